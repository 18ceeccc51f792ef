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
use crate::diffusion::run_error::{RunError, RunResult};
use crate::diffusion::tokenizer::{ClipTokenizer, Truncation, CONTEXT_LENGTH};
use crate::diffusion::unet::UNet2DConditionModel;
use crate::diffusion::upload::GpuWeights;
use crate::diffusion::vae::AutoencoderKL;
use crate::diffusion::weights::StableDiffusionWeights;
use crate::nn::Weights;
use crate::ops::layout::{broadcast_to, concat, narrow};
use crate::ops::random::{random, Distribution, RandomKey};
use crate::{Gpu, Tensor};

/// A loaded SD 1.x pipeline: tokenizer, text encoder, U-Net, VAE and DDIM schedule.
pub struct StableDiffusion {
    gpu: Gpu,
    config: StableDiffusionConfig,
    tokenizer: ClipTokenizer,
    text_encoder: ClipTextModel,
    unet: UNet2DConditionModel,
    vae: AutoencoderKL,
    scheduler: DdimScheduler,
}

/// What to sample.
#[derive(Debug, Clone)]
pub struct SampleRequest {
    /// One prompt per image.
    pub prompts: Vec<String>,
    /// What to steer away from, for every image (None: the empty prompt, as diffusers).
    pub negative_prompt: Option<String>,
    /// DDIM steps (default 50).
    pub steps: usize,
    /// Classifier-free guidance scale; at most 1 turns guidance off (default 7.5).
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
            steps: 50,
            guidance: 7.5,
            eta: 0.0,
            seed: 0,
            size: (512, 512),
            init_latents: None,
        }
    }
}

/// Prompts as the U-Net reads them.
#[derive(Debug, Clone)]
pub struct PromptEmbeddings {
    /// Last hidden states [N, 77, D].
    pub hidden_states: Tensor,
    /// The prompts that were cut to fit, with what was dropped (for a warning).
    pub truncated: Vec<(String, Truncation)>,
}

