//! Gradient checkpointing: a segment of ops whose intermediate results are not kept for the
//! backward pass but recomputed there, trading one more forward of the segment for its
//! activations' memory (`torch.utils.checkpoint`, as diffusers' training scripts use it per U-Net
//! layer).

use std::sync::Arc;

use super::mode::enable_grad;
use super::node::record;
use crate::{Result, Tensor};

/// `segment(inputs)` recorded as one op: its forward runs untracked, so nothing inside it stays
/// alive for the backward but the inputs and the result; the backward runs the segment again
/// with recording on and differentiates that. Parameters the segment reads (tensors that
/// require grad, captured by the closure) get their gradients too. The segment must compute the
/// same function both times: no random draws that differ between calls.
pub fn checkpoint<F>(op: &'static str, inputs: &[&Tensor], segment: F) -> Result<Tensor>
where
    F: Fn(&[Tensor]) -> Result<Tensor> + Send + Sync + 'static,
{
    let segment = Arc::new(segment);
    let forward = segment.clone();
    let detached: Vec<Tensor> = inputs.iter().map(|t| t.detach()).collect();
    record(
        op,
        inputs,
        move || forward(&detached),
        move |saved| {
            let fresh: Vec<Tensor> = saved
                .inputs
                .iter()
                .zip(saved.needs)
                .map(|(t, &needed)| if needed { t.requires_grad() } else { t.detach() })
                .collect();
            let output = enable_grad(|| segment(&fresh))?;
            if !output.tracks_grad() {
                return Ok(vec![None; fresh.len()]);
            }
            let mut grads = output.backward_with(saved.grad)?;
            let input_grads = fresh.iter().map(|t| grads.remove(t)).collect();
            saved.leaf_grads.extend(grads.into_entries());
            Ok(input_grads)
        },
    )
}
