//! The DrQ-v2 agent (drqv2.py's DrQV2Agent): acting with scheduled exploration noise, the critic
//! update (which alone trains the encoder), the actor update on detached features, and the soft
//! update of the target critic. Every random draw of an update is an input ([`UpdateNoise`]), so an
//! update can be replayed exactly by another implementation.

use serde::{Deserialize, Serialize};

use super::batch::GpuBatch;
use super::networks::{Actor, Critic, Encoder, NetworkConfig};
use super::schedule::StdSchedule;
use crate::autograd::no_grad;
use crate::nn::{init, Adam, AdamConfig, Optimizer, ParamStore, Weights};
use crate::ops::augment::{pad_replicate, random_shift_offsets, translate_bilinear};
use crate::ops::elementwise::{binary, unary, BinaryOp, UnaryOp};
use crate::ops::random::{random, Distribution, RandomKey};
use crate::philox::PhiloxStream;
use crate::{Gpu, Result, Tensor};

/// Everything the agent is made of besides its network sizes (DrQ-v2's values in the `DRQ_V2_*`
/// constants, which [`AgentConfig::drq_v2`] uses).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AgentConfig {
    /// Network sizes.
    pub networks: NetworkConfig,
    /// Adam's learning rate for encoder, actor and critic ([`Self::DRQ_V2_LR`]).
    pub lr: f32,
    /// Target critic's soft-update rate ([`Self::DRQ_V2_CRITIC_TAU`]).
    pub critic_tau: f32,
    /// Exploration standard deviation by agent steps ([`StdSchedule::default`]).
    pub stddev: StdSchedule,
    /// Bound of the exploration noise in the updates ([`Self::DRQ_V2_STDDEV_CLIP`]).
    pub stddev_clip: f32,
    /// Replicate padding of the random shift, pixels ([`Self::DRQ_V2_SHIFT_PAD`]).
    pub shift_pad: usize,
    /// Seed of the parameter init.
    pub seed: u64,
}

impl AgentConfig {
    /// DrQ-v2's learning rate.
    pub const DRQ_V2_LR: f32 = 1e-4;
    /// DrQ-v2's target-critic soft-update rate.
    pub const DRQ_V2_CRITIC_TAU: f32 = 0.01;
    /// DrQ-v2's bound of the exploration noise in the updates.
    pub const DRQ_V2_STDDEV_CLIP: f32 = 0.3;
    /// DrQ-v2's random-shift padding, pixels.
    pub const DRQ_V2_SHIFT_PAD: usize = 4;

    /// DrQ-v2's settings for `networks`.
    pub fn drq_v2(networks: NetworkConfig, seed: u64) -> Self {
        Self {
            networks,
            lr: Self::DRQ_V2_LR,
            critic_tau: Self::DRQ_V2_CRITIC_TAU,
            stddev: StdSchedule::default(),
            stddev_clip: Self::DRQ_V2_STDDEV_CLIP,
            shift_pad: Self::DRQ_V2_SHIFT_PAD,
            seed,
        }
    }
}

/// The trainable parameters, one store per network (each with its own optimiser).
pub struct AgentStores {
    /// "encoder.*".
    pub encoder: ParamStore,
    /// "actor.*".
    pub actor: ParamStore,
    /// "critic.*".
    pub critic: ParamStore,
    /// "critic.*" of the target critic (never trained directly).
    pub target: ParamStore,
}

/// The random draws of one update.
pub struct UpdateNoise {
    /// Random-shift offsets of the observations, [B, 2] integers in [0, 2 pad].
    pub obs_shift: Tensor,
    /// Random-shift offsets of the next observations, [B, 2].
    pub next_obs_shift: Tensor,
    /// Standard normal draws of the target's next action, [B, A].
    pub critic_noise: Tensor,
    /// Standard normal draws of the actor update's action, [B, A].
    pub actor_noise: Tensor,
}

/// Streams of update randomness start here, above the host streams (which use small numbers).
const UPDATE_STREAMS: u64 = 1 << 40;

