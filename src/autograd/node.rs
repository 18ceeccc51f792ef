//! The recorded graph: each tracked tensor owns a node; an op's node holds its inputs and the rule
//! that turns the output's gradient into the inputs' gradients.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use super::mode::{is_grad_enabled, no_grad};
use crate::{Error, Result, Tensor};

/// The identity of a tracked tensor: clones and the gradient store agree on it, a reshape or any
/// other op makes a new one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TensorId(u64);

impl TensorId {
    fn fresh() -> Self {
        static NEXT: AtomicU64 = AtomicU64::new(1);
        Self(NEXT.fetch_add(1, Ordering::Relaxed))
    }
}

/// What a backward rule gets: the output's gradient, the op's inputs and output (untracked), and
/// which inputs need a gradient (a rule may skip the others).
pub(crate) struct Saved<'a> {
    pub grad: &'a Tensor,
    pub inputs: &'a [Tensor],
    pub output: &'a Tensor,
    pub needs: &'a [bool],
}

/// One gradient per input (`None`: no gradient flows there). A gradient may have the output's
/// broadcast shape: the engine sums it back to the input's shape.
pub(crate) type InputGrads = Vec<Option<Tensor>>;
type Rule = Box<dyn FnOnce(Saved<'_>) -> Result<InputGrads> + Send>;

pub(crate) struct Recorded {
    pub op: &'static str,
    pub inputs: Vec<Tensor>,
    pub output: Tensor,
    pub rule: Rule,
}

pub(crate) enum State {
    /// A tensor marked with `requires_grad`: its gradient is kept in the store.
    Leaf,
    /// The result of an op, not yet differentiated.
    Op(Recorded),
    /// The result of an op whose graph a backward pass has already consumed.
    Freed(&'static str),
}

/// A tracked tensor's place in the graph.
pub struct Node {
    pub(crate) id: TensorId,
    pub(crate) state: Mutex<State>,
}

impl Node {
    pub(crate) fn leaf() -> Arc<Self> {
        Arc::new(Self { id: TensorId::fresh(), state: Mutex::new(State::Leaf) })
    }

    pub(crate) fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

/// Whether an op on `inputs` would be recorded now.
pub(crate) fn is_tracking(inputs: &[&Tensor]) -> bool {
    is_grad_enabled() && inputs.iter().any(|t| t.tracks_grad())
}

/// Runs `forward` with recording off (ops it calls inside stay untracked) and, when grad mode is
/// on and an input tracks gradients, makes the result remember `op`, its inputs and `rule`.
pub(crate) fn record<R>(
    op: &'static str,
    inputs: &[&Tensor],
    forward: impl FnOnce() -> Result<Tensor>,
    rule: R,
) -> Result<Tensor>
where
    R: FnOnce(Saved<'_>) -> Result<InputGrads> + Send + 'static,
{
    let tracking = is_tracking(inputs);
    let output = no_grad(forward)?;
    if !tracking {
        return Ok(output);
    }
    let recorded = Recorded {
        op,
        inputs: inputs.iter().map(|t| (*t).clone()).collect(),
        output: output.detach(),
        rule: Box::new(rule),
    };
    let node = Arc::new(Node { id: TensorId::fresh(), state: Mutex::new(State::Op(recorded)) });
    Ok(output.detach().with_node(node))
}

/// The rule of an op that has no backward yet: differentiating through it is a typed error.
pub(crate) fn no_backward(op: &'static str) -> impl FnOnce(Saved<'_>) -> Result<InputGrads> + Send + 'static {
    move |_| {
        Err(Error::NoBackward {
            op,
            why: "this op has no backward rule; compute it under `no_grad` or on detached inputs".into(),
        })
    }
}
