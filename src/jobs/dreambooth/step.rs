//! One DreamBooth training step, as diffusers' DreamBooth recipe takes it: instance and class
//! examples in one batch, noisy latents by the forward process √ᾱ_t·x0 + √(1−ᾱ_t)·ε, loss =
//! MSE on the instance half + prior weight × MSE on the class half (ε targets, or v targets for
//! v-prediction models), gradients clipped to a global norm, one AdamW update. With the text
//! encoder trained, the prompts are encoded with gradient inside the step.

use crate::autograd::no_grad;
use crate::diffusion::config::PredictionType;
use crate::diffusion::control::AttentionHook;
use crate::diffusion::ddim::DdimScheduler;
use crate::diffusion::{DiffusionError, Result};
use crate::jobs::dreambooth::trainable::TrainableModels;
use std::collections::HashMap;
use std::path::Path;

use crate::nn::{
    clip_grad_norm, load_checkpoint, save_checkpoint, scale_grads, Adam, AdamConfig, FileDType, LossScaler, Optimizer,
};
use crate::ops::layout::{full, narrow};
use crate::{DType, Tensor};

/// The inputs of one step, all given so a step can be replayed exactly (the training job draws
/// them from its seed).
#[derive(Debug, Clone)]
pub struct StepBatch {
    /// Clean latents x0 (VAE sample × scaling factor) [N, C, h, w]: the instance examples first,
    /// then as many class examples when prior preservation is on.
    pub latents: Tensor,
    /// The noise ε added, same shape.
    pub noise: Tensor,
    /// One training timestep in [0, num_train_timesteps) per example.
    pub timesteps: Vec<usize>,
    /// Each example's prompt.
    pub prompts: PromptInput,
}

/// The prompts of a batch, as the models being trained read them.
#[derive(Debug, Clone)]
pub enum PromptInput {
    /// Text embeddings [N, 77, D] of a frozen text encoder, computed once for the whole run.
    Embeddings(Tensor),
    /// Token ids (u32) [N, 77], encoded at every step by the text encoder being trained.
    TokenIds(Tensor),
}

/// The hyper-parameters of the recipe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainerConfig {
    /// Constant learning rate (default 5e-6).
    pub lr: f32,
    /// AdamW's decoupled weight decay (default 1e-2).
    pub weight_decay: f32,
    /// Global gradient norm clip (default 1.0).
    pub max_grad_norm: f32,
    /// Weight of the class half of the loss; None trains without prior preservation (the
    /// whole batch is instance examples).
    pub prior_weight: Option<f32>,
}

impl Default for TrainerConfig {
    fn default() -> Self {
        Self { lr: 5e-6, weight_decay: 1e-2, max_grad_norm: 1.0, prior_weight: Some(1.0) }
    }
}

/// What one step measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// The total loss (instance + weighted prior).
    pub loss: f32,
    /// The instance half's MSE.
    pub instance_loss: f32,
    /// The class half's MSE (0 without prior preservation).
    pub prior_loss: f32,
    /// The global gradient norm before clipping (not finite when a scaled f16 backward
    /// overflowed).
    pub grad_norm: f32,
    /// The loss scale of a mixed-precision step (None at f32).
    pub loss_scale: Option<f32>,
    /// Whether the update was skipped because the gradients overflowed (the scale is halved).
    pub skipped: bool,
    /// Device bytes the forward pass kept for the backward: the growth of live memory from before
    /// the text encoder and U-Net ran to the loss (other work on the same device counts too).
    pub activation_bytes: u64,
}

