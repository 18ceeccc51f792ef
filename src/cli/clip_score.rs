//! `lfvoid clip-score`: every image against every prompt with a transformers `CLIPModel` folder,
//! printed as one JSON object.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use lfvoid::diffusion::clip::ClipModel;
use lfvoid::diffusion::image::RgbImage;
use lfvoid::gpu::Gpu;

use super::stdout::outln;

/// Arguments of `lfvoid clip-score`.
#[derive(Args)]
pub struct ClipScoreArgs {
    /// The CLIPModel folder (config.json, model.safetensors, preprocessor_config.json, and
    /// vocab.json + merges.txt or tokenizer.json).
    #[arg(long)]
    model: PathBuf,
    /// A PNG to score; repeat for several.
    #[arg(long = "image", required = true)]
    images: Vec<PathBuf>,
    /// A prompt to score against; repeat for several.
    #[arg(long = "prompt", required = true)]
    prompts: Vec<String>,
}

/// Runs `lfvoid clip-score`: prints `images`, `prompts`, `logits_per_image` and `cosine`
/// ([images][prompts] each).
pub fn run_clip_score(args: ClipScoreArgs) -> Result<()> {
    let images = args
        .images
        .iter()
        .map(|path| RgbImage::read_png(path).map_err(|e| anyhow::anyhow!("{}: {e}; give a PNG", path.display())))
        .collect::<Result<Vec<_>>>()?;
    let gpu = Gpu::from_env().context("opening the GPU")?;
    let model = ClipModel::load(&gpu, &args.model).with_context(|| format!("loading {}", args.model.display()))?;
    let scores = model.score(&images, &args.prompts).context("scoring")?;
    let json = serde_json::json!({
        "images": args.images.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "prompts": args.prompts,
        "logits_per_image": scores.logits_per_image,
        "cosine": scores.cosine,
    });
    outln!("{json}")?;
    Ok(())
}
