//! InstructPix2Pix as diffusers' `StableDiffusionInstructPix2PixPipeline` runs it, on the DDIM
//! core every command shares: the U-Net reads the noisy latents and the source image's latents
//! side by side, guided by three branches (instruction + image, image only, neither).

use indicatif::ProgressBar;

use crate::autograd::no_grad;
use crate::diffusion::control::AttentionHook;
use crate::diffusion::image::{to_tensor, RgbImage};
use crate::diffusion::pipeline::{DenoiseRequest, ImageCondition, NullContext, Sample, StableDiffusion};
use crate::diffusion::Result;
use crate::ops::layout::{concat, full, narrow};
use crate::Tensor;

/// InstructPix2Pix's image guidance scale by default (1.5, diffusers' and the paper's).
pub const DEFAULT_IMAGE_GUIDANCE: f32 = 1.5;

/// One InstructPix2Pix edit.
#[derive(Debug, Clone)]
pub struct InstructRequest {
    /// The source image; its size is the output's, in multiples the model accepts.
    pub image: RgbImage,
    /// What to change, e.g. "make the cube red".
    pub instruction: String,
    /// DDIM steps (diffusers' default 100; the command's 50).
    pub steps: usize,
    /// Text guidance scale ([`crate::diffusion::DEFAULT_GUIDANCE`]); at most 1 turns the three-branch guidance off.
    pub guidance: f32,
    /// Image guidance scale ([`DEFAULT_IMAGE_GUIDANCE`]); below 1 turns the three-branch guidance off.
    pub image_guidance: f32,
    /// Seed of the initial latents when none are given.
    pub seed: u64,
    /// x_T [1, C, h, w], used as is (DDIM's initial sigma is 1).
    pub init_latents: Option<Tensor>,
}

impl StableDiffusion {
    /// The latents an InstructPix2Pix U-Net reads of `image` [1, C, h, w]: the VAE posterior's
    /// mode (its mean) of x = u8/127.5 − 1, without the scaling factor, as diffusers'
    /// `prepare_image_latents` does.
    pub fn image_latents(&self, image: &RgbImage) -> Result<Tensor> {
        self.latent_size((image.height, image.width))?;
        let pixels = to_tensor(self.gpu(), std::slice::from_ref(image))?;
        Ok(no_grad(|| self.vae().encode(&pixels).map(|posterior| posterior.mean))?)
    }

    /// Edits `request.image` as `request.instruction` says; the empty prompt is the
    /// unconditional branch, as in diffusers without a negative prompt. The result's latents
    /// are scaled like every sample's ([`Self::decode`] reads them).
    pub fn instruct(&self, request: &InstructRequest, progress: &ProgressBar) -> Result<Sample> {
        no_grad(|| {
            let image = self.image_latents(&request.image)?;
            let cond = self.encode_prompts(std::slice::from_ref(&request.instruction))?.hidden_states;
            let uncond = self.encode_prompts(&[String::new()])?.hidden_states;
            let shape = self.latents_shape(1, (request.image.height, request.image.width))?;
            let run = DenoiseRequest {
                latents: self.initial_latents(request.init_latents.as_ref(), shape, request.seed)?,
                cond: &cond,
                uncond: Some(NullContext::Shared(&uncond)),
                steps: request.steps,
                guidance: request.guidance,
                eta: 0.0,
                seed: request.seed,
                image: Some(ImageCondition { latents: &image, guidance: request.image_guidance }),
            };
            Ok(Sample { latents: self.denoise(run, None, progress)? })
        })
    }

    /// An InstructPix2Pix U-Net's noise prediction for `latents` [B, C, h, w] at timestep `t`.
    /// Guided (an unconditional context, `guidance` > 1 and image guidance ≥ 1): one U-Net call
    /// on the batch [instruction + image, uncond + image, uncond + zeros], then ε_n + guidance·(ε_t
    /// − ε_i) + image_guidance·(ε_i − ε_n), diffusers' order of operations. Otherwise the
    /// instruction and image branch alone.
    #[allow(clippy::too_many_arguments)]
    pub fn predict_instruct_noise(
        &self,
        latents: &Tensor,
        t: usize,
        uncond: Option<&Tensor>,
        cond: &Tensor,
        guidance: f32,
        image: ImageCondition<'_>,
        hook: &mut AttentionHook<'_>,
    ) -> Result<Tensor> {
        match uncond.filter(|_| guidance > 1.0 && image.guidance >= 1.0) {
            Some(uncond) => {
                let batch = latents.dims()[0];
                let no_image = full(self.gpu(), image.latents.shape().clone(), 0.0, image.latents.dtype())?;
                let noisy = concat(&[latents, latents, latents], 0)?;
                let images = concat(&[image.latents, image.latents, &no_image], 0)?;
                let input = concat(&[&noisy, &images], 1)?;
                let context = concat(&[cond, uncond, uncond], 0)?;
                let out = self.unet().forward(&input, &[t as f32], &context, hook)?;
                let text = narrow(&out, 0, 0, batch)?;
                let image_only = narrow(&out, 0, batch, batch)?;
                let neither = narrow(&out, 0, 2 * batch, batch)?;
                Ok(neither
                    .add(&text.sub(&image_only)?.scale(guidance)?)?
                    .add(&image_only.sub(&neither)?.scale(image.guidance)?)?)
            }
            None => {
                let input = concat(&[latents, image.latents], 1)?;
                Ok(self.unet().forward(&input, &[t as f32], cond, hook)?)
            }
        }
    }
}
