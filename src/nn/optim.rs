//! Optimisers over a [`ParamStore`]: Adam, AdamW and SGD as fused GPU updates, learning-rate
//! schedules, and gradient clipping by global norm.

use std::collections::BTreeMap;

use super::store::ParamStore;
use super::weights::HostTensor;
use crate::autograd::{no_grad, Gradients};
use crate::ops::elementwise::UnaryOp;
use crate::ops::optim::{adam_update, sgd_update, AdamStep, SgdStep};
use crate::{DType, Error, Result, Shape, Tensor};

/// The learning rate as a function of the step (counted from 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LrSchedule {
    /// The same rate every step.
    Constant(f32),
    /// From `start` to `end` linearly over `steps`, then `end`.
    Linear {
        /// Rate at step 0.
        start: f32,
        /// Rate from `steps` on.
        end: f32,
        /// Length of the ramp in steps.
        steps: u64,
    },
    /// Linear warm-up from 0 to `peak` over `warmup` steps, then a cosine down to `floor` at
    /// `total` steps, then `floor`.
    WarmupCosine {
        /// Rate at the end of the warm-up.
        peak: f32,
        /// Rate at and after `total`.
        floor: f32,
        /// Warm-up length in steps.
        warmup: u64,
        /// Step at which the cosine reaches `floor`.
        total: u64,
    },
}

impl LrSchedule {
    /// The rate at `step`.
    pub fn at(&self, step: u64) -> f32 {
        match *self {
            LrSchedule::Constant(lr) => lr,
            LrSchedule::Linear { start, end, steps } => {
                let t = if steps == 0 { 1.0 } else { (step as f64 / steps as f64).min(1.0) };
                (start as f64 + (end as f64 - start as f64) * t) as f32
            }
            LrSchedule::WarmupCosine { peak, floor, warmup, total } => {
                if step < warmup {
                    return (peak as f64 * (step + 1) as f64 / warmup as f64) as f32;
                }
                let span = total.saturating_sub(warmup).max(1) as f64;
                let t = ((step - warmup) as f64 / span).min(1.0);
                (floor as f64 + 0.5 * (peak - floor) as f64 * (1.0 + (std::f64::consts::PI * t).cos())) as f32
            }
        }
    }
}

/// What every optimiser offers: a step over the store's parameters, and its state for
/// checkpoints, keyed by "<state>.<parameter key>".
pub trait Optimizer {
    /// Updates every parameter that has a gradient in `grads`, in place.
    fn step(&mut self, params: &ParamStore, grads: &Gradients) -> Result<()>;
    /// Steps taken so far.
    fn steps(&self) -> u64;
    /// The state tensors by key.
    fn state_tensors(&self) -> BTreeMap<String, Tensor>;
    /// Replaces the state with one read from a checkpoint (keys must match the parameters).
    fn restore(&mut self, params: &ParamStore, steps: u64, state: BTreeMap<String, HostTensor>) -> Result<()>;
}

/// Adam's hyper-parameters (PyTorch's defaults but the rate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConfig {
    /// Learning rate by step.
    pub lr: LrSchedule,
    /// Moment decays (default 0.9, 0.999).
    pub betas: (f32, f32),
    /// Denominator term (default 1e-8).
    pub eps: f32,
    /// Weight decay (default 0).
    pub weight_decay: f32,
    /// AdamW's decoupled decay when true; Adam's L2 term when false.
    pub decoupled: bool,
}

impl AdamConfig {
    /// Adam with `lr` and PyTorch's other defaults.
    pub fn adam(lr: f32) -> Self {
        Self { lr: LrSchedule::Constant(lr), betas: (0.9, 0.999), eps: 1e-8, weight_decay: 0.0, decoupled: false }
    }

    /// AdamW with `lr`, `weight_decay` and PyTorch's other defaults.
    pub fn adamw(lr: f32, weight_decay: f32) -> Self {
        Self { weight_decay, decoupled: true, ..Self::adam(lr) }
    }
}

