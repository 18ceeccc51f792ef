//! The training loop (the paper's Algorithm 2 on DrQ-v2): act in every env, store whole
//! episodes, train the discriminator ensemble on goal images against recent observations, and
//! update the agent every few steps. Counts are agent steps (one per env per `step` call) and
//! frames (agent steps times the action repeat), the unit of every schedule.

use serde::{Deserialize, Serialize};

use super::agent::{Agent, AgentConfig, UpdateMetrics, UpdateNoise};
use super::batch::GpuBatch;
use super::clip_reward::ClipReward;
use super::discriminator::{ClassifierBatch, Ensemble, EnsembleConfig, Mixup, RewardOutput};
use super::env::{FrameStacks, PixelEnvs};
use super::error::{RlError, RlResult};
use super::replay::{EpisodeEnd, ReplayBuffer, ReplayConfig, ReplaySampling};
use super::reward::{
    learned_reward, n_step_return, ClassifierInput, EnsembleReward, ObservationReward, RewardLabels, RewardView,
};
use crate::autograd::no_grad;
use crate::nn::Optimizer;
use crate::ops::augment::random_shift_offsets;
use crate::ops::layout::unpack_u8;
use crate::ops::random::RandomKey;
use crate::philox::PhiloxStream;
use crate::rl::agent::shift;
use crate::{Gpu, Result, Tensor};

/// What a failure end (arm-table contact, joint limit, cube off the table) is under a learned
/// reward (`--failure-ends`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum FailureEnds {
    /// A truncation the critic bootstraps through (default): learned rewards are mostly
    /// negative, and a terminal failure would stop them, so failing early would pay.
    #[default]
    Truncation,
    /// A terminal state, as the env says.
    Terminal,
}

impl FailureEnds {
    /// `Terminal`: what runs configured before the choice existed used.
    pub fn terminal() -> Self {
        FailureEnds::Terminal
    }
}

/// How a step ends its episode in the buffer: success ends and time limits as the env says; a
/// failure end (terminated, not solved) as `failure_ends` says under a learned reward (Some),
/// and as the env says under the true reward (None).
pub fn episode_end(
    terminated: bool,
    truncated: bool,
    success: bool,
    failure_ends: Option<FailureEnds>,
) -> Option<EpisodeEnd> {
    let failure_truncates = failure_ends == Some(FailureEnds::Truncation);
    if terminated && (success || !failure_truncates) {
        Some(EpisodeEnd::Terminated)
    } else if terminated || truncated {
        Some(EpisodeEnd::Truncated)
    } else {
        None
    }
}

/// The discriminator's schedule and inputs (the paper's values in brackets).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClassifierSettings {
    /// Agent steps between classifier rounds (1000).
    pub every_steps: u64,
    /// Training steps per round (10).
    pub steps: usize,
    /// Positives and negatives per training step, each (128).
    pub batch: usize,
    /// Negatives come from the most recent part of the buffer holding this fraction (0.05).
    pub negative_fraction: f64,
    /// Whether the classifiers' loss trains the shared encoder too (false).
    pub trains_encoder: bool,
    /// What an observation's reward is (logit).
    pub output: RewardOutput,
    /// When rewards are computed (collect).
    pub labels: RewardLabels,
    /// What the classifiers see of an observation (last frame).
    pub input: ClassifierInput,
    /// What a failure end is under this learned reward (truncation).
    pub failure_ends: FailureEnds,
}

impl Default for ClassifierSettings {
    fn default() -> Self {
        Self {
            every_steps: 1000,
            steps: 10,
            batch: 128,
            negative_fraction: 0.05,
            trains_encoder: false,
            output: RewardOutput::Logit,
            labels: RewardLabels::default(),
            input: ClassifierInput::default(),
            failure_ends: FailureEnds::default(),
        }
    }
}

/// The loop's settings (DrQ-v2's values in the `DRQ_V2_*` constants, which the CLI defaults to).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoopSettings {
    /// Transitions per update ([`Self::DRQ_V2_BATCH_SIZE`]).
    pub batch_size: usize,
    /// Frames of uniform random actions before learning starts ([`Self::DRQ_V2_SEED_FRAMES`]).
    pub seed_frames: u64,
    /// Agent steps per agent update ([`Self::DRQ_V2_UPDATE_EVERY_STEPS`]).
    pub update_every_steps: u64,
    /// Env steps per agent step ([`Self::DRQ_V2_ACTION_REPEAT`]).
    pub action_repeat: usize,
    /// Frames per observation ([`Self::DRQ_V2_FRAME_STACK`]).
    pub frame_stack: usize,
    /// Seed of every random draw of the loop.
    pub seed: u64,
}

