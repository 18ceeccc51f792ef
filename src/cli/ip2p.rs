//! `lfvoid ip2p`: parse arguments, call the InstructPix2Pix library function, print warnings,
//! progress and peak memory.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use lfvoid::gpu::Gpu;
use lfvoid::jobs::ip2p::{instruct_pix2pix, InstructOptions};

use super::goals::write_profile;
use lfvoid_envs::output::{bytes_counter, progress_bar};

/// Arguments of `lfvoid ip2p`.
#[derive(Args)]
pub struct Ip2pArgs {
    /// The diffusers InstructPix2Pix folder (its U-Net reads the noise and the image: in_channels 8).
    #[arg(long)]
    model: PathBuf,
    /// The source PNG; its height and width must be multiples the model accepts (64 for SD 1.x).
    #[arg(long)]
    image: PathBuf,
    /// What to change, e.g. "make the cube red".
    #[arg(long)]
    instruction: String,
    /// DDIM steps.
    #[arg(long, default_value_t = lfvoid::diffusion::DEFAULT_STEPS)]
    steps: usize,
    /// Text guidance scale (at most 1: no guidance).
    #[arg(long, default_value_t = lfvoid::diffusion::DEFAULT_GUIDANCE)]
    guidance: f32,
    /// Image guidance scale: how closely to keep the source (below 1: no guidance).
    #[arg(long, default_value_t = lfvoid::diffusion::DEFAULT_IMAGE_GUIDANCE)]
    image_guidance: f32,
    /// Seed of the initial latents.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// safetensors file with one tensor `latents` [1, 4, height/8, width/8]: the initial noise, used as is.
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

/// Runs `lfvoid ip2p`.
pub fn run_ip2p(args: Ip2pArgs) -> Result<()> {
    let profile = args.profile.clone();
    let options = InstructOptions {
        model: args.model,
        image: args.image,
        instruction: args.instruction,
        steps: args.steps,
        guidance: args.guidance,
        image_guidance: args.image_guidance,
        seed: args.seed,
        init_latents: args.init_latents,
        save_latents: args.save_latents,
        out: args.out,
    };
    let gpu = Gpu::from_env().context("opening the GPU")?;
    let (loading, steps) = (bytes_counter("loading"), progress_bar("editing", "steps", 0));
    steps.set_length(options.steps as u64);
    let report = instruct_pix2pix(&gpu, &options, &loading, &steps)
        .with_context(|| format!("editing {} with {}", options.image.display(), options.model.display()))?;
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
