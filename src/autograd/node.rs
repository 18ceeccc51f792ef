//! Recording: an op on tracked inputs runs untracked and its result gets a node holding the
//! inputs and the backward rule ([`crate::tensor::Node`]).

use super::mode::{is_grad_enabled, no_grad};
use crate::tensor::{InputGrads, Node, Recorded, Saved};
use crate::{Error, Result, Tensor};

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
    Ok(output.detach().with_node(Node::of_op(recorded)))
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