/// The noisy latents and the training target of x0 `latents` and noise `noise` (flat, [N, …]
/// with `timesteps.len()` = N equal parts) under `scheduler`'s ᾱ, in float32 as diffusers'
/// `add_noise` and `get_velocity` compute them.
pub fn forward_process(
    scheduler: &DdimScheduler,
    latents: &[f32],
    noise: &[f32],
    timesteps: &[usize],
) -> Result<(Vec<f32>, Vec<f32>)> {
    let alphas = scheduler.alphas_cumprod();
    let velocity = match scheduler.config().prediction_type {
        PredictionType::Epsilon => false,
        PredictionType::VPrediction => true,
        PredictionType::Sample => {
            return Err(DiffusionError::Request {
                what: "scheduler prediction_type",
                message: "DreamBooth trains epsilon or v_prediction models; this folder's scheduler says \"sample\""
                    .into(),
            })
        }
    };
    if timesteps.is_empty() || latents.len() != noise.len() || !latents.len().is_multiple_of(timesteps.len()) {
        return Err(DiffusionError::Request {
            what: "training batch",
            message: format!(
                "{} latents, {} noise values and {} timesteps; give equal-sized latents and noise with one timestep per example",
                latents.len(),
                noise.len(),
                timesteps.len()
            ),
        });
    }
    let per = latents.len() / timesteps.len();
    let (mut noisy, mut target) = (Vec::with_capacity(latents.len()), Vec::with_capacity(latents.len()));
    for (i, &t) in timesteps.iter().enumerate() {
        let alpha = *alphas.get(t).ok_or_else(|| DiffusionError::Request {
            what: "training timestep",
            message: format!("{t} is past the schedule's {} steps", alphas.len()),
        })?;
        let (signal, sigma) = (alpha.sqrt(), (1.0 - alpha).sqrt());
        for (&x, &e) in latents[i * per..(i + 1) * per].iter().zip(&noise[i * per..(i + 1) * per]) {
            noisy.push(signal * x + sigma * e);
            target.push(if velocity { signal * e - sigma * x } else { e });
        }
    }
    Ok((noisy, target))
}

/// Mean of the squared difference of two equal-shaped tensors, as a one-element tensor.
fn mse(prediction: &Tensor, target: &Tensor) -> crate::Result<Tensor> {
    prediction.sub(target)?.square()?.sum_all()?.scale(1.0 / prediction.numel() as f32)
}

/// The text context [N, 77, D] of `prompts` for `models`: the given embeddings when the text
/// encoder is frozen, the trained encoder's output (tracking gradients) when it is not.
fn context(models: &TrainableModels, prompts: &PromptInput) -> Result<Tensor> {
    match (prompts, models.text_encoder()) {
        (PromptInput::Embeddings(embeddings), None) => Ok(embeddings.clone()),
        (PromptInput::TokenIds(ids), Some(encoder)) => Ok(encoder.forward(ids)?),
        (PromptInput::Embeddings(_), Some(_)) => Err(DiffusionError::Request {
            what: "training batch",
            message: "text embeddings for a run that trains the text encoder; give the prompts' token ids".into(),
        }),
        (PromptInput::TokenIds(_), None) => Err(DiffusionError::Request {
            what: "training batch",
            message: "token ids for a run whose text encoder is frozen; give the prompts' text embeddings".into(),
        }),
    }
}

/// The models being trained with their AdamW state (one optimiser over every parameter): steps
/// them in place. Models that compute in f16 train with dynamic loss scaling.
pub struct DreamBoothTrainer {
    models: TrainableModels,
    optimizer: Adam,
    config: TrainerConfig,
    scaler: Option<LossScaler>,
    steps: usize,
}

/// The checkpoint note counting the steps taken, skipped ones included.
const STEPS_NOTE: &str = "dreambooth.steps";

impl DreamBoothTrainer {
    /// A fresh trainer (AdamW β 0.9/0.999, ε 1e-8, constant rate), with a [`LossScaler`] when
    /// the models compute in f16.
    pub fn new(models: TrainableModels, config: TrainerConfig) -> Self {
        let optimizer = Adam::new(AdamConfig::adamw(config.lr, config.weight_decay));
        let scaler = (models.compute_dtype() == DType::F16).then(LossScaler::default);
        Self { models, optimizer, config, scaler, steps: 0 }
    }

    /// The models being trained.
    pub fn models(&self) -> &TrainableModels {
        &self.models
    }

