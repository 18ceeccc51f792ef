//! Inversion: a source image back to the starting noise and the per-step unconditional ("null")
//! text embeddings from which guided DDIM sampling regenerates it, the starting point of every
//! edit. DDIM inversion walks the schedule upwards on the conditional embedding alone; null-text
//! inversion (Mokady et al. 2022) then optimises one null embedding per step so that the guided
//! trajectory lands on the inversion's latents. Two faster methods skip the optimisation.

use indicatif::ProgressBar;

use crate::autograd::no_grad;
use crate::diffusion::control::AttentionHook;
use crate::diffusion::ddim_step::ddim_step;
use crate::diffusion::image::{to_tensor, RgbImage};
use crate::diffusion::pipeline::StableDiffusion;
use crate::diffusion::{DiffusionError, Result};
use crate::nn::{Adam, AdamConfig, Optimizer};
use crate::nn::{Init, ParamStore, WeightSource};
use crate::ops::layout::{concat, narrow};
use crate::{Gpu, Tensor};

/// How the null embeddings of an inversion are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum InversionMethod {
    /// Null-text inversion: Adam on one null embedding per step (the paper's method; default).
    NullText,
    /// Negative-prompt inversion (Miyake et al. 2023): the prompt's own embedding serves as the
    /// null embedding at every step; no optimisation.
    NegativePrompt,
    /// Direct inversion (Ju et al. 2023, "PnP Inversion"): the empty prompt's embedding, and the
    /// source branch of an edit is put back on the inversion trajectory after every step, so the
    /// DDIM latents are kept.
    Direct,
}

impl InversionMethod {
    /// Every method, in the order the command line lists them.
    pub const ALL: [InversionMethod; 3] = [Self::NullText, Self::NegativePrompt, Self::Direct];

    /// The name on the command line and in inversion files.
    pub fn name(self) -> &'static str {
        match self {
            Self::NullText => "null-text",
            Self::NegativePrompt => "negative-prompt",
            Self::Direct => "direct",
        }
    }

    /// The method called `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Whether edits need the DDIM latents of every step (the source branch follows them).
    pub fn keeps_trajectory(self) -> bool {
        self == Self::Direct
    }
}

impl std::str::FromStr for InversionMethod {
    type Err = String;

    fn from_str(name: &str) -> Result<Self, String> {
        Self::from_name(name).ok_or_else(|| {
            let known: Vec<&str> = Self::ALL.iter().map(|m| m.name()).collect();
            format!("unknown inversion method `{name}`; use one of {}", known.join(", "))
        })
    }
}

impl std::fmt::Display for InversionMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Adam updates per step of null-text inversion at most, as the paper's code runs it.
pub const DEFAULT_INNER_STEPS: usize = 10;

/// The settings of an inversion; `lfvoid invert`'s flags are these fields.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct InversionSettings {
    /// The prompt describing the source images.
    #[arg(long)]
    pub prompt: String,
    /// DDIM steps.
    #[arg(long, default_value_t = crate::diffusion::DEFAULT_STEPS)]
    pub steps: usize,
    /// Guidance scale the null embeddings are fitted for.
    #[arg(long, default_value_t = crate::diffusion::DEFAULT_GUIDANCE)]
    pub guidance: f32,
    /// Adam updates per step of null-text inversion at most.
    #[arg(long, default_value_t = DEFAULT_INNER_STEPS)]
    pub inner_steps: usize,
    /// null-text (the paper's), negative-prompt (no optimisation) or direct (the source branch
    /// follows the inversion trajectory when editing).
    #[arg(long, default_value_t = InversionMethod::NullText)]
    pub method: InversionMethod,
}

impl Default for InversionSettings {
    fn default() -> Self {
        Self {
            prompt: String::new(),
            steps: crate::diffusion::DEFAULT_STEPS,
            guidance: crate::diffusion::DEFAULT_GUIDANCE,
            inner_steps: DEFAULT_INNER_STEPS,
            method: InversionMethod::NullText,
        }
    }
}

/// The learning rate of null-text inversion's Adam at outer step `step`: 1e-2 · (1 − step/100).
pub fn null_text_learning_rate(step: usize) -> f32 {
    1e-2 * (1.0 - step as f32 / 100.0)
}

/// The loss below which null-text inversion stops its inner loop at outer step `step`:
/// 1e-5 + step · 2e-5.
pub fn null_text_early_stop(step: usize) -> f32 {
    1e-5 + step as f32 * 2e-5
}

/// One inverted image.
#[derive(Debug, Clone)]
pub struct Inversion {
    /// The starting noise x_T [1, C, h, w].
    pub latent_t: Tensor,
    /// The null embedding of every sampling step, in sampling order, each [1, 77, D].
    pub null_embeddings: Vec<Tensor>,
    /// The DDIM-inversion latents x'_0 … x'_S, each [1, C, h, w], when the method needs them.
    pub ddim_latents: Option<Vec<Tensor>>,
    /// The last null-text loss of every step (empty for the other methods).
    pub losses: Vec<f32>,
}