impl LoopSettings {
    /// DrQ-v2's agent steps per agent update.
    pub const DRQ_V2_UPDATE_EVERY_STEPS: u64 = 2;
    /// DrQ-v2's transitions per update.
    pub const DRQ_V2_BATCH_SIZE: usize = 256;
    /// DrQ-v2's frames of random actions before learning (`num_seed_frames`).
    pub const DRQ_V2_SEED_FRAMES: u64 = 4000;
    /// DrQ-v2's env steps per agent step.
    pub const DRQ_V2_ACTION_REPEAT: usize = 2;
    /// DrQ-v2's frames per observation.
    pub const DRQ_V2_FRAME_STACK: usize = 3;
}

/// Counters of a run, saved with its checkpoints.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    /// Agent steps, summed over envs.
    pub steps: u64,
    /// Frames: steps times the action repeat.
    pub frames: u64,
    /// Agent updates.
    pub updates: u64,
    /// Classifier rounds.
    pub classifier_rounds: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Seed of the next reset of all envs.
    pub next_reset_seed: u64,
}

/// The random streams of the loop, saved with its checkpoints.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Streams {
    /// Uniform seed-phase actions and exploration noise.
    pub act: PhiloxStream,
    /// Replay sampling.
    pub sample: PhiloxStream,
    /// Classifier rounds: positives, negatives, mixup.
    pub classifier: PhiloxStream,
}

impl Streams {
    fn new(seed: u64) -> Self {
        Self {
            act: PhiloxStream::new(seed, 1),
            sample: PhiloxStream::new(seed, 2),
            classifier: PhiloxStream::new(seed, 3),
        }
    }
}

/// What the last update and classifier round measured.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainMetrics {
    /// Critic loss of the last update.
    pub critic_loss: f32,
    /// Mean Q1 of the last update's batch.
    pub critic_q1: f32,
    /// Mean TD target of the last update.
    pub critic_target_q: f32,
    /// Actor loss of the last update.
    pub actor_loss: f32,
    /// Mean reward of the last update's batch (learned or true).
    pub batch_reward: f32,
    /// Mixup loss of the last classifier step.
    pub classifier_loss: f32,
}

/// The discriminator side: the ensemble and its positives.
pub struct Discriminator {
    /// The classifiers.
    pub ensemble: Ensemble,
    /// Goal frames [P, C, H, W] used for training.
    pub positives: Vec<u8>,
    /// Goal frames kept out of training, for the held-out accuracy.
    pub held_out: Vec<u8>,
    /// How often and on what it trains.
    pub settings: ClassifierSettings,
}

/// What a run's discriminator starts from: the ensemble's sizes (its `in_dim` is set to the
/// encoder's width), the goal frames it trains on and holds out, and its schedule.
pub struct DiscriminatorSetup {
    /// Sizes, learning rate and seed of the ensemble.
    pub ensemble: EnsembleConfig,
    /// Goal frames [P, C, H, W] for training.
    pub positives: Vec<u8>,
    /// Goal frames kept out of training, for the held-out accuracy.
    pub held_out: Vec<u8>,
    /// How often and on what it trains.
    pub settings: ClassifierSettings,
}

/// The CLIP-score reward of a run (`--reward clip`): nothing trained, rewards at collection.
pub struct PromptReward {
    /// The model and prompt.
    pub clip: ClipReward,
    /// What a failure end is under this reward.
    pub failure_ends: FailureEnds,
}

/// A run in progress over envs `E`.
pub struct Trainer<E> {
    /// Loop settings.
    pub settings: LoopSettings,
    /// The agent.
    pub agent: Agent,
    /// The learned reward, if the run uses one.
    pub discriminator: Option<Discriminator>,
    /// The CLIP-score reward, if the run uses it instead.
    pub prompt_reward: Option<PromptReward>,
    /// Stored episodes.
    pub replay: ReplayBuffer,
    /// Counters.
    pub counters: Counters,
    /// Random streams.
    pub streams: Streams,
    /// What the last update measured.
    pub metrics: TrainMetrics,
    /// The last update's metrics, not read back yet.
    pub last_update: Option<UpdateMetrics>,
    /// The checkpoint folder last written or loaded, named when a loss turns non-finite.
    pub last_checkpoint: Option<std::path::PathBuf>,
    pub(super) envs: E,
    pub(super) stacks: FrameStacks,
    frame: [usize; 3],
    gpu: Gpu,
}

