//! unet/config.json: diffusers' `UNet2DConditionModel` config, read strictly and validated into the
//! SD 1.x U-Net this crate runs.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::json::{validated_from_file, validated_from_json, ConfigJson, OneOrPerBlock, SampleSize, Validator};
use crate::diffusion::error::Result;

/// Every key `UNet2DConditionModel.save_pretrained` writes, as written (the diffusers default in
/// brackets applies when a key is absent). Values are validated by [`UNetConfig::from_json`].
#[derive(Debug, Clone, Deserialize)]
#[serde(default)]
pub struct UNet2DConditionModelJson {
    /// `_class_name` ("UNet2DConditionModel").
    #[serde(rename = "_class_name")]
    pub class_name: String,
    /// Latent side the model was trained at, in latent pixels (None; 64 for SD 1.x = 512 px).
    pub sample_size: Option<SampleSize>,
    /// Latent channels in (4).
    pub in_channels: usize,
    /// Channels out: epsilon or v has the latent's channels (4).
    pub out_channels: usize,
    /// Map the input from [0, 1] to [-1, 1] first (false; only false is run).
    pub center_input_sample: bool,
    /// Timestep embedding as [cos, sin] instead of [sin, cos] (true).
    pub flip_sin_to_cos: bool,
    /// Shift of the frequency denominator in the timestep embedding (0).
    pub freq_shift: f64,
    /// One type per resolution level ([CrossAttnDownBlock2D ×3, DownBlock2D]).
    pub down_block_types: Vec<String>,
    /// Middle block type (UNetMidBlock2DCrossAttn).
    pub mid_block_type: Option<String>,
    /// One type per level, deepest first ([UpBlock2D, CrossAttnUpBlock2D ×3]).
    pub up_block_types: Vec<String>,
    /// Self-attention replaced by cross-attention (false; only false is run).
    pub only_cross_attention: OneOrPerBlock<bool>,
    /// Channels per level ([320, 640, 1280, 1280]).
    pub block_out_channels: Vec<usize>,
    /// ResNet layers per down block; up blocks have one more (2; one value only).
    pub layers_per_block: OneOrPerBlock<usize>,
    /// Padding of the stride-2 downsampling convolutions, in pixels (1; only 1 is run).
    pub downsample_padding: usize,
    /// Output scale of the middle block's ResNets (1.0).
    pub mid_block_scale_factor: f64,
    /// Dropout probability; inactive at inference (0.0).
    pub dropout: f64,
    /// Activation (silu; only silu is run).
    pub act_fn: String,
    /// GroupNorm groups (32).
    pub norm_num_groups: Option<usize>,
    /// GroupNorm epsilon (1e-5).
    pub norm_eps: f64,
    /// Width of the text embeddings attended to (1280; 768 for SD 1.x; one value only).
    pub cross_attention_dim: OneOrPerBlock<usize>,
    /// Transformer blocks per attention layer (1; only 1 is run).
    pub transformer_layers_per_block: Value,
    /// Per-up-block transformer depth override (None; only None is run).
    pub reverse_transformer_layers_per_block: Option<Value>,
    /// Projection of the text embeddings before cross-attention (None; only None is run).
    pub encoder_hid_dim: Option<usize>,
    /// Kind of that projection (None; only None is run).
    pub encoder_hid_dim_type: Option<String>,
    /// Number of attention heads (despite the name), once or per down block (8).
    pub attention_head_dim: OneOrPerBlock<usize>,
    /// Must stay unset: diffusers refuses it and reads heads from `attention_head_dim` (None).
    pub num_attention_heads: Option<OneOrPerBlock<usize>>,
    /// Two cross-attentions per transformer (false; only false is run).
    pub dual_cross_attention: bool,
    /// Linear proj_in/proj_out (SD 2.x) instead of 1×1 convolutions (SD 1.x) (false).
    pub use_linear_projection: bool,
    /// Class embedding added to the time embedding (None; only None is run).
    pub class_embed_type: Option<String>,
    /// Extra conditioning embedding (None; only None is run).
    pub addition_embed_type: Option<String>,
    /// Width of that embedding's time input (None; only None is run).
    pub addition_time_embed_dim: Option<usize>,
    /// Number of class labels for a class embedding (None; only None is run).
    pub num_class_embeds: Option<usize>,
    /// Attention scores in f32 under half precision (false); this crate keeps scores in f32.
    pub upcast_attention: bool,
    /// How the time embedding enters the ResNets (default; only "default", an added bias, is run).
    pub resnet_time_scale_shift: String,
    /// Activation on the time embedding inside each ResNet (false; only false is run).
    pub resnet_skip_time_act: bool,
    /// ResNet output scale (1.0; only 1.0 is run).
    pub resnet_out_scale_factor: f64,
    /// Timestep embedding kind (positional; only positional is run).
    pub time_embedding_type: String,
    /// Time embedding width (None = 4 × `block_out_channels[0]`; only None is run).
    pub time_embedding_dim: Option<usize>,
    /// Activation after the time embedding (None; only None is run).
    pub time_embedding_act_fn: Option<String>,
    /// Activation after the time MLP (None; only None is run).
    pub timestep_post_act: Option<String>,
    /// Guidance-embedding input width (None; only None is run).
    pub time_cond_proj_dim: Option<usize>,
    /// Kernel of conv_in, in pixels (3; only 3 is run).
    pub conv_in_kernel: usize,
    /// Kernel of conv_out, in pixels (3; only 3 is run).
    pub conv_out_kernel: usize,
    /// Input width of a projection class embedding (None; only None is run).
    pub projection_class_embeddings_input_dim: Option<usize>,
    /// Attention variant (default; only "default" is run).
    pub attention_type: String,
    /// Concatenate the class embedding instead of adding it (false; only false is run).
    pub class_embeddings_concat: bool,
    /// Middle block without self-attention (None; only None or false is run).
    pub mid_block_only_cross_attention: Option<bool>,
    /// Normalisation of the cross-attention context (None; only None is run).
    pub cross_attention_norm: Option<String>,
    /// Heads of the text-time addition embedding; unused without one (64).
    pub addition_embed_type_num_heads: usize,
    /// Every other key, checked against the metadata keys.
    #[serde(flatten)]
    pub other: BTreeMap<String, Value>,
}