impl Inversion {
    /// The latents' (height, width).
    pub fn latent_size(&self) -> (usize, usize) {
        let dims = self.latent_t.dims();
        (dims[2], dims[3])
    }
}

impl StableDiffusion {
    /// The scaled latent means [B, C, h, w] of equal-sized images: x = u8/127.5 − 1, then the
    /// VAE posterior's mean × scaling_factor (the mean, not a draw, so an inversion is exact).
    pub fn encode_images(&self, images: &[RgbImage]) -> Result<Tensor> {
        let first =
            images.first().ok_or(DiffusionError::Request { what: "images", message: "no image given".into() })?;
        let (w, h) = (first.width, first.height);
        if let Some(other) = images.iter().find(|i| (i.width, i.height) != (w, h)) {
            return Err(DiffusionError::Request {
                what: "images",
                message: format!(
                    "images of {w}×{h} and {}×{} pixels in one batch; give images of one size",
                    other.width, other.height
                ),
            });
        }
        self.latent_size((h, w))?;
        let pixels = to_tensor(self.gpu(), images)?;
        Ok(no_grad(|| self.vae().encode(&pixels)?.mean.scale(self.config().vae.scaling_factor))?)
    }

    /// DDIM inversion of latents `z0` [B, C, h, w] with the conditional context `cond` [B, 77, D]
    /// and no guidance: x'_0 = z0, x'_1, …, x'_S, walking the `steps`-step schedule upwards with
    /// the U-Net called at the timestep each step lands on.
    pub fn ddim_inversion(
        &self,
        z0: &Tensor,
        cond: &Tensor,
        steps: usize,
        progress: &ProgressBar,
    ) -> Result<Vec<Tensor>> {
        let timesteps = self.scheduler().timesteps(steps)?;
        let mut latents = vec![z0.clone()];
        no_grad(|| {
            for &t in timesteps.iter().rev() {
                let current = latents.last().expect("starts with z0");
                let eps = self.predict_noise(current, t, None, cond, 1.0, &mut AttentionHook::none())?;
                let coefficients = self.scheduler().inversion_coefficients(t, steps)?;
                latents.push(ddim_step(&coefficients, &eps, current, None)?);
                progress.inc(1);
            }
            Ok::<_, DiffusionError>(())
        })?;
        Ok(latents)
    }

    /// Inverts equal-sized `images` as one batch with `settings`; `progress` counts U-Net
    /// evaluations of the inversion (S for DDIM, up to S · inner_steps more for null-text).
    pub fn invert(
        &self,
        images: &[RgbImage],
        settings: &InversionSettings,
        progress: &ProgressBar,
    ) -> Result<Vec<Inversion>> {
        let batch = images.len();
        let z0 = self.encode_images(images)?;
        let prompts = vec![settings.prompt.clone(); batch];
        let cond = no_grad(|| self.encode_prompts(&prompts))?.hidden_states;
        let optimised = settings.method == InversionMethod::NullText;
        progress.set_length((settings.steps * (1 + if optimised { settings.inner_steps } else { 0 })) as u64);
        let trajectory = self.ddim_inversion(&z0, &cond, settings.steps, progress)?;
        let empty = no_grad(|| self.encode_prompts(&vec![String::new(); batch]))?.hidden_states;
        let (nulls, losses) = match settings.method {
            InversionMethod::NullText => self.null_text_inversion(&trajectory, &cond, &empty, settings, progress)?,
            InversionMethod::NegativePrompt => (vec![cond.clone(); settings.steps], Vec::new()),
            InversionMethod::Direct => (vec![empty; settings.steps], Vec::new()),
        };
        let row = |t: &Tensor, b: usize| narrow(t, 0, b, 1);
        (0..batch)
            .map(|b| {
                Ok(Inversion {
                    latent_t: row(trajectory.last().expect("S ≥ 1 latents"), b)?,
                    null_embeddings: nulls.iter().map(|n| row(n, b)).collect::<crate::Result<_>>()?,
                    ddim_latents: match settings.method.keeps_trajectory() {
                        true => Some(trajectory.iter().map(|l| row(l, b)).collect::<crate::Result<_>>()?),
                        false => None,
                    },
                    losses: losses.iter().map(|step: &Vec<f32>| step[b]).collect(),
                })
            })
            .collect()
    }

