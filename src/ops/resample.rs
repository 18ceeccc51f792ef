//! Nearest upsampling and 2-D pooling of NCHW tensors.

use bytemuck::{Pod, Zeroable};

use super::params::count;
use crate::autograd::record;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{Error, Result, Tensor};

const UPSAMPLE_NEAREST: Kernel = Kernel::new(Shader::Resample, "upsample_nearest");
const POOL2D: Kernel = Kernel::new(Shader::Resample, "pool2d");
const POOL2D_BACKWARD: Kernel = Kernel::new(Shader::Resample, "pool2d_backward");

/// `upsample_nearest`'s parameters, mirrored by `UpsampleParams` in resample.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct UpsampleParams {
    /// N * C.
    planes: u32,
    h: u32,
    w: u32,
    factor: u32,
}

/// `pool2d`'s and `pool2d_backward`'s parameters, mirrored by `PoolParams` in resample.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct PoolParams {
    /// N * C.
    planes: u32,
    h: u32,
    w: u32,
    ho: u32,
    wo: u32,
    kh: u32,
    kw: u32,
    stride_h: u32,
    stride_w: u32,
    pad_h: u32,
    pad_w: u32,
}

impl PoolParams {
    /// The window of `options` over [n, c, h, w] into [n, c, out.0, out.1].
    fn new([n, c, h, w]: [usize; 4], out: (usize, usize), options: &Pool2dOptions) -> Result<Self> {
        let Pool2dOptions { kernel: k, stride: s, padding: p } = *options;
        Ok(Self {
            planes: count(n * c)?,
            h: count(h)?,
            w: count(w)?,
            ho: count(out.0)?,
            wo: count(out.1)?,
            kh: count(k.0)?,
            kw: count(k.1)?,
            stride_h: count(s.0)?,
            stride_w: count(s.1)?,
            pad_h: count(p.0)?,
            pad_w: count(p.1)?,
        })
    }
}

/// resample.wgsl's buffer bindings.
mod slot {
    pub(super) const DST: u32 = 1;
    pub(super) const SRC: u32 = 2;
    pub(super) const OUT_GRAD: u32 = 3;
}

fn expect_nchw(op: &'static str, x: &Tensor) -> Result<[usize; 4]> {
    x.expect_float(op)?;
    match x.dims() {
        &[n, c, h, w] => Ok([n, c, h, w]),
        _ => Err(Error::InvalidArgument { op, why: format!("needs an [N, C, H, W] tensor, got {}", x.shape()) }),
    }
}

/// Each pixel repeated `factor` x `factor` times (the U-Net's Upsample2D uses 2).
pub fn upsample_nearest(x: &Tensor, factor: usize) -> Result<Tensor> {
    record(
        "upsample_nearest",
        &[x],
        || upsample_kernel(x, factor),
        move |s| {
            // Each input pixel's gradient is the sum over its factor x factor block.
            let window = Pool2dOptions { kernel: (factor, factor), stride: (factor, factor), padding: (0, 0) };
            Ok(vec![Some(pool2d_kernel(s.grad, PoolKind::Average, &window)?.scale((factor * factor) as f32)?)])
        },
    )
}

fn upsample_kernel(x: &Tensor, factor: usize) -> Result<Tensor> {
    let [n, c, h, w] = expect_nchw("upsample_nearest", x)?;
    if factor == 0 {
        return Err(Error::InvalidArgument { op: "upsample_nearest", why: "the factor must be at least 1".into() });
    }
    let out = Tensor::empty(x.gpu(), [n, c, h * factor, w * factor], x.dtype())?;
    let params = UpsampleParams { planes: count(n * c)?, h: count(h)?, w: count(w)?, factor: count(factor)? };
    x.gpu().dispatch(
        UPSAMPLE_NEAREST.at(x.dtype()),
        &[],
        &params,
        &[(slot::DST, out.buffer()), (slot::SRC, x.buffer())],
        Grid::covering(out.numel() as u64, 256),
    )?;
    Ok(out)
}

