//! Text to image with Stable Diffusion 1.x (diffusers `StableDiffusionPipeline` with a
//! `DDIMScheduler`): prompts to text embeddings, classifier-free guided DDIM sampling in latent
//! space on the GPU, and VAE decoding.

use std::path::Path;

use indicatif::ProgressBar;

use crate::diffusion::clip_text::ClipTextModel;
use crate::diffusion::config::StableDiffusionConfig;
use crate::diffusion::control::{AttentionControl, AttentionHook};
use crate::diffusion::ddim::DdimScheduler;
use crate::diffusion::ddim_step::ddim_step;
use crate::diffusion::tokenizer::{ClipTokenizer, CONTEXT_LENGTH};
use crate::diffusion::unet::UNet2DConditionModel;
use crate::diffusion::vae::AutoencoderKL;
use crate::diffusion::weights::StableDiffusionWeights;
use crate::diffusion::{DiffusionError, Result};
use crate::nn::{GpuWeights, Weights};
use crate::ops::layout::{broadcast_to, concat, narrow};
use crate::ops::random::{random, Distribution, RandomKey};
use crate::{DType, Gpu, Tensor};

/// A loaded SD 1.x pipeline: tokenizer, text encoder, U-Net, VAE and DDIM schedule.
pub struct StableDiffusion {
    gpu: Gpu,
    config: StableDiffusionConfig,
    tokenizer: ClipTokenizer,
    text_encoder: ClipTextModel,
    unet: UNet2DConditionModel,
    vae: AutoencoderKL,
    scheduler: DdimScheduler,
    unet_fingerprint: String,
}

/// The classifier-free guidance scale every command defaults to (7.5, diffusers' and the papers').
pub const DEFAULT_GUIDANCE: f32 = 7.5;

/// DDIM steps of sampling and inversion unless asked otherwise (diffusers' and the paper's 50).
pub const DEFAULT_STEPS: usize = 50;

/// What to sample.
#[derive(Debug, Clone)]
pub struct SampleRequest {
    /// One prompt per image.
    pub prompts: Vec<String>,
    /// What to steer away from, for every image (None: the empty prompt, as diffusers).
    pub negative_prompt: Option<String>,
    /// DDIM steps (default [`DEFAULT_STEPS`]).
    pub steps: usize,
    /// Classifier-free guidance scale; at most 1 turns guidance off (default [`DEFAULT_GUIDANCE`]).
    pub guidance: f32,
    /// DDIM η: 0 is deterministic, 1 DDPM-like (default 0).
    pub eta: f32,
    /// Seed of the initial latents (when not given) and of the η noise (default 0).
    pub seed: u64,
    /// Image (height, width) in pixels, multiples of the VAE's scale factor times the U-Net's
    /// (default 512 × 512).
    pub size: (usize, usize),
    /// Initial latents [1 or B, 4, h, w], used as is (DDIM's initial sigma is 1); drawn from
    /// `seed` when None.
    pub init_latents: Option<Tensor>,
}

impl Default for SampleRequest {
    fn default() -> Self {
        Self {
            prompts: Vec::new(),
            negative_prompt: None,
            steps: DEFAULT_STEPS,
            guidance: DEFAULT_GUIDANCE,
            eta: 0.0,
            seed: 0,
            size: (512, 512),
            init_latents: None,
        }
    }
}

/// The unconditional ("null") text context of a guided run.
#[derive(Debug, Clone, Copy)]
pub enum NullContext<'a> {
    /// The same [B, 77, D] at every step (the negative prompt's embedding).
    Shared(&'a Tensor),
    /// One [B, 77, D] per sampling step, in sampling order (null-text inversion's embeddings).
    PerStep(&'a [Tensor]),
}

impl<'a> NullContext<'a> {
    /// The context of sampling step `step`.
    pub fn at(self, step: usize) -> Result<&'a Tensor> {
        match self {
            Self::Shared(context) => Ok(context),
            Self::PerStep(contexts) => contexts.get(step).ok_or_else(|| DiffusionError::Request {
                what: "null embeddings",
                message: format!(
                    "{} per-step embeddings for a run that reached step {step}; give one per step",
                    contexts.len()
                ),
            }),
        }
    }
}

