//! `lfvoid train` as a library call: a run folder with config.json, eval.jsonl, train.jsonl, the
//! replay buffer's frames file and the last checkpoint; resumable.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use indicatif::ProgressBar;
use lfvoid_envs::output::{rate_bar, write_atomically, write_json};
use serde::{Deserialize, Serialize};

use super::clip_reward::ClipReward;
use super::config::RunConfig;
use super::env::{ActionRepeat, PixelEnvs, TaskEnvs};
use super::error::{RlError, RlResult};
use super::eval::{evaluate, evaluation_seeds, Evaluation};
use super::goals::{load_goals, real_goals};
use super::replay::{ReplayBuffer, ReplayConfig};
use super::reward::RewardKind;
use super::trainer::{DiscriminatorSetup, PromptReward, TrainMetrics, Trainer};
use crate::Gpu;

/// Positives rendered for `--reward real-goals` (the paper's goal-set size).
const REAL_GOALS: usize = 1024;
/// Real goals come from initial states far from the training envs' seeds.
const REAL_GOAL_SEEDS: u64 = 1 << 32;
/// The evaluation episodes' seeds start here, far from the training envs' seeds (which start at
/// `seed * 1_000_003` and grow by one per episode) and the real goals'.
const EVAL_SEEDS: u64 = 1 << 33;
/// Every tenth goal image is held out for the classifier accuracy.
const HELD_OUT_EVERY: usize = 10;

/// A line of train.jsonl.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrainLine {
    /// Frames so far.
    pub frames: u64,
    /// Agent steps so far.
    pub steps: u64,
    /// Agent updates so far.
    pub updates: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Losses, Q values and the batch's mean reward.
    #[serde(flatten)]
    pub metrics: TrainMetrics,
    /// Fraction of held-out goal images the ensemble calls positive.
    pub classifier_accuracy_goals: Option<f32>,
    /// Fraction of recent observations the ensemble calls negative.
    pub classifier_accuracy_recent: Option<f32>,
    /// Frames per second since the previous line.
    pub frames_per_second: f64,
    /// Updates per second since the previous line.
    pub updates_per_second: f64,
    /// Seconds since the run (or its resumption) started.
    pub wall_seconds: f64,
}

/// The files of a run folder.
struct RunFiles {
    config: PathBuf,
    eval: PathBuf,
    train: PathBuf,
    checkpoint: PathBuf,
    replay: PathBuf,
}

impl RunFiles {
    fn new(out: &Path) -> Self {
        Self {
            config: out.join("config.json"),
            eval: out.join("eval.jsonl"),
            train: out.join("train.jsonl"),
            checkpoint: out.join("checkpoint"),
            replay: out.join("replay.frames"),
        }
    }
}

fn run_error(path: &Path, why: impl std::fmt::Display) -> RlError {
    RlError::Run { path: path.to_owned(), why: why.to_string() }
}

fn append_line(path: &Path, value: &impl Serialize) -> RlResult<()> {
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| run_error(path, format!("cannot open for appending: {e}")))?;
    let line = serde_json::to_string(value).map_err(|e| run_error(path, e))?;
    writeln!(file, "{line}").map_err(|e| run_error(path, format!("cannot write: {e}")))
}

/// Keeps the lines of a jsonl file whose `frames` is at most `frames` (what a resumed run keeps
/// of what its interrupted part wrote).
fn keep_lines_until(path: &Path, frames: u64) -> RlResult<()> {
    let Ok(text) = std::fs::read_to_string(path) else { return Ok(()) };
    let kept: Vec<&str> = text
        .lines()
        .filter(|line| {
            serde_json::from_str::<serde_json::Value>(line)
                .ok()
                .and_then(|v| v.get("frames").and_then(|f| f.as_u64()))
                .is_some_and(|f| f <= frames)
        })
        .collect();
    write_atomically(path, |w| {
        kept.iter()
            .try_for_each(|line| writeln!(w, "{line}"))
            .map_err(|source| lfvoid_envs::EnvError::Io { path: path.to_owned(), source })
    })?;
    Ok(())
}

fn crossed(before: u64, after: u64, every: u64) -> bool {
    every > 0 && after / every > before / every
}

/// The CLIP-score reward of a `--reward clip` run, checked before anything is written.
fn prompt_reward(config: &RunConfig, gpu: &Gpu) -> RlResult<Option<PromptReward>> {
    if config.reward != RewardKind::Clip {
        return Ok(None);
    }
    let (Some(dir), Some(prompt)) = (&config.clip_model, &config.prompt) else {
        return Err(RlError::Run {
            path: PathBuf::from("--reward clip"),
            why: "needs --clip-model DIR (a transformers CLIPModel folder) and --prompt \"...\"".into(),
        });
    };
    let clip = ClipReward::load(gpu, dir, prompt, config.frame_stack)?;
    Ok(Some(PromptReward { clip, failure_ends: config.failure_ends }))
}

