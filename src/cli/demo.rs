//! `lfvoid demo`: the method end to end on one task, with a summary sheet.

use anyhow::{Context, Result};
use lfvoid::demo::{run_demo, DemoOptions};
use lfvoid::gpu::Gpu;

/// Runs `lfvoid demo`.
pub fn run_demo_command(options: DemoOptions) -> Result<()> {
    let gpu = Gpu::from_env().context("opening the GPU")?;
    let report =
        run_demo(&gpu, &options).with_context(|| format!("the {} demo in {}", options.task, options.out.display()))?;
    eprintln!(
        "{} goals made ({:.1} s each) with {}",
        report.goals.made,
        report.goals.seconds_per_goal,
        report.model.display()
    );
    eprintln!("wrote {} and {}", report.summary.display(), report.readme.display());
    Ok(())
}