/// Adam / AdamW with bias correction; moments start at zero on a parameter's first update.
pub struct Adam {
    /// Hyper-parameters.
    pub config: AdamConfig,
    steps: u64,
    moments: BTreeMap<String, (Tensor, Tensor)>,
}

impl Adam {
    /// A fresh optimiser.
    pub fn new(config: AdamConfig) -> Self {
        Self { config, steps: 0, moments: BTreeMap::new() }
    }
}

const EXP_AVG: &str = "exp_avg.";
const EXP_AVG_SQ: &str = "exp_avg_sq.";
const MOMENTUM: &str = "momentum_buffer.";

/// Uploads the state tensors under `prefixes` for each parameter. A parameter with no state had
/// no gradient yet; one with only part of it, or a key for no parameter, is a
/// [`Error::CheckpointKeys`].
fn restore_state(
    params: &ParamStore,
    prefixes: &[&str],
    mut state: BTreeMap<String, HostTensor>,
) -> Result<BTreeMap<String, Vec<Tensor>>> {
    let mut restored = BTreeMap::new();
    let mut missing = Vec::new();
    for (name, param) in params.iter() {
        let found: Vec<Option<HostTensor>> = prefixes.iter().map(|p| state.remove(&format!("{p}{name}"))).collect();
        if found.iter().all(Option::is_none) {
            continue;
        }
        let mut tensors = Vec::new();
        for (prefix, entry) in prefixes.iter().zip(found) {
            match entry {
                Some(HostTensor { shape, data }) if shape == param.dims() => {
                    tensors.push(Tensor::from_f32(params.gpu(), &data, shape)?)
                }
                Some(HostTensor { shape, .. }) => {
                    return Err(Error::WeightShape {
                        name: format!("optimizer.{prefix}{name}"),
                        expected: param.shape().clone(),
                        found: Shape::new(shape),
                    })
                }
                None => missing.push(format!("optimizer.{prefix}{name}")),
            }
        }
        restored.insert(name.to_string(), tensors);
    }
    if !missing.is_empty() || !state.is_empty() {
        return Err(Error::CheckpointKeys {
            path: std::path::PathBuf::new(),
            missing,
            unknown: state.keys().map(|k| format!("optimizer.{k}")).collect(),
        });
    }
    Ok(restored)
}

impl Optimizer for Adam {
    fn step(&mut self, params: &ParamStore, grads: &Gradients) -> Result<()> {
        let lr = self.config.lr.at(self.steps);
        self.steps += 1;
        let step = AdamStep {
            lr,
            beta1: self.config.betas.0,
            beta2: self.config.betas.1,
            eps: self.config.eps,
            weight_decay: self.config.weight_decay,
            decoupled: self.config.decoupled,
            step: self.steps,
        };
        no_grad(|| {
            for (name, param) in params.iter() {
                let Some(grad) = grads.get(param) else { continue };
                if !self.moments.contains_key(name) {
                    let zeros = || Tensor::zeros(param.gpu(), param.shape().clone(), DType::F32);
                    self.moments.insert(name.to_string(), (zeros()?, zeros()?));
                }
                let (m, v) = &self.moments[name];
                adam_update(param, grad, m, v, &step)?;
            }
            Ok(())
        })
    }

    fn steps(&self) -> u64 {
        self.steps
    }

    fn state_tensors(&self) -> BTreeMap<String, Tensor> {
        let mut out = BTreeMap::new();
        for (name, (m, v)) in &self.moments {
            out.insert(format!("{EXP_AVG}{name}"), m.clone());
            out.insert(format!("{EXP_AVG_SQ}{name}"), v.clone());
        }
        out
    }

    fn restore(&mut self, params: &ParamStore, steps: u64, state: BTreeMap<String, HostTensor>) -> Result<()> {
        let restored = restore_state(params, &[EXP_AVG, EXP_AVG_SQ], state)?;
        self.moments = restored.into_iter().map(|(k, mut t)| (k, (t.remove(0), t.remove(0)))).collect();
        self.steps = steps;
        Ok(())
    }
}