impl Default for UNet2DConditionModelJson {
    fn default() -> Self {
        let names = |list: &[&str]| list.iter().map(|s| s.to_string()).collect();
        Self {
            class_name: "UNet2DConditionModel".into(),
            sample_size: None,
            in_channels: 4,
            out_channels: 4,
            center_input_sample: false,
            flip_sin_to_cos: true,
            freq_shift: 0.0,
            down_block_types: names(&[
                "CrossAttnDownBlock2D",
                "CrossAttnDownBlock2D",
                "CrossAttnDownBlock2D",
                "DownBlock2D",
            ]),
            mid_block_type: Some("UNetMidBlock2DCrossAttn".into()),
            up_block_types: names(&["UpBlock2D", "CrossAttnUpBlock2D", "CrossAttnUpBlock2D", "CrossAttnUpBlock2D"]),
            only_cross_attention: OneOrPerBlock::One(false),
            block_out_channels: vec![320, 640, 1280, 1280],
            layers_per_block: OneOrPerBlock::One(2),
            downsample_padding: 1,
            mid_block_scale_factor: 1.0,
            dropout: 0.0,
            act_fn: "silu".into(),
            norm_num_groups: Some(32),
            norm_eps: 1e-5,
            cross_attention_dim: OneOrPerBlock::One(1280),
            transformer_layers_per_block: Value::from(1),
            reverse_transformer_layers_per_block: None,
            encoder_hid_dim: None,
            encoder_hid_dim_type: None,
            attention_head_dim: OneOrPerBlock::One(8),
            num_attention_heads: None,
            dual_cross_attention: false,
            use_linear_projection: false,
            class_embed_type: None,
            addition_embed_type: None,
            addition_time_embed_dim: None,
            num_class_embeds: None,
            upcast_attention: false,
            resnet_time_scale_shift: "default".into(),
            resnet_skip_time_act: false,
            resnet_out_scale_factor: 1.0,
            time_embedding_type: "positional".into(),
            time_embedding_dim: None,
            time_embedding_act_fn: None,
            timestep_post_act: None,
            time_cond_proj_dim: None,
            conv_in_kernel: 3,
            conv_out_kernel: 3,
            projection_class_embeddings_input_dim: None,
            attention_type: "default".into(),
            class_embeddings_concat: false,
            mid_block_only_cross_attention: None,
            cross_attention_norm: None,
            addition_embed_type_num_heads: 64,
            other: BTreeMap::new(),
        }
    }
}

