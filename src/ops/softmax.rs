//! Softmax and log-softmax along the last axis.

use bytemuck::{Pod, Zeroable};

use super::params::count;
use crate::autograd::record;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{Error, Result, Tensor};

const SOFTMAX_ROWS: Kernel = Kernel::new(Shader::Softmax, "softmax_rows");

/// `softmax_rows`' parameters, mirrored by `SoftmaxParams` in softmax.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct SoftmaxParams {
    rows: u32,
    len: u32,
}

/// softmax.wgsl's buffer bindings.
mod slot {
    pub(super) const DST: u32 = 1;
    pub(super) const SRC: u32 = 2;
}

fn softmax_kind(x: &Tensor, log: bool) -> Result<Tensor> {
    let dtype = x.expect_float("softmax")?;
    let len = *x
        .dims()
        .last()
        .ok_or(Error::InvalidArgument { op: "softmax", why: "a scalar has no last axis to normalise".into() })?;
    let rows = x.numel() / len.max(1);
    let out = Tensor::empty(x.gpu(), x.shape().clone(), dtype)?;
    let params = SoftmaxParams { rows: count(rows)?, len: count(len)? };
    x.gpu().dispatch(
        SOFTMAX_ROWS.at(dtype),
        &[("LOG", if log { 1.0 } else { 0.0 })],
        &params,
        &[(slot::DST, out.buffer()), (slot::SRC, x.buffer())],
        Grid::Linear(rows as u64),
    )?;
    Ok(out)
}

/// exp(x - max) / sum(exp(x - max)) along the last axis.
pub fn softmax(x: &Tensor) -> Result<Tensor> {
    record("softmax", &[x], || softmax_kind(x, false), |s| Ok(vec![Some(softmax_backward(s.output, s.grad)?)]))
}

/// The gradient of softmax's input from its output y and output gradient g:
/// y * (g - sum(g * y)) along the last axis.
pub fn softmax_backward(y: &Tensor, g: &Tensor) -> Result<Tensor> {
    y.mul(&g.sub(&g.mul(y)?.sum(-1, true)?)?)
}

/// x - max - log(sum(exp(x - max))) along the last axis.
pub fn log_softmax(x: &Tensor) -> Result<Tensor> {
    record(
        "log_softmax",
        &[x],
        || softmax_kind(x, true),
        |s| {
            // dx = g - softmax(x) * sum(g), with softmax(x) = exp(output).
            Ok(vec![Some(s.grad.sub(&s.output.exp()?.mul(&s.grad.sum(-1, true)?)?)?)])
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(SoftmaxParams, [SOFTMAX_ROWS], [rows, len]);
    }
}
