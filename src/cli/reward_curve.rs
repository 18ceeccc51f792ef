//! `lfvoid reward-curve`: the paper's reward-curve check. Parses arguments and calls the
//! library's `reward_curve`; prints each trajectory's rise and the AUC.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use lfvoid::rl::reward_curve::{reward_curve, ClassifierTraining, CurveScorer, Negatives, RewardCurveRequest};
use lfvoid::Gpu;
use lfvoid_envs::TaskKind;

use super::stdout::outln;

/// Arguments of `lfvoid reward-curve`.
#[derive(clap::Args)]
pub struct RewardCurveArgs {
    /// push, wipe or led.
    #[arg(long)]
    task: TaskKind,
    /// Goal images: a folder of PNGs or a goal set's manifest.json (the classifier's positives).
    #[arg(long, required_unless_present = "clip_model", conflicts_with = "clip_model")]
    positives: Option<PathBuf>,
    /// A folder of PNG observations, or random:N for N frames of random-policy episodes.
    #[arg(long, required_unless_present = "clip_model", conflicts_with = "clip_model")]
    negatives: Option<Negatives>,
    /// Score frames with the CLIP score of --prompt under this transformers CLIPModel folder
    /// instead of a trained classifier (the paper's CLIP baseline).
    #[arg(long, requires = "prompt")]
    clip_model: Option<PathBuf>,
    /// The task prompt the CLIP score compares frames with.
    #[arg(long, requires = "clip_model")]
    prompt: Option<String>,
    /// Successful trajectories to score (scripted rollouts unless --episodes).
    #[arg(long, default_value_t = 5)]
    trajectories: usize,
    /// Score the episodes `lfvoid env rollout --save-frames` wrote here instead.
    #[arg(long)]
    episodes: Option<PathBuf>,
    /// Passes over the training images.
    #[arg(long, default_value_t = 200)]
    epochs: usize,
    /// Positives and negatives per step, each.
    #[arg(long, default_value_t = 32)]
    batch: usize,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 1e-4)]
    lr: f32,
    /// Hidden width of the classifier head.
    #[arg(long, default_value_t = 1024)]
    hidden_dim: usize,
    /// Observation side in pixels.
    #[arg(long, default_value_t = 84)]
    size: u32,
    /// Seed of the classifier's init and batches.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder for curve.png and curves.json.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `lfvoid reward-curve`.
pub fn run_reward_curve(args: RewardCurveArgs) -> Result<()> {
    let gpu = Gpu::from_env().context("opening the GPU")?;
    let scorer = match (args.clip_model, args.prompt, args.positives, args.negatives) {
        (Some(model), Some(prompt), _, _) => CurveScorer::Clip { model, prompt },
        (_, _, Some(positives), Some(negatives)) => CurveScorer::Classifier {
            positives,
            negatives,
            training: ClassifierTraining {
                epochs: args.epochs,
                batch: args.batch,
                lr: args.lr,
                hidden_dim: args.hidden_dim,
                seed: args.seed,
            },
        },
        _ => bail!("give --positives and --negatives (a trained classifier) or --clip-model and --prompt"),
    };
    let request = RewardCurveRequest {
        task: args.task,
        scorer,
        trajectories: args.trajectories,
        episodes: args.episodes,
        size: args.size,
        out: args.out.clone(),
    };
    let result = reward_curve(&request, &gpu)?;
    let rises: Vec<String> = result.rise.iter().map(|r| format!("{r:.2}")).collect();
    let spearman: Vec<String> = result.spearman.iter().map(|r| format!("{r:.2}")).collect();
    let loss = result.final_loss.map(|l| format!(" (final loss {l:.4})")).unwrap_or_default();
    outln!(
        "{}: rise {} spearman {} auc {:.3}{loss}",
        args.out.display(),
        rises.join(" "),
        spearman.join(" "),
        result.auc,
    )?;
    Ok(())
}
