//! The configs of a diffusers Stable Diffusion 1.x folder, one file per component. Each is read
//! with serde into a raw type that knows every key diffusers/transformers write (any other key is
//! an error naming it and the file), then validated into a typed config in which every value is
//! one the model code runs (anything else is an error naming the key, the value and what is
//! supported). Each typed config of an SD folder has an `sd_v1_5()` preset; [`clip`] reads a
//! transformers `CLIPModel` folder the same way.

pub mod clip;
mod json;
pub mod model_index;
pub mod scheduler;
pub mod text_encoder;
pub mod unet;
pub mod vae;

use std::path::Path;

pub use clip::{ClipConfig, Preprocess, TextPooling, VisionConfig};
pub use json::{OneOrPerBlock, SampleSize};
pub use model_index::{ComponentEntry, ModelIndex, ModelIndexJson};
pub use scheduler::{
    BetaSchedule, DdimConfig, DdimSchedulerJson, PredictionType, SchedulerOrigin, TimestepSpacing,
    CONVERTIBLE_SCHEDULERS,
};
pub use text_encoder::{ClipTextConfigJson, TextEncoderConfig};
pub use unet::{DownBlockType, UNet2DConditionModelJson, UNetConfig, UpBlockType};
pub use vae::{AutoencoderKLJson, VaeConfig};

use crate::diffusion::error::Result;

/// The architecture and sampler settings of a whole SD 1.x pipeline.
#[derive(Debug, Clone, PartialEq)]
pub struct StableDiffusionConfig {
    /// The denoising U-Net.
    pub unet: UNetConfig,
    /// The image autoencoder.
    pub vae: VaeConfig,
    /// The CLIP text encoder.
    pub text_encoder: TextEncoderConfig,
    /// The DDIM sampler.
    pub scheduler: DdimConfig,
    /// The scheduler class the folder shipped, converted to DDIM when it was another.
    pub scheduler_origin: SchedulerOrigin,
}

impl StableDiffusionConfig {
    /// Reads model_index.json and every component's config from a diffusers folder as downloaded
    /// (unet/config.json, vae/config.json, text_encoder/config.json,
    /// scheduler/scheduler_config.json of any class in [`CONVERTIBLE_SCHEDULERS`]).
    pub fn from_dir(dir: &Path) -> Result<Self> {
        ModelIndex::from_file(&dir.join("model_index.json"))?;
        let unet_file = dir.join("unet").join("config.json");
        let (scheduler, scheduler_origin) =
            DdimConfig::read_file(&dir.join("scheduler").join("scheduler_config.json"))?;
        let config = Self {
            unet: UNetConfig::from_file(&unet_file)?,
            vae: VaeConfig::from_file(&dir.join("vae").join("config.json"))?,
            text_encoder: TextEncoderConfig::from_file(&dir.join("text_encoder").join("config.json"))?,
            scheduler,
            scheduler_origin,
        };
        config.check_components_fit(&unet_file.display().to_string())?;
        Ok(config)
    }

    /// The U-Net reads the text encoder's embeddings and denoises the VAE's latents; errors name
    /// the U-Net's config (`unet_source`), the side that has to match.
    pub fn check_components_fit(&self, unet_source: &str) -> Result<()> {
        let v = json::Validator::new(unet_source);
        let width = self.text_encoder.hidden_size;
        v.require(
            self.unet.cross_attention_dim == width,
            "cross_attention_dim",
            &self.unet.cross_attention_dim,
            format!("the text encoder's hidden_size ({width})"),
        )?;
        let latents = self.vae.latent_channels;
        v.require(
            self.unet.in_channels == latents || self.unet.in_channels == 2 * latents,
            "in_channels",
            &self.unet.in_channels,
            format!(
                "the VAE's latent_channels ({latents}), or twice that for an InstructPix2Pix U-Net that also reads the source image's latents"
            ),
        )?;
        v.require(
            self.unet.out_channels == latents,
            "out_channels",
            &self.unet.out_channels,
            format!("the VAE's latent_channels ({latents})"),
        )?;
        Ok(())
    }

    /// The channels of the image latents the U-Net reads beside the noisy latents: 0 for text to
    /// image, the VAE's latent channels for InstructPix2Pix.
    pub fn image_channels(&self) -> usize {
        self.unet.in_channels - self.vae.latent_channels
    }

    /// Stable Diffusion v1.4/v1.5 with the DDIM sampler; the configs for a single-file checkpoint.
    pub fn sd_v1_5() -> Self {
        Self {
            unet: UNetConfig::sd_v1_5(),
            vae: VaeConfig::sd_v1_5(),
            text_encoder: TextEncoderConfig::sd_v1_5(),
            scheduler: DdimConfig::sd_v1_5(),
            scheduler_origin: SchedulerOrigin::native(),
        }
    }
}
