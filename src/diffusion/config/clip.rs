//! A transformers `CLIPModel` folder's configs: config.json (`CLIPConfig`, with its text and
//! vision towers' configs inside) and preprocessor_config.json (`CLIPImageProcessor`), read
//! strictly and validated into what [`crate::diffusion::clip::ClipModel`] runs.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use serde_json::Value;

use super::json::{parse_validated, validated_from_file, ConfigJson, Validator};
use super::text_encoder::{clip_activation, ClipTextConfigJson, TextEncoderConfig};
use crate::diffusion::error::{DiffusionError, Result};
use crate::ops::Activation;

/// `PretrainedConfig`'s generic keys that a `CLIPModel` folder's configs carry (provenance,
/// dtype, output switches); none changes the model's output.
const METADATA_KEYS: &[&str] = &[
    "_name_or_path",
    "_commit_hash",
    "_attn_implementation",
    "_attn_implementation_autoset",
    "transformers_version",
    "torch_dtype",
    "dtype",
    "use_bfloat16",
    "torchscript",
    "return_dict",
    "output_hidden_states",
    "output_attentions",
    "pruned_heads",
    "tie_word_embeddings",
    "chunk_size_feed_forward",
    "is_encoder_decoder",
    "is_decoder",
    "id2label",
    "label2id",
    "problem_type",
    "initializer_factor",
    "initializer_range",
    "text_config_dict",
    "vision_config_dict",
];

/// Every key of `CLIPConfig` (transformers' default in brackets).
#[derive(Debug, Clone, Deserialize)]
#[serde(default)]
pub struct ClipConfigJson {
    /// "clip".
    pub model_type: String,
    /// Model classes the weights were saved from (["CLIPModel"]).
    pub architectures: Option<Vec<String>>,
    /// The text tower's `CLIPTextConfig`.
    pub text_config: Value,
    /// The vision tower's `CLIPVisionConfig`.
    pub vision_config: Value,
    /// Width of the shared embedding space both projections map to (512).
    pub projection_dim: usize,
    /// The initial log of the logit scale, training only; the weights hold the trained value (2.6592).
    pub logit_scale_init_value: f64,
    /// Every other key, checked against the metadata keys.
    #[serde(flatten)]
    pub other: BTreeMap<String, Value>,
}

impl Default for ClipConfigJson {
    fn default() -> Self {
        Self {
            model_type: "clip".into(),
            architectures: None,
            text_config: Value::Object(Default::default()),
            vision_config: Value::Object(Default::default()),
            projection_dim: 512,
            logit_scale_init_value: 2.6592,
            other: BTreeMap::new(),
        }
    }
}

/// Every key of `CLIPVisionConfig` (transformers' default in brackets).
#[derive(Debug, Clone, Deserialize)]
#[serde(default)]
pub struct ClipVisionConfigJson {
    /// "clip_vision_model".
    pub model_type: String,
    /// Transformer width (768).
    pub hidden_size: usize,
    /// MLP width (3072).
    pub intermediate_size: usize,
    /// Width of the projection, read from the outer config instead (512).
    pub projection_dim: Option<usize>,
    /// Transformer layers (12).
    pub num_hidden_layers: usize,
    /// Attention heads (12).
    pub num_attention_heads: usize,
    /// Input channels (3).
    pub num_channels: usize,
    /// Side of the square input in pixels (224).
    pub image_size: usize,
    /// Side of a square patch in pixels (32).
    pub patch_size: usize,
    /// MLP activation (quick_gelu; quick_gelu or gelu).
    pub hidden_act: String,
    /// LayerNorm epsilon (1e-5).
    pub layer_norm_eps: f64,
    /// Attention dropout probability; inactive at inference (0.0).
    pub attention_dropout: f64,
    /// Dropout probability written by older transformers; inactive at inference (0.0).
    pub dropout: f64,
    /// Every other key, checked against the metadata keys.
    #[serde(flatten)]
    pub other: BTreeMap<String, Value>,
}

impl Default for ClipVisionConfigJson {
    fn default() -> Self {
        Self {
            model_type: "clip_vision_model".into(),
            hidden_size: 768,
            intermediate_size: 3072,
            projection_dim: Some(512),
            num_hidden_layers: 12,
            num_attention_heads: 12,
            num_channels: 3,
            image_size: 224,
            patch_size: 32,
            hidden_act: "quick_gelu".into(),
            layer_norm_eps: 1e-5,
            attention_dropout: 0.0,
            dropout: 0.0,
            other: BTreeMap::new(),
        }
    }
}

/// CLIP's vision tower (transformers `CLIPVisionTransformer`), validated.
#[derive(Debug, Clone, PartialEq)]
pub struct VisionConfig {
    /// Transformer width (default 768).
    pub hidden_size: usize,
    /// MLP width (default 3072).
    pub intermediate_size: usize,
    /// Transformer layers (default 12).
    pub num_hidden_layers: usize,
    /// Attention heads, dividing the width (default 12).
    pub num_attention_heads: usize,
    /// Input channels (default 3).
    pub num_channels: usize,
    /// Side of the square input in pixels, a multiple of the patch side (default 224).
    pub image_size: usize,
    /// Side of a patch in pixels (default 32).
    pub patch_size: usize,
    /// LayerNorm epsilon (default 1e-5).
    pub layer_norm_eps: f32,
    /// The MLP's activation (default quick_gelu).
    pub activation: Activation,
}

