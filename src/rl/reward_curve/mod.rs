//! The paper's reward-curve check (its appendix "Reward curve visualization"): train one
//! classifier on goal images against observations (or take the CLIP score of a prompt, the
//! paper's baseline), score every frame of successful trajectories, shift each curve to start at 0, and see whether the learned reward rises as
//! the task gets done. Writes `curve.png` (mean and 95% band over trajectories) and
//! `curves.json`.

mod classifier;
mod stats;
mod trajectories;

use std::path::{Path, PathBuf};
use std::str::FromStr;

use lfvoid_envs::output::write_json;
use lfvoid_envs::render::Renderer;
use lfvoid_envs::TaskKind;
use serde::{Deserialize, Serialize};

pub use classifier::{ClassifierTraining, RewardClassifier};
pub use stats::{auc, spearman_with_step};
pub use trajectories::{random_frames, saved_episodes, scripted_successes, Trajectory};

use super::clip_reward::ClipReward;
use super::error::{RlError, RlResult};
use super::goals::load_goals;
use crate::report::curves::{draw, mean_band, Axes, Curve};
use crate::Gpu;

/// Scripted trajectories start from this seed on, apart from `lfvoid env render`'s and
/// `collect`'s usual seeds.
const TRAJECTORY_SEEDS: u64 = 1 << 20;
/// Random-policy negatives start from this seed on.
const RANDOM_NEGATIVE_SEEDS: u64 = 1 << 21;

/// Where the negatives come from (`--negatives`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Negatives {
    /// A folder of PNG observations (such as `lfvoid env collect` writes).
    Images(PathBuf),
    /// This many frames of random-policy episodes.
    Random(usize),
}

/// `--negatives` that did not parse.
#[derive(Debug, thiserror::Error)]
#[error("`{0}` is not a count of random frames: write random:N, such as random:64, or give a folder of PNGs")]
pub struct NegativesError(String);

impl FromStr for Negatives {
    type Err = NegativesError;

    fn from_str(text: &str) -> Result<Self, NegativesError> {
        match text.strip_prefix("random:") {
            Some(count) => match count.parse::<usize>() {
                Ok(n) if n > 0 => Ok(Negatives::Random(n)),
                _ => Err(NegativesError(text.to_owned())),
            },
            None => Ok(Negatives::Images(PathBuf::from(text))),
        }
    }
}

/// What scores the frames.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CurveScorer {
    /// One classifier trained on goal images against observations (the paper's check).
    Classifier {
        /// Goal images: a folder of PNGs or a goal set's manifest.json.
        positives: PathBuf,
        /// Observations the goals are told apart from.
        negatives: Negatives,
        /// How the classifier is trained.
        training: ClassifierTraining,
    },
    /// The CLIP score of each frame and a prompt, nothing trained (the paper's baseline).
    Clip {
        /// A transformers CLIPModel folder.
        model: PathBuf,
        /// The task prompt.
        prompt: String,
    },
}

/// What `lfvoid reward-curve` does.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RewardCurveRequest {
    /// The task.
    pub task: TaskKind,
    /// What scores the frames.
    pub scorer: CurveScorer,
    /// Trajectories scored (5).
    pub trajectories: usize,
    /// Episodes written by `lfvoid env rollout --save-frames`, instead of scripted rollouts.
    pub episodes: Option<PathBuf>,
    /// Observation side in pixels (84).
    pub size: u32,
    /// Output folder.
    pub out: PathBuf,
}

/// `curves.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RewardCurves {
    /// What was run.
    pub request: RewardCurveRequest,
    /// Each trajectory's seed (null for episodes read from files).
    pub seeds: Vec<Option<u64>>,
    /// Per trajectory, the score of every frame minus that of its first frame.
    pub trajectories: Vec<Vec<f32>>,
    /// Spearman's rank correlation of score with step, per trajectory.
    pub spearman: Vec<f64>,
    /// Last score minus first, per trajectory.
    pub rise: Vec<f64>,
    /// Area under the ROC curve of the trajectories' last frames against their first frames.
    pub auc: f64,
    /// Mean classifier loss over the last epoch (null for the CLIP score).
    pub final_loss: Option<f32>,
}