    /// Null-text inversion of a batch along its DDIM `trajectory` (x'_0 … x'_S, each [B, C, h, w]):
    /// per sampling step i, a fresh Adam per image with rate [`null_text_learning_rate`] runs up
    /// to `inner_steps` updates of that image's null embedding (starting from the previous
    /// step's), minimising the MSE between the guided DDIM step and x'_{S−i−1}; an image stops
    /// once its loss is below [`null_text_early_stop`] (the update of that iteration is kept).
    /// Returns the embeddings [B, 77, D] per step and the last loss per step and image. `cond`
    /// and `empty` are the prompt's and the empty prompt's embeddings [B, 77, D].
    pub fn null_text_inversion(
        &self,
        trajectory: &[Tensor],
        cond: &Tensor,
        empty: &Tensor,
        settings: &InversionSettings,
        progress: &ProgressBar,
    ) -> Result<(Vec<Tensor>, Vec<Vec<f32>>)> {
        let steps = settings.steps;
        let timesteps = self.scheduler().timesteps(steps)?;
        let batch = cond.dims()[0];
        let row = |t: &Tensor, b: usize| narrow(t, 0, b, 1);
        let mut current = trajectory.last().expect("S ≥ 1 latents").clone();
        let mut nulls: Vec<Tensor> = (0..batch).map(|b| row(empty, b)).collect::<crate::Result<_>>()?;
        let (mut embeddings, mut losses) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
        for (i, &t) in timesteps.iter().enumerate() {
            let target = &trajectory[steps - i - 1];
            let coefficients = self.scheduler().coefficients(t, steps, 0.0)?;
            let cond_eps = no_grad(|| self.predict_noise(&current, t, None, cond, 1.0, &mut AttentionHook::none()))?;
            let mut fits: Vec<NullFit> =
                nulls.iter().map(|null| NullFit::new(self.gpu(), null, i)).collect::<Result<_>>()?;
            let mut active: Vec<usize> = (0..batch).collect();
            let mut last_loss = vec![0.0f32; batch];
            let mut updates = 0;
            while updates < settings.inner_steps && !active.is_empty() {
                updates += 1;
                let pick = |t: &Tensor| -> crate::Result<Tensor> {
                    let rows: Vec<Tensor> = active.iter().map(|&b| row(t, b)).collect::<crate::Result<_>>()?;
                    concat(&rows.iter().collect::<Vec<_>>(), 0)
                };
                let leaves: Vec<&Tensor> = active.iter().map(|&b| fits[b].embedding()).collect();
                let uncond = concat(&leaves, 0)?;
                let latents = pick(&current)?;
                let uncond_eps = self.unet().forward(&latents, &[t as f32], &uncond, &mut AttentionHook::none())?;
                let eps = uncond_eps.add(&pick(&cond_eps)?.sub(&uncond_eps)?.scale(settings.guidance)?)?;
                let reconstructed = ddim_step(&coefficients, &eps, &latents, None)?;
                let per_image = reconstructed
                    .sub(&pick(target)?)?
                    .square()?
                    .reshape([active.len(), target.numel() / batch])?
                    .mean(1, false)?;
                let gradients = per_image.sum_all()?.backward()?;
                let values = per_image.to_vec_f32()?;
                for (&b, &loss) in active.iter().zip(&values) {
                    if !loss.is_finite() {
                        return Err(DiffusionError::Request {
                            what: "null-text inversion",
                            message: format!(
                                "the loss of image {b} became {loss} at step {i}; check the image and the model"
                            ),
                        });
                    }
                    fits[b].step(&gradients)?;
                    last_loss[b] = loss;
                }
                progress.inc(1);
                let threshold = null_text_early_stop(i);
                active =
                    active.into_iter().zip(values).filter(|&(_, loss)| loss >= threshold).map(|(b, _)| b).collect();
            }
            progress.inc((settings.inner_steps - updates) as u64);
            nulls = fits.iter().map(NullFit::snapshot).collect::<crate::Result<_>>()?;
            let uncond = concat(&nulls.iter().collect::<Vec<_>>(), 0)?;
            current = no_grad(|| -> Result<Tensor> {
                let eps = self.predict_noise(
                    &current,
                    t,
                    Some(&uncond),
                    cond,
                    settings.guidance,
                    &mut AttentionHook::none(),
                )?;
                Ok(ddim_step(&coefficients, &eps, &current, None)?)
            })?;
            embeddings.push(uncond);
            losses.push(last_loss);
        }
        Ok((embeddings, losses))
    }
}

/// One image's null embedding under optimisation at one outer step: a parameter of its own with
/// a fresh Adam, as the reference creates one optimiser per step.
struct NullFit {
    params: ParamStore,
    adam: Adam,
}

/// The parameter name of the null embedding in its store.
const NULL_EMBEDDING: &str = "null_embedding";

impl NullFit {
    /// A copy of `start` [1, 77, D] to optimise at outer step `step`.
    fn new(gpu: &Gpu, start: &Tensor, step: usize) -> Result<Self> {
        let mut params = ParamStore::new(gpu, 0, |_, _| Init::Constant(0.0));
        params.tensor(NULL_EMBEDDING, start.dims())?;
        params.write(NULL_EMBEDDING, &start.to_vec_f32()?)?;
        Ok(Self { params, adam: Adam::new(AdamConfig::adam(null_text_learning_rate(step))) })
    }

    /// The embedding being optimised (tracks gradients).
    fn embedding(&self) -> &Tensor {
        self.params.get(NULL_EMBEDDING).expect("created in new")
    }

    /// One Adam update from `gradients`.
    fn step(&mut self, gradients: &crate::autograd::Gradients) -> Result<()> {
        Ok(self.adam.step(&self.params, gradients)?)
    }

    /// A detached copy of the current embedding (later updates do not change it).
    fn snapshot(&self) -> crate::Result<Tensor> {
        no_grad(|| self.embedding().scale(1.0))
    }
}