impl ConfigJson for UNet2DConditionModelJson {
    const CLASS: &'static str = "UNet2DConditionModel";
    const METADATA_KEYS: &'static [&'static str] = &["_diffusers_version", "_name_or_path"];
    type Validated = UNetConfig;

    fn other_keys(&self) -> &BTreeMap<String, Value> {
        &self.other
    }

    fn validate(&self, source_name: &str) -> Result<UNetConfig> {
        let v = Validator::new(source_name);
        v.require_eq("_class_name", &self.class_name, &"UNet2DConditionModel".to_string())?;
        self.reject_unsupported_features(&v)?;

        let blocks = self.block_out_channels.len();
        v.require(blocks > 0, "block_out_channels", &self.block_out_channels, "at least one level")?;
        for &c in &self.block_out_channels {
            v.positive("block_out_channels", c)?;
        }
        let down_block_types = self
            .down_block_types
            .iter()
            .map(|name| match name.as_str() {
                "CrossAttnDownBlock2D" => Ok(DownBlockType::CrossAttnDownBlock2D),
                "DownBlock2D" => Ok(DownBlockType::DownBlock2D),
                _ => Err(v.unsupported("down_block_types", name, "\"CrossAttnDownBlock2D\" or \"DownBlock2D\"")),
            })
            .collect::<Result<Vec<_>>>()?;
        let up_block_types = self
            .up_block_types
            .iter()
            .map(|name| match name.as_str() {
                "CrossAttnUpBlock2D" => Ok(UpBlockType::CrossAttnUpBlock2D),
                "UpBlock2D" => Ok(UpBlockType::UpBlock2D),
                _ => Err(v.unsupported("up_block_types", name, "\"CrossAttnUpBlock2D\" or \"UpBlock2D\"")),
            })
            .collect::<Result<Vec<_>>>()?;
        let one_per_level = format!("{blocks} entries, one per block_out_channels entry");
        v.require(down_block_types.len() == blocks, "down_block_types", &self.down_block_types, &one_per_level)?;
        v.require(up_block_types.len() == blocks, "up_block_types", &self.up_block_types, &one_per_level)?;

        let layers_per_block = match self.layers_per_block {
            OneOrPerBlock::One(n) => v.positive("layers_per_block", n)?,
            ref list => return Err(v.unsupported("layers_per_block", list, "one integer for all blocks")),
        };
        let cross_attention_dim = match self.cross_attention_dim {
            OneOrPerBlock::One(n) => v.positive("cross_attention_dim", n)?,
            ref list => return Err(v.unsupported("cross_attention_dim", list, "one integer for all blocks")),
        };
        let attention_heads = v.per_block("attention_head_dim", &self.attention_head_dim, blocks)?;
        let norm_num_groups = self
            .norm_num_groups
            .ok_or_else(|| v.unsupported("norm_num_groups", &self.norm_num_groups, "a group count"))?;
        v.groups_divide("norm_num_groups", norm_num_groups, &self.block_out_channels)?;

        let config = UNetConfig {
            sample_size: self.sample_size.map(SampleSize::height_width),
            in_channels: v.positive("in_channels", self.in_channels)?,
            out_channels: v.positive("out_channels", self.out_channels)?,
            flip_sin_to_cos: self.flip_sin_to_cos,
            freq_shift: self.freq_shift as f32,
            down_block_types,
            up_block_types,
            block_out_channels: self.block_out_channels.clone(),
            layers_per_block,
            attention_heads,
            cross_attention_dim,
            use_linear_projection: self.use_linear_projection,
            norm_num_groups,
            norm_eps: self.norm_eps as f32,
            mid_block_scale_factor: self.mid_block_scale_factor as f32,
            upcast_attention: self.upcast_attention,
        };
        check_heads_divide_channels(&v, &config, &self.attention_head_dim)?;
        Ok(config)
    }
}

/// A down block (diffusers `CrossAttnDownBlock2D` / `DownBlock2D`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum DownBlockType {
    /// ResNets each followed by a transformer (self- and cross-attention).
    CrossAttnDownBlock2D,
    /// ResNets only.
    DownBlock2D,
}

/// An up block (diffusers `CrossAttnUpBlock2D` / `UpBlock2D`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum UpBlockType {
    /// ResNets each followed by a transformer (self- and cross-attention).
    CrossAttnUpBlock2D,
    /// ResNets only.
    UpBlock2D,
}

impl DownBlockType {
    /// Whether the block holds attention layers.
    pub fn has_attention(self) -> bool {
        self == Self::CrossAttnDownBlock2D
    }
}

impl UpBlockType {
    /// Whether the block holds attention layers.
    pub fn has_attention(self) -> bool {
        self == Self::CrossAttnUpBlock2D
    }
}