/// Which statistic a pooling window takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoolKind {
    /// The mean over the window, padding counted as zeros.
    Average,
    /// The largest element in the window (padding ignored).
    Max,
}

/// Window, stride and padding of a pooling, as (height, width).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pool2dOptions {
    /// Window size.
    pub kernel: (usize, usize),
    /// Step between windows.
    pub stride: (usize, usize),
    /// Padding on each side; at most half the window.
    pub padding: (usize, usize),
}

/// 2-D pooling (torch's avg_pool2d / max_pool2d, floor mode).
pub fn pool2d(x: &Tensor, kind: PoolKind, options: &Pool2dOptions) -> Result<Tensor> {
    let o = *options;
    record(
        "pool2d",
        &[x],
        || pool2d_kernel(x, kind, options),
        move |s| Ok(vec![Some(pool2d_backward(&s.inputs[0], s.grad, kind, &o)?)]),
    )
}

/// The gradient of [`pool2d`]'s input x from the output gradient `grad` (max pooling routes each
/// window's gradient to its first maximum).
pub fn pool2d_backward(x: &Tensor, grad: &Tensor, kind: PoolKind, options: &Pool2dOptions) -> Result<Tensor> {
    let [n, c, h, w] = expect_nchw("pool2d_backward", x)?;
    let [gn, gc, ho, wo] = expect_nchw("pool2d_backward", grad)?;
    if (gn, gc) != (n, c) {
        return Err(Error::ShapeMismatch {
            op: "pool2d_backward",
            lhs: x.shape().clone(),
            rhs: grad.shape().clone(),
            why: "the gradient needs the input's batch and channels".into(),
        });
    }
    grad.expect_dtype("pool2d_backward", x.dtype())?;
    let out = Tensor::empty(x.gpu(), x.shape().clone(), x.dtype())?;
    let params = PoolParams::new([n, c, h, w], (ho, wo), options)?;
    x.gpu().dispatch(
        POOL2D_BACKWARD.at(x.dtype()),
        &[("MAX_POOL", if kind == PoolKind::Max { 1.0 } else { 0.0 })],
        &params,
        &[(slot::DST, out.buffer()), (slot::SRC, x.buffer()), (slot::OUT_GRAD, grad.buffer())],
        Grid::covering(out.numel() as u64, 256),
    )?;
    Ok(out)
}

fn pool2d_kernel(x: &Tensor, kind: PoolKind, options: &Pool2dOptions) -> Result<Tensor> {
    let [n, c, h, w] = expect_nchw("pool2d", x)?;
    let Pool2dOptions { kernel: k, stride: s, padding: p } = *options;
    let valid = k.0 > 0
        && k.1 > 0
        && s.0 > 0
        && s.1 > 0
        && 2 * p.0 <= k.0
        && 2 * p.1 <= k.1
        && h + 2 * p.0 >= k.0
        && w + 2 * p.1 >= k.1;
    if !valid {
        return Err(Error::InvalidArgument {
            op: "pool2d",
            why: format!("window {k:?}, stride {s:?}, padding {p:?} do not fit a {h}x{w} input (padding at most half the window)"),
        });
    }
    let ho = (h + 2 * p.0 - k.0) / s.0 + 1;
    let wo = (w + 2 * p.1 - k.1) / s.1 + 1;
    let out = Tensor::empty(x.gpu(), [n, c, ho, wo], x.dtype())?;
    let params = PoolParams::new([n, c, h, w], (ho, wo), options)?;
    x.gpu().dispatch(
        POOL2D.at(x.dtype()),
        &[("MAX_POOL", if kind == PoolKind::Max { 1.0 } else { 0.0 })],
        &params,
        &[(slot::DST, out.buffer()), (slot::SRC, x.buffer())],
        Grid::covering(out.numel() as u64, 256),
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(UpsampleParams, [UPSAMPLE_NEAREST], [planes, h, w, factor]);
        assert_params_mirror!(
            PoolParams,
            [POOL2D, POOL2D_BACKWARD],
            [planes, h, w, ho, wo, kh, kw, stride_h, stride_w, pad_h, pad_w]
        );
    }
}
