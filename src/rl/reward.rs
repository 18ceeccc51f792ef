//! Where rewards come from: the env's true reward, the discriminator ensemble on the agent's
//! encoder with goal images as positives, or the CLIP score; and when learned rewards are
//! computed.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

use super::discriminator::{Ensemble, RewardOutput};
use super::error::RlResult;
use super::networks::Encoder;
use crate::autograd::no_grad;
use crate::ops::layout::unpack_u8;
use crate::{Result, Tensor};

/// The reward the agent learns from (`--reward`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum RewardKind {
    /// The env's dense reward, for reference.
    True,
    /// The ensemble, positives the goal images of `--goals` (LfVoid).
    Goals,
    /// The ensemble, positives the env's real-goal renders of random initial states (the
    /// paper's upper bound).
    RealGoals,
    /// The CLIP score of the newest frame and `--prompt` under `--clip-model` (the paper's
    /// baseline).
    Clip,
}

/// When learned rewards are computed (`--reward-labels`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum RewardLabels {
    /// For each sampled batch, with the current ensemble.
    Sample,
    /// Once, when a transition is collected, as in the paper's pseudo-code (default: on the
    /// point task it learns faster than `sample`, see tests/rl_learning.rs).
    #[default]
    Collect,
}

/// What the classifiers see of an observation (`--classifier-input`), the same for goals,
/// buffer negatives and the rewards given to the critic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ClassifierInput {
    /// The newest frame repeated over the stack, as a goal image is (default): no motion to tell
    /// goals from observations by.
    #[default]
    LastFrame,
    /// The stack as it is (goals still a repeated frame, so a still stack looks like a goal).
    Stack,
}

impl ClassifierInput {
    /// `Stack`: what runs configured before the choice existed used.
    pub fn stack() -> Self {
        ClassifierInput::Stack
    }

    /// Stacks of `depth` frames (each `stack_len` bytes) as the classifiers see them.
    pub fn view(self, stacks: &[u8], stack_len: usize, depth: usize) -> Cow<'_, [u8]> {
        match self {
            ClassifierInput::Stack => Cow::Borrowed(stacks),
            ClassifierInput::LastFrame => {
                let frame_len = stack_len / depth.max(1);
                Cow::Owned(stacks.chunks(stack_len).flat_map(|s| s[stack_len - frame_len..].repeat(depth)).collect())
            }
        }
    }
}

/// How observations become learned rewards: the ensemble's output and input form, and the
/// frames per observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RewardView {
    /// Logit or probability.
    pub output: RewardOutput,
    /// Last frame or stack.
    pub input: ClassifierInput,
    /// Frames per observation.
    pub frame_stack: usize,
}

/// Learned rewards of observations [N, C, H, W] given as u8 bytes: the ensemble on the encoder's
/// (untracked) features of the observations in `view`'s input form, [N, 1].
pub fn learned_reward(
    encoder: &Encoder,
    ensemble: &Ensemble,
    obs: &[u8],
    dims: [usize; 4],
    view: RewardView,
) -> Result<Tensor> {
    let seen = view.input.view(obs, dims[1] * dims[2] * dims[3], view.frame_stack);
    no_grad(|| {
        let pixels = unpack_u8(ensemble.store.gpu(), &seen, dims)?;
        ensemble.reward(&encoder.forward(&pixels)?, view.output)
    })
}

/// A reward computed from observations alone (the discriminator ensemble's or CLIP's), given
/// to the critic and reported by evaluations.
pub trait ObservationReward {
    /// The reward [N] of each stacked observation of `stacks`, u8 bytes of `dims` [N, C, H, W].
    fn rewards(&self, stacks: &[u8], dims: [usize; 4]) -> RlResult<Vec<f32>>;
}

impl<T: ObservationReward + ?Sized> ObservationReward for &T {
    fn rewards(&self, stacks: &[u8], dims: [usize; 4]) -> RlResult<Vec<f32>> {
        (**self).rewards(stacks, dims)
    }
}

/// The ensemble's reward on an encoder's features, as a run configures it.
pub struct EnsembleReward<'a> {
    /// The agent's encoder the ensemble reads.
    pub encoder: &'a Encoder,
    /// The classifiers.
    pub ensemble: &'a Ensemble,
    /// Their output and input forms.
    pub view: RewardView,
}

impl ObservationReward for EnsembleReward<'_> {
    fn rewards(&self, stacks: &[u8], dims: [usize; 4]) -> RlResult<Vec<f32>> {
        Ok(learned_reward(self.encoder, self.ensemble, stacks, dims, self.view)?.to_vec_f32()?)
    }
}

/// The n-step return of learned rewards: rewards [B * n, 1] of the observation after each step,
/// weighted by `step_weights` [B * n] (discount^k within the episode, 0 past its end), [B, 1].
pub fn n_step_return(step_rewards: &Tensor, step_weights: &[f32], batch: usize) -> Result<Tensor> {
    let n = step_weights.len() / batch.max(1);
    let weights = Tensor::from_f32(step_rewards.gpu(), step_weights, [batch, n])?;
    no_grad(|| step_rewards.reshape([batch, n])?.mul(&weights)?.sum(-1, true))
}
