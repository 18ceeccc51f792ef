//! A training run's settings, each with its one default (the clap attribute), written to the
//! run folder's config.json and compared on `--resume`.

use std::path::PathBuf;

use lfvoid_envs::TaskKind;
use serde::{Deserialize, Serialize};

use super::agent::AgentConfig;
use super::discriminator::{EnsembleConfig, RewardOutput};
use super::networks::NetworkConfig;
use super::replay::ReplaySampling;
use super::reward::{ClassifierInput, RewardKind, RewardLabels};
use super::schedule::StdSchedule;
use super::trainer::{ClassifierSettings, FailureEnds, LoopSettings};

/// Every setting of `lfvoid train`; frames count env steps (agent steps times the action repeat).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
pub struct RunConfig {
    /// push, wipe or led.
    #[arg(long)]
    pub task: TaskKind,
    /// The camera the agent sees through: agentview, sideview or front [default: the task's own,
    /// as the paper shows it].
    #[arg(long)]
    #[serde(default)]
    pub camera: Option<lfvoid_envs::CameraView>,
    /// The action form: pose (6-D, robosuite's OSC_POSE benchmark) or position (3-D).
    #[arg(long, default_value_t = lfvoid_envs::ActionMode::default())]
    #[serde(default)]
    pub action: lfvoid_envs::ActionMode,
    /// true (the env's reward), goals (the ensemble on --goals), real-goals (the ensemble on
    /// rendered solved states) or clip (the CLIP score of --prompt under --clip-model).
    #[arg(long, value_enum)]
    pub reward: RewardKind,
    /// Goal images for --reward goals: a folder of PNGs or a goal set's manifest.json.
    #[arg(long)]
    pub goals: Option<PathBuf>,
    /// A transformers CLIPModel folder for --reward clip.
    #[arg(long)]
    #[serde(default)]
    pub clip_model: Option<PathBuf>,
    /// The task prompt --reward clip scores observations against, such as "a robot arm pushing
    /// a red cube to the dot".
    #[arg(long)]
    #[serde(default)]
    pub prompt: Option<String>,
    /// Frames to train for.
    #[arg(long)]
    pub frames: u64,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Parallel training envs.
    #[arg(long, default_value_t = 1)]
    pub num_envs: usize,
    /// Transitions per agent update.
    #[arg(long, default_value_t = 256)]
    pub batch_size: usize,
    /// Frames of uniform random actions before learning starts.
    #[arg(long, default_value_t = 4000)]
    pub seed_frames: u64,
    /// Frames between evaluations.
    #[arg(long, default_value_t = 10_000)]
    pub eval_every: u64,
    /// Episodes per evaluation.
    #[arg(long, default_value_t = 10)]
    pub eval_episodes: usize,
    /// Frames between checkpoints.
    #[arg(long, default_value_t = 50_000)]
    pub checkpoint_every: u64,
    /// Frames the replay buffer holds (one byte per pixel and channel each, in a mapped file).
    #[arg(long, default_value_t = 1_000_000)]
    pub replay_capacity: usize,
    /// How replay draws a transition: episodes (an episode, then a step, as DrQ-v2) or
    /// transitions (uniformly over all).
    #[arg(long, value_enum, default_value_t = ReplaySampling::default())]
    #[serde(default = "ReplaySampling::transitions")]
    pub replay_sampling: ReplaySampling,
    /// When learned rewards are computed: collect (once per transition, the paper's pseudo-code)
    /// or sample (each batch, current ensemble).
    #[arg(long, value_enum, default_value_t = RewardLabels::default())]
    pub reward_labels: RewardLabels,
    /// What the classifiers see of an observation, for goals, buffer negatives and rewards alike:
    /// last-frame (the newest frame repeated over the stack) or stack.
    #[arg(long, value_enum, default_value_t = ClassifierInput::default())]
    #[serde(default = "ClassifierInput::stack")]
    pub classifier_input: ClassifierInput,
    /// Under a learned reward, what a failure end (arm-table contact, joint limit, cube off the
    /// table) is: truncation (bootstrapped through) or terminal (as the env says).
    #[arg(long, value_enum, default_value_t = FailureEnds::default())]
    #[serde(default = "FailureEnds::terminal")]
    pub failure_ends: FailureEnds,
    /// The reward of an observation: logit (l_pos - l_neg) or prob.
    #[arg(long, value_enum, default_value_t = RewardOutput::Logit)]
    pub reward_output: RewardOutput,
    /// Let the classifiers' loss train the shared encoder too.
    #[arg(long)]
    pub classifier_trains_encoder: bool,
    /// Exploration std by agent steps (DrQ-v2 counts steps, not frames): a constant or
    /// linear(START,END,STEPS).
    #[arg(long, default_value = "linear(1,0.1,500000)")]
    pub stddev_schedule: StdSchedule,
    /// Observation side in pixels.
    #[arg(long, default_value_t = 84)]
    pub size: u32,
    /// Env steps per agent step.
    #[arg(long, default_value_t = 2)]
    pub action_repeat: usize,
    /// Frames per observation.
    #[arg(long, default_value_t = 3)]
    pub frame_stack: usize,
    /// Width of the actor's, critic's and classifiers' hidden layers.
    #[arg(long, default_value_t = 1024)]
    pub hidden_dim: usize,
    /// Classifiers in the ensemble.
    #[arg(long, default_value_t = 10)]
    pub ensemble_size: usize,
    /// Frames between lines of train.jsonl.
    #[arg(long, default_value_t = 2000)]
    pub log_every: u64,
}