impl UpdateNoise {
    /// The draws of update number `update` under `seed`, for a batch of `batch` and `action_dim`.
    pub fn draw(gpu: &Gpu, batch: usize, action_dim: usize, pad: usize, seed: u64, update: u64) -> Result<Self> {
        let key = |k: u64| RandomKey { seed, stream: UPDATE_STREAMS + 4 * update + k };
        Ok(Self {
            obs_shift: random_shift_offsets(gpu, batch, pad, key(0))?,
            next_obs_shift: random_shift_offsets(gpu, batch, pad, key(1))?,
            critic_noise: random(gpu, [batch, action_dim], Distribution::Normal, key(2))?,
            actor_noise: random(gpu, [batch, action_dim], Distribution::Normal, key(3))?,
        })
    }
}

/// One update's losses and values, as one-element tensors (read them only when logging, so an
/// update does not wait for the GPU).
pub struct UpdateMetrics {
    /// MSE(Q1, target) + MSE(Q2, target).
    pub critic_loss: Tensor,
    /// Mean of Q1 on the batch.
    pub critic_q1: Tensor,
    /// Mean of the TD target.
    pub critic_target_q: Tensor,
    /// -mean(min(Q1, Q2)) at the actor's actions.
    pub actor_loss: Tensor,
}

/// DrQ-v2: encoder, actor, critic, target critic and their optimisers.
pub struct Agent {
    /// Settings.
    pub config: AgentConfig,
    /// The shared encoder.
    pub encoder: Encoder,
    /// The policy.
    pub actor: Actor,
    /// The twin Q functions.
    pub critic: Critic,
    /// The slowly following copy of the critic that gives TD targets.
    pub target: Critic,
    /// The parameters.
    pub stores: AgentStores,
    /// Adam for the encoder (the critic's loss and, optionally, the discriminators' train it).
    pub encoder_optimizer: Adam,
    /// Adam for the actor.
    pub actor_optimizer: Adam,
    /// Adam for the critic.
    pub critic_optimizer: Adam,
}

/// A random shift with given offsets: replicate-pad, then crop back by translation.
pub fn shift(obs: &Tensor, offsets: &Tensor, pad: usize) -> Result<Tensor> {
    let (h, w) = (obs.dims()[2], obs.dims()[3]);
    translate_bilinear(&pad_replicate(obs, pad)?, offsets, (h, w))
}

/// DrQ-v2's clipped truncated-normal sample: mean + clamp(std * noise, -clip, clip), clamped to
/// (-1, 1) with the gradient passed straight through the clamp (drqv2's `_clamp`).
pub fn sample_action(mean: &Tensor, noise: &Tensor, std: f32, clip: f32) -> Result<Tensor> {
    let eps = unary(&noise.scale(std)?, UnaryOp::Clamp { min: -clip, max: clip })?;
    let x = mean.add(&eps)?;
    let bound = 1.0 - 1e-6;
    let clamped = unary(&x, UnaryOp::Clamp { min: -bound, max: bound })?;
    x.add(&clamped.sub(&x)?.detach())
}

fn mse(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    a.sub(b)?.square()?.mean(0, false)?.mean(0, false)
}

impl Agent {
    /// A fresh agent: DrQ-v2's orthogonal init under `config.seed`; the target critic starts as a
    /// copy of the critic (same keys, same seed, so the same values).
    pub fn new(gpu: &Gpu, config: AgentConfig) -> Result<Self> {
        let store = || ParamStore::new(gpu, config.seed, init::drq_v2);
        let mut stores = AgentStores { encoder: store(), actor: store(), critic: store(), target: store() };
        let net = &config.networks;
        let encoder = Encoder::load(&mut Weights::new(&mut stores.encoder).at("encoder"), net)?;
        let actor = Actor::load(&mut Weights::new(&mut stores.actor).at("actor"), net)?;
        let critic = Critic::load(&mut Weights::new(&mut stores.critic).at("critic"), net)?;
        let target = Critic::load(&mut Weights::new(&mut stores.target).at("critic"), net)?;
        let adam = || Adam::new(AdamConfig::adam(config.lr));
        Ok(Self {
            config,
            encoder,
            actor,
            critic,
            target,
            stores,
            encoder_optimizer: adam(),
            actor_optimizer: adam(),
            critic_optimizer: adam(),
        })
    }

