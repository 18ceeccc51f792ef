//! 8-bit RGB images and their PNG files, read and written through the `image` crate: the one
//! image type of both crates (renders, goal images, decoded samples, figures).

use std::io::Write;
use std::path::Path;

use image::codecs::png::{PngDecoder, PngEncoder};
use image::error::{ParameterError, ParameterErrorKind};
use image::{DynamicImage, ExtendedColorType, ImageEncoder, ImageError};

use super::atomic::write_atomically;
use crate::error::EnvError;
use crate::render::interleave;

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
    /// The image of a channel-planar [3, `height`, `width`] buffer (a rendered frame).
    pub fn from_planar(planar: &[u8], width: usize, height: usize) -> RgbImage {
        RgbImage { width, height, pixels: interleave(planar) }
    }

    /// The pixels channel-planar, [3, height, width]: all reds, then greens, then blues (the
    /// layout of observations and of the networks' inputs).
    pub fn planar(&self) -> impl Iterator<Item = u8> + '_ {
        (0..3).flat_map(|c| self.pixels.iter().skip(c).step_by(3).copied())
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

    /// Encodes the image as PNG into `out`; a pixel buffer that is not width · height · 3 bytes,
    /// or a side past u32, is an error rather than a panic.
    fn encode_png(&self, out: impl Write) -> Result<(), ImageError> {
        let mismatch = || ImageError::Parameter(ParameterError::from_kind(ParameterErrorKind::DimensionMismatch));
        let (width, height) = (u32::try_from(self.width), u32::try_from(self.height));
        let (Ok(width), Ok(height)) = (width, height) else { return Err(mismatch()) };
        if self.pixels.len() != self.width * self.height * 3 {
            return Err(mismatch());
        }
        PngEncoder::new(out).write_image(&self.pixels, width, height, ExtendedColorType::Rgb8)
    }

    /// Writes the image as a PNG to `path`, whole or not at all ([`write_atomically`]).
    pub fn write_png(&self, path: &Path) -> Result<(), EnvError> {
        write_atomically(path, |out| {
            self.encode_png(out).map_err(|e| EnvError::Encode { path: path.to_owned(), source: e.into() })
        })
    }

    /// Reads a PNG as 8-bit RGB: alpha dropped, grey repeated over the three channels, palettes
    /// expanded, 16-bit samples rounded to 8 bits. The error names the file and why it could not
    /// be read.
    pub fn read_png(path: &Path) -> Result<RgbImage, EnvError> {
        let not_png = |source| EnvError::NotPng { path: path.to_owned(), source };
        let file = std::fs::File::open(path).map_err(|source| EnvError::Open { path: path.to_owned(), source })?;
        let decoder = PngDecoder::new(std::io::BufReader::new(file)).map_err(not_png)?;
        let rgb = DynamicImage::from_decoder(decoder).map_err(not_png)?.into_rgb8();
        let (width, height) = (rgb.width() as usize, rgb.height() as usize);
        Ok(RgbImage { width, height, pixels: rgb.into_raw() })
    }
}

#[cfg(test)]
mod tests {
    use std::error::Error;

    use super::*;

    fn image(width: usize, height: usize) -> RgbImage {
        RgbImage { width, height, pixels: (0..width * height * 3).map(|i| (i * 37 % 256) as u8).collect() }
    }

    #[test]
    fn png_files_read_back_as_written() {
        let dir = std::env::temp_dir().join(format!("lfvoid-rgb-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.png");
        let written = image(5, 3);
        written.write_png(&path).unwrap();
        assert_eq!(RgbImage::read_png(&path).unwrap(), written);
        let mut encoded = Vec::new();
        written.encode_png(&mut encoded).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), encoded, "the file holds the encoder's bytes");
        std::fs::write(&path, b"not a png").unwrap();
        let error = RgbImage::read_png(&path).unwrap_err();
        assert!(matches!(error, EnvError::NotPng { .. }), "{error}");
        assert!(error.to_string().ends_with(&format!("a.png: not a readable PNG ({})", error.source().unwrap())));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_short_pixel_buffer_is_an_error() {
        let mut short = image(4, 4);
        short.pixels.pop();
        assert!(short.encode_png(Vec::new()).is_err());
    }

    #[test]
    fn planar_and_interleaved_are_inverses() {
        let original = image(3, 2);
        let planar: Vec<u8> = original.planar().collect();
        assert_eq!(planar[..6], original.pixels.iter().step_by(3).copied().collect::<Vec<_>>()[..]);
        assert_eq!(RgbImage::from_planar(&planar, 3, 2), original);
    }
}