/// A DDIM run from given latents and text contexts, the input of [`StableDiffusion::denoise`].
#[derive(Debug, Clone)]
pub struct DenoiseRequest<'a> {
    /// x_T [B, C, h, w].
    pub latents: Tensor,
    /// The conditional text context [B, 77, D].
    pub cond: &'a Tensor,
    /// The unconditional context; None runs without guidance.
    pub uncond: Option<NullContext<'a>>,
    /// DDIM steps.
    pub steps: usize,
    /// Classifier-free guidance scale; at most 1 turns guidance off.
    pub guidance: f32,
    /// DDIM η (0: deterministic).
    pub eta: f32,
    /// Seed of the η noise; step i draws stream i + 1.
    pub seed: u64,
    /// The source image an InstructPix2Pix U-Net reads beside the noisy latents; None for a
    /// text-to-image U-Net.
    pub image: Option<ImageCondition<'a>>,
}

/// The source image of an InstructPix2Pix run ([`StableDiffusion::predict_instruct_noise`]).
#[derive(Debug, Clone, Copy)]
pub struct ImageCondition<'a> {
    /// The image's latents [B, C, h, w]: the VAE posterior's mode, unscaled.
    pub latents: &'a Tensor,
    /// Image guidance scale: the weight of the image-only branch against neither (diffusers'
    /// `image_guidance_scale`); below 1 turns the three-branch guidance off.
    pub guidance: f32,
}

/// Prompts as the U-Net reads them.
#[derive(Debug, Clone)]
pub struct PromptEmbeddings {
    /// Last hidden states [N, 77, D].
    pub hidden_states: Tensor,
}

/// A finished sampling run.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Final latents [B, 4, h, w], before VAE decoding.
    pub latents: Tensor,
}

/// Whether latents of shape `given` can start a run of `shape` [B, C, h, w]: [1 or B, C, h, w]
/// (one set of latents is shared by every image).
pub fn latents_fit(given: &[usize], shape: &[usize; 4]) -> bool {
    given.len() == 4 && (given[0] == 1 || given[0] == shape[0]) && given[1..] == shape[1..]
}

/// The random stream of the initial latents; step i's η noise uses stream i + 1.
const INIT_LATENTS_STREAM: u64 = 0;

impl StableDiffusion {
    /// Loads a diffusers SD 1.x folder (model_index.json, unet/, vae/, text_encoder/, tokenizer/,
    /// scheduler/) onto `gpu` at f32; `progress` counts weight bytes read. Weights the configs do
    /// not use are an error.
    pub fn load(gpu: &Gpu, dir: &Path, progress: &ProgressBar) -> Result<Self> {
        Self::load_as(gpu, dir, DType::F32, progress)
    }

    /// [`Self::load`] with the models' weights and activations stored as `dtype` (see
    /// [`Self::from_weights`]).
    pub fn load_as(gpu: &Gpu, dir: &Path, dtype: DType, progress: &ProgressBar) -> Result<Self> {
        let (config, tokenizer) = Self::read_configs(dir)?;
        let weights = StableDiffusionWeights::from_dir(dir, progress)?;
        Self::from_weights(gpu, config, tokenizer, weights, dtype)
    }

    /// Loads an original CompVis single-file `.safetensors` checkpoint, with the configs and
    /// tokenizer of the diffusers folder `config_dir` (its weight files are not read).
    pub fn load_single_file(gpu: &Gpu, checkpoint: &Path, config_dir: &Path, progress: &ProgressBar) -> Result<Self> {
        let (config, tokenizer) = Self::read_configs(config_dir)?;
        let weights = StableDiffusionWeights::from_single_file(checkpoint, &config.unet, &config.vae, progress)?;
        Self::from_weights(gpu, config, tokenizer, weights, DType::F32)
    }

    fn read_configs(dir: &Path) -> Result<(StableDiffusionConfig, ClipTokenizer)> {
        let config = StableDiffusionConfig::from_dir(dir)?;
        config.check_components_fit(&dir.join("unet").join("config.json").display().to_string())?;
        Ok((config, ClipTokenizer::from_dir(&dir.join("tokenizer"))?))
    }

