//! Softmax and log-softmax along the last axis.

use bytemuck::{Pod, Zeroable};

use super::params::count;
use crate::autograd::record;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{Error, Result, Tensor};

const SOFTMAX_ROWS: Kernel = Kernel::new(Shader::Softmax, "softmax_rows");
/// One thread per row, for rows of at most [`SHORT_ROW`] (cross-attention maps over 77 tokens).
const SOFTMAX_SHORT_ROWS: Kernel = Kernel::new(Shader::Softmax, "softmax_short_rows");
/// The longest row `softmax_short_rows` takes. On the software adapter one thread per 77-wide
/// row runs about 100 times faster than a 256-thread workgroup per row (`cargo bench --bench
/// kernels -- reductions`); past a few hundred values a row's workgroup has work for its threads.
const SHORT_ROW: usize = 128;
/// Threads per workgroup of `softmax_short_rows`.
const SHORT_ROWS_PER_WORKGROUP: u64 = 64;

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
    let (kernel, grid) = if len <= SHORT_ROW {
        (SOFTMAX_SHORT_ROWS, Grid::covering(rows as u64, SHORT_ROWS_PER_WORKGROUP))
    } else {
        (SOFTMAX_ROWS, Grid::Linear(rows as u64))
    };
    x.gpu().dispatch(
        kernel.at(dtype),
        &[("LOG", if log { 1.0 } else { 0.0 })],
        &params,
        &[(slot::DST, out.buffer()), (slot::SRC, x.buffer())],
        grid,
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
        assert_params_mirror!(SoftmaxParams, [SOFTMAX_ROWS, SOFTMAX_SHORT_ROWS], [rows, len]);
    }
}