/// Stream of the classifier rounds' random shifts, above the agent's update streams.
const CLASSIFIER_SHIFT_STREAMS: u64 = 1 << 41;
/// Streams of the logged accuracy's negatives (one per agent step), above the shifts'.
const ACCURACY_STREAMS: u64 = 1 << 42;

impl<E: PixelEnvs> Trainer<E> {
    /// A fresh run: the agent from `agent`, the discriminator when one is set up, and every env
    /// reset.
    pub fn new(
        gpu: &Gpu,
        settings: LoopSettings,
        agent: AgentConfig,
        discriminator: Option<DiscriminatorSetup>,
        replay: ReplayBuffer,
        envs: E,
    ) -> RlResult<Self> {
        let frame = envs.frame();
        let agent = Agent::new(gpu, agent)?;
        let discriminator = match discriminator {
            Some(DiscriminatorSetup { ensemble, positives, held_out, settings }) => {
                let config = EnsembleConfig { in_dim: agent.encoder.repr_dim, ..ensemble };
                Some(Discriminator {
                    ensemble: Ensemble::new(gpu, config, 2 * settings.batch)?,
                    positives,
                    held_out,
                    settings,
                })
            }
            None => None,
        };
        let frame_len = frame.iter().product();
        let stacks =
            FrameStacks::new(&vec![0; frame_len * envs.num_envs()], envs.num_envs(), frame_len, settings.frame_stack);
        let mut trainer = Self {
            settings,
            agent,
            discriminator,
            prompt_reward: None,
            replay,
            counters: Counters { next_reset_seed: settings.seed.wrapping_mul(1_000_003), ..Default::default() },
            streams: Streams::new(settings.seed),
            metrics: TrainMetrics::default(),
            last_update: None,
            last_checkpoint: None,
            envs,
            stacks,
            frame,
            gpu: gpu.clone(),
        };
        trainer.reset_envs()?;
        Ok(trainer)
    }

    /// The run rewarded by the CLIP score of `reward` instead of the env's reward.
    pub fn with_prompt_reward(mut self, reward: PromptReward) -> Self {
        self.prompt_reward = Some(reward);
        self
    }

    /// The reward this run computes from observations (the ensemble's or CLIP's); None under
    /// the true reward.
    pub fn observation_reward(&self) -> Option<Box<dyn ObservationReward + '_>> {
        if let Some(d) = &self.discriminator {
            let view = self.reward_view(d);
            return Some(Box::new(EnsembleReward { encoder: &self.agent.encoder, ensemble: &d.ensemble, view }));
        }
        self.prompt_reward.as_ref().map(|p| Box::new(&p.clip) as Box<dyn ObservationReward + '_>)
    }

    /// What a failure end is: as configured under a learned reward, the env's under the true one.
    fn failure_ends(&self) -> Option<FailureEnds> {
        let learned = self.discriminator.as_ref().map(|d| d.settings.failure_ends);
        learned.or(self.prompt_reward.as_ref().map(|p| p.failure_ends))
    }

    /// Resets every env from fresh seeds and starts their episodes in the buffer (a new run, or
    /// one resumed from a checkpoint that kept no running episodes).
    pub fn reset_envs(&mut self) -> RlResult<()> {
        let n = self.envs.num_envs();
        let seeds: Vec<u64> = (0..n as u64).map(|i| self.counters.next_reset_seed.wrapping_add(i)).collect();
        self.counters.next_reset_seed = self.counters.next_reset_seed.wrapping_add(n as u64);
        let obs = self.envs.reset(&seeds)?;
        let frame_len = self.frame_len();
        self.stacks = FrameStacks::new(&obs, n, frame_len, self.settings.frame_stack);
        for i in 0..n {
            self.replay.begin(i, &obs[i * frame_len..(i + 1) * frame_len])?;
        }
        Ok(())
    }

