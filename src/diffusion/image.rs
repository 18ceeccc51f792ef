//! Images as 8-bit RGB: decoded from the VAE or read from PNG files, resized, tiled into a grid
//! and encoded as PNG.

use std::path::Path;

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

    /// Reads an 8-bit PNG (RGB, RGBA with alpha dropped, grey or grey + alpha); other depths
    /// and palettes are expanded to 8-bit RGB first.
    pub fn read_png(path: &Path) -> std::result::Result<RgbImage, String> {
        let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
        let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
        decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
        let mut reader = decoder.read_info().map_err(|e| format!("not a readable PNG ({e})"))?;
        let mut buffer = vec![0; reader.output_buffer_size().ok_or("the PNG is too large")?];
        let frame = reader.next_frame(&mut buffer).map_err(|e| format!("not a readable PNG ({e})"))?;
        let (width, height) = (frame.width as usize, frame.height as usize);
        let data = &buffer[..frame.buffer_size()];
        let channels = match frame.color_type {
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            png::ColorType::Grayscale => 1,
            png::ColorType::GrayscaleAlpha => 2,
            png::ColorType::Indexed => return Err("an indexed PNG that could not be expanded".into()),
        };
        let pixels = data
            .chunks_exact(channels)
            .flat_map(|p| if channels < 3 { [p[0], p[0], p[0]] } else { [p[0], p[1], p[2]] })
            .collect();
        Ok(RgbImage { width, height, pixels })
    }

    /// The image resampled to `width` × `height` by area averaging (each output pixel the mean
    /// of the source area it covers, with fractional edge weights): exact for equal sizes,
    /// alias-free when shrinking, nearest-neighbour when growing.
    pub fn resize(&self, width: usize, height: usize) -> RgbImage {
        if (width, height) == (self.width, self.height) {
            return self.clone();
        }
        let spans = |from: usize, to: usize| -> Vec<Vec<(usize, f32)>> {
            let scale = from as f32 / to as f32;
            (0..to)
                .map(|o| {
                    let (start, end) = (o as f32 * scale, (o + 1) as f32 * scale);
                    let (first, last) = (start.floor() as usize, (end.ceil() as usize).min(from));
                    (first..last.max(first + 1))
                        .map(|i| {
                            let covered = (end.min(i as f32 + 1.0) - start.max(i as f32)).max(0.0);
                            (i.min(from - 1), if scale < 1.0 { 1.0 } else { covered })
                        })
                        .collect()
                })
                .collect()
        };
        let (xs, ys) = (spans(self.width, width), spans(self.height, height));
        let mut pixels = Vec::with_capacity(width * height * 3);
        for y_span in &ys {
            for x_span in &xs {
                let mut sum = [0.0f32; 3];
                let mut total = 0.0;
                for &(y, wy) in y_span {
                    for &(x, wx) in x_span {
                        let at = (y * self.width + x) * 3;
                        for (s, &p) in sum.iter_mut().zip(&self.pixels[at..at + 3]) {
                            *s += wy * wx * f32::from(p);
                        }
                        total += wy * wx;
                    }
                }
                pixels.extend(sum.map(|v| (v / total).round().clamp(0.0, 255.0) as u8));
            }
        }
        RgbImage { width, height, pixels }
    }
}
