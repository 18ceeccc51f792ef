//! `lfvoid dreambooth`: parse arguments, run the fine-tuning job, draw progress and print the
//! memory it holds by kind and at its peak.

use anyhow::{Context, Result};
use lfvoid::gpu::Gpu;
use lfvoid::jobs::dreambooth::{train, DreamBoothOptions, JobProgress};
use lfvoid_envs::output::progress_bar;

/// Runs `lfvoid dreambooth`.
pub fn run_dreambooth(options: DreamBoothOptions) -> Result<()> {
    let gpu = Gpu::from_env().context("opening the GPU")?;
    let class_images = progress_bar("class images", "images", 0);
    let steps = progress_bar("training", "steps", 0);
    let report = train(&gpu, &options, JobProgress { class_images: &class_images, steps: &steps })
        .with_context(|| format!("fine-tuning {}", options.model.display()))?;
    class_images.finish_and_clear();
    steps.finish();
    if report.resumed_from > 0 {
        eprintln!("resumed from step {}", report.resumed_from);
    }
    eprintln!("class images generated: {}", report.generated_class_images);
    if let Some(loss) = report.final_loss {
        eprintln!("final loss: {loss:.6}");
    }
    if let Some(memory) = report.memory {
        eprintln!("GPU memory of the run: {memory}");
    }
    eprintln!("peak GPU memory: {:.1} MiB", report.peak_bytes as f64 / (1024.0 * 1024.0));
    eprintln!("wrote {}", report.out.display());
    Ok(())
}