    pub(super) fn frame_len(&self) -> usize {
        self.frame.iter().product()
    }

    /// [C, H, W] of a stacked observation.
    pub fn obs_dims(&self) -> [usize; 3] {
        [self.frame[0] * self.settings.frame_stack, self.frame[1], self.frame[2]]
    }

    /// The envs (for tests and evaluation set-up).
    pub fn envs(&self) -> &E {
        &self.envs
    }

    /// Whether the seed phase is over.
    pub fn learning(&self) -> bool {
        self.counters.frames >= self.settings.seed_frames
    }

    /// One agent step in every env, then the classifier rounds and updates that fall due.
    pub fn step(&mut self) -> RlResult<()> {
        let (n, a) = (self.envs.num_envs(), self.envs.action_dim());
        let [c, h, w] = self.obs_dims();
        let obs = self.stacks.all();
        let actions: Vec<f32> = if self.learning() {
            let pixels = unpack_u8(&self.gpu, &obs, [n, c, h, w])?;
            self.agent.act(&pixels, self.counters.steps, false, &mut self.streams.act)?
        } else {
            (0..n * a).map(|_| self.streams.act.uniform() * 2.0 - 1.0).collect()
        };
        let step = self.envs.step(&actions)?;
        let frame_len = self.frame_len();
        let mut next_stacks = Vec::with_capacity(n);
        for i in 0..n {
            let ended = step.terminated[i] || step.truncated[i];
            let frame = match (&step.final_obs[i], ended) {
                (Some(last), true) => last.as_slice(),
                _ => &step.obs[i * frame_len..(i + 1) * frame_len],
            };
            self.stacks.push(i, frame, false);
            next_stacks.push(self.stacks.all()[i * c * h * w..(i + 1) * c * h * w].to_vec());
        }
        let rewards = self.collected_rewards(&step.reward, &next_stacks.concat())?;
        for i in 0..n {
            let failure_ends = self.failure_ends();
            let end = episode_end(step.terminated[i], step.truncated[i], step.success[i], failure_ends);
            let next_frame = &next_stacks[i][(self.settings.frame_stack - 1) * frame_len..];
            self.replay.push(i, &actions[i * a..(i + 1) * a], rewards[i], next_frame, end)?;
            if end.is_some() {
                self.counters.episodes += 1;
                let first = &step.obs[i * frame_len..(i + 1) * frame_len];
                self.replay.begin(i, first)?;
                self.stacks.push(i, first, true);
            }
        }
        let before = self.counters.steps;
        self.counters.steps += n as u64;
        self.counters.frames += (n * self.settings.action_repeat) as u64;
        if self.learning() && !self.replay.is_empty() {
            self.classifier_rounds_due(before)?;
            // The updates that fell due in this step; those of steps taken while nothing could be
            // sampled are not owed (no burst once the first episode ends).
            let every = self.settings.update_every_steps.max(1);
            let started = self.settings.seed_frames / self.settings.action_repeat.max(1) as u64;
            let owed = |steps: u64| (steps / every).saturating_sub(started / every);
            for _ in 0..owed(self.counters.steps) - owed(before) {
                self.last_update = Some(self.update()?);
            }
        }
        Ok(())
    }

    /// The rewards stored with the new transitions: the true ones, or the learned reward of the
    /// next observations when it is computed at collection (always for CLIP's).
    fn collected_rewards(&self, true_reward: &[f32], next_obs: &[u8]) -> RlResult<Vec<f32>> {
        let sampled = self.discriminator.as_ref().is_some_and(|d| d.settings.labels == RewardLabels::Sample);
        match self.observation_reward() {
            Some(reward) if !sampled => {
                let [c, h, w] = self.obs_dims();
                reward.rewards(next_obs, [true_reward.len(), c, h, w])
            }
            _ => Ok(true_reward.to_vec()),
        }
    }

    fn classifier_rounds_due(&mut self, steps_before: u64) -> RlResult<()> {
        let Some(every) = self.discriminator.as_ref().map(|d| d.settings.every_steps.max(1)) else { return Ok(()) };
        let first = self.counters.classifier_rounds == 0;
        if first || self.counters.steps / every > steps_before / every {
            self.classifier_round()?;
        }
        Ok(())
    }

    /// How this run turns observations into learned rewards.
    pub fn reward_view(&self, d: &Discriminator) -> RewardView {
        RewardView { output: d.settings.output, input: d.settings.input, frame_stack: self.settings.frame_stack }
    }