impl VisionConfig {
    /// Patches per image: (image_size / patch_size)².
    pub fn patches(&self) -> usize {
        (self.image_size / self.patch_size).pow(2)
    }
}

/// Which text position the pooled text output is read from, as transformers' `CLIPTextTransformer`
/// picks it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TextPooling {
    /// The first position holding the largest id (configs with the legacy `eos_token_id` 2; in
    /// CLIP's vocabulary the end token has the largest id).
    LargestId,
    /// The first position holding this end-token id.
    FirstId(u32),
}

/// A `CLIPModel`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipConfig {
    /// The text tower.
    pub text: TextEncoderConfig,
    /// The vision tower.
    pub vision: VisionConfig,
    /// Width of the shared embedding space (default 512).
    pub projection_dim: usize,
    /// Where the pooled text output is read.
    pub pooling: TextPooling,
}

impl ConfigJson for ClipConfigJson {
    const CLASS: &'static str = "CLIPConfig";
    const METADATA_KEYS: &'static [&'static str] = METADATA_KEYS;
    type Validated = ClipConfig;

    fn other_keys(&self) -> &BTreeMap<String, Value> {
        &self.other
    }

    fn validate(&self, source_name: &str) -> Result<ClipConfig> {
        let v = Validator::new(source_name);
        v.model_class(&self.model_type, "clip", self.architectures.as_ref(), "CLIPModel")?;
        let text_source = format!("{source_name} (text_config)");
        let (raw_text, text) = parse_validated::<ClipTextConfigJson>(&self.text_config.to_string(), &text_source)?;
        let pooling = match raw_text.eos_token_id.as_u64() {
            Some(2) => TextPooling::LargestId,
            Some(id) => TextPooling::FirstId(id as u32),
            None => {
                return Err(Validator::new(&text_source).unsupported(
                    "eos_token_id",
                    &raw_text.eos_token_id,
                    "one token id",
                ))
            }
        };
        let vision_source = format!("{source_name} (vision_config)");
        let (_, vision) = parse_validated::<ClipVisionConfigJson>(&self.vision_config.to_string(), &vision_source)?;
        Ok(ClipConfig { text, vision, projection_dim: v.positive("projection_dim", self.projection_dim)?, pooling })
    }
}

impl ConfigJson for ClipVisionConfigJson {
    const CLASS: &'static str = "CLIPVisionConfig";
    const METADATA_KEYS: &'static [&'static str] = METADATA_KEYS;
    type Validated = VisionConfig;

    fn other_keys(&self) -> &BTreeMap<String, Value> {
        &self.other
    }

    fn validate(&self, source_name: &str) -> Result<VisionConfig> {
        let v = Validator::new(source_name);
        v.require_eq("model_type", &self.model_type, &"clip_vision_model".to_string())?;
        let hidden_size = v.positive("hidden_size", self.hidden_size)?;
        let heads = v.heads("num_attention_heads", self.num_attention_heads, hidden_size)?;
        let patch_size = v.positive("patch_size", self.patch_size)?;
        let image_size = v.positive("image_size", self.image_size)?;
        v.require(image_size % patch_size == 0, "image_size", &image_size, format!("a multiple of {patch_size}"))?;
        Ok(VisionConfig {
            hidden_size,
            intermediate_size: v.positive("intermediate_size", self.intermediate_size)?,
            num_hidden_layers: v.positive("num_hidden_layers", self.num_hidden_layers)?,
            num_attention_heads: heads,
            num_channels: v.positive("num_channels", self.num_channels)?,
            image_size,
            patch_size,
            layer_norm_eps: v.epsilon("layer_norm_eps", self.layer_norm_eps)?,
            activation: clip_activation(&v, &self.hidden_act)?,
        })
    }
}

impl ClipConfig {
    /// Reads and validates a `CLIPModel` folder's config.json.
    pub fn from_file(path: &Path) -> Result<Self> {
        validated_from_file::<ClipConfigJson>(path)
    }
}

/// A size given as one number or as an object, as `CLIPImageProcessor` configs of either age write it.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum SizeJson {
    /// One number (older configs).
    One(usize),
    /// `{"shortest_edge": n}` or `{"height": h, "width": w}`.
    Keys(BTreeMap<String, usize>),
}

