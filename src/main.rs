//! The `lfvoid` command line: each subcommand calls one library function.

mod cli {
    pub mod clip_score;
    pub mod demo;
    pub mod dreambooth;
    pub mod env;
    pub mod generate;
    pub mod goals;
    pub mod ip2p;
    pub mod plot;
    pub mod reward_curve;
    pub mod stdout;
    pub mod train;
}

use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use cli::stdout::{is_broken_pipe, outln};
use lfvoid::diagnostics::self_check;
use lfvoid::gpu::{Gpu, GpuReport};

/// Visual goals from a text-to-image model, and visual RL from those goals alone.
#[derive(Parser)]
#[command(name = "lfvoid", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the adapter, features and limits in use, then check a few kernels against their
    /// CPU references. LFVOID_ADAPTER=software forces the CPU adapter.
    Info,
    /// The method end to end on one task: start observations and real goals, goal images through
    /// inversion and editing, one edit's attention maps, a reward curve, and a summary sheet.
    Demo(Box<lfvoid::demo::DemoOptions>),
    /// Text to image with a Stable Diffusion 1.x diffusers folder (DDIM, classifier-free guidance).
    Generate(cli::generate::GenerateArgs),
    /// Edit an image as an instruction says with an InstructPix2Pix diffusers folder (DDIM, text
    /// and image guidance).
    Ip2p(cli::ip2p::Ip2pArgs),
    /// Invert source images: the starting noise and per-step null embeddings that regenerate
    /// each (DDIM + null-text inversion by default).
    Invert(lfvoid::jobs::invert::InvertOptions),
    /// Edit an inverted image into a goal: prompt-to-prompt appearance edits, or with --box a
    /// P2P-DD structure edit moving --tokens into the box.
    Edit(cli::goals::EditArgs),
    /// A task's goal set from a folder of source observations, with the paper's settings
    /// (resumable; --shard splits it over jobs).
    Goals(cli::goals::GoalsArgs),
    /// Draw an edit's per-word cross-attention maps over the steps as a labelled grid.
    AttnMaps(cli::goals::AttnMapsArgs),
    /// Fine-tune the U-Net on photos of an object (DreamBooth with prior preservation) into a
    /// new diffusers folder.
    Dreambooth(lfvoid::jobs::dreambooth::DreamBoothOptions),
    /// Print the 77 CLIP token ids of a prompt as a JSON array.
    Tokenize(cli::generate::TokenizeArgs),
    /// The tabletop tasks: render a state, collect source images, roll out a policy.
    Env {
        #[command(subcommand)]
        command: cli::env::EnvCommand,
    },
    /// Train DrQ-v2 on a task from the true reward or from goal images (a discriminator ensemble).
    Train(Box<cli::train::TrainArgs>),
    /// Draw an evaluation metric of training runs against frames as a PNG.
    Plot(cli::plot::PlotArgs),
    /// Train a classifier on goal images against observations and draw its reward along
    /// successful episodes (the paper's reward-curve check).
    RewardCurve(cli::reward_curve::RewardCurveArgs),
    /// Score images against prompts with a CLIP model folder (transformers CLIPModel), as JSON.
    ClipScore(cli::clip_score::ClipScoreArgs),
}

fn info() -> Result<()> {
    let gpu = Gpu::from_env().context("opening the GPU")?;
    outln!("{}", GpuReport(&gpu).to_string().trim_end())?;
    outln!("self check (relative error / tolerance)")?;
    let mut failed = false;
    for check in self_check(&gpu)? {
        let ok = check.relative_error <= check.tolerance;
        failed |= !ok;
        outln!(
            "  {:<40} {:>9.2e} / {:.0e}  {:>8.1} ms  {}",
            check.name,
            check.relative_error,
            check.tolerance,
            check.millis,
            if ok { "ok" } else { "FAILED" }
        )?;
    }
    if failed {
        bail!("the adapter computed wrong results; try another adapter with LFVOID_ADAPTER");
    }
    Ok(())
}

/// Runs the command; a closed stdout ends it quietly with success, as `head` expects of a
/// producer. Errors print once each, the cause chain below the error.
fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) if is_broken_pipe(&error) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("Error: {error}");
            for cause in error.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Info => info(),
        Command::Demo(options) => cli::demo::run_demo_command(*options),
        Command::Generate(args) => cli::generate::run_generate(args),
        Command::Ip2p(args) => cli::ip2p::run_ip2p(args),
        Command::Invert(args) => cli::goals::run_invert(args),
        Command::Edit(args) => cli::goals::run_edit(args),
        Command::Goals(args) => cli::goals::run_goals(args),
        Command::AttnMaps(args) => cli::goals::run_attn_maps(args),
        Command::Dreambooth(args) => cli::dreambooth::run_dreambooth(args),
        Command::Tokenize(args) => cli::generate::run_tokenize(args),
        Command::Env { command } => {
            let gpu = Gpu::from_env().context("opening the GPU")?;
            cli::env::run(command, gpu.device(), gpu.queue())
        }
        Command::Train(args) => cli::train::run_train(*args),
        Command::Plot(args) => cli::plot::run_plot(args),
        Command::RewardCurve(args) => cli::reward_curve::run_reward_curve(args),
        Command::ClipScore(args) => cli::clip_score::run_clip_score(args),
    }
}
