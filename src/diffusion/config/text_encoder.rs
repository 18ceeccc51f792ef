//! text_encoder/config.json: transformers' `CLIPTextConfig`, read strictly and validated into the
//! CLIP text transformer of SD 1.x (also the text tower of a `CLIPModel`, see [`super::clip`]).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use serde_json::Value;

use super::json::{validated_from_file, validated_from_json, ConfigJson, Validator};
use crate::diffusion::error::Result;
use crate::ops::Activation;

/// Every key of `CLIPTextConfig` (the transformers default in brackets applies when a key is
/// absent); the generic `PretrainedConfig` keys are accepted as metadata. Values are validated by
/// [`TextEncoderConfig::from_json`].
#[derive(Debug, Clone, Deserialize)]
#[serde(default)]
pub struct ClipTextConfigJson {
    /// "clip_text_model" (only this is run).
    pub model_type: String,
    /// Model classes the weights were saved from (["CLIPTextModel"]).
    pub architectures: Option<Vec<String>>,
    /// Token embedding rows (49408).
    pub vocab_size: usize,
    /// Transformer width (512; SD 1.x: 768).
    pub hidden_size: usize,
    /// MLP width (2048; SD 1.x: 3072).
    pub intermediate_size: usize,
    /// Width of the pooled projection, unused by the text model (512).
    pub projection_dim: Option<usize>,
    /// Transformer layers (12).
    pub num_hidden_layers: usize,
    /// Attention heads (8; SD 1.x: 12).
    pub num_attention_heads: usize,
    /// Position embedding rows, at least the 77-token context (77).
    pub max_position_embeddings: usize,
    /// MLP activation (quick_gelu; quick_gelu or gelu).
    pub hidden_act: String,
    /// LayerNorm epsilon (1e-5).
    pub layer_norm_eps: f64,
    /// Attention dropout probability; inactive at inference (0.0).
    pub attention_dropout: f64,
    /// Dropout probability written by older transformers; inactive at inference (0.0).
    pub dropout: f64,
    /// Weight-init std, training only (0.02).
    pub initializer_range: f64,
    /// Weight-init scale, training only (1.0).
    pub initializer_factor: f64,
    /// Padding token id, unused by the text model (1).
    pub pad_token_id: Value,
    /// Start token id, unused by the text model (49406).
    pub bos_token_id: Value,
    /// End token id(s), used only for the pooled output (49407).
    pub eos_token_id: Value,
    /// Every other key, checked against the metadata keys.
    #[serde(flatten)]
    pub other: BTreeMap<String, Value>,
}

impl Default for ClipTextConfigJson {
    fn default() -> Self {
        Self {
            model_type: "clip_text_model".into(),
            architectures: None,
            vocab_size: 49408,
            hidden_size: 512,
            intermediate_size: 2048,
            projection_dim: Some(512),
            num_hidden_layers: 12,
            num_attention_heads: 8,
            max_position_embeddings: 77,
            hidden_act: "quick_gelu".into(),
            layer_norm_eps: 1e-5,
            attention_dropout: 0.0,
            dropout: 0.0,
            initializer_range: 0.02,
            initializer_factor: 1.0,
            pad_token_id: Value::from(1),
            bos_token_id: Value::from(49406),
            eos_token_id: Value::from(49407),
            other: BTreeMap::new(),
        }
    }
}