    /// Saves the weights of every trained model, the optimiser state (float32, exact), the
    /// steps taken and the loss scale to `path`.
    pub fn save_checkpoint(&self, path: &Path) -> crate::Result<()> {
        let mut notes: HashMap<String, String> = self.scaler.iter().flat_map(LossScaler::notes).collect();
        notes.insert(STEPS_NOTE.into(), self.steps.to_string());
        save_checkpoint(path, self.models.params(), Some(&self.optimizer), FileDType::F32, &notes)
    }

    /// Restores what [`Self::save_checkpoint`] saved; returns the steps taken before it was
    /// saved (skipped ones included).
    pub fn load_checkpoint(&mut self, path: &Path) -> crate::Result<usize> {
        let notes = load_checkpoint(path, self.models.params(), Some(&mut self.optimizer))?;
        if self.scaler.is_some() {
            self.scaler = Some(LossScaler::from_notes(&notes).unwrap_or_default());
        }
        self.steps = notes.get(STEPS_NOTE).and_then(|s| s.parse().ok()).unwrap_or(self.optimizer.steps() as usize);
        Ok(self.steps)
    }

    /// One step on `batch`: forward process, text encoding when the encoder trains, loss,
    /// backward, clipping over every parameter, AdamW update. In mixed precision the backward
    /// runs on the loss times the scale, the gradients are unscaled before clipping, and a step
    /// whose gradients overflowed is skipped.
    pub fn step(&mut self, scheduler: &DdimScheduler, batch: &StepBatch) -> Result<StepReport> {
        let (noisy, target) =
            forward_process(scheduler, &batch.latents.to_vec_f32()?, &batch.noise.to_vec_f32()?, &batch.timesteps)?;
        let gpu = batch.latents.gpu();
        let shape = batch.latents.shape().clone();
        let noisy = Tensor::from_f32(gpu, &noisy, shape.clone())?;
        let target = Tensor::from_f32(gpu, &target, shape)?;
        let times: Vec<f32> = batch.timesteps.iter().map(|&t| t as f32).collect();
        let before = gpu.memory().live_bytes;
        let context = context(&self.models, &batch.prompts)?;
        let prediction = self.models.unet().forward(&noisy, &times, &context, &mut AttentionHook::none())?;
        let (loss, instance, prior) = match self.config.prior_weight {
            Some(weight) => {
                let n = batch.timesteps.len();
                if !n.is_multiple_of(2) {
                    return Err(DiffusionError::Request {
                        what: "training batch",
                        message: format!(
                            "{n} examples with prior preservation; give instance and class examples in equal numbers"
                        ),
                    });
                }
                let half = |x: &Tensor, i: usize| narrow(x, 0, i * n / 2, n / 2);
                let instance = mse(&half(&prediction, 0)?, &half(&target, 0)?)?;
                let prior = mse(&half(&prediction, 1)?, &half(&target, 1)?)?;
                (instance.add(&prior.scale(weight)?)?, instance, Some(prior))
            }
            None => {
                let loss = mse(&prediction, &target)?;
                (loss.clone(), loss, None)
            }
        };
        let activation_bytes = gpu.memory().live_bytes.saturating_sub(before);
        let params = self.models.params();
        let loss_scale = self.scaler.map(|s| s.scale());
        let mut grads = match loss_scale {
            Some(scale) => {
                let mut grads = loss.scale(scale)?.backward()?;
                scale_grads(&mut grads, params, &full(gpu, [1], 1.0 / scale, DType::F32)?)?;
                grads
            }
            None => loss.backward()?,
        };
        let scalar = |t: &Tensor| -> Result<f32> { Ok(no_grad(|| t.to_vec_f32())?[0]) };
        let grad_norm = scalar(&clip_grad_norm(&mut grads, params, self.config.max_grad_norm)?)?;
        let apply = self.scaler.as_mut().is_none_or(|s| s.update(grad_norm.is_finite()));
        if apply {
            self.optimizer.step(params, &grads)?;
        }
        self.steps += 1;
        Ok(StepReport {
            loss: scalar(&loss)?,
            instance_loss: scalar(&instance)?,
            prior_loss: prior.as_ref().map(scalar).transpose()?.unwrap_or(0.0),
            grad_norm,
            loss_scale,
            skipped: !apply,
            activation_bytes,
        })
    }
}