    /// Buffer stacks as the classifiers see them.
    fn classifier_view(&self, input: ClassifierInput, stacks: &[u8]) -> Vec<u8> {
        input.view(stacks, self.frame_len() * self.settings.frame_stack, self.settings.frame_stack).into_owned()
    }

    /// Stacked positives: goal frames repeated over the stack.
    fn goal_stacks(&self, frames: &[u8], picks: &[usize]) -> Vec<u8> {
        let frame_len = self.frame_len();
        picks
            .iter()
            .flat_map(|&p| frames[p * frame_len..(p + 1) * frame_len].repeat(self.settings.frame_stack))
            .collect()
    }

    /// One classifier round: `steps` mixup steps on random-shifted positives and recent negatives.
    pub fn classifier_round(&mut self) -> RlResult<()> {
        let Some(mut d) = self.discriminator.take() else { return Ok(()) };
        let result = self.classifier_steps(&mut d);
        self.discriminator = Some(d);
        result?;
        self.counters.classifier_rounds += 1;
        Ok(())
    }

    /// The mixup steps of one classifier round on `d`, held apart from the trainer meanwhile.
    fn classifier_steps(&mut self, d: &mut Discriminator) -> RlResult<()> {
        let settings = d.settings;
        let frame_len = self.frame_len();
        let goals = d.positives.len() / frame_len;
        let [c, h, w] = self.obs_dims();
        let rows = settings.batch;
        for step in 0..settings.steps as u64 {
            let picks: Vec<usize> = (0..rows).map(|_| self.streams.classifier.below(goals)).collect();
            let positives = self.goal_stacks(&d.positives, &picks);
            let recent = self.replay.sample_recent(rows, settings.negative_fraction, &mut self.streams.classifier)?;
            let negatives = self.classifier_view(settings.input, &recent);
            let key = |k: u64| RandomKey {
                seed: self.settings.seed,
                stream: CLASSIFIER_SHIFT_STREAMS
                    + 2 * (self.counters.classifier_rounds * settings.steps as u64 + step)
                    + k,
            };
            let pad = self.agent.config.shift_pad;
            let features = |bytes: &[u8], k: u64| -> Result<Tensor> {
                let pixels = unpack_u8(&self.gpu, bytes, [rows, c, h, w])?;
                let shifted = shift(&pixels, &random_shift_offsets(&self.gpu, rows, pad, key(k))?, pad)?;
                let f = self.agent.encoder.forward(&shifted)?;
                Ok(if settings.trains_encoder { f } else { f.detach() })
            };
            let (pos, neg) = (features(&positives, 0)?, features(&negatives, 1)?);
            let mixup = Mixup::draw(d.ensemble.config.heads, 2 * rows, &mut self.streams.classifier);
            let (loss, grads) = d.ensemble.train_step(&ClassifierBatch { positives: &pos, negatives: &neg }, &mixup)?;
            if settings.trains_encoder {
                self.agent.encoder_optimizer.step(&self.agent.stores.encoder, &grads)?;
            }
            self.metrics.classifier_loss = self.check_finite("classifier loss", loss.to_scalar()?)?;
        }
        Ok(())
    }

    /// The ensemble's accuracy on the held-out goal images (called positive) and on as many
    /// recent observations (called negative); None without a discriminator or before any episode.
    pub fn classifier_accuracy(&self) -> RlResult<Option<(f32, f32)>> {
        let Some(d) = self.discriminator.as_ref() else { return Ok(None) };
        if self.replay.is_empty() {
            return Ok(None);
        }
        let count = (d.held_out.len() / self.frame_len()).min(256);
        let positives = self.goal_stacks(&d.held_out, &(0..count).collect::<Vec<_>>());
        // Its own stream, keyed by the step: logging draws nothing from the training streams.
        let mut draws = PhiloxStream::new(self.settings.seed, ACCURACY_STREAMS + self.counters.steps);
        let recent = self.replay.sample_recent(count, d.settings.negative_fraction, &mut draws)?;
        let negatives = self.classifier_view(d.settings.input, &recent);
        let [c, h, w] = self.obs_dims();
        let features = |bytes: &[u8]| -> Result<Tensor> {
            no_grad(|| self.agent.encoder.forward(&unpack_u8(&self.gpu, bytes, [count, c, h, w])?))
        };
        Ok(Some((
            d.ensemble.accuracy(&features(&positives)?, true)?,
            d.ensemble.accuracy(&features(&negatives)?, false)?,
        )))
    }