    /// Builds every model from `weights` as `config` describes, storing the text encoder's and
    /// the U-Net's weights and activations as `dtype`, and the VAE's too unless its config says
    /// `force_upcast` (then it runs in f32, as diffusers runs it). Every model takes and returns
    /// f32 tensors, so the sampler's arithmetic stays at full precision either way.
    pub fn from_weights(
        gpu: &Gpu,
        config: StableDiffusionConfig,
        tokenizer: ClipTokenizer,
        weights: StableDiffusionWeights,
        dtype: DType,
    ) -> Result<Self> {
        if !dtype.is_float() {
            return Err(DiffusionError::Request {
                what: "--dtype",
                message: format!("{dtype:?} is not a float type; use f16 or f32"),
            });
        }
        let mut source = GpuWeights::new(gpu, weights.text_encoder).with_dtype(dtype);
        let text_encoder = ClipTextModel::new(&mut Weights::new(&mut source), &config.text_encoder)?;
        source.finish()?;
        let unet_fingerprint = weights.unet.fingerprint();
        let mut source = GpuWeights::new(gpu, weights.unet).with_dtype(dtype);
        let unet = UNet2DConditionModel::new(&mut Weights::new(&mut source), &config.unet)?;
        source.finish()?;
        let vae_dtype = if config.vae.force_upcast { DType::F32 } else { dtype };
        let mut source = GpuWeights::new(gpu, weights.vae).with_dtype(vae_dtype);
        let vae = AutoencoderKL::new(&mut Weights::new(&mut source), &config.vae)?;
        source.finish()?;
        let scheduler = DdimScheduler::new(&config.scheduler)?;
        Ok(Self { gpu: gpu.clone(), config, tokenizer, text_encoder, unet, vae, scheduler, unet_fingerprint })
    }

    /// The GPU the models live on.
    pub fn gpu(&self) -> &Gpu {
        &self.gpu
    }

    /// Every component's config.
    pub fn config(&self) -> &StableDiffusionConfig {
        &self.config
    }

    /// The CLIP tokenizer.
    pub fn tokenizer(&self) -> &ClipTokenizer {
        &self.tokenizer
    }

    /// The CLIP text encoder.
    pub fn text_encoder(&self) -> &ClipTextModel {
        &self.text_encoder
    }

    /// The denoising U-Net.
    pub fn unet(&self) -> &UNet2DConditionModel {
        &self.unet
    }

    /// The autoencoder.
    pub fn vae(&self) -> &AutoencoderKL {
        &self.vae
    }

    /// The fingerprint of the U-Net's weights ([`crate::nn::WeightStore::fingerprint`]):
    /// files made with this model (inversions) record it.
    pub fn unet_fingerprint(&self) -> &str {
        &self.unet_fingerprint
    }

    /// The DDIM schedule.
    pub fn scheduler(&self) -> &DdimScheduler {
        &self.scheduler
    }

    /// Pixels per latent pixel (8 in SD 1.x).
    pub fn vae_scale_factor(&self) -> usize {
        self.vae.scale_factor()
    }

    /// Tokenizes `prompts` to ids (u32) [N, 77] (what a text encoder being trained reads). A
    /// prompt longer than the text encoder's context is refused rather than cut: its dropped
    /// words would silently be missing from the image and from every edit that names them.
    pub fn prompt_ids(&self, prompts: &[String]) -> Result<Tensor> {
        let mut ids = Vec::with_capacity(prompts.len() * CONTEXT_LENGTH);
        for prompt in prompts {
            let tokens = self.tokenizer.encode(prompt)?;
            if let Some(truncation) = tokens.truncation {
                return Err(DiffusionError::PromptTooLong { prompt: prompt.clone(), truncation });
            }
            ids.extend_from_slice(&tokens.ids);
        }
        Ok(Tensor::from_u32(&self.gpu, &ids, [prompts.len(), CONTEXT_LENGTH])?)
    }