/// The SD 1.x U-Net architecture, validated: only what the model code needs, every value supported.
#[derive(Debug, Clone, PartialEq)]
pub struct UNetConfig {
    /// Latent sample size the model was trained at, (height, width) in latent pixels; informational
    /// (default None; SD 1.x: 64×64, i.e. 512×512 images).
    pub sample_size: Option<(usize, usize)>,
    /// Latent channels in (default 4).
    pub in_channels: usize,
    /// Prediction channels out (default 4).
    pub out_channels: usize,
    /// Timestep embedding order [cos, sin] when true, [sin, cos] when false (default true).
    pub flip_sin_to_cos: bool,
    /// Frequency shift of the timestep embedding: frequencies are
    /// exp(−ln(10000)·i / (half − freq_shift)) (default 0).
    pub freq_shift: f32,
    /// Down block kinds, highest resolution first (SD 1.x: three cross-attention blocks, then one plain).
    pub down_block_types: Vec<DownBlockType>,
    /// Up block kinds, lowest resolution first (SD 1.x: one plain block, then three cross-attention).
    pub up_block_types: Vec<UpBlockType>,
    /// Output channels of each down block; up block i uses the reversed list (default [320, 640, 1280, 1280]).
    pub block_out_channels: Vec<usize>,
    /// ResNets per down block; every up block has one more (default 2).
    pub layers_per_block: usize,
    /// Attention heads per down block (diffusers' `attention_head_dim`, which in SD 1.x is the number
    /// of heads); the mid block uses the last entry and up block i entry `len − 1 − i` (default 8).
    pub attention_heads: Vec<usize>,
    /// Width of the text embeddings that cross-attention reads (default 1280; SD 1.x: 768).
    pub cross_attention_dim: usize,
    /// Linear proj_in/proj_out on [B, h·w, C] when true, 1×1 convolutions on [B, C, h, w] when false
    /// (default false; SD 1.x: false).
    pub use_linear_projection: bool,
    /// GroupNorm groups in every ResNet, transformer input norm and the output norm (default 32).
    pub norm_num_groups: usize,
    /// GroupNorm epsilon (default 1e-5).
    pub norm_eps: f32,
    /// Output scale of the mid block's ResNets: out = (skip + h) / factor (default 1.0).
    pub mid_block_scale_factor: f32,
    /// The checkpoint asks for f32 attention scores under half precision (default false); the f32
    /// path computes scores in f32 either way.
    pub upcast_attention: bool,
}

impl UNetConfig {
    /// Reads and validates a unet/config.json file.
    pub fn from_file(path: &Path) -> Result<Self> {
        validated_from_file::<UNet2DConditionModelJson>(path)
    }

    /// Parses and validates config text; `source_name` names it in errors.
    pub fn from_json(text: &str, source_name: &str) -> Result<Self> {
        validated_from_json::<UNet2DConditionModelJson>(text, source_name)
    }

    /// The U-Net of Stable Diffusion v1.4 and v1.5 (runwayml / CompVis unet/config.json).
    pub fn sd_v1_5() -> Self {
        Self {
            sample_size: Some((64, 64)),
            in_channels: 4,
            out_channels: 4,
            flip_sin_to_cos: true,
            freq_shift: 0.0,
            down_block_types: vec![
                DownBlockType::CrossAttnDownBlock2D,
                DownBlockType::CrossAttnDownBlock2D,
                DownBlockType::CrossAttnDownBlock2D,
                DownBlockType::DownBlock2D,
            ],
            up_block_types: vec![
                UpBlockType::UpBlock2D,
                UpBlockType::CrossAttnUpBlock2D,
                UpBlockType::CrossAttnUpBlock2D,
                UpBlockType::CrossAttnUpBlock2D,
            ],
            block_out_channels: vec![320, 640, 1280, 1280],
            layers_per_block: 2,
            attention_heads: vec![8; 4],
            cross_attention_dim: 768,
            use_linear_projection: false,
            norm_num_groups: 32,
            norm_eps: 1e-5,
            mid_block_scale_factor: 1.0,
            upcast_attention: false,
        }
    }

    /// Width of the timestep embedding: 4 × `block_out_channels[0]` (1280 in SD 1.x).
    pub fn time_embed_dim(&self) -> usize {
        4 * self.block_out_channels[0]
    }

    /// Attention heads of the mid block. Panics if `attention_heads` is empty, which validation
    /// never returns.
    pub fn mid_block_heads(&self) -> usize {
        *self.attention_heads.last().expect("validated: at least one block")
    }

    /// Attention heads of up block `index` (0 = lowest resolution).
    pub fn up_block_heads(&self, index: usize) -> usize {
        self.attention_heads[self.attention_heads.len() - 1 - index]
    }
}

