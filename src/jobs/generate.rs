//! `lfvoid generate` and `lfvoid tokenize` as library functions: files in, files out. Outputs are
//! written to a temporary file in the same folder and renamed, so a failed run leaves nothing
//! half-written.

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use safetensors::tensor::{Dtype, TensorView};

use crate::diffusion::image::{from_decoded, RgbImage};
use crate::diffusion::pipeline::SampleRequest;
use crate::diffusion::tokenizer::{ClipTokenizer, TokenizedPrompt};
use crate::diffusion::{DiffusionError, Result};
use crate::jobs::precision::{load_model, ModelDType};
use crate::nn::read_tensors;
use crate::{Gpu, Tensor};
use lfvoid_envs::output::write_bytes;

/// The tensor name of a latents file, read by `--init-latents` and written by `--save-latents`.
pub const LATENTS_KEY: &str = "latents";

/// Everything `lfvoid generate` is asked to do; the command's flags are these fields.
#[derive(Debug, Clone, clap::Args)]
pub struct GenerateOptions {
    /// The diffusers folder (model_index.json, unet/, vae/, text_encoder/, tokenizer/, scheduler/).
    #[arg(long)]
    pub model: PathBuf,
    /// Weights and activations in f16 (half the memory) or f32 [default: f16 where the adapter
    /// has SHADER_F16, f32 elsewhere].
    #[arg(long, value_enum)]
    pub dtype: Option<ModelDType>,
    /// The prompt, used for every image of the batch.
    #[arg(long)]
    pub prompt: String,
    /// What to steer away from (default: the empty prompt).
    #[arg(long)]
    pub negative_prompt: Option<String>,
    /// DDIM steps.
    #[arg(long, default_value_t = crate::diffusion::DEFAULT_STEPS)]
    pub steps: usize,
    /// Classifier-free guidance scale (at most 1: no guidance).
    #[arg(long, default_value_t = crate::diffusion::DEFAULT_GUIDANCE)]
    pub guidance: f32,
    /// Seed of the initial latents and of the eta noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Image width in pixels.
    #[arg(long, default_value_t = 512)]
    pub width: usize,
    /// Image height in pixels.
    #[arg(long, default_value_t = 512)]
    pub height: usize,
    /// Images to generate (more than one are written as one grid).
    #[arg(long, default_value_t = 1)]
    pub batch: usize,
    /// DDIM eta: 0 deterministic, 1 DDPM-like.
    #[arg(long, default_value_t = 0.0)]
    pub eta: f32,
    /// safetensors file with one tensor `latents` [1 or batch, 4, height/8, width/8]: the initial noise, used as is.
    #[arg(long)]
    pub init_latents: Option<PathBuf>,
    /// Write the final latents (before VAE decoding) to this safetensors file as `latents`.
    #[arg(long)]
    pub save_latents: Option<PathBuf>,
    /// The PNG to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// What a finished `generate` run reports.
#[derive(Debug, Clone)]
pub struct GenerateReport {
    /// The one-line note when the folder's scheduler config was converted to DDIM.
    pub scheduler_note: Option<String>,
    /// The most device memory the engine held, in bytes.
    pub peak_bytes: u64,
    /// The run's dispatch and memory counts (`--profile`).
    pub profile: Profile,
    /// The PNG written.
    pub out: PathBuf,
}

/// What a sampling run cost the device, as `--profile FILE` writes it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Profile {
    /// Kernel dispatches of sampling per step: one (guided) U-Net call and its DDIM update, with
    /// the prompts' encoding shared out over the steps.
    pub dispatches_per_unet_call: f64,
    /// U-Net calls of the loop (one per step).
    pub unet_calls: usize,
    /// The most device memory held, in bytes.
    pub peak_device_bytes: u64,
    /// Bytes of every buffer the run created (reuses not counted).
    pub bytes_allocated: u64,
}

impl Profile {
    /// The counts of a run whose sampling loop of `steps` steps dispatched `dispatches` kernels.
    pub fn of_run(gpu: &Gpu, dispatches: u64, steps: usize) -> Self {
        let memory = gpu.memory();
        Self {
            dispatches_per_unet_call: dispatches as f64 / steps.max(1) as f64,
            unet_calls: steps,
            peak_device_bytes: memory.peak_bytes,
            bytes_allocated: memory.allocated_bytes,
        }
    }

