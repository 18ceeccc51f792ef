//! The configs of a diffusers Stable Diffusion 1.x folder, one file per component. Each is read
//! with serde into a raw type that knows every key diffusers/transformers write (any other key is
//! an error naming it and the file), then validated into a typed config in which every value is
//! one the model code runs (anything else is an error naming the key, the value and what is
//! supported). Each typed config has an `sd_v1_5()` preset.

mod json;
pub mod model_index;
pub mod scheduler;
pub mod text_encoder;
pub mod unet;
pub mod vae;

use std::path::Path;

pub use json::{OneOrPerBlock, SampleSize};
pub use model_index::{ComponentEntry, ModelIndex, ModelIndexJson};
pub use scheduler::{BetaSchedule, DdimConfig, DdimSchedulerJson, PredictionType, TimestepSpacing};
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
}

impl StableDiffusionConfig {
    /// Reads model_index.json and every component's config from a diffusers folder as downloaded
    /// (unet/config.json, vae/config.json, text_encoder/config.json,
    /// scheduler/scheduler_config.json).
    pub fn from_dir(dir: &Path) -> Result<Self> {
        ModelIndex::from_file(&dir.join("model_index.json"))?;
        Ok(Self {
            unet: UNetConfig::from_file(&dir.join("unet").join("config.json"))?,
            vae: VaeConfig::from_file(&dir.join("vae").join("config.json"))?,
            text_encoder: TextEncoderConfig::from_file(
                &dir.join("text_encoder").join("config.json"),
            )?,
            scheduler: DdimConfig::from_file(&dir.join("scheduler").join("scheduler_config.json"))?,
        })
    }

    /// Stable Diffusion v1.4/v1.5 with the DDIM sampler; the configs for a single-file checkpoint.
    pub fn sd_v1_5() -> Self {
        Self {
            unet: UNetConfig::sd_v1_5(),
            vae: VaeConfig::sd_v1_5(),
            text_encoder: TextEncoderConfig::sd_v1_5(),
            scheduler: DdimConfig::sd_v1_5(),
        }
    }
}
