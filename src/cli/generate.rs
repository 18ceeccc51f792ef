//! `lfvoid generate` and `lfvoid tokenize`: parse arguments, call the diffusion library, print
//! warnings, progress and peak memory.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use lfvoid::gpu::Gpu;
use lfvoid::jobs::generate::{generate, tokenize, GenerateOptions};
use lfvoid_envs::output::{bytes_counter, progress_bar};

use super::goals::write_profile;

/// Arguments of `lfvoid generate`: the job's options and where to write its device counts.
#[derive(Args)]
pub struct GenerateArgs {
    #[command(flatten)]
    options: GenerateOptions,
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
    let GenerateArgs { options, profile } = args;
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