    /// Actions for observations [N, C, H, W] (0..=255): the actor's mean in evaluation, plus
    /// Gaussian noise of the std scheduled at agent step `step` (clamped to [-1, 1]) otherwise,
    /// drawn from `noise`.
    pub fn act(&self, obs: &Tensor, step: u64, eval: bool, noise: &mut PhiloxStream) -> Result<Vec<f32>> {
        let mean = no_grad(|| self.actor.forward(&self.encoder.forward(obs)?))?.to_vec_f32()?;
        if eval {
            return Ok(mean);
        }
        let std = self.config.stddev.at(step);
        Ok(mean.iter().map(|m| (m + std * noise.normal()).clamp(-1.0, 1.0)).collect())
    }

    /// One DrQ-v2 update at agent step `step`: the critic (and encoder) on the TD error, then the
    /// actor on detached features, then the target critic.
    pub fn update(&mut self, batch: &GpuBatch, noise: &UpdateNoise, step: u64) -> Result<UpdateMetrics> {
        let pad = self.config.shift_pad;
        let std = self.config.stddev.at(step);
        let clip = self.config.stddev_clip;
        let obs = shift(&batch.obs, &noise.obs_shift, pad)?;
        let features = self.encoder.forward(&obs)?;

        let target_q = no_grad(|| -> Result<Tensor> {
            let next = self.encoder.forward(&shift(&batch.next_obs, &noise.next_obs_shift, pad)?)?;
            let next_action = sample_action(&self.actor.forward(&next)?, &noise.critic_noise, std, clip)?;
            let (t1, t2) = self.target.forward(&next, &next_action)?;
            batch.reward.add(&batch.discount.mul(&binary(&t1, &t2, BinaryOp::Minimum)?)?)
        })?;
        let (q1, q2) = self.critic.forward(&features, &batch.action)?;
        let critic_loss = mse(&q1, &target_q)?.add(&mse(&q2, &target_q)?)?;
        let grads = critic_loss.backward()?;
        self.critic_optimizer.step(&self.stores.critic, &grads)?;
        self.encoder_optimizer.step(&self.stores.encoder, &grads)?;

        let features = features.detach();
        let action = sample_action(&self.actor.forward(&features)?, &noise.actor_noise, std, clip)?;
        let (a1, a2) = self.critic.detached().forward(&features, &action)?;
        let actor_loss = binary(&a1, &a2, BinaryOp::Minimum)?.mean(0, false)?.mean(0, false)?.neg()?;
        let grads = actor_loss.backward()?;
        self.actor_optimizer.step(&self.stores.actor, &grads)?;

        soft_update(&self.stores.target, &self.stores.critic, self.config.critic_tau)?;
        no_grad(|| {
            Ok(UpdateMetrics {
                critic_loss: critic_loss.detach(),
                critic_q1: q1.mean(0, false)?.mean(0, false)?,
                critic_target_q: target_q.mean(0, false)?.mean(0, false)?,
                actor_loss: actor_loss.detach(),
            })
        })
    }
}

/// target <- target + tau (online - target) for every parameter the stores share, on the GPU;
/// the result is copied into the target's buffers, so layers built on them see it.
pub fn soft_update(target: &ParamStore, online: &ParamStore, tau: f32) -> Result<()> {
    no_grad(|| {
        for (name, t) in target.iter() {
            let Some(o) = online.get(name) else { continue };
            let moved = t.add(&o.sub(t)?.scale(tau)?)?;
            let bytes = (t.numel() * t.dtype().size()) as u64;
            t.gpu().record(|encoder| encoder.copy_buffer_to_buffer(moved.buffer(), 0, t.buffer(), 0, bytes));
        }
        Ok(())
    })
}