    /// Writes the counts as JSON to `path`, whole or not at all.
    pub fn write(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(DiffusionError::write(path))?;
        Ok(write_bytes(path, &json)?)
    }
}

/// Loads the model, samples, decodes and writes `options.out` (and the latents when asked);
/// `load_progress` counts weight bytes, `step_progress` sampling steps.
pub fn generate(
    gpu: &Gpu,
    options: &GenerateOptions,
    load_progress: &ProgressBar,
    step_progress: &ProgressBar,
) -> Result<GenerateReport> {
    if options.batch == 0 {
        return Err(DiffusionError::Request { what: "--batch", message: "0 images; use 1 or more".into() });
    }
    let init_latents = match &options.init_latents {
        Some(path) => Some(read_init_latents(gpu, path)?),
        None => None,
    };
    let sd = load_model(gpu, &options.model, options.dtype, load_progress)?;
    let request = SampleRequest {
        prompts: vec![options.prompt.clone(); options.batch],
        negative_prompt: options.negative_prompt.clone(),
        steps: options.steps,
        guidance: options.guidance,
        eta: options.eta,
        seed: options.seed,
        size: (options.height, options.width),
        init_latents,
    };
    let dispatched = gpu.dispatch_count();
    let sample = sd.sample(&request, None, step_progress).map_err(|error| match (error, &options.init_latents) {
        (DiffusionError::LatentsShape { found, expected }, Some(path)) => DiffusionError::InitLatents {
            path: path.clone(),
            source: format!(
                "shape {found} does not fit --batch {} at {}×{} pixels: expected {expected}",
                options.batch, options.width, options.height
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
    let image = RgbImage::grid(&images)
        .ok_or(DiffusionError::Request { what: "--batch", message: "no image was produced".into() })?;
    image.write_png(&options.out)?;
    Ok(GenerateReport {
        scheduler_note: sd.config().scheduler_origin.note(),
        peak_bytes: gpu.memory().peak_bytes,
        profile,
        out: options.out.clone(),
    })
}

/// Reads the tensor `latents` of a safetensors file onto `gpu` (any float dtype, as float32).
pub fn read_init_latents(gpu: &Gpu, path: &Path) -> Result<Tensor> {
    let tensors = read_tensors(path, |_| true)
        .map_err(|e| DiffusionError::InitLatents { path: path.to_path_buf(), source: e.into() })?
        .tensors;
    let names: Vec<&String> = tensors.keys().collect();
    let latents = tensors.get(LATENTS_KEY).ok_or_else(|| DiffusionError::InitLatents {
        path: path.to_path_buf(),
        source: format!("no tensor named `{LATENTS_KEY}` (found {names:?})").into(),
    })?;
    if latents.shape.len() != 4 {
        return Err(DiffusionError::InitLatents {
            path: path.to_path_buf(),
            source: format!("`{LATENTS_KEY}` has shape {:?}, not 4 axes", latents.shape).into(),
        });
    }
    Ok(Tensor::from_f32(gpu, &latents.data, latents.shape.clone())?)
}

/// Writes `latents` as a safetensors file with one float32 tensor named `latents`.
pub fn write_latents(path: &Path, latents: &Tensor) -> Result<()> {
    let data = latents.to_vec_f32()?;
    let bytes: &[u8] = bytemuck::cast_slice(&data);
    let view = TensorView::new(Dtype::F32, latents.dims().to_vec(), bytes).map_err(DiffusionError::write(path))?;
    let file = safetensors::tensor::serialize([(LATENTS_KEY, view)], None).map_err(DiffusionError::write(path))?;
    Ok(write_bytes(path, &file)?)
}

/// The 77 token ids of `prompt` with the tokenizer of the model folder `model`.
pub fn tokenize(model: &Path, prompt: &str) -> Result<TokenizedPrompt> {
    ClipTokenizer::from_dir(&model.join("tokenizer"))?.encode(prompt)
}
