//! `lfvoid ip2p` as a library function: a source PNG and an instruction in, the edited PNG (and
//! optionally its final latents) out, each written whole or not at all.

use std::path::PathBuf;

use indicatif::ProgressBar;

use crate::diffusion::image::from_decoded;
use crate::diffusion::instruct::InstructRequest;
use crate::diffusion::{DiffusionError, Result};
use crate::jobs::generate::{read_init_latents, write_latents, GenerateReport, Profile};
use crate::jobs::invert::read_source;
use crate::jobs::precision::{load_model, ModelDType};
use crate::Gpu;

/// Everything `lfvoid ip2p` is asked to do; the command's flags are these fields.
#[derive(Debug, Clone, clap::Args)]
pub struct InstructOptions {
    /// The diffusers InstructPix2Pix folder (its U-Net reads the noise and the image: in_channels 8).
    #[arg(long)]
    pub model: PathBuf,
    /// Weights and activations in f16 (half the memory) or f32 [default: f16 where the adapter
    /// has SHADER_F16, f32 elsewhere].
    #[arg(long, value_enum)]
    pub dtype: Option<ModelDType>,
    /// The source PNG; its height and width must be multiples the model accepts (64 for SD 1.x).
    #[arg(long)]
    pub image: PathBuf,
    /// What to change, e.g. "make the cube red".
    #[arg(long)]
    pub instruction: String,
    /// DDIM steps.
    #[arg(long, default_value_t = crate::diffusion::DEFAULT_STEPS)]
    pub steps: usize,
    /// Text guidance scale (at most 1: no guidance).
    #[arg(long, default_value_t = crate::diffusion::DEFAULT_GUIDANCE)]
    pub guidance: f32,
    /// Image guidance scale: how closely to keep the source (below 1: no guidance).
    #[arg(long, default_value_t = crate::diffusion::DEFAULT_IMAGE_GUIDANCE)]
    pub image_guidance: f32,
    /// Seed of the initial latents.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// safetensors file with one tensor `latents` [1, 4, height/8, width/8]: the initial noise, used as is.
    #[arg(long)]
    pub init_latents: Option<PathBuf>,
    /// Write the final latents (before VAE decoding) to this safetensors file as `latents`.
    #[arg(long)]
    pub save_latents: Option<PathBuf>,
    /// The PNG to write.
    #[arg(long)]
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
    let sd = load_model(gpu, &options.model, options.dtype, load_progress)?;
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
    images[0].write_png(&options.out)?;
    Ok(GenerateReport {
        scheduler_note: sd.config().scheduler_origin.note(),
        peak_bytes: gpu.memory().peak_bytes,
        profile,
        out: options.out.clone(),
    })
}
