//! `CLIPImageProcessor`'s preprocessing (transformers' PIL backend): the shortest edge resized
//! with PIL's bicubic filter, the centre cropped, then rescaled and normalised per channel, giving
//! the vision tower's pixel values [3, H, W].
//!
//! The resize follows PIL's 8-bit resampling: per output pixel, the bicubic kernel (a = −0.5,
//! support 2, widened by the scale when shrinking) over the input pixels whose centres it covers,
//! normalised to sum 1, turned into 22-bit fixed point, and applied horizontally then vertically
//! with rounding and clamping to u8 after each pass. [`resample_matrix`] gives the same weights
//! in float for resizing on the GPU.

use crate::diffusion::config::Preprocess;
use crate::diffusion::image::RgbImage;
use crate::{Error, Result};

/// PIL's fixed-point precision for 8-bit images.
const PRECISION_BITS: u32 = 32 - 8 - 2;
/// The bicubic kernel's half-width at scale 1.
const SUPPORT: f64 = 2.0;

/// PIL's bicubic kernel (Keys, a = −0.5).
fn bicubic(x: f64) -> f64 {
    const A: f64 = -0.5;
    let x = x.abs();
    if x < 1.0 {
        ((A + 2.0) * x - (A + 3.0)) * x * x + 1.0
    } else if x < 2.0 {
        (((x - 5.0) * x + 8.0) * x - 4.0) * A
    } else {
        0.0
    }
}

/// Per output position of a resize from `input` to `output` samples: the first input sample read
/// and the normalised weights of the samples from there on.
pub fn resample_weights(input: usize, output: usize) -> Vec<(usize, Vec<f64>)> {
    let scale = input as f64 / output as f64;
    let filter_scale = scale.max(1.0);
    let support = SUPPORT * filter_scale;
    (0..output)
        .map(|out| {
            let center = (out as f64 + 0.5) * scale;
            // C's truncating casts, as PIL rounds the window's ends.
            let first = ((center - support + 0.5) as i64).max(0) as usize;
            let end = ((center + support + 0.5) as i64).min(input as i64) as usize;
            let mut weights: Vec<f64> =
                (first..end).map(|x| bicubic((x as f64 - center + 0.5) / filter_scale)).collect();
            let total: f64 = weights.iter().sum();
            if total != 0.0 {
                weights.iter_mut().for_each(|w| *w /= total);
            }
            (first, weights)
        })
        .collect()
}

/// The resize from `input` to `output` samples as a dense [output, input] matrix (f32, row-major):
/// PIL's weights without its rounding to u8.
pub fn resample_matrix(input: usize, output: usize) -> Vec<f32> {
    let mut matrix = vec![0.0f32; output * input];
    for (out, (first, weights)) in resample_weights(input, output).into_iter().enumerate() {
        for (k, w) in weights.into_iter().enumerate() {
            matrix[out * input + first + k] = w as f32;
        }
    }
    matrix
}

/// One 8-bit pass along rows (`horizontal`) or columns, as PIL computes it.
fn pass(image: &RgbImage, width: usize, height: usize, horizontal: bool) -> RgbImage {
    let weights =
        if horizontal { resample_weights(image.width, width) } else { resample_weights(image.height, height) };
    let fixed: Vec<(usize, Vec<i64>)> = weights
        .into_iter()
        .map(|(first, ws)| {
            let scaled = ws.iter().map(|&w| {
                let v = w * f64::from(1u32 << PRECISION_BITS);
                (if v < 0.0 { v - 0.5 } else { v + 0.5 }) as i64
            });
            (first, scaled.collect())
        })
        .collect();
    let mut pixels = vec![0u8; width * height * 3];
    for y in 0..height {
        for x in 0..width {
            let (first, ks) = &fixed[if horizontal { x } else { y }];
            for c in 0..3 {
                let mut sum: i64 = 1 << (PRECISION_BITS - 1);
                for (k, &w) in ks.iter().enumerate() {
                    let (sx, sy) = if horizontal { (first + k, y) } else { (x, first + k) };
                    sum += i64::from(image.pixels[(sy * image.width + sx) * 3 + c]) * w;
                }
                pixels[(y * width + x) * 3 + c] = (sum >> PRECISION_BITS).clamp(0, 255) as u8;
            }
        }
    }
    RgbImage { width, height, pixels }
}

/// `image` resized to `width` × `height` as PIL's `Image.resize(…, BICUBIC)` does it on RGB.
pub fn resize_bicubic(image: &RgbImage, width: usize, height: usize) -> RgbImage {
    let across = if width != image.width { pass(image, width, image.height, true) } else { image.clone() };
    if height != across.height {
        pass(&across, width, height, false)
    } else {
        across
    }
}

/// The size (width, height) whose shorter side is `edge`, the longer scaled and truncated as
/// transformers' `get_resize_output_image_size` does.
pub fn shortest_edge_size(width: usize, height: usize, edge: usize) -> (usize, usize) {
    let (short, long) = if width <= height { (width, height) } else { (height, width) };
    let scaled = (edge as f64 * long as f64 / short as f64) as usize;
    if width <= height {
        (edge, scaled)
    } else {
        (scaled, edge)
    }
}

/// The pixel values [3, H, W] (channel-major) that `preprocess` makes of `image`.
pub fn pixel_values(image: &RgbImage, preprocess: &Preprocess) -> Result<Vec<f32>> {
    let resized = match preprocess.shortest_edge {
        Some(edge) => {
            let (w, h) = shortest_edge_size(image.width, image.height, edge);
            resize_bicubic(image, w, h)
        }
        None => image.clone(),
    };
    let (ch, cw) = preprocess.crop.unwrap_or((resized.height, resized.width));
    if ch > resized.height || cw > resized.width {
        return Err(Error::InvalidArgument {
            op: "CLIP preprocessing",
            why: format!(
                "the crop {ch}×{cw} is larger than the resized {}×{} image; give a preprocessor config whose \
                 shortest edge is at least the crop",
                resized.height, resized.width
            ),
        });
    }
    let (top, left) = ((resized.height - ch) / 2, (resized.width - cw) / 2);
    let mut values = Vec::with_capacity(3 * ch * cw);
    for c in 0..3 {
        for y in top..top + ch {
            for x in left..left + cw {
                let rescaled = (f64::from(resized.pixels[(y * resized.width + x) * 3 + c]) * preprocess.rescale) as f32;
                values.push((rescaled - preprocess.mean[c]) / preprocess.std[c]);
            }
        }
    }
    Ok(values)
}
