//! `lfvoid ip2p` as a library function: a source PNG and an instruction in, the edited PNG (and
//! optionally its final latents) out, each written whole or not at all.

use std::path::PathBuf;

use indicatif::ProgressBar;

use crate::diffusion::image::from_decoded;
use crate::diffusion::instruct::InstructRequest;
use crate::diffusion::pipeline::StableDiffusion;
use crate::diffusion::{DiffusionError, Result};
use crate::jobs::generate::{read_init_latents, write_atomically, write_latents, GenerateReport, Profile};
use crate::jobs::invert::read_source;
use crate::Gpu;

/// Everything `lfvoid ip2p` is asked to do.
#[derive(Debug, Clone)]
pub struct InstructOptions {
    /// The diffusers InstructPix2Pix folder (its U-Net reads 8 channels).
    pub model: PathBuf,
    /// The source PNG; the output has its size.
    pub image: PathBuf,
    /// What to change.
    pub instruction: String,
    /// DDIM steps (default [`crate::diffusion::DEFAULT_STEPS`]).
    pub steps: usize,
    /// Text guidance scale (default [`crate::diffusion::DEFAULT_GUIDANCE`]).
    pub guidance: f32,
    /// Image guidance scale (default [`crate::diffusion::DEFAULT_IMAGE_GUIDANCE`]).
    pub image_guidance: f32,
    /// Seed of the initial latents (default 0).
    pub seed: u64,
    /// A safetensors file whose tensor `latents` [1, 4, h/8, w/8] is the initial noise.
    pub init_latents: Option<PathBuf>,
    /// Where to write the final latents (before decoding) as a safetensors file.
    pub save_latents: Option<PathBuf>,
    /// The PNG to write.
    pub out: PathBuf,
}

/// Loads the model and the source, edits, decodes and writes `options.out` (and the latents
/// when asked); `load_progress` counts weight bytes, `step_progress` sampling steps.
pub fn instruct_pix2pix(
    gpu: &Gpu,
    options: &InstructOptions,
    load_progress: &ProgressBar,
    step_progress: &ProgressBar,
) -> Result<GenerateReport> {
    let image = read_source(&options.image)?;
    let init_latents = match &options.init_latents {
        Some(path) => Some(read_init_latents(gpu, path)?),
        None => None,
    };
    let sd = StableDiffusion::load(gpu, &options.model, load_progress)?;
    let request = InstructRequest {
        image,
        instruction: options.instruction.clone(),
        steps: options.steps,
        guidance: options.guidance,
        image_guidance: options.image_guidance,
        seed: options.seed,
        init_latents,
    };
    let dispatched = gpu.dispatch_count();
    let sample = sd.instruct(&request, step_progress).map_err(|error| match (error, &options.init_latents) {
        (DiffusionError::LatentsShape { found, expected }, Some(path)) => DiffusionError::InitLatents {
            path: path.clone(),
            source: format!(
                "shape {found} does not fit the {}×{} source image: expected {expected}",
                request.image.width, request.image.height
            )
            .into(),
        },
        (error, _) => error,
    })?;
    let profile = Profile::of_run(gpu, gpu.dispatch_count() - dispatched, options.steps);
    if let Some(path) = &options.save_latents {
        write_latents(path, &sample.latents)?;
    }
    let images = from_decoded(&sd.decode(&sample.latents)?)?;
    let png = images[0].to_png().map_err(DiffusionError::write(&options.out))?;
    write_atomically(&options.out, &png)?;
    Ok(GenerateReport {
        scheduler_note: sd.config().scheduler_origin.note(),
        peak_bytes: gpu.memory().peak_bytes,
        profile,
        out: options.out.clone(),
    })
}
