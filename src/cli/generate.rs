//! `lfvoid generate` and `lfvoid tokenize`: parse arguments, call the diffusion library, print
//! warnings, progress and peak memory.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use lfvoid::gpu::Gpu;
use lfvoid::jobs::generate::{generate, tokenize, GenerateOptions};
use lfvoid_envs::output::{bytes_counter, progress_bar};

use super::goals::write_profile;

/// Arguments of `lfvoid generate`.
#[derive(Args)]
pub struct GenerateArgs {
    /// The diffusers folder (model_index.json, unet/, vae/, text_encoder/, tokenizer/, scheduler/).
    #[arg(long)]
    model: PathBuf,
    /// The prompt.
    #[arg(long)]
    prompt: String,
    /// What to steer away from.
    #[arg(long)]
    negative_prompt: Option<String>,
    /// DDIM steps.
    #[arg(long, default_value_t = lfvoid::diffusion::DEFAULT_STEPS)]
    steps: usize,
    /// Classifier-free guidance scale (at most 1: no guidance).
    #[arg(long, default_value_t = lfvoid::diffusion::DEFAULT_GUIDANCE)]
    guidance: f32,
    /// Seed of the initial latents and of the eta noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Image width in pixels.
    #[arg(long, default_value_t = 512)]
    width: usize,
    /// Image height in pixels.
    #[arg(long, default_value_t = 512)]
    height: usize,
    /// Images to generate (written as one grid).
    #[arg(long, default_value_t = 1)]
    batch: usize,
    /// DDIM eta: 0 deterministic, 1 DDPM-like.
    #[arg(long, default_value_t = 0.0)]
    eta: f32,
    /// safetensors file with one tensor `latents` [1 or batch, 4, height/8, width/8]: the initial noise, used as is.
    #[arg(long)]
    init_latents: Option<PathBuf>,
    /// Write the final latents (before VAE decoding) to this safetensors file as `latents`.
    #[arg(long)]
    save_latents: Option<PathBuf>,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
    /// Write the run's device counts to this JSON file: dispatches_per_unet_call (per step,
    /// with its DDIM update), unet_calls, peak_device_bytes and bytes_allocated.
    #[arg(long)]
    profile: Option<PathBuf>,
}

/// Arguments of `lfvoid tokenize`.
#[derive(Args)]
pub struct TokenizeArgs {
    /// The diffusers folder whose tokenizer/ to use.
    #[arg(long)]
    model: PathBuf,
    /// The prompt.
    #[arg(long)]
    prompt: String,
}

/// Runs `lfvoid generate`.
pub fn run_generate(args: GenerateArgs) -> Result<()> {
    let profile = args.profile.clone();
    let options = GenerateOptions {
        model: args.model,
        prompt: args.prompt,
        negative_prompt: args.negative_prompt,
        steps: args.steps,
        guidance: args.guidance,
        seed: args.seed,
        width: args.width,
        height: args.height,
        batch: args.batch,
        eta: args.eta,
        init_latents: args.init_latents,
        save_latents: args.save_latents,
        out: args.out,
    };
    let gpu = Gpu::from_env().context("opening the GPU")?;
    let loading = bytes_counter("loading");
    let steps = progress_bar("sampling", "steps", options.steps as u64);
    let report = generate(&gpu, &options, &loading, &steps)
        .with_context(|| format!("generating from {}", options.model.display()))?;
    loading.finish_and_clear();
    steps.finish();
    if let Some(note) = &report.scheduler_note {
        eprintln!("{note}");
    }
    eprintln!("peak GPU memory: {:.1} MiB", report.peak_bytes as f64 / (1024.0 * 1024.0));
    write_profile(&report.profile, profile.as_deref())?;
    eprintln!("wrote {}", report.out.display());
    Ok(())
}

/// Runs `lfvoid tokenize`.
pub fn run_tokenize(args: TokenizeArgs) -> Result<()> {
    let TokenizeArgs { model, prompt } = args;
    let tokens =
        tokenize(&model, &prompt).with_context(|| format!("tokenizing with {}", model.join("tokenizer").display()))?;
    if let Some(truncation) = tokens.truncation {
        eprintln!("warning: {truncation}");
    }
    super::stdout::outln!("{}", serde_json::to_string(&tokens.ids)?)?;
    Ok(())
}
