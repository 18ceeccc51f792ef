//! `lfvoid plot`: learning curves of training runs (mean and 95% band per configuration).

use std::path::PathBuf;

use anyhow::Result;
use lfvoid::report::curves::{draw, Metric};
use lfvoid::rl::learning_curves::curves;

/// Arguments of `lfvoid plot`.
#[derive(clap::Args)]
pub struct PlotArgs {
    /// Run folders (each with config.json and eval.jsonl); runs differing only in seed are
    /// averaged.
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// success_rate, mean_markers_wiped or mean_return.
    #[arg(long, value_enum, default_value_t = Metric::SuccessRate)]
    metric: Metric,
    /// PNG to write.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `lfvoid plot`.
pub fn run_plot(args: PlotArgs) -> Result<()> {
    let curves = curves(&args.runs, args.metric)?;
    draw(&curves, &args.metric.axes(), &args.out, (960, 600))?;
    println!("wrote {} ({} configurations)", args.out.display(), curves.len());
    Ok(())
}
