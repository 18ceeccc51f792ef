//! The tape's node: each tracked tensor owns one; an op's node holds its inputs and the rule that
//! turns the output's gradient into the inputs' gradients. It lives beside the tensor that holds
//! it, so [`crate::autograd`], which records and walks these nodes, depends on the tensor and not
//! the other way round.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use crate::{Result, Tensor};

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
/// which inputs need a gradient (a rule may skip the others). A rule that differentiates leaves
/// which are not among its inputs (a checkpointed segment's parameters) adds their gradients to
/// `leaf_grads`.
pub(crate) struct Saved<'a> {
    pub grad: &'a Tensor,
    pub inputs: &'a [Tensor],
    pub output: &'a Tensor,
    pub needs: &'a [bool],
    pub leaf_grads: &'a mut Vec<(TensorId, Tensor)>,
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

    /// The node of an op's result.
    pub(crate) fn of_op(recorded: Recorded) -> Arc<Self> {
        Arc::new(Self { id: TensorId::fresh(), state: Mutex::new(State::Op(recorded)) })
    }

    pub(crate) fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}
