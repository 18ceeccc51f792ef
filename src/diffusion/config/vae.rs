//! vae/config.json: diffusers' `AutoencoderKL` config, read strictly and validated into the SD 1.x
//! VAE this crate runs.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use serde_json::Value;

use super::json::{validated_from_file, validated_from_json, ConfigJson, SampleSize, Validator};
use crate::diffusion::error::Result;

/// Every key `AutoencoderKL.save_pretrained` writes, as written (the diffusers default in brackets
/// applies when a key is absent). Values are validated by [`VaeConfig::from_json`].
#[derive(Debug, Clone, Deserialize)]
#[serde(default)]
pub struct AutoencoderKLJson {
    /// `_class_name` ("AutoencoderKL").
    #[serde(rename = "_class_name")]
    pub class_name: String,
    /// Image channels in (3).
    pub in_channels: usize,
    /// Image channels out (3).
    pub out_channels: usize,
    /// One type per level (`["DownEncoderBlock2D"]`; only DownEncoderBlock2D is run).
    pub down_block_types: Vec<String>,
    /// One type per level (`["UpDecoderBlock2D"]`; only UpDecoderBlock2D is run).
    pub up_block_types: Vec<String>,
    /// Channels per level (`[64]`; SD 1.x: `[128, 256, 512, 512]`).
    pub block_out_channels: Vec<usize>,
    /// ResNets per encoder level; decoder levels have one more (1; SD 1.x: 2).
    pub layers_per_block: usize,
    /// Activation (silu; only silu is run).
    pub act_fn: String,
    /// Latent channels (4).
    pub latent_channels: usize,
    /// GroupNorm groups (32).
    pub norm_num_groups: usize,
    /// Image side the model was trained at, in pixels (32; SD 1.x: 512).
    pub sample_size: SampleSize,
    /// Latent scale: the U-Net sees `scaling_factor × z` (0.18215).
    pub scaling_factor: f64,
    /// Latent shift before scaling (None; only None is run).
    pub shift_factor: Option<f64>,
    /// Per-channel latent mean (None; only None is run).
    pub latents_mean: Option<Vec<f64>>,
    /// Per-channel latent std (None; only None is run).
    pub latents_std: Option<Vec<f64>>,
    /// Run the VAE in f32 under half precision (true).
    pub force_upcast: bool,
    /// 1×1 convolution after the encoder (true; only true is run).
    pub use_quant_conv: bool,
    /// 1×1 convolution before the decoder (true; only true is run).
    pub use_post_quant_conv: bool,
    /// Self-attention in the mid blocks (true; only true is run).
    pub mid_block_add_attention: bool,
    /// Every other key, checked against the metadata keys.
    #[serde(flatten)]
    pub other: BTreeMap<String, Value>,
}

impl Default for AutoencoderKLJson {
    fn default() -> Self {
        Self {
            class_name: "AutoencoderKL".into(),
            in_channels: 3,
            out_channels: 3,
            down_block_types: vec!["DownEncoderBlock2D".into()],
            up_block_types: vec!["UpDecoderBlock2D".into()],
            block_out_channels: vec![64],
            layers_per_block: 1,
            act_fn: "silu".into(),
            latent_channels: 4,
            norm_num_groups: 32,
            sample_size: SampleSize::Square(32),
            scaling_factor: 0.18215,
            shift_factor: None,
            latents_mean: None,
            latents_std: None,
            force_upcast: true,
            use_quant_conv: true,
            use_post_quant_conv: true,
            mid_block_add_attention: true,
            other: BTreeMap::new(),
        }
    }
}