impl ConfigJson for ClipTextConfigJson {
    const CLASS: &'static str = "CLIPTextConfig";
    /// `PretrainedConfig`'s generic keys of transformers 4.x and 5.x (provenance, dtype, output and
    /// fine-tuning switches, generation defaults): none of them changes the text model's output.
    const METADATA_KEYS: &'static [&'static str] = &[
        "_name_or_path",
        "_commit_hash",
        "_attn_implementation",
        "_attn_implementation_autoset",
        "gradient_checkpointing",
        "use_cache",
        "transformers_version",
        "torch_dtype",
        "dtype",
        "use_bfloat16",
        "torchscript",
        "tf_legacy_loss",
        "return_dict",
        "output_hidden_states",
        "output_attentions",
        "pruned_heads",
        "tie_word_embeddings",
        "chunk_size_feed_forward",
        "is_encoder_decoder",
        "is_decoder",
        "cross_attention_hidden_size",
        "add_cross_attention",
        "tie_encoder_decoder",
        "finetuning_task",
        "id2label",
        "label2id",
        "problem_type",
        "tokenizer_class",
        "prefix",
        "sep_token_id",
        "decoder_start_token_id",
        "task_specific_params",
        "max_length",
        "min_length",
        "do_sample",
        "early_stopping",
        "num_beams",
        "num_beam_groups",
        "diversity_penalty",
        "temperature",
        "top_k",
        "top_p",
        "typical_p",
        "repetition_penalty",
        "length_penalty",
        "no_repeat_ngram_size",
        "encoder_no_repeat_ngram_size",
        "bad_words_ids",
        "num_return_sequences",
        "output_scores",
        "return_dict_in_generate",
        "forced_bos_token_id",
        "forced_eos_token_id",
        "remove_invalid_values",
        "exponential_decay_length_penalty",
        "suppress_tokens",
        "begin_suppress_tokens",
    ];
    type Validated = TextEncoderConfig;

    fn other_keys(&self) -> &BTreeMap<String, Value> {
        &self.other
    }

    fn validate(&self, source_name: &str) -> Result<TextEncoderConfig> {
        let v = Validator::new(source_name);
        v.model_class(&self.model_type, "clip_text_model", self.architectures.as_ref(), "CLIPTextModel")?;
        let activation = clip_activation(&v, &self.hidden_act)?;
        let hidden_size = v.positive("hidden_size", self.hidden_size)?;
        let heads = v.heads("num_attention_heads", self.num_attention_heads, hidden_size)?;
        v.require(
            self.max_position_embeddings >= crate::diffusion::tokenizer::CONTEXT_LENGTH,
            "max_position_embeddings",
            &self.max_position_embeddings,
            "at least the 77-token context",
        )?;
        Ok(TextEncoderConfig {
            vocab_size: v.positive("vocab_size", self.vocab_size)?,
            hidden_size,
            intermediate_size: v.positive("intermediate_size", self.intermediate_size)?,
            num_hidden_layers: v.positive("num_hidden_layers", self.num_hidden_layers)?,
            num_attention_heads: heads,
            max_position_embeddings: self.max_position_embeddings,
            layer_norm_eps: v.epsilon("layer_norm_eps", self.layer_norm_eps)?,
            activation,
        })
    }
}

/// CLIP's MLP activation named by `hidden_act`: quick_gelu (OpenAI's models) or gelu (the exact
/// erf form, as LAION's models use).
pub(crate) fn clip_activation(v: &Validator<'_>, hidden_act: &str) -> Result<Activation> {
    match hidden_act {
        "quick_gelu" => Ok(Activation::QuickGelu),
        "gelu" => Ok(Activation::GeluErf),
        other => Err(v.unsupported("hidden_act", &other, "quick_gelu or gelu")),
    }
}

/// The CLIP text transformer of SD 1.x (transformers `CLIPTextModel`), validated: pre-LayerNorm
/// layers with causal self-attention and a quick_gelu MLP, then a final LayerNorm.
#[derive(Debug, Clone, PartialEq)]
pub struct TextEncoderConfig {
    /// Token embedding rows (default 49408).
    pub vocab_size: usize,
    /// Transformer width, also the width of the text embeddings the U-Net reads (SD 1.x: 768).
    pub hidden_size: usize,
    /// MLP width (SD 1.x: 3072).
    pub intermediate_size: usize,
    /// Transformer layers (default 12).
    pub num_hidden_layers: usize,
    /// Attention heads; each has hidden_size / heads channels (SD 1.x: 12).
    pub num_attention_heads: usize,
    /// Position embedding rows, at least 77 (default 77).
    pub max_position_embeddings: usize,
    /// LayerNorm epsilon (default 1e-5).
    pub layer_norm_eps: f32,
    /// The MLP's activation (default quick_gelu; SD 1.x: quick_gelu).
    pub activation: Activation,
}

impl TextEncoderConfig {
    /// Reads and validates a text_encoder/config.json file.
    pub fn from_file(path: &Path) -> Result<Self> {
        validated_from_file::<ClipTextConfigJson>(path)
    }

    /// Parses and validates config text; `source_name` names it in errors.
    pub fn from_json(text: &str, source_name: &str) -> Result<Self> {
        validated_from_json::<ClipTextConfigJson>(text, source_name)
    }

    /// The text encoder of Stable Diffusion v1.4 and v1.5 (OpenAI CLIP ViT-L/14's text tower).
    pub fn sd_v1_5() -> Self {
        Self {
            vocab_size: 49408,
            hidden_size: 768,
            intermediate_size: 3072,
            num_hidden_layers: 12,
            num_attention_heads: 12,
            max_position_embeddings: 77,
            layer_norm_eps: 1e-5,
            activation: Activation::QuickGelu,
        }
    }
}