impl RunConfig {
    /// The loop's settings.
    pub fn loop_settings(&self) -> LoopSettings {
        LoopSettings {
            batch_size: self.batch_size,
            seed_frames: self.seed_frames,
            update_every_steps: 2,
            action_repeat: self.action_repeat,
            frame_stack: self.frame_stack,
            seed: self.seed,
        }
    }

    /// The envs' configuration: the task seen through the run's camera, driven by its actions.
    pub fn env_config(&self) -> lfvoid_envs::EnvConfig {
        lfvoid_envs::EnvConfig::new(self.task).seen_through(self.camera).driven_by(self.action)
    }

    /// DrQ-v2 with this run's sizes and schedule.
    pub fn agent(&self, action_dim: usize) -> AgentConfig {
        let size = self.size as usize;
        let networks = NetworkConfig {
            obs: [3 * self.frame_stack, size, size],
            action_dim,
            conv_channels: 32,
            feature_dim: 50,
            hidden_dim: self.hidden_dim,
        };
        AgentConfig { stddev: self.stddev_schedule, ..AgentConfig::drq_v2(networks, self.seed) }
    }

    /// The ensemble (its input width is set from the encoder) and its schedule.
    pub fn discriminator(&self) -> (EnsembleConfig, ClassifierSettings) {
        let ensemble = EnsembleConfig {
            heads: self.ensemble_size,
            in_dim: 0,
            hidden_dim: self.hidden_dim,
            lr: 1e-4,
            seed: self.seed,
        };
        let classifier = ClassifierSettings {
            trains_encoder: self.classifier_trains_encoder,
            output: self.reward_output,
            labels: self.reward_labels,
            input: self.classifier_input,
            failure_ends: self.failure_ends,
            ..ClassifierSettings::default()
        };
        (ensemble, classifier)
    }

    /// The settings that differ from `saved` (all but `frames`, which a resumed run may extend),
    /// as `name: saved -> given`.
    pub fn differences(&self, saved: &RunConfig) -> Vec<String> {
        let (Ok(serde_json::Value::Object(mine)), Ok(serde_json::Value::Object(theirs))) =
            (serde_json::to_value(self), serde_json::to_value(saved))
        else {
            return vec!["the saved config does not parse".into()];
        };
        mine.iter()
            .filter(|(k, v)| k.as_str() != "frames" && theirs.get(*k) != Some(v))
            .map(|(k, v)| format!("{k}: {} -> {v}", theirs.get(k).map(|t| t.to_string()).unwrap_or_default()))
            .collect()
    }
}