/// Trains as `config` says into the folder `out`, or continues the run there with `resume`.
/// Once `stop` is set (by a Ctrl-C or SIGTERM handler), the run writes its checkpoint after the
/// step under way and returns [`RlError::Interrupted`].
pub fn train(config: &RunConfig, out: &Path, resume: bool, gpu: &Gpu, stop: &AtomicBool) -> RlResult<()> {
    let prompt_reward = prompt_reward(config, gpu)?;
    let files = RunFiles::new(out);
    if resume && !files.checkpoint.exists() {
        return Err(run_error(
            out,
            "holds no checkpoint to resume from (nothing was changed); run without --resume into a new --out to start over",
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| run_error(out, format!("cannot create the run folder: {e}")))?;
    match (files.config.exists(), resume) {
        (true, false) => {
            return Err(run_error(out, "holds a run already; pass --resume to continue it or pick another --out"))
        }
        (true, true) => {
            let text = std::fs::read_to_string(&files.config).map_err(|e| run_error(&files.config, e))?;
            let saved: RunConfig =
                serde_json::from_str(&text).map_err(|e| run_error(&files.config, format!("not a run config: {e}")))?;
            let differences = config.differences(&saved);
            if !differences.is_empty() {
                return Err(RlError::ConfigMismatch { path: files.config, differences: differences.join(", ") });
            }
        }
        (false, _) => {}
    }
    write_json(&files.config, config)?;
    let (device, queue) = (gpu.device(), gpu.queue());
    let size = config.size;
    let repeat = config.action_repeat;
    let envs =
        ActionRepeat { inner: TaskEnvs::new(config.env_config(), config.num_envs, size, device, queue)?, repeat };
    let mut eval_envs = ActionRepeat {
        inner: TaskEnvs::new(config.env_config(), config.eval_episodes.clamp(1, 16), size, device, queue)?,
        repeat,
    };
    let frame = envs.frame();
    let frame_len: usize = frame.iter().product();
    let goals = match (config.reward, &config.goals) {
        (RewardKind::True | RewardKind::Clip, _) => None,
        (RewardKind::Goals, Some(dir)) => Some(load_goals(dir, size as usize)?),
        (RewardKind::Goals, None) => {
            return Err(RlError::Goals { path: PathBuf::new(), why: "--reward goals needs --goals DIR".into() })
        }
        (RewardKind::RealGoals, _) => {
            Some(real_goals(config.env_config(), REAL_GOALS, REAL_GOAL_SEEDS, size, device, queue)?)
        }
    };
    let settings = config.loop_settings();
    let replay_config = ReplayConfig {
        n_step: config.n_step,
        discount: config.discount,
        sampling: config.replay_sampling,
        ..Trainer::<TaskEnvs>::replay_config(&settings, frame, envs.action_dim(), config.replay_capacity)
    };
    let replay = ReplayBuffer::mapped(replay_config, config.num_envs, &files.replay)?;
    let discriminator = goals.map(|g| {
        let (positives, held_out) = g.split(HELD_OUT_EVERY, frame_len);
        let (ensemble, settings) = config.discriminator();
        DiscriminatorSetup { ensemble, positives, held_out, settings }
    });
    let mut trainer = Trainer::new(gpu, settings, config.agent(envs.action_dim()), discriminator, replay, envs)?;
    if let Some(reward) = prompt_reward {
        trainer = trainer.with_prompt_reward(reward);
    }
    if resume {
        trainer.load(&files.checkpoint)?;
    }
    for path in [&files.eval, &files.train] {
        if resume {
            keep_lines_until(path, trainer.counters.frames)?;
        } else if path.exists() {
            std::fs::remove_file(path).map_err(|e| run_error(path, e))?;
        }
    }

    let progress = rate_bar("training", "frames", config.frames);
    progress.set_position(trainer.counters.frames);
    let start = Instant::now();
    let mut last_log = (start, trainer.counters.frames, trainer.counters.updates);
    let eval_seeds = evaluation_seeds(EVAL_SEEDS, config.eval_episodes);
    let mut evaluate_now = |trainer: &mut Trainer<ActionRepeat<TaskEnvs>>, progress: &ProgressBar| -> RlResult<()> {
        let reward = trainer.observation_reward();
        let mut result: Evaluation =
            evaluate(&trainer.agent, reward.as_deref(), &mut eval_envs, &eval_seeds, config.frame_stack)?;
        result.frames = trainer.counters.frames;
        result.wall_seconds = start.elapsed().as_secs_f64();
        progress
            .set_message(format!("last eval: success {:.2}, return {:.1}", result.success_rate, result.mean_return));
        append_line(&files.eval, &result)
    };
    if trainer.counters.frames == 0 {
        evaluate_now(&mut trainer, &progress)?;
    }
    while trainer.counters.frames < config.frames {
        let before = trainer.counters.frames;
        trainer.step()?;
        let now = trainer.counters.frames;
        progress.set_position(now);
        if crossed(before, now, config.log_every) {
            if let Some(update) = trainer.last_update.take() {
                trainer.record(&update)?;
            }
            let (accuracy_goals, accuracy_recent) = trainer.classifier_accuracy()?.unzip();
            let elapsed = last_log.0.elapsed().as_secs_f64().max(1e-9);
            append_line(
                &files.train,
                &TrainLine {
                    frames: now,
                    steps: trainer.counters.steps,
                    updates: trainer.counters.updates,
                    episodes: trainer.counters.episodes,
                    metrics: trainer.metrics,
                    classifier_accuracy_goals: accuracy_goals,
                    classifier_accuracy_recent: accuracy_recent,
                    frames_per_second: (now - last_log.1) as f64 / elapsed,
                    updates_per_second: (trainer.counters.updates - last_log.2) as f64 / elapsed,
                    wall_seconds: start.elapsed().as_secs_f64(),
                },
            )?;
            last_log = (Instant::now(), now, trainer.counters.updates);
        }
        if crossed(before, now, config.eval_every) {
            evaluate_now(&mut trainer, &progress)?;
        }
        // The run's end is checkpointed too, so that extending it with --resume loses nothing.
        let interrupted = stop.load(Ordering::SeqCst);
        if crossed(before, now, config.checkpoint_every) || now >= config.frames || interrupted {
            trainer.save(&files.checkpoint)?;
        }
        if interrupted && now < config.frames {
            progress.abandon();
            return Err(RlError::Interrupted { path: out.to_owned(), frames: now });
        }
    }
    progress.finish();
    Ok(())
}