fn request_error(path: &Path, why: impl Into<String>) -> RlError {
    RlError::Run { path: path.to_owned(), why: why.into() }
}

/// Runs the check and writes `curve.png` and `curves.json` into `request.out`.
pub fn reward_curve(request: &RewardCurveRequest, gpu: &Gpu) -> RlResult<RewardCurves> {
    if request.trajectories == 0 {
        return Err(request_error(Path::new("--trajectories"), "must be at least 1"));
    }
    let size = request.size as usize;
    let frame = [3, size, size];
    let mut renderer = Renderer::new(gpu.device(), gpu.queue(), request.size)?;
    let trajectories = match &request.episodes {
        Some(dir) => saved_episodes(dir, size)?,
        None => scripted_successes(request.task, request.trajectories, TRAJECTORY_SEEDS, &mut renderer)?,
    };
    let mut raw = Vec::with_capacity(trajectories.len());
    let final_loss = match &request.scorer {
        CurveScorer::Classifier { positives, negatives, training } => {
            let positives = load_goals(positives, size)?.frames;
            let negatives = match negatives {
                Negatives::Images(dir) => load_goals(dir, size)?.frames,
                Negatives::Random(n) => random_frames(request.task, *n, RANDOM_NEGATIVE_SEEDS, &mut renderer)?,
            };
            let (classifier, final_loss) = RewardClassifier::train(gpu, frame, &positives, &negatives, training)?;
            for t in &trajectories {
                raw.push(classifier.score(&t.frames)?);
            }
            Some(final_loss)
        }
        CurveScorer::Clip { model, prompt } => {
            let clip = ClipReward::load(gpu, model, prompt, 1)?;
            for t in &trajectories {
                raw.push(clip.frame_scores(&t.frames, frame)?);
            }
            None
        }
    };
    let raw: Vec<Vec<f64>> = raw.into_iter().map(|s| s.into_iter().map(f64::from).collect()).collect();
    let firsts: Vec<f64> = raw.iter().map(|s| s[0]).collect();
    let lasts: Vec<f64> = raw.iter().map(|s| s[s.len() - 1]).collect();
    let result = RewardCurves {
        request: request.clone(),
        seeds: trajectories.iter().map(|t| t.seed).collect(),
        trajectories: raw.iter().map(|s| s.iter().map(|v| (v - s[0]) as f32).collect()).collect(),
        spearman: raw.iter().map(|s| spearman_with_step(s)).collect(),
        rise: lasts.iter().zip(&firsts).map(|(l, f)| l - f).collect(),
        auc: auc(&lasts, &firsts),
        final_loss,
    };
    std::fs::create_dir_all(&request.out)
        .map_err(|e| request_error(&request.out, format!("cannot create the output folder: {e}")))?;
    write_json(&request.out.join("curves.json"), &result)?;
    draw_curves(&result, &request.out.join("curve.png"))?;
    Ok(result)
}

/// The mean and 95% band over trajectories by step; a trajectory that ended holds its last
/// score (its env stays in the final state).
fn draw_curves(result: &RewardCurves, out: &Path) -> RlResult<()> {
    let longest = result.trajectories.iter().map(Vec::len).max().unwrap_or(0);
    let points = (0..longest)
        .map(|step| {
            let values: Vec<f64> = result.trajectories.iter().map(|t| f64::from(t[step.min(t.len() - 1)])).collect();
            let (mean, half) = mean_band(&values);
            (step as u64, mean, half)
        })
        .collect();
    let scored = match result.request.scorer {
        CurveScorer::Classifier { .. } => "learned reward",
        CurveScorer::Clip { .. } => "CLIP score",
    };
    let curve = Curve {
        label: format!("{} {scored}", result.request.task),
        points,
        members: (result.trajectories.len(), "trajectory", "trajectories"),
    };
    let axes = Axes { x: "step", y: "reward - reward at step 0", y_range: None };
    Ok(draw(&[curve], &axes, out, (960, 600))?)
}
