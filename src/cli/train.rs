//! `lfvoid train`: DrQ-v2 from the true reward or a discriminator ensemble on goal images. Parses
//! arguments and calls the library's run; the run folder holds its config, logs and checkpoint.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result};
use lfvoid::rl::config::RunConfig;
use lfvoid::Gpu;

/// Arguments of `lfvoid train`.
#[derive(clap::Args)]
pub struct TrainArgs {
    /// The run's settings (written to RUN/config.json).
    #[command(flatten)]
    config: RunConfig,
    /// Continue the run in --out from its last checkpoint (its settings must match).
    #[arg(long)]
    resume: bool,
    /// The run folder.
    #[arg(long)]
    out: PathBuf,
}

/// Set by the first Ctrl-C or SIGTERM: the run checkpoints and stops after its current step.
static STOP: AtomicBool = AtomicBool::new(false);

/// Runs `lfvoid train`. The first Ctrl-C (or SIGTERM) stops the run after a checkpoint; a
/// second one quits at once.
pub fn run_train(args: TrainArgs) -> Result<()> {
    ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
    })
    .context("installing the Ctrl-C and SIGTERM handler")?;
    let gpu = Gpu::from_env().context("opening the GPU")?;
    lfvoid::rl::run::train(&args.config, &args.out, args.resume, &gpu, &STOP)?;
    println!("{}: trained to {} frames", args.out.display(), args.config.frames);
    Ok(())
}
