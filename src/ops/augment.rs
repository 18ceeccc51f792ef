//! DrQ-v2's image augmentation as differentiable ops: replicate padding, translation by
//! per-sample offsets sampled bilinearly, and the random shift built from them.

use bytemuck::{Pod, Zeroable};

use super::params::count;
use super::random::RandomKey;
use crate::autograd::record;
use crate::gpu::{Grid, Kernel, Shader};
use crate::philox::uniform;
use crate::{DType, Error, Result, Tensor};

const PAD_REPLICATE: Kernel = Kernel::new(Shader::Augment, "pad_replicate");
const PAD_REPLICATE_BACKWARD: Kernel = Kernel::new(Shader::Augment, "pad_replicate_backward");
const TRANSLATE_BILINEAR: Kernel = Kernel::new(Shader::Augment, "translate_bilinear");
const TRANSLATE_BILINEAR_BACKWARD: Kernel = Kernel::new(Shader::Augment, "translate_bilinear_backward");

/// `pad_replicate`'s and its backward's parameters, mirrored by `PadParams` in augment.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct PadParams {
    /// N * C.
    planes: u32,
    h: u32,
    w: u32,
    pad: u32,
}

/// `translate_bilinear`'s and its backward's parameters, mirrored by `TranslateParams` in
/// augment.wgsl: the image is [n, c, h, w], the translated one [n, c, ho, wo].
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct TranslateParams {
    n: u32,
    c: u32,
    h: u32,
    w: u32,
    ho: u32,
    wo: u32,
}

/// augment.wgsl's buffer bindings.
mod slot {
    pub(super) const DST: u32 = 1;
    pub(super) const SRC: u32 = 2;
    pub(super) const OFFSETS: u32 = 3;
}

fn expect_nchw(op: &'static str, x: &Tensor) -> Result<[usize; 4]> {
    x.expect_dtype(op, DType::F32)?;
    match x.dims() {
        &[n, c, h, w] if h > 0 && w > 0 => Ok([n, c, h, w]),
        _ => {
            Err(Error::InvalidArgument { op, why: format!("needs a non-empty [N, C, H, W] tensor, got {}", x.shape()) })
        }
    }
}

/// x [N, C, H, W] padded by `pad` on every side with copies of the edge pixels
/// (torch's F.pad(mode="replicate")): [N, C, H + 2 pad, W + 2 pad].
pub fn pad_replicate(x: &Tensor, pad: usize) -> Result<Tensor> {
    record(
        "pad_replicate",
        &[x],
        || pad_kernel(PAD_REPLICATE, x, pad, None),
        move |s| Ok(vec![Some(pad_kernel(PAD_REPLICATE_BACKWARD, s.grad, pad, Some(s.inputs[0].dims()))?)]),
    )
}

/// The forward (`input` None: x is the image) or the backward (x is the padded gradient, `input`
/// the image's dims).
fn pad_kernel(kernel: Kernel, x: &Tensor, pad: usize, input: Option<&[usize]>) -> Result<Tensor> {
    let [n, c, h, w] = match input {
        Some(&[n, c, h, w]) => [n, c, h, w],
        _ => expect_nchw("pad_replicate", x)?,
    };
    let dims = if input.is_some() { [n, c, h, w] } else { [n, c, h + 2 * pad, w + 2 * pad] };
    let out = Tensor::empty(x.gpu(), dims, DType::F32)?;
    let params = PadParams { planes: count(n * c)?, h: count(h)?, w: count(w)?, pad: count(pad)? };
    x.gpu().dispatch(
        kernel,
        &[],
        &params,
        &[(slot::DST, out.buffer()), (slot::SRC, x.buffer())],
        Grid::covering(out.numel() as u64, 256),
    )?;
    Ok(out)
}

/// x [N, C, H, W] sampled bilinearly at (i + offsets[n, 0], j + offsets[n, 1]) for every output
/// pixel (i, j) of [N, C, Ho, Wo], zero outside the image. With integer offsets this is a crop
/// (DrQ-v2's grid_sample shift). The offsets [N, 2] (y, x in pixels) get no gradient.
pub fn translate_bilinear(x: &Tensor, offsets: &Tensor, out_size: (usize, usize)) -> Result<Tensor> {
    let [n, c, h, w] = expect_nchw("translate_bilinear", x)?;
    offsets.expect_dtype("translate_bilinear", DType::F32)?;
    if offsets.dims() != [n, 2] {
        return Err(Error::InvalidArgument {
            op: "translate_bilinear",
            why: format!("offsets must be [N, 2] = [{n}, 2] (y, x per sample), got {}", offsets.shape()),
        });
    }
    let offsets = offsets.detach();
    let params = TranslateParams {
        n: count(n)?,
        c: count(c)?,
        h: count(h)?,
        w: count(w)?,
        ho: count(out_size.0)?,
        wo: count(out_size.1)?,
    };
    let forward_offsets = offsets.clone();
    record(
        "translate_bilinear",
        &[x],
        || translate_kernel(TRANSLATE_BILINEAR, x, &forward_offsets, &params, [n, c, out_size.0, out_size.1]),
        move |s| {
            Ok(vec![Some(translate_kernel(TRANSLATE_BILINEAR_BACKWARD, s.grad, &offsets, &params, [n, c, h, w])?)])
        },
    )
}

fn translate_kernel(
    kernel: Kernel,
    x: &Tensor,
    offsets: &Tensor,
    params: &TranslateParams,
    out: [usize; 4],
) -> Result<Tensor> {
    let out = Tensor::empty(x.gpu(), out, DType::F32)?;
    let bindings = [(slot::DST, out.buffer()), (slot::SRC, x.buffer()), (slot::OFFSETS, offsets.buffer())];
    x.gpu().dispatch(kernel, &[], params, &bindings, Grid::covering(out.numel() as u64, 256))?;
    Ok(out)
}

/// Integer shifts in [0, 2 pad] per sample, (y, x), drawn from Philox under `key`: the same
/// numbers on every adapter.
pub fn random_shift_offsets(gpu: &crate::Gpu, batch: usize, pad: usize, key: RandomKey) -> Result<Tensor> {
    let choices = (2 * pad + 1) as f32;
    let offsets: Vec<f32> = (0..2 * batch)
        .map(|i| (uniform(i as u32, key.seed, key.stream) * choices).floor().min(choices - 1.0))
        .collect();
    Tensor::from_f32(gpu, &offsets, [batch, 2])
}

/// DrQ-v2's random shift: replicate-pad by `pad`, then translate each sample by an integer offset
/// in [0, 2 pad] (from [`random_shift_offsets`]) back to the input's size.
pub fn random_shift(x: &Tensor, pad: usize, key: RandomKey) -> Result<Tensor> {
    let [n, _, h, w] = expect_nchw("random_shift", x)?;
    let offsets = random_shift_offsets(x.gpu(), n, pad, key)?;
    translate_bilinear(&pad_replicate(x, pad)?, &offsets, (h, w))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(PadParams, [PAD_REPLICATE, PAD_REPLICATE_BACKWARD], [planes, h, w, pad]);
        assert_params_mirror!(TranslateParams, [TRANSLATE_BILINEAR, TRANSLATE_BILINEAR_BACKWARD], [n, c, h, w, ho, wo]);
    }
}