/// SGD's hyper-parameters (PyTorch's SGD without Nesterov).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SgdConfig {
    /// Learning rate by step.
    pub lr: LrSchedule,
    /// Momentum factor (0: none).
    pub momentum: f32,
    /// Dampening of the momentum (default 0).
    pub dampening: f32,
    /// L2 term added to the gradient (default 0).
    pub weight_decay: f32,
}

/// Stochastic gradient descent with optional momentum.
pub struct Sgd {
    /// Hyper-parameters.
    pub config: SgdConfig,
    steps: u64,
    buffers: BTreeMap<String, Tensor>,
}

impl Sgd {
    /// A fresh optimiser.
    pub fn new(config: SgdConfig) -> Self {
        Self { config, steps: 0, buffers: BTreeMap::new() }
    }
}

impl Optimizer for Sgd {
    fn step(&mut self, params: &ParamStore, grads: &Gradients) -> Result<()> {
        let lr = self.config.lr.at(self.steps);
        self.steps += 1;
        no_grad(|| {
            for (name, param) in params.iter() {
                let Some(grad) = grads.get(param) else { continue };
                let first = !self.buffers.contains_key(name);
                if first {
                    self.buffers
                        .insert(name.to_string(), Tensor::zeros(param.gpu(), param.shape().clone(), DType::F32)?);
                }
                let step = SgdStep {
                    lr,
                    momentum: self.config.momentum,
                    dampening: self.config.dampening,
                    weight_decay: self.config.weight_decay,
                    first,
                };
                sgd_update(param, grad, &self.buffers[name], &step)?;
            }
            Ok(())
        })
    }

    fn steps(&self) -> u64 {
        self.steps
    }

    fn state_tensors(&self) -> BTreeMap<String, Tensor> {
        self.buffers.iter().map(|(k, v)| (format!("{MOMENTUM}{k}"), v.clone())).collect()
    }

    fn restore(&mut self, params: &ParamStore, steps: u64, state: BTreeMap<String, HostTensor>) -> Result<()> {
        let restored = restore_state(params, &[MOMENTUM], state)?;
        self.buffers = restored.into_iter().map(|(k, mut t)| (k, t.remove(0))).collect();
        self.steps = steps;
        Ok(())
    }
}

/// Scales the gradients of `params` so that their global L2 norm is at most `max_norm`
/// (torch.nn.utils.clip_grad_norm_, factor max_norm / (norm + 1e-6) when it exceeds), all on the
/// GPU. Returns the norm before clipping as a one-element tensor.
pub fn clip_grad_norm(grads: &mut Gradients, params: &ParamStore, max_norm: f32) -> Result<Tensor> {
    no_grad(|| {
        let mut total: Option<Tensor> = None;
        for (_, param) in params.iter() {
            if let Some(grad) = grads.get(param) {
                let squares = grad.square()?.sum_all()?;
                total = Some(match total {
                    Some(t) => t.add(&squares)?,
                    None => squares,
                });
            }
        }
        let Some(total) = total else { return Tensor::zeros(params.gpu(), [1], DType::F32) };
        let norm = total.sqrt()?;
        let factor = crate::ops::elementwise::unary(
            &norm.affine(1.0, 1e-6)?.recip()?.scale(max_norm)?,
            UnaryOp::Clamp { min: 0.0, max: 1.0 },
        )?;
        scale_grads(grads, params, &factor)?;
        Ok(norm)
    })
}

/// Multiplies the gradient of every parameter of `params` by the one-element `factor` (a clip
/// factor, or the inverse of a loss scale).
pub fn scale_grads(grads: &mut Gradients, params: &ParamStore, factor: &Tensor) -> Result<()> {
    no_grad(|| {
        for (_, param) in params.iter() {
            if let Some(grad) = grads.get(param) {
                let scaled = grad.mul(factor)?;
                grads.insert(param, scaled);
            }
        }
        Ok(())
    })
}
