//! Decoded images as 8-bit RGB, tiled into a grid and encoded as PNG.

use crate::{Error, Result, Tensor};

/// An 8-bit RGB image, rows top to bottom, pixels interleaved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// width · height · 3 bytes.
    pub pixels: Vec<u8>,
}

impl RgbImage {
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

    /// Equal-sized images tiled row by row on a grid of ⌈√n⌉ columns (black where the last row is short).
    pub fn grid(images: &[RgbImage]) -> Option<RgbImage> {
        let first = images.first()?;
        let (w, h) = (first.width, first.height);
        let cols = (images.len() as f64).sqrt().ceil() as usize;
        let rows = images.len().div_ceil(cols);
        let mut out = RgbImage { width: cols * w, height: rows * h, pixels: vec![0; cols * w * rows * h * 3] };
        for (k, image) in images.iter().enumerate() {
            let (gx, gy) = ((k % cols) * w, (k / cols) * h);
            for y in 0..h {
                let dst = ((gy + y) * out.width + gx) * 3;
                out.pixels[dst..dst + w * 3].copy_from_slice(&image.pixels[y * w * 3..(y + 1) * w * 3]);
            }
        }
        Some(out)
    }

    /// The image as PNG bytes.
    pub fn to_png(&self) -> std::result::Result<Vec<u8>, png::EncodingError> {
        let mut bytes = Vec::new();
        let mut encoder = png::Encoder::new(&mut bytes, self.width as u32, self.height as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.write_header()?.write_image_data(&self.pixels)?;
        Ok(bytes)
    }
}