    /// One agent update on a sampled batch.
    pub fn update(&mut self) -> RlResult<UpdateMetrics> {
        let labels_now = self.discriminator.as_ref().filter(|d| d.settings.labels == RewardLabels::Sample);
        let batch = self.replay.sample(self.settings.batch_size, labels_now.is_some(), &mut self.streams.sample)?;
        let [c, h, w] = self.obs_dims();
        let reward = match (labels_now, &batch.step_obs) {
            (Some(d), Some(step_obs)) => {
                let count = step_obs.len() / (c * h * w);
                let step_rewards =
                    learned_reward(&self.agent.encoder, &d.ensemble, step_obs, [count, c, h, w], self.reward_view(d))?;
                Some(n_step_return(&step_rewards, &batch.step_weights, batch.size)?)
            }
            _ => None,
        };
        let gpu_batch = GpuBatch::upload(&self.gpu, &batch, [c, h, w], reward)?;
        let noise = UpdateNoise::draw(
            &self.gpu,
            batch.size,
            self.envs.action_dim(),
            self.agent.config.shift_pad,
            self.settings.seed,
            self.counters.updates,
        )?;
        let metrics = self.agent.update(&gpu_batch, &noise, self.counters.steps)?;
        self.counters.updates += 1;
        self.metrics.batch_reward = no_grad(|| gpu_batch.reward.mean(0, false)?.mean(0, false))?.to_scalar()?;
        Ok(metrics)
    }

    /// Reads an update's metrics into [`Trainer::metrics`], failing on a non-finite loss.
    pub fn record(&mut self, metrics: &UpdateMetrics) -> RlResult<()> {
        self.metrics.critic_loss = self.check_finite("critic loss", metrics.critic_loss.to_scalar()?)?;
        self.metrics.actor_loss = self.check_finite("actor loss", metrics.actor_loss.to_scalar()?)?;
        self.metrics.critic_q1 = metrics.critic_q1.to_scalar()?;
        self.metrics.critic_target_q = metrics.critic_target_q.to_scalar()?;
        Ok(())
    }

    /// A loss that is NaN or infinite stops the run, naming the agent step and the last checkpoint.
    fn check_finite(&self, what: &'static str, value: f32) -> RlResult<f32> {
        if value.is_finite() {
            return Ok(value);
        }
        let checkpoint = match &self.last_checkpoint {
            Some(dir) => dir.display().to_string(),
            None => "no checkpoint (none was written yet)".into(),
        };
        Err(RlError::NonFinite { what, value, step: self.counters.steps, checkpoint })
    }

    /// The replay configuration a run of these settings needs (DrQ-v2's n-step return, discount
    /// and episode sampling).
    pub fn replay_config(
        settings: &LoopSettings,
        frame: [usize; 3],
        action_dim: usize,
        capacity: usize,
    ) -> ReplayConfig {
        ReplayConfig {
            capacity,
            frame,
            frame_stack: settings.frame_stack,
            action_dim,
            n_step: ReplayConfig::DRQ_V2_N_STEP,
            discount: ReplayConfig::DRQ_V2_DISCOUNT,
            sampling: ReplaySampling::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failures_truncate_under_learned_rewards_unless_asked_to_terminate() {
        let (learned, terminal) = (Some(FailureEnds::Truncation), Some(FailureEnds::Terminal));
        for failure_ends in [None, learned, terminal] {
            // Success ends, time limits and running steps are the env's, whatever the reward.
            assert_eq!(episode_end(true, false, true, failure_ends), Some(EpisodeEnd::Terminated));
            assert_eq!(episode_end(false, true, false, failure_ends), Some(EpisodeEnd::Truncated));
            assert_eq!(episode_end(false, false, false, failure_ends), None);
        }
        assert_eq!(episode_end(true, false, false, learned), Some(EpisodeEnd::Truncated));
        assert_eq!(episode_end(true, false, false, terminal), Some(EpisodeEnd::Terminated));
        assert_eq!(episode_end(true, false, false, None), Some(EpisodeEnd::Terminated), "the true reward's semantics");
    }
}
