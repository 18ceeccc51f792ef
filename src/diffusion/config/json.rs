//! Reading a component's config.json strictly: every key is either a field of the raw serde type or
//! a known piece of metadata, and anything else is an error naming the key and the file.

use std::collections::BTreeMap;
use std::path::Path;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::diffusion::error::{DiffusionError, Result};

/// A raw config type: serde fields for the keys that shape the model, plus a catch-all map that
/// collects every other key so it can be checked against the class's metadata keys.
pub(crate) trait ConfigJson: DeserializeOwned {
    /// The diffusers/transformers class whose `save_pretrained` writes this file.
    const CLASS: &'static str;
    /// Keys the class writes that carry no architecture (versions, provenance, training-only
    /// settings); they are accepted and ignored.
    const METADATA_KEYS: &'static [&'static str];
    /// The typed config that validation produces.
    type Validated;
    /// The keys that matched no field.
    fn other_keys(&self) -> &BTreeMap<String, Value>;
    /// Checks every value against what the model code runs; errors name `source_name`.
    fn validate(&self, source_name: &str) -> Result<Self::Validated>;
}

/// Reads, parses and validates the config file at `path` as `T`.
pub(crate) fn validated_from_file<T: ConfigJson>(path: &Path) -> Result<T::Validated> {
    let text = std::fs::read_to_string(path).map_err(|e| DiffusionError::io(path, e))?;
    validated_from_json::<T>(&text, &path.display().to_string())
}

/// Parses and validates config text as `T`; `source_name` names it in errors.
pub(crate) fn validated_from_json<T: ConfigJson>(text: &str, source_name: &str) -> Result<T::Validated> {
    parse_config::<T>(text, source_name)?.validate(source_name)
}

/// Parses and validates config text as `T`, keeping the raw keys beside the typed config.
pub(crate) fn parse_validated<T: ConfigJson>(text: &str, source_name: &str) -> Result<(T, T::Validated)> {
    let raw = parse_config::<T>(text, source_name)?;
    let validated = raw.validate(source_name)?;
    Ok((raw, validated))
}

/// Parses `text` as `T`, naming `source_name` in every error.
fn parse_config<T: ConfigJson>(text: &str, source_name: &str) -> Result<T> {
    let raw: T = serde_json::from_str(text).map_err(|e| DiffusionError::ConfigSyntax {
        source_name: source_name.to_string(),
        class: T::CLASS,
        source: e.into(),
    })?;
    let unknown: Vec<String> =
        raw.other_keys().keys().filter(|key| !T::METADATA_KEYS.contains(&key.as_str())).cloned().collect();
    if unknown.is_empty() {
        Ok(raw)
    } else {
        Err(DiffusionError::UnknownConfigKeys { source_name: source_name.to_string(), class: T::CLASS, keys: unknown })
    }
}

/// A value that diffusers accepts either once for the whole model or once per block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OneOrPerBlock<T> {
    /// The same value for every block.
    One(T),
    /// One value per down block, in down-block order.
    PerBlock(Vec<T>),
}

/// Turns raw values into typed ones, naming the file in every rejection.
pub(crate) struct Validator<'a> {
    source_name: &'a str,
}

impl<'a> Validator<'a> {
    /// A validator whose errors name `source_name`.
    pub(crate) fn new(source_name: &'a str) -> Self {
        Self { source_name }
    }

    /// The error for `key` = `value`, which is not among `supported`.
    pub(crate) fn unsupported(
        &self,
        key: &str,
        value: &impl Serialize,
        supported: impl Into<String>,
    ) -> DiffusionError {
        DiffusionError::UnsupportedConfig {
            source_name: self.source_name.to_string(),
            key: key.to_string(),
            value: serde_json::to_string(value).unwrap_or_else(|_| "<unprintable>".to_string()),
            supported: supported.into(),
        }
    }

    /// Accepts `value` only when it equals `only`, the one value this implementation runs.
    pub(crate) fn require_eq<T: PartialEq + Serialize>(&self, key: &str, value: &T, only: &T) -> Result<()> {
        if value == only {
            Ok(())
        } else {
            let shown = serde_json::to_string(only).unwrap_or_default();
            Err(self.unsupported(key, value, format!("only {shown}")))
        }
    }

    /// Accepts `value` only when `ok` holds; `supported` describes the accepted values.
    pub(crate) fn require(
        &self,
        ok: bool,
        key: &str,
        value: &impl Serialize,
        supported: impl Into<String>,
    ) -> Result<()> {
        if ok {
            Ok(())
        } else {
            Err(self.unsupported(key, value, supported))
        }
    }

    /// A transformers config's `model_type`, which must be `model_type`, and its optional
    /// `architectures`, which must all name `class`.
    pub(crate) fn model_class(
        &self,
        found_type: &String,
        model_type: &str,
        architectures: Option<&Vec<String>>,
        class: &str,
    ) -> Result<()> {
        self.require_eq("model_type", found_type, &model_type.to_string())?;
        match architectures {
            Some(names) => {
                self.require(names.iter().all(|a| a == class), "architectures", names, format!("[\"{class}\"]"))
            }
            None => Ok(()),
        }
    }

    /// An attention head count: positive and a divisor of the `width` it splits.
    pub(crate) fn heads(&self, key: &str, heads: usize, width: usize) -> Result<usize> {
        let heads = self.positive(key, heads)?;
        self.require(width.is_multiple_of(heads), key, &heads, format!("a divisor of the width {width}"))?;
        Ok(heads)
    }

    /// A norm's epsilon: finite and positive.
    pub(crate) fn epsilon(&self, key: &str, value: f64) -> Result<f32> {
        self.require(value.is_finite() && value > 0.0, key, &value, "a positive number")?;
        Ok(value as f32)
    }

    /// A count that must be at least one.
    pub(crate) fn positive(&self, key: &str, value: usize) -> Result<usize> {
        self.require(value > 0, key, &value, "a positive integer")?;
        Ok(value)
    }

    /// Expands a once-or-per-block value to exactly `blocks` values.
    pub(crate) fn per_block<T: Clone + Serialize>(
        &self,
        key: &str,
        value: &OneOrPerBlock<T>,
        blocks: usize,
    ) -> Result<Vec<T>> {
        match value {
            OneOrPerBlock::One(v) => Ok(vec![v.clone(); blocks]),
            OneOrPerBlock::PerBlock(list) if list.len() == blocks => Ok(list.clone()),
            OneOrPerBlock::PerBlock(_) => {
                Err(self.unsupported(key, value, format!("one value, or a list of {blocks} (one per down block)")))
            }
        }
    }

    /// Checks that group normalisation with `groups` groups divides every channel count.
    pub(crate) fn groups_divide(&self, key: &str, groups: usize, channels: &[usize]) -> Result<()> {
        self.positive(key, groups)?;
        match channels.iter().find(|&&c| c % groups != 0) {
            None => Ok(()),
            Some(c) => Err(self.unsupported(
                key,
                &groups,
                format!("a group count that divides every block's channels ({c} is not divisible)"),
            )),
        }
    }
}

/// A model's native sample size: one side for a square, or `[height, width]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SampleSize {
    /// A square of this side.
    Square(usize),
    /// `[height, width]`.
    HeightWidth([usize; 2]),
}

impl SampleSize {
    /// `(height, width)`.
    pub fn height_width(self) -> (usize, usize) {
        match self {
            Self::Square(side) => (side, side),
            Self::HeightWidth([h, w]) => (h, w),
        }
    }
}
