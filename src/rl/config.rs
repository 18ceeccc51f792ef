//! A training run's settings, written to the run folder's config.json and compared on `--resume`.
//! Each default is stated once, where the part it configures lives (DrQ-v2's beside its agent,
//! networks, replay and loop); the clap attributes and the serde defaults of settings added
//! after runs were saved both read it there, so an older config.json resumes as it ran.

use std::path::PathBuf;

use lfvoid_envs::TaskKind;
use serde::{Deserialize, Serialize};

use super::agent::AgentConfig;
use super::discriminator::{EnsembleConfig, RewardOutput};
use super::networks::NetworkConfig;
use super::replay::{ReplayConfig, ReplaySampling};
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
    #[arg(long, default_value_t = LoopSettings::DRQ_V2_BATCH_SIZE)]
    pub batch_size: usize,
    /// Frames of uniform random actions before learning starts.
    #[arg(long, default_value_t = LoopSettings::DRQ_V2_SEED_FRAMES)]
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
    #[arg(long, default_value_t = StdSchedule::default())]
    pub stddev_schedule: StdSchedule,
    /// Observation side in pixels.
    #[arg(long, default_value_t = 84)]
    pub size: u32,
    /// Env steps per agent step.
    #[arg(long, default_value_t = LoopSettings::DRQ_V2_ACTION_REPEAT)]
    pub action_repeat: usize,
    /// Frames per observation.
    #[arg(long, default_value_t = LoopSettings::DRQ_V2_FRAME_STACK)]
    pub frame_stack: usize,
    /// Width of the actor's, critic's and classifiers' hidden layers.
    #[arg(long, default_value_t = NetworkConfig::DRQ_V2_HIDDEN_DIM)]
    pub hidden_dim: usize,
    /// Width of the encoder features' trunk output that actor and critic read.
    #[arg(long, default_value_t = NetworkConfig::DRQ_V2_FEATURE_DIM)]
    #[serde(default = "drq_v2_feature_dim")]
    pub feature_dim: usize,
    /// Output channels of every encoder convolution.
    #[arg(long, default_value_t = NetworkConfig::DRQ_V2_CONV_CHANNELS)]
    #[serde(default = "drq_v2_conv_channels")]
    pub conv_channels: usize,
    /// Agent steps summed into a return before bootstrapping.
    #[arg(long, default_value_t = ReplayConfig::DRQ_V2_N_STEP)]
    #[serde(default = "drq_v2_n_step")]
    pub n_step: usize,
    /// Discount per agent step.
    #[arg(long, default_value_t = ReplayConfig::DRQ_V2_DISCOUNT)]
    #[serde(default = "drq_v2_discount")]
    pub discount: f32,
    /// Agent steps between agent updates (once seeding is over).
    #[arg(long, default_value_t = LoopSettings::DRQ_V2_UPDATE_EVERY_STEPS)]
    #[serde(default = "drq_v2_update_every_steps")]
    pub update_every_steps: u64,
    /// Adam's learning rate of the classifier ensemble.
    #[arg(long, default_value_t = EnsembleConfig::PAPER_LR)]
    #[serde(default = "paper_classifier_lr")]
    pub classifier_lr: f32,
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
            update_every_steps: self.update_every_steps,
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
            conv_channels: self.conv_channels,
            feature_dim: self.feature_dim,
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
            lr: self.classifier_lr,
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

// What a config.json saved before a setting existed ran with: the serde defaults of those settings.

fn drq_v2_feature_dim() -> usize {
    NetworkConfig::DRQ_V2_FEATURE_DIM
}

fn drq_v2_conv_channels() -> usize {
    NetworkConfig::DRQ_V2_CONV_CHANNELS
}

fn drq_v2_n_step() -> usize {
    ReplayConfig::DRQ_V2_N_STEP
}

fn drq_v2_discount() -> f32 {
    ReplayConfig::DRQ_V2_DISCOUNT
}

fn drq_v2_update_every_steps() -> u64 {
    LoopSettings::DRQ_V2_UPDATE_EVERY_STEPS
}

fn paper_classifier_lr() -> f32 {
    EnsembleConfig::PAPER_LR
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    /// `lfvoid train`'s settings alone, parsed as the command line would.
    #[derive(Parser)]
    struct Train {
        #[command(flatten)]
        config: RunConfig,
    }

    /// A run folder written before the DrQ-v2 sizes and the classifiers' learning rate were
    /// settings resumes with the values it ran with, which are today's defaults.
    #[test]
    fn a_config_without_the_later_settings_resumes_with_their_old_values() {
        let given = Train::parse_from(["train", "--task", "push", "--reward", "true", "--frames", "100"]).config;
        let serde_json::Value::Object(mut saved) = serde_json::to_value(&given).unwrap() else {
            panic!("a run config serialises to an object");
        };
        for key in ["feature_dim", "conv_channels", "n_step", "discount", "update_every_steps", "classifier_lr"] {
            assert!(saved.remove(key).is_some(), "{key} is saved");
        }
        let saved: RunConfig = serde_json::from_value(serde_json::Value::Object(saved)).unwrap();
        assert_eq!(given.differences(&saved), Vec::<String>::new());
        assert_eq!(saved, given);
        assert_eq!((saved.n_step, saved.discount, saved.update_every_steps), (3, 0.99, 2));
        assert_eq!((saved.feature_dim, saved.conv_channels, saved.classifier_lr), (50, 32, 1e-4));
        let other =
            Train::parse_from(["train", "--task", "push", "--reward", "true", "--frames", "100", "--n-step", "5"]);
        assert_eq!(other.config.differences(&saved), vec!["n_step: 3 -> 5".to_owned()], "a changed one is refused");
    }
}
