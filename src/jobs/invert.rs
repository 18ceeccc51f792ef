//! `lfvoid invert` as a library function: source PNGs in, one inversion file per image out,
//! all images inverted as one batch.

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;

use crate::diffusion::image::RgbImage;
use crate::diffusion::inversion::InversionSettings;
use crate::diffusion::{DiffusionError, Result};
use crate::jobs::inversion_file::{inversion_path, model_name, InversionMeta, InversionRecord};
use crate::jobs::precision::{load_model, ModelDType};
use crate::Gpu;

/// Everything `lfvoid invert` is asked to do; the command's flags are these fields.
#[derive(Debug, Clone, clap::Args)]
pub struct InvertOptions {
    /// The diffusers folder (model_index.json, unet/, vae/, text_encoder/, tokenizer/, scheduler/).
    #[arg(long)]
    pub model: PathBuf,
    /// Weights and activations in f16 (half the memory) or f32 [default: f16 where the adapter
    /// has SHADER_F16, f32 elsewhere].
    #[arg(long, value_enum)]
    pub dtype: Option<ModelDType>,
    /// A source PNG; repeat for several, all of one size, inverted as one batch (then --out is a folder).
    #[arg(long = "image", required = true)]
    pub images: Vec<PathBuf>,
    /// Prompt, steps, guidance, inner steps and method.
    #[command(flatten)]
    pub settings: InversionSettings,
    /// The inversion file (.safetensors) for one image; for several, a folder that gets
    /// `<stem>.safetensors` each.
    #[arg(long)]
    pub out: PathBuf,
}

/// What a finished inversion reports.
#[derive(Debug, Clone)]
pub struct InvertReport {
    /// The files written, one per image, in the order given.
    pub written: Vec<PathBuf>,
    /// Null-text inversion's mean last loss per image (None for the other methods).
    pub mean_losses: Vec<Option<f32>>,
    /// The note when the folder's scheduler config was converted to DDIM.
    pub scheduler_note: Option<String>,
    /// The most device memory the engine held, in bytes.
    pub peak_bytes: u64,
}

/// Reads a source PNG, naming the file in the error.
pub fn read_source(path: &Path) -> Result<RgbImage> {
    RgbImage::read_png(path).map_err(|source| DiffusionError::SourceImage { flag: "--image", source })
}

/// Where each image's inversion goes: `out` itself for one image, `out/<stem>.safetensors` for
/// several (two images with one stem are an error).
pub fn output_paths(images: &[PathBuf], out: &Path) -> Result<Vec<PathBuf>> {
    if images.len() == 1 && !out.is_dir() {
        return Ok(vec![out.to_path_buf()]);
    }
    let paths: Vec<PathBuf> = images.iter().map(|image| inversion_path(out, image)).collect();
    for (i, path) in paths.iter().enumerate() {
        if paths[..i].contains(path) {
            return Err(DiffusionError::Request {
                what: "--image",
                message: format!("two images would both write {}; give images with distinct names", path.display()),
            });
        }
    }
    Ok(paths)
}

/// Loads the model, inverts every image in one batch and writes the files; `load_progress`
/// counts weight bytes, `progress` U-Net evaluations.
pub fn invert(
    gpu: &Gpu,
    options: &InvertOptions,
    load_progress: &ProgressBar,
    progress: &ProgressBar,
) -> Result<InvertReport> {
    if options.images.is_empty() {
        return Err(DiffusionError::Request { what: "--image", message: "no image given; pass --image PNG".into() });
    }
    let paths = output_paths(&options.images, &options.out)?;
    let images = options.images.iter().map(|p| read_source(p)).collect::<Result<Vec<_>>>()?;
    let sd = load_model(gpu, &options.model, options.dtype, load_progress)?;
    let s = &options.settings;
    let meta = InversionMeta::new(&sd, &model_name(&options.model), &s.prompt, s.steps, s.guidance, s.method)?;
    let inversions = sd.invert(&images, s, progress)?;
    if paths.len() > 1 {
        std::fs::create_dir_all(&options.out).map_err(DiffusionError::write(&options.out))?;
    }
    let mut mean_losses = Vec::new();
    for (inversion, path) in inversions.into_iter().zip(&paths) {
        mean_losses.push(
            (!inversion.losses.is_empty())
                .then(|| inversion.losses.iter().sum::<f32>() / inversion.losses.len() as f32),
        );
        InversionRecord { inversion, meta: meta.clone() }.write(path)?;
    }
    Ok(InvertReport {
        written: paths,
        mean_losses,
        scheduler_note: sd.config().scheduler_origin.note(),
        peak_bytes: gpu.memory().peak_bytes,
    })
}