/// Every key of a `CLIPImageProcessor`'s preprocessor_config.json (transformers' default in brackets).
#[derive(Debug, Clone, Deserialize)]
#[serde(default)]
pub struct ClipImageProcessorJson {
    /// Whether to resize ([true]).
    pub do_resize: bool,
    /// The shortest edge after resizing ({"shortest_edge": 224}).
    pub size: SizeJson,
    /// PIL's resampling filter (3, bicubic; only bicubic is run).
    pub resample: u32,
    /// Whether to crop the centre ([true]).
    pub do_center_crop: bool,
    /// The crop ({"height": 224, "width": 224}).
    pub crop_size: SizeJson,
    /// Whether to rescale ([true]).
    pub do_rescale: bool,
    /// The rescale factor (1/255).
    pub rescale_factor: f64,
    /// Whether to normalise ([true]).
    pub do_normalize: bool,
    /// Per-channel mean (OpenAI CLIP's).
    pub image_mean: Vec<f64>,
    /// Per-channel std (OpenAI CLIP's).
    pub image_std: Vec<f64>,
    /// Whether to convert to RGB ([true]); images are read as RGB either way.
    pub do_convert_rgb: bool,
    /// Every other key (provenance), accepted.
    #[serde(flatten)]
    pub other: BTreeMap<String, Value>,
}

impl Default for ClipImageProcessorJson {
    fn default() -> Self {
        Self {
            do_resize: true,
            size: SizeJson::Keys([("shortest_edge".to_string(), 224)].into()),
            resample: 3,
            do_center_crop: true,
            crop_size: SizeJson::Keys([("height".to_string(), 224), ("width".to_string(), 224)].into()),
            do_rescale: true,
            rescale_factor: 1.0 / 255.0,
            do_normalize: true,
            image_mean: vec![0.48145466, 0.4578275, 0.40821073],
            image_std: vec![0.26862954, 0.26130258, 0.27577711],
            do_convert_rgb: true,
            other: BTreeMap::new(),
        }
    }
}

/// What `CLIPImageProcessor` does to an image, validated: resize the shortest edge (bicubic, as
/// PIL does it), crop the centre, then x · rescale, then (x − mean) / std per channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Preprocess {
    /// The shortest edge after resizing, or None for no resize.
    pub shortest_edge: Option<usize>,
    /// The crop (height, width), or None for no crop.
    pub crop: Option<(usize, usize)>,
    /// The factor on the u8 values, applied in f64 as NumPy does (1 when not rescaling).
    pub rescale: f64,
    /// Per-channel mean subtracted (0 when not normalising).
    pub mean: [f32; 3],
    /// Per-channel std divided by (1 when not normalising).
    pub std: [f32; 3],
}

impl ConfigJson for ClipImageProcessorJson {
    const CLASS: &'static str = "CLIPImageProcessor";
    const METADATA_KEYS: &'static [&'static str] =
        &["image_processor_type", "feature_extractor_type", "processor_class", "default_to_square"];
    type Validated = Preprocess;

    fn other_keys(&self) -> &BTreeMap<String, Value> {
        &self.other
    }

    fn validate(&self, source_name: &str) -> Result<Preprocess> {
        let v = Validator::new(source_name);
        v.require_eq("resample", &self.resample, &3)?;
        let shortest_edge = match &self.size {
            SizeJson::One(n) => *n,
            SizeJson::Keys(keys) => *keys
                .get("shortest_edge")
                .ok_or_else(|| v.unsupported("size", &keys, "{\"shortest_edge\": n} or one number"))?,
        };
        let crop = match &self.crop_size {
            SizeJson::One(n) => (*n, *n),
            SizeJson::Keys(keys) => match (keys.get("height"), keys.get("width")) {
                (Some(&h), Some(&w)) => (h, w),
                _ => return Err(v.unsupported("crop_size", &keys, "{\"height\": h, \"width\": w} or one number")),
            },
        };
        let three = |key: &str, values: &[f64]| -> Result<[f32; 3]> {
            v.require(values.len() == 3 && values.iter().all(|x| x.is_finite()), key, &values, "three numbers")?;
            Ok([values[0] as f32, values[1] as f32, values[2] as f32])
        };
        let std = three("image_std", &self.image_std)?;
        v.require(std.iter().all(|&s| s > 0.0), "image_std", &self.image_std, "positive numbers")?;
        Ok(Preprocess {
            shortest_edge: self.do_resize.then_some(v.positive("size", shortest_edge)?),
            crop: self.do_center_crop.then_some(crop),
            rescale: if self.do_rescale { self.rescale_factor } else { 1.0 },
            mean: if self.do_normalize { three("image_mean", &self.image_mean)? } else { [0.0; 3] },
            std: if self.do_normalize { std } else { [1.0; 3] },
        })
    }
}

impl Preprocess {
    /// Reads and validates a preprocessor_config.json.
    pub fn from_file(path: &Path) -> Result<Self> {
        validated_from_file::<ClipImageProcessorJson>(path)
    }
}

/// Reads both configs of a `CLIPModel` folder; a missing preprocessor config is an error naming it.
pub fn read_clip_folder(dir: &Path) -> Result<(ClipConfig, Preprocess)> {
    let preprocessor = dir.join("preprocessor_config.json");
    if !preprocessor.is_file() {
        return Err(DiffusionError::io(
            &preprocessor,
            std::io::Error::new(std::io::ErrorKind::NotFound, "a CLIP folder needs its preprocessor_config.json"),
        ));
    }
    Ok((ClipConfig::from_file(&dir.join("config.json"))?, Preprocess::from_file(&preprocessor)?))
}
