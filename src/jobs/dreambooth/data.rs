//! Training images: PNG folders read, resized and centre-cropped to the training resolution.

use std::path::{Path, PathBuf};

use crate::diffusion::image::RgbImage;
use crate::diffusion::{DiffusionError, Result};

/// The files of `dir` in name order, hidden files (a leading dot) left out.
pub fn image_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(DiffusionError::file(dir, "read the folder"))?;
    let mut files = Vec::new();
    for entry in entries {
        let path = entry.map_err(DiffusionError::file(dir, "read the folder"))?.path();
        let hidden = path.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with('.'));
        if path.is_file() && !hidden {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

/// Reads a PNG, or a [`DiffusionError::NotAnImage`] naming it.
pub fn read_image(path: &Path) -> Result<RgbImage> {
    RgbImage::read_png(path).map_err(|source| DiffusionError::NotAnImage { path: path.to_path_buf(), source })
}

/// The image scaled so that its shorter side is `size`, then the centre `size` × `size`
/// (torchvision's Resize(size) + CenterCrop(size), with area-averaging resampling).
pub fn resize_and_crop(image: &RgbImage, size: usize) -> RgbImage {
    let short = image.width.min(image.height).max(1);
    let scaled_w = (image.width * size).div_ceil(short).max(size);
    let scaled_h = (image.height * size).div_ceil(short).max(size);
    let scaled = image.resize(scaled_w, scaled_h);
    let (left, top) = ((scaled_w - size) / 2, (scaled_h - size) / 2);
    let mut pixels = Vec::with_capacity(size * size * 3);
    for y in top..top + size {
        let row = (y * scaled_w + left) * 3;
        pixels.extend_from_slice(&scaled.pixels[row..row + size * 3]);
    }
    RgbImage { width: size, height: size, pixels }
}