    /// Tokenizes and encodes `prompts` to [N, 77, D]; over-long prompts are refused as in
    /// [`Self::prompt_ids`].
    pub fn encode_prompts(&self, prompts: &[String]) -> Result<PromptEmbeddings> {
        Ok(PromptEmbeddings { hidden_states: self.text_encoder.forward(&self.prompt_ids(prompts)?)? })
    }

    /// The latent (height, width) of an image size, checked against the models' multiples.
    pub fn latent_size(&self, size: (usize, usize)) -> Result<(usize, usize)> {
        let multiple = self.vae_scale_factor() * self.unet.size_multiple();
        if size.0 == 0 || size.1 == 0 || !size.0.is_multiple_of(multiple) || !size.1.is_multiple_of(multiple) {
            return Err(DiffusionError::Request {
                what: "image size",
                message: format!(
                    "{}×{} (height × width) pixels does not fit this model; use multiples of {multiple} on each side (the VAE scale factor times the U-Net's downsampling)",
                    size.0, size.1
                ),
            });
        }
        Ok((size.0 / self.vae_scale_factor(), size.1 / self.vae_scale_factor()))
    }

    /// The latents' shape [B, C, h, w] for `batch` images of `size` (height, width) pixels.
    pub fn latents_shape(&self, batch: usize, size: (usize, usize)) -> Result<[usize; 4]> {
        let (h, w) = self.latent_size(size)?;
        Ok([batch, self.config.vae.latent_channels, h, w])
    }

    /// x_T of `shape` [B, C, h, w]: `given` [1 or B, C, h, w] broadcast, or drawn from `seed`.
    pub fn initial_latents(&self, given: Option<&Tensor>, shape: [usize; 4], seed: u64) -> Result<Tensor> {
        match given {
            Some(given) => {
                if !latents_fit(given.dims(), &shape) {
                    return Err(DiffusionError::LatentsShape {
                        found: given.shape().clone(),
                        expected: format!("[1 or {}, {}, {}, {}]", shape[0], shape[1], shape[2], shape[3]),
                    });
                }
                Ok(broadcast_to(given, shape)?)
            }
            None => {
                Ok(random(&self.gpu, shape, Distribution::Normal, RandomKey { seed, stream: INIT_LATENTS_STREAM })?)
            }
        }
    }

    /// Runs DDIM sampling for `request`, asking `control` at every attention layer of every step
    /// and calling its `end_step` after each; `progress` advances once per step.
    pub fn sample(
        &self,
        request: &SampleRequest,
        control: Option<&mut dyn AttentionControl>,
        progress: &ProgressBar,
    ) -> Result<Sample> {
        let batch = request.prompts.len();
        if batch == 0 {
            return Err(DiffusionError::Request {
                what: "prompts",
                message: "no prompt given; give at least one".into(),
            });
        }
        let cond = self.encode_prompts(&request.prompts)?;
        let uncond = if request.guidance > 1.0 {
            let negative = vec![request.negative_prompt.clone().unwrap_or_default(); batch];
            Some(self.encode_prompts(&negative)?.hidden_states)
        } else {
            None
        };
        let shape = self.latents_shape(batch, request.size)?;
        let latents = self.initial_latents(request.init_latents.as_ref(), shape, request.seed)?;
        let run = DenoiseRequest {
            latents,
            cond: &cond.hidden_states,
            uncond: uncond.as_ref().map(NullContext::Shared),
            steps: request.steps,
            guidance: request.guidance,
            eta: request.eta,
            seed: request.seed,
            image: None,
        };
        Ok(Sample { latents: self.denoise(run, control, progress)? })
    }