/// A finished sampling run.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Final latents [B, 4, h, w], before VAE decoding.
    pub latents: Tensor,
    /// Prompts that were cut to fit the text encoder.
    pub truncated: Vec<(String, Truncation)>,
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
    /// scheduler/) onto `gpu`; `progress` counts weight bytes read. Weights the configs do not
    /// use are an error.
    pub fn load(gpu: &Gpu, dir: &Path, progress: &ProgressBar) -> RunResult<Self> {
        let (config, tokenizer) = Self::read_configs(dir)?;
        let weights = StableDiffusionWeights::from_dir(dir, progress)?;
        Self::from_weights(gpu, config, tokenizer, weights)
    }

    /// Loads an original CompVis single-file `.safetensors` checkpoint, with the configs and
    /// tokenizer of the diffusers folder `config_dir` (its weight files are not read).
    pub fn load_single_file(
        gpu: &Gpu,
        checkpoint: &Path,
        config_dir: &Path,
        progress: &ProgressBar,
    ) -> RunResult<Self> {
        let (config, tokenizer) = Self::read_configs(config_dir)?;
        let weights = StableDiffusionWeights::from_single_file(checkpoint, &config.unet, &config.vae, progress)?;
        Self::from_weights(gpu, config, tokenizer, weights)
    }

    fn read_configs(dir: &Path) -> RunResult<(StableDiffusionConfig, ClipTokenizer)> {
        let config = StableDiffusionConfig::from_dir(dir)?;
        config.check_components_fit(&dir.join("unet").join("config.json").display().to_string())?;
        Ok((config, ClipTokenizer::from_dir(&dir.join("tokenizer"))?))
    }

    /// Builds every model from `weights` as `config` describes.
    pub fn from_weights(
        gpu: &Gpu,
        config: StableDiffusionConfig,
        tokenizer: ClipTokenizer,
        weights: StableDiffusionWeights,
    ) -> RunResult<Self> {
        let mut source = GpuWeights::new(gpu, weights.text_encoder);
        let text_encoder = ClipTextModel::new(&mut Weights::new(&mut source), &config.text_encoder)?;
        source.finish()?;
        let mut source = GpuWeights::new(gpu, weights.unet);
        let unet = UNet2DConditionModel::new(&mut Weights::new(&mut source), &config.unet)?;
        source.finish()?;
        let mut source = GpuWeights::new(gpu, weights.vae);
        let vae = AutoencoderKL::new(&mut Weights::new(&mut source), &config.vae)?;
        source.finish()?;
        let scheduler = DdimScheduler::new(&config.scheduler)?;
        Ok(Self { gpu: gpu.clone(), config, tokenizer, text_encoder, unet, vae, scheduler })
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

    /// The DDIM schedule.
    pub fn scheduler(&self) -> &DdimScheduler {
        &self.scheduler
    }

    /// Pixels per latent pixel (8 in SD 1.x).
    pub fn vae_scale_factor(&self) -> usize {
        self.vae.scale_factor()
    }

    /// Tokenizes and encodes `prompts` to [N, 77, D].
    pub fn encode_prompts(&self, prompts: &[String]) -> RunResult<PromptEmbeddings> {
        let mut ids = Vec::with_capacity(prompts.len() * CONTEXT_LENGTH);
        let mut truncated = Vec::new();
        for prompt in prompts {
            let tokens = self.tokenizer.encode(prompt)?;
            ids.extend_from_slice(&tokens.ids);
            if let Some(t) = tokens.truncation {
                truncated.push((prompt.clone(), t));
            }
        }
        let ids = Tensor::from_u32(&self.gpu, &ids, [prompts.len(), CONTEXT_LENGTH])?;
        Ok(PromptEmbeddings { hidden_states: self.text_encoder.forward(&ids)?, truncated })
    }

    /// The latent (height, width) of an image size, checked against the models' multiples.
    pub fn latent_size(&self, size: (usize, usize)) -> RunResult<(usize, usize)> {
        let multiple = self.vae_scale_factor() * self.unet.size_multiple();
        if size.0 == 0 || size.1 == 0 || !size.0.is_multiple_of(multiple) || !size.1.is_multiple_of(multiple) {
            return Err(RunError::Request {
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
    pub fn latents_shape(&self, batch: usize, size: (usize, usize)) -> RunResult<[usize; 4]> {
        let (h, w) = self.latent_size(size)?;
        Ok([batch, self.config.unet.in_channels, h, w])
    }

    /// Runs DDIM sampling for `request`, asking `control` at every attention layer of every step
    /// and calling its `end_step` after each; `progress` advances once per step.
    pub fn sample(
        &self,
        request: &SampleRequest,
        mut control: Option<&mut dyn AttentionControl>,
        progress: &ProgressBar,
    ) -> RunResult<Sample> {
        let batch = request.prompts.len();
        if batch == 0 {
            return Err(RunError::Request { what: "prompts", message: "no prompt given; give at least one".into() });
        }
        let timesteps = self.scheduler.timesteps(request.steps)?;
        let guided = request.guidance > 1.0;
        let cond = self.encode_prompts(&request.prompts)?;
        let mut truncated = cond.truncated;
        let context = if guided {
            let negative = vec![request.negative_prompt.clone().unwrap_or_default(); batch];
            let uncond = self.encode_prompts(&negative)?;
            truncated.extend(uncond.truncated.into_iter().take(1));
            concat(&[&uncond.hidden_states, &cond.hidden_states], 0)?
        } else {
            cond.hidden_states
        };
        let shape = self.latents_shape(batch, request.size)?;
        let mut latents = match &request.init_latents {
            Some(given) => {
                if !latents_fit(given.dims(), &shape) {
                    return Err(RunError::Request {
                        what: "init latents",
                        message: format!(
                            "shape {} does not fit; expected [1 or {batch}, {}, {}, {}]",
                            given.shape(),
                            shape[1],
                            shape[2],
                            shape[3]
                        ),
                    });
                }
                broadcast_to(given, shape)?
            }
            None => random(
                &self.gpu,
                shape,
                Distribution::Normal,
                RandomKey { seed: request.seed, stream: INIT_LATENTS_STREAM },
            )?,
        };
        progress.set_length(timesteps.len() as u64);
        for (i, &t) in timesteps.iter().enumerate() {
            let input = if guided { concat(&[&latents, &latents], 0)? } else { latents.clone() };
            let mut hook = AttentionHook::new(
                control.as_mut().map(|c| &mut **c as &mut dyn AttentionControl),
                i,
                timesteps.len(),
                if guided { batch } else { 0 },
            );
            let out = self.unet.forward(&input, &[t as f32], &context, &mut hook)?;
            let prediction = if guided {
                let uncond = narrow(&out, 0, 0, batch)?;
                let text = narrow(&out, 0, batch, batch)?;
                uncond.add(&text.sub(&uncond)?.scale(request.guidance)?)?
            } else {
                out
            };
            let coefficients = self.scheduler.coefficients(t, request.steps, request.eta)?;
            let noise = if coefficients.noise_std > 0.0 {
                Some(random(
                    &self.gpu,
                    shape,
                    Distribution::Normal,
                    RandomKey { seed: request.seed, stream: i as u64 + 1 },
                )?)
            } else {
                None
            };
            latents = ddim_step(&coefficients, &prediction, &latents, noise.as_ref())?;
            if let Some(control) = control.as_deref_mut() {
                control.end_step(i, &latents)?;
            }
            progress.inc(1);
        }
        Ok(Sample { latents, truncated })
    }

    /// Decodes latents [B, 4, h, w] (as sampled, i.e. scaled) to images [B, 3, H, W] in about [-1, 1].
    pub fn decode(&self, latents: &Tensor) -> RunResult<Tensor> {
        Ok(self.vae.decode(&latents.scale(1.0 / self.config.vae.scaling_factor)?)?)
    }
}
