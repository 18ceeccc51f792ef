//! Gated activations: value · act(gate) where the last axis holds the value half, then the gate
//! half (diffusers' GEGLU with GELU), as one kernel instead of two slices, an activation and a
//! product.

use bytemuck::{Pod, Zeroable};

use super::activation::Activation;
use super::elementwise::slot;
use super::params::count;
use crate::autograd::record;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{Error, Result, Tensor};

const GATED: Kernel = Kernel::new(Shader::Elementwise, "gated");
const GATED_BACKWARD: Kernel = Kernel::new(Shader::Elementwise, "gated_backward");
const WG: u64 = 256;

/// `gated`'s and `gated_backward`'s parameters, mirrored by `GatedParams` in elementwise.wgsl:
/// `count` is the dispatch's elements, `half` the width of each half.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct GatedParams {
    count: u32,
    half: u32,
}

/// h [..., 2·D] -> [..., D]: h[..., :D] · act(h[..., D:]), with its backward.
pub fn gated_activation(h: &Tensor, activation: Activation) -> Result<Tensor> {
    let dtype = h.expect_float("gated activation")?;
    let width = h.dims().last().copied().unwrap_or(0);
    if width % 2 != 0 || width == 0 {
        return Err(Error::InvalidArgument {
            op: "gated activation",
            why: format!("the last axis of {} must hold a value half and a gate half (an even width)", h.shape()),
        });
    }
    let half = width / 2;
    record(
        "gated_activation",
        &[h],
        || {
            let mut dims = h.dims().to_vec();
            *dims.last_mut().expect("rank checked above") = half;
            let out = Tensor::empty(h.gpu(), dims, dtype)?;
            dispatch(GATED, &out, h, None, half, activation)?;
            Ok(out)
        },
        move |s| {
            s.grad.expect_dtype("gated activation backward", dtype)?;
            let dh = Tensor::empty(s.inputs[0].gpu(), s.inputs[0].shape().clone(), dtype)?;
            dispatch(GATED_BACKWARD, &dh, &s.inputs[0], Some(s.grad), half, activation)?;
            Ok(vec![Some(dh)])
        },
    )
}

/// One `gated` or `gated_backward` dispatch over `out`'s elements.
fn dispatch(
    kernel: Kernel,
    out: &Tensor,
    h: &Tensor,
    grad: Option<&Tensor>,
    half: usize,
    activation: Activation,
) -> Result<()> {
    let params = GatedParams { count: count(out.numel())?, half: count(half)? };
    let mut bindings = vec![(slot::DST, out.buffer()), (slot::SRC0, h.buffer())];
    bindings.extend(grad.map(|g| (slot::SRC1, g.buffer())));
    out.gpu().dispatch(
        kernel.at(out.dtype()),
        &[("OP", activation.code() as f64)],
        &params,
        &bindings,
        Grid::covering(out.numel() as u64, WG),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(GatedParams, [GATED, GATED_BACKWARD], [count, half]);
    }
}