impl ConfigJson for AutoencoderKLJson {
    const CLASS: &'static str = "AutoencoderKL";
    const METADATA_KEYS: &'static [&'static str] = &["_diffusers_version", "_name_or_path"];
    type Validated = VaeConfig;

    fn other_keys(&self) -> &BTreeMap<String, Value> {
        &self.other
    }

    fn validate(&self, source_name: &str) -> Result<VaeConfig> {
        let v = Validator::new(source_name);
        v.require_eq("_class_name", &self.class_name, &"AutoencoderKL".to_string())?;
        let levels = self.block_out_channels.len();
        v.require(levels > 0, "block_out_channels", &self.block_out_channels, "at least one level")?;
        let one_per_level = |kind: &str| format!("{levels} × \"{kind}\", one per block_out_channels entry");
        v.require(
            self.down_block_types.len() == levels && self.down_block_types.iter().all(|t| t == "DownEncoderBlock2D"),
            "down_block_types",
            &self.down_block_types,
            one_per_level("DownEncoderBlock2D"),
        )?;
        v.require(
            self.up_block_types.len() == levels && self.up_block_types.iter().all(|t| t == "UpDecoderBlock2D"),
            "up_block_types",
            &self.up_block_types,
            one_per_level("UpDecoderBlock2D"),
        )?;
        v.require_eq("act_fn", &self.act_fn, &"silu".to_string())?;
        v.require_eq("shift_factor", &self.shift_factor, &None)?;
        v.require_eq("latents_mean", &self.latents_mean, &None)?;
        v.require_eq("latents_std", &self.latents_std, &None)?;
        v.require_eq("use_quant_conv", &self.use_quant_conv, &true)?;
        v.require_eq("use_post_quant_conv", &self.use_post_quant_conv, &true)?;
        v.require_eq("mid_block_add_attention", &self.mid_block_add_attention, &true)?;
        v.require(
            self.scaling_factor.is_finite() && self.scaling_factor > 0.0,
            "scaling_factor",
            &self.scaling_factor,
            "a positive number",
        )?;
        for &c in &self.block_out_channels {
            v.positive("block_out_channels", c)?;
        }
        v.groups_divide("norm_num_groups", self.norm_num_groups, &self.block_out_channels)?;
        Ok(VaeConfig {
            in_channels: v.positive("in_channels", self.in_channels)?,
            out_channels: v.positive("out_channels", self.out_channels)?,
            latent_channels: v.positive("latent_channels", self.latent_channels)?,
            block_out_channels: self.block_out_channels.clone(),
            layers_per_block: v.positive("layers_per_block", self.layers_per_block)?,
            norm_num_groups: self.norm_num_groups,
            sample_size: self.sample_size.height_width(),
            scaling_factor: self.scaling_factor as f32,
            force_upcast: self.force_upcast,
        })
    }
}

/// The SD 1.x VAE (diffusers `AutoencoderKL`), validated. Encoder level i has `layers_per_block`
/// ResNets and, except the last, a stride-2 downsampler; decoder level i (lowest resolution first)
/// uses the reversed channels, `layers_per_block + 1` ResNets and, except the last, a 2× upsampler;
/// both mid blocks are ResNet, single-head self-attention, ResNet.
#[derive(Debug, Clone, PartialEq)]
pub struct VaeConfig {
    /// Image channels in (default 3).
    pub in_channels: usize,
    /// Image channels out (default 3).
    pub out_channels: usize,
    /// Latent channels (default 4).
    pub latent_channels: usize,
    /// Channels per encoder level, highest resolution first (SD 1.x: [128, 256, 512, 512]).
    pub block_out_channels: Vec<usize>,
    /// ResNets per encoder level; decoder levels have one more (SD 1.x: 2).
    pub layers_per_block: usize,
    /// GroupNorm groups everywhere, epsilon 1e-6 as in diffusers (default 32).
    pub norm_num_groups: usize,
    /// Image size the model was trained at, (height, width) in pixels; informational (SD 1.x: 512).
    pub sample_size: (usize, usize),
    /// Latent scale: U-Net latents = `scaling_factor × z`, decoder input = latents / scaling_factor
    /// (default 0.18215).
    pub scaling_factor: f32,
    /// Whether a half-precision pipeline still runs this VAE in f32 (default true: SD 1.x's VAE
    /// overflows f16 in its decoder's last levels).
    pub force_upcast: bool,
}

impl VaeConfig {
    /// Reads and validates a vae/config.json file.
    pub fn from_file(path: &Path) -> Result<Self> {
        validated_from_file::<AutoencoderKLJson>(path)
    }

    /// Parses and validates config text; `source_name` names it in errors.
    pub fn from_json(text: &str, source_name: &str) -> Result<Self> {
        validated_from_json::<AutoencoderKLJson>(text, source_name)
    }

    /// The VAE of Stable Diffusion v1.4 and v1.5 (vae/config.json).
    pub fn sd_v1_5() -> Self {
        Self {
            in_channels: 3,
            out_channels: 3,
            latent_channels: 4,
            block_out_channels: vec![128, 256, 512, 512],
            layers_per_block: 2,
            norm_num_groups: 32,
            sample_size: (512, 512),
            scaling_factor: 0.18215,
            force_upcast: true,
        }
    }
}
