//! model_index.json: the pipeline's list of components, checked to be a Stable Diffusion 1.x
//! text-to-image pipeline whose parts this crate runs.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use serde_json::Value;

use super::json::{validated_from_file, validated_from_json, ConfigJson, Validator};
use super::scheduler::CONVERTIBLE_SCHEDULERS;
use crate::diffusion::error::Result;

/// A component entry: `[library, class]`, or `[null, null]` for an absent optional component.
pub type ComponentEntry = (Option<String>, Option<String>);

/// Every key `StableDiffusionPipeline.save_pretrained` writes to model_index.json.
#[derive(Debug, Clone, Deserialize)]
pub struct ModelIndexJson {
    /// `_class_name`, one of [`PIPELINE_CLASSES`].
    #[serde(rename = "_class_name")]
    pub class_name: String,
    /// `_diffusers_version`: the diffusers release that wrote the folder.
    #[serde(rename = "_diffusers_version", default)]
    pub diffusers_version: Option<String>,
    /// ["diffusers", "AutoencoderKL"].
    pub vae: ComponentEntry,
    /// ["transformers", "CLIPTextModel"].
    pub text_encoder: ComponentEntry,
    /// ["transformers", "CLIPTokenizer"] (or "CLIPTokenizerFast").
    pub tokenizer: ComponentEntry,
    /// ["diffusers", "UNet2DConditionModel"].
    pub unet: ComponentEntry,
    /// ["diffusers", a class in [`CONVERTIBLE_SCHEDULERS`]] (SD 1.x ships "PNDMScheduler").
    pub scheduler: ComponentEntry,
    /// The NSFW classifier; never run (optional).
    #[serde(default)]
    pub safety_checker: Option<ComponentEntry>,
    /// The safety checker's image preprocessor; never run (optional).
    #[serde(default)]
    pub feature_extractor: Option<ComponentEntry>,
    /// IP-Adapter image encoder; only absent (`[null, null]`) is run (optional).
    #[serde(default)]
    pub image_encoder: Option<ComponentEntry>,
    /// Whether diffusers warns without a safety checker; no effect here (optional).
    #[serde(default)]
    pub requires_safety_checker: Option<bool>,
    /// Every other key, checked against the metadata keys.
    #[serde(flatten)]
    pub other: BTreeMap<String, Value>,
}

/// The pipeline classes whose folders load: text to image, and InstructPix2Pix (the same parts,
/// its U-Net reading the source image's latents beside the noisy ones).
pub const PIPELINE_CLASSES: [&str; 2] = ["StableDiffusionPipeline", "StableDiffusionInstructPix2PixPipeline"];

impl ConfigJson for ModelIndexJson {
    const CLASS: &'static str = "StableDiffusionPipeline";
    const METADATA_KEYS: &'static [&'static str] = &["_name_or_path"];
    type Validated = ModelIndex;

    fn other_keys(&self) -> &BTreeMap<String, Value> {
        &self.other
    }

    fn validate(&self, source_name: &str) -> Result<ModelIndex> {
        let v = Validator::new(source_name);
        v.require(
            PIPELINE_CLASSES.contains(&self.class_name.as_str()),
            "_class_name",
            &self.class_name,
            PIPELINE_CLASSES.join(" or "),
        )?;
        let entry = |library: &str, class: &str| (Some(library.to_string()), Some(class.to_string()));
        v.require_eq("vae", &self.vae, &entry("diffusers", "AutoencoderKL"))?;
        v.require_eq("text_encoder", &self.text_encoder, &entry("transformers", "CLIPTextModel"))?;
        v.require_eq("unet", &self.unet, &entry("diffusers", "UNet2DConditionModel"))?;
        v.require(
            self.tokenizer == entry("transformers", "CLIPTokenizer")
                || self.tokenizer == entry("transformers", "CLIPTokenizerFast"),
            "tokenizer",
            &self.tokenizer,
            "[\"transformers\", \"CLIPTokenizer\"] or [\"transformers\", \"CLIPTokenizerFast\"]",
        )?;
        v.require(
            matches!(&self.scheduler, (Some(library), Some(class))
                if library == "diffusers" && CONVERTIBLE_SCHEDULERS.contains(&class.as_str())),
            "scheduler",
            &self.scheduler,
            format!(
                "[\"diffusers\", class] with a class whose config DDIM can take: {}",
                CONVERTIBLE_SCHEDULERS.join(", ")
            ),
        )?;
        let absent =
            |e: &Option<ComponentEntry>| e.as_ref().is_none_or(|(lib, class)| lib.is_none() && class.is_none());
        v.require(absent(&self.image_encoder), "image_encoder", &self.image_encoder, "[null, null]")?;
        Ok(ModelIndex {
            diffusers_version: self.diffusers_version.clone(),
            has_safety_checker: !absent(&self.safety_checker),
        })
    }
}

/// A validated model_index.json: the folder is an SD 1.x text-to-image pipeline.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelIndex {
    /// The diffusers release that wrote the folder, if recorded.
    pub diffusers_version: Option<String>,
    /// Whether the folder ships a safety checker (which is never run).
    pub has_safety_checker: bool,
}

impl ModelIndex {
    /// Reads and validates a model_index.json file.
    pub fn from_file(path: &Path) -> Result<Self> {
        validated_from_file::<ModelIndexJson>(path)
    }

    /// Parses and validates model_index.json text; `source_name` names it in errors.
    pub fn from_json(text: &str, source_name: &str) -> Result<Self> {
        validated_from_json::<ModelIndexJson>(text, source_name)
    }
}
