//! `lfvoid ip2p`: parse arguments, call the InstructPix2Pix library function, print warnings,
//! progress and peak memory.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use lfvoid::gpu::Gpu;
use lfvoid::jobs::ip2p::{instruct_pix2pix, InstructOptions};

use super::goals::write_profile;
use lfvoid_envs::output::{bytes_counter, progress_bar};

/// Arguments of `lfvoid ip2p`: the job's options and where to write its device counts.
#[derive(Args)]
pub struct Ip2pArgs {
    #[command(flatten)]
    options: InstructOptions,
    /// Write the run's device counts to this JSON file: dispatches_per_unet_call (per step,
    /// with its DDIM update), unet_calls, peak_device_bytes and bytes_allocated.
    #[arg(long)]
    profile: Option<PathBuf>,
}

/// Runs `lfvoid ip2p`.
pub fn run_ip2p(args: Ip2pArgs) -> Result<()> {
    let Ip2pArgs { options, profile } = args;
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