    /// The model's noise prediction for `latents` [B, C, h, w] at timestep `t`: with an
    /// unconditional context and `guidance` > 1, ε_u + guidance·(ε_c − ε_u) from one U-Net call on
    /// the CFG batch [uncond..., cond...]; otherwise ε_c. `cond` and `uncond` are [B, 77, D]; the
    /// result is differentiable in both (null-text inversion trains `uncond` through it).
    pub fn predict_noise(
        &self,
        latents: &Tensor,
        t: usize,
        uncond: Option<&Tensor>,
        cond: &Tensor,
        guidance: f32,
        hook: &mut AttentionHook<'_>,
    ) -> Result<Tensor> {
        match uncond.filter(|_| guidance > 1.0) {
            Some(uncond) => {
                let batch = latents.dims()[0];
                let input = concat(&[latents, latents], 0)?;
                let context = concat(&[uncond, cond], 0)?;
                let out = self.unet.forward(&input, &[t as f32], &context, hook)?;
                let uncond = narrow(&out, 0, 0, batch)?;
                let text = narrow(&out, 0, batch, batch)?;
                Ok(uncond.add(&text.sub(&uncond)?.scale(guidance)?)?)
            }
            None => Ok(self.unet.forward(latents, &[t as f32], cond, hook)?),
        }
    }

    /// The DDIM step loop shared by sampling, inversion and editing: from `run.latents` (x_T)
    /// through every timestep of `run.steps`, asking `control` at each attention layer and calling
    /// its `end_step` (which may rewrite the latents) after each step; returns x_0.
    pub fn denoise(
        &self,
        run: DenoiseRequest<'_>,
        mut control: Option<&mut dyn AttentionControl>,
        progress: &ProgressBar,
    ) -> Result<Tensor> {
        self.check_image_condition(run.image.as_ref())?;
        let timesteps = self.scheduler.timesteps(run.steps)?;
        let batch = run.latents.dims()[0];
        let guided = run.uncond.is_some() && run.guidance > 1.0;
        let mut latents = run.latents;
        progress.set_length(timesteps.len() as u64);
        for (i, &t) in timesteps.iter().enumerate() {
            let uncond = run.uncond.map(|u| u.at(i)).transpose()?;
            let mut hook = AttentionHook::new(
                control.as_mut().map(|c| &mut **c as &mut dyn AttentionControl),
                i,
                timesteps.len(),
                if guided { batch } else { 0 },
            );
            let prediction = match run.image {
                Some(image) => {
                    self.predict_instruct_noise(&latents, t, uncond, run.cond, run.guidance, image, &mut hook)?
                }
                None => self.predict_noise(&latents, t, uncond, run.cond, run.guidance, &mut hook)?,
            };
            let coefficients = self.scheduler.coefficients(t, run.steps, run.eta)?;
            let noise = if coefficients.noise_std > 0.0 {
                Some(random(
                    &self.gpu,
                    latents.shape().clone(),
                    Distribution::Normal,
                    RandomKey { seed: run.seed, stream: i as u64 + 1 },
                )?)
            } else {
                None
            };
            latents = ddim_step(&coefficients, &prediction, &latents, noise.as_ref())?;
            if let Some(control) = control.as_deref_mut() {
                control.end_step(i, &mut latents)?;
            }
            progress.inc(1);
        }
        Ok(latents)
    }

    /// The U-Net reads a source image's latents exactly when it is an InstructPix2Pix U-Net.
    fn check_image_condition(&self, image: Option<&ImageCondition<'_>>) -> Result<()> {
        let needed = self.config.image_channels();
        if image.map_or(0, |i| i.latents.dims().get(1).copied().unwrap_or(0)) == needed {
            return Ok(());
        }
        let message = if needed == 0 {
            format!(
                "this U-Net reads no source image (unet in_channels {} equals the VAE's latent channels); give an \
                 InstructPix2Pix folder, whose U-Net reads twice the latent channels",
                self.config.unet.in_channels
            )
        } else {
            format!(
                "this InstructPix2Pix U-Net (unet in_channels {}) reads a source image beside the noise; run it \
                 with `lfvoid ip2p --image X`",
                self.config.unet.in_channels
            )
        };
        Err(DiffusionError::Request { what: "--model", message })
    }

    /// Decodes latents [B, 4, h, w] (as sampled, i.e. scaled) to images [B, 3, H, W] in about [-1, 1].
    pub fn decode(&self, latents: &Tensor) -> Result<Tensor> {
        Ok(self.vae.decode(&latents.scale(1.0 / self.config.vae.scaling_factor)?)?)
    }
}
