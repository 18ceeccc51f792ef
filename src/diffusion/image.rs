//! Images and the VAE's pixel tensors: decoded samples to 8-bit RGB, and 8-bit RGB to the
//! [−1, 1] tensors the VAE encodes. The image type itself, its PNG files and resizing live in
//! [`lfvoid_envs::output`], shared with the envs' renders.

pub use lfvoid_envs::output::RgbImage;

use crate::{Error, Gpu, Result, Tensor};

/// Images of a [B, 3, H, W] tensor in [-1, 1] (the VAE's output), mapped as diffusers does:
/// clamp((x + 1) / 2, 0, 1) · 255, rounded.
pub fn from_decoded(images: &Tensor) -> Result<Vec<RgbImage>> {
    let d = images.dims();
    if d.len() != 4 || d[1] != 3 {
        return Err(Error::InvalidArgument {
            op: "RGB image",
            why: format!("expected [B, 3, H, W], got {}", images.shape()),
        });
    }
    let (b, h, w) = (d[0], d[2], d[3]);
    let data = images.to_vec_f32()?;
    Ok((0..b)
        .map(|i| {
            let mut pixels = Vec::with_capacity(h * w * 3);
            for y in 0..h {
                for x in 0..w {
                    for c in 0..3 {
                        let v = data[((i * 3 + c) * h + y) * w + x];
                        pixels.push(((v / 2.0 + 0.5).clamp(0.0, 1.0) * 255.0).round() as u8);
                    }
                }
            }
            RgbImage { width: w, height: h, pixels }
        })
        .collect())
}

/// Images of one size as a [N, 3, H, W] tensor in [−1, 1] (x / 127.5 − 1), the VAE's input as
/// diffusers' image processor makes it. The caller checks that the sizes agree.
pub fn to_tensor(gpu: &Gpu, images: &[RgbImage]) -> Result<Tensor> {
    let (w, h) = images.first().map_or((0, 0), |i| (i.width, i.height));
    let mut data = Vec::with_capacity(images.len() * 3 * h * w);
    for image in images {
        data.extend(image.planar().map(|p| f32::from(p) / 127.5 - 1.0));
    }
    Tensor::from_f32(gpu, &data, [images.len(), 3, h, w])
}