impl UNet2DConditionModelJson {
    /// Rejects every diffusers option that changes the network away from SD 1.x.
    fn reject_unsupported_features(&self, v: &Validator) -> Result<()> {
        v.require_eq("mid_block_type", &self.mid_block_type, &Some("UNetMidBlock2DCrossAttn".into()))?;
        v.require_eq("center_input_sample", &self.center_input_sample, &false)?;
        let no_only_cross = match &self.only_cross_attention {
            OneOrPerBlock::One(flag) => !flag,
            OneOrPerBlock::PerBlock(flags) => flags.iter().all(|f| !f),
        };
        v.require(no_only_cross, "only_cross_attention", &self.only_cross_attention, "false")?;
        v.require_eq("downsample_padding", &self.downsample_padding, &1)?;
        v.require_eq("act_fn", &self.act_fn, &"silu".to_string())?;
        let one = Value::from(1);
        let single_transformer = match &self.transformer_layers_per_block {
            Value::Array(list) => list.iter().all(|n| *n == one),
            n => *n == one,
        };
        v.require(
            single_transformer,
            "transformer_layers_per_block",
            &self.transformer_layers_per_block,
            "1 (or a list of 1s)",
        )?;
        v.require_eq("reverse_transformer_layers_per_block", &self.reverse_transformer_layers_per_block, &None)?;
        v.require_eq("encoder_hid_dim", &self.encoder_hid_dim, &None)?;
        v.require_eq("encoder_hid_dim_type", &self.encoder_hid_dim_type, &None)?;
        v.require_eq("num_attention_heads", &self.num_attention_heads, &None)?;
        v.require_eq("dual_cross_attention", &self.dual_cross_attention, &false)?;
        v.require_eq("class_embed_type", &self.class_embed_type, &None)?;
        v.require_eq("addition_embed_type", &self.addition_embed_type, &None)?;
        v.require_eq("addition_time_embed_dim", &self.addition_time_embed_dim, &None)?;
        v.require_eq("num_class_embeds", &self.num_class_embeds, &None)?;
        v.require_eq("resnet_time_scale_shift", &self.resnet_time_scale_shift, &"default".to_string())?;
        v.require_eq("resnet_skip_time_act", &self.resnet_skip_time_act, &false)?;
        v.require_eq("resnet_out_scale_factor", &self.resnet_out_scale_factor, &1.0)?;
        v.require_eq("time_embedding_type", &self.time_embedding_type, &"positional".to_string())?;
        v.require_eq("time_embedding_dim", &self.time_embedding_dim, &None)?;
        v.require_eq("time_embedding_act_fn", &self.time_embedding_act_fn, &None)?;
        v.require_eq("timestep_post_act", &self.timestep_post_act, &None)?;
        v.require_eq("time_cond_proj_dim", &self.time_cond_proj_dim, &None)?;
        v.require_eq("conv_in_kernel", &self.conv_in_kernel, &3)?;
        v.require_eq("conv_out_kernel", &self.conv_out_kernel, &3)?;
        v.require_eq("projection_class_embeddings_input_dim", &self.projection_class_embeddings_input_dim, &None)?;
        v.require_eq("attention_type", &self.attention_type, &"default".to_string())?;
        v.require_eq("class_embeddings_concat", &self.class_embeddings_concat, &false)?;
        v.require(
            self.mid_block_only_cross_attention != Some(true),
            "mid_block_only_cross_attention",
            &self.mid_block_only_cross_attention,
            "null or false",
        )?;
        v.require_eq("cross_attention_norm", &self.cross_attention_norm, &None)
    }
}

/// Every attention layer splits its block's channels evenly over its heads.
fn check_heads_divide_channels(v: &Validator, config: &UNetConfig, raw: &OneOrPerBlock<usize>) -> Result<()> {
    let channels = &config.block_out_channels;
    let last = channels.len() - 1;
    let mut sites: Vec<(usize, usize)> = Vec::new();
    for (i, kind) in config.down_block_types.iter().enumerate() {
        if kind.has_attention() {
            sites.push((config.attention_heads[i], channels[i]));
        }
    }
    sites.push((config.mid_block_heads(), channels[last]));
    for (i, kind) in config.up_block_types.iter().enumerate() {
        if kind.has_attention() {
            sites.push((config.up_block_heads(i), channels[last - i]));
        }
    }
    for (heads, width) in sites {
        v.require(
            heads > 0 && width % heads == 0,
            "attention_head_dim",
            raw,
            format!("head counts that divide their block's channels ({heads} heads for {width} channels)"),
        )?;
    }
    Ok(())
}
