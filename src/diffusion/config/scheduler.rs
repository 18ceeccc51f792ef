//! scheduler/scheduler_config.json: diffusers' `DDIMScheduler` config, read strictly and validated
//! into the noise schedule and sampling options the DDIM scheduler runs.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use serde_json::Value;

use super::json::{validated_from_json, ConfigJson, Validator};
use crate::diffusion::error::{Cause, DiffusionError, Result};

/// Scheduler classes whose configs hold a noise schedule DDIM runs as is: diffusers'
/// `KarrasDiffusionSchedulers`, the classes `DDIMScheduler.from_config` declares compatible.
/// Published SD 1.x folders ship `PNDMScheduler`; others ship Euler, LMS or DPM-Solver configs.
pub const CONVERTIBLE_SCHEDULERS: &[&str] = &[
    "DDIMScheduler",
    "DDPMScheduler",
    "PNDMScheduler",
    "LMSDiscreteScheduler",
    "EulerDiscreteScheduler",
    "HeunDiscreteScheduler",
    "EulerAncestralDiscreteScheduler",
    "DPMSolverMultistepScheduler",
    "DPMSolverSinglestepScheduler",
    "KDPM2DiscreteScheduler",
    "KDPM2AncestralDiscreteScheduler",
    "DEISMultistepScheduler",
    "UniPCMultistepScheduler",
    "DPMSolverSDEScheduler",
    "EDMEulerScheduler",
];

/// The key diffusers uses to list the config keys a scheduler took from its own defaults
/// (absent from the file it was built from); `from_config` treats them as absent.
const USED_DEFAULTS_KEY: &str = "_use_default_values";

/// The DDIM keys that shape the schedule and the step; a converted config that lacks one is
/// reported, since DDIM's default may differ from the other class's.
const SCHEDULE_KEYS: &[&str] = &[
    "num_train_timesteps",
    "beta_start",
    "beta_end",
    "beta_schedule",
    "trained_betas",
    "clip_sample",
    "set_alpha_to_one",
    "steps_offset",
    "prediction_type",
    "timestep_spacing",
];

/// Which scheduler config a [`DdimConfig`] was built from: DDIM's own, or another class's
/// converted as diffusers' `DDIMScheduler.from_config` converts it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchedulerOrigin {
    /// The `_class_name` of the file ("DDIMScheduler" when it is DDIM's own).
    pub class: String,
    /// Keys of the other class that DDIM has no use for, ignored as diffusers ignores them.
    pub ignored_keys: Vec<String>,
    /// Keys of the schedule the file lacks, which took DDIM's defaults (e.g. `clip_sample`:
    /// true, `set_alpha_to_one`: true, as in diffusers).
    pub defaulted_keys: Vec<String>,
}

impl SchedulerOrigin {
    /// A DDIM config read as DDIM's own.
    pub fn native() -> Self {
        Self { class: "DDIMScheduler".into(), ignored_keys: Vec::new(), defaulted_keys: Vec::new() }
    }

    /// One line for the log when the config was converted; None for DDIM's own.
    pub fn note(&self) -> Option<String> {
        (self.class != "DDIMScheduler").then(|| {
            let list = |what: &str, keys: &[String]| {
                if keys.is_empty() {
                    String::new()
                } else {
                    format!("; {what} {}", keys.join(", "))
                }
            };
            format!(
                "scheduler: {} config run as DDIMScheduler, as diffusers' DDIMScheduler.from_config does{}{}",
                self.class,
                list("DDIM defaults for", &self.defaulted_keys),
                list("ignored", &self.ignored_keys)
            )
        })
    }
}

/// Every key `DDIMScheduler.save_pretrained` writes, as written (the diffusers default in brackets
/// applies when a key is absent). Values are validated by [`DdimConfig::from_json`].
#[derive(Debug, Clone, Deserialize)]
#[serde(default)]
pub struct DdimSchedulerJson {
    /// `_class_name` ("DDIMScheduler"; only this is run).
    #[serde(rename = "_class_name")]
    pub class_name: String,
    /// Diffusion steps the model was trained with (1000).
    pub num_train_timesteps: usize,
    /// First beta (0.0001; SD 1.x: 0.00085).
    pub beta_start: f64,
    /// Last beta (0.02; SD 1.x: 0.012).
    pub beta_end: f64,
    /// "linear" or "scaled_linear" (linear; SD 1.x: scaled_linear).
    pub beta_schedule: String,
    /// Explicit betas, one per training step, overriding the schedule (None).
    pub trained_betas: Option<Vec<f64>>,
    /// Clamp the predicted x0 to ±clip_sample_range (true; SD 1.x: false).
    pub clip_sample: bool,
    /// Use ᾱ = 1 past the last step instead of ᾱ₀ (true; SD 1.x: false).
    pub set_alpha_to_one: bool,
    /// Added to every "leading" timestep (0; SD 1.x: 1).
    pub steps_offset: usize,
    /// "epsilon", "v_prediction" or "sample" (epsilon).
    pub prediction_type: String,
    /// Dynamic thresholding of x0 (false; only false is run).
    pub thresholding: bool,
    /// Percentile of dynamic thresholding; unused without it (0.995).
    pub dynamic_thresholding_ratio: f64,
    /// Clamp range of clip_sample (1.0).
    pub clip_sample_range: f64,
    /// Upper bound of dynamic thresholding; unused without it (1.0).
    pub sample_max_value: f64,
    /// "leading", "trailing" or "linspace" (leading).
    pub timestep_spacing: String,
    /// Rescale betas to zero terminal SNR (false; only false is run).
    pub rescale_betas_zero_snr: bool,
    /// Every other key, checked against the metadata keys.
    #[serde(flatten)]
    pub other: BTreeMap<String, Value>,
}

impl Default for DdimSchedulerJson {
    fn default() -> Self {
        Self {
            class_name: "DDIMScheduler".into(),
            num_train_timesteps: 1000,
            beta_start: 0.0001,
            beta_end: 0.02,
            beta_schedule: "linear".into(),
            trained_betas: None,
            clip_sample: true,
            set_alpha_to_one: true,
            steps_offset: 0,
            prediction_type: "epsilon".into(),
            thresholding: false,
            dynamic_thresholding_ratio: 0.995,
            clip_sample_range: 1.0,
            sample_max_value: 1.0,
            timestep_spacing: "leading".into(),
            rescale_betas_zero_snr: false,
            other: BTreeMap::new(),
        }
    }
}

impl ConfigJson for DdimSchedulerJson {
    const CLASS: &'static str = "DDIMScheduler";
    /// Version metadata, and `skip_prk_steps`: SD 1.x ships a PNDMScheduler config, and diffusers
    /// keeps that key when such a config is turned into a DDIM one; DDIM has no use for it.
    const METADATA_KEYS: &'static [&'static str] = &["_diffusers_version", "_name_or_path", "skip_prk_steps"];
    type Validated = DdimConfig;

    fn other_keys(&self) -> &BTreeMap<String, Value> {
        &self.other
    }

    fn validate(&self, source_name: &str) -> Result<DdimConfig> {
        let v = Validator::new(source_name);
        v.require(
            self.class_name == "DDIMScheduler",
            "_class_name",
            &self.class_name,
            "\"DDIMScheduler\" (other schedulers' configs are converted before validation)",
        )?;
        v.require_eq("thresholding", &self.thresholding, &false)?;
        v.require_eq("rescale_betas_zero_snr", &self.rescale_betas_zero_snr, &false)?;
        let steps = self.num_train_timesteps;
        v.require(steps >= 2, "num_train_timesteps", &steps, "at least 2")?;
        let betas = match (&self.trained_betas, self.beta_schedule.as_str()) {
            (Some(betas), _) => {
                v.require(
                    betas.len() == steps && betas.iter().all(|b| *b > 0.0 && *b < 1.0),
                    "trained_betas",
                    betas,
                    format!("{steps} values (num_train_timesteps), each in (0, 1)"),
                )?;
                BetaSchedule::Trained(betas.clone())
            }
            (None, schedule @ ("linear" | "scaled_linear")) => {
                let (start, end) = (self.beta_start, self.beta_end);
                let in_range = |b: f64| b > 0.0 && b < 1.0;
                v.require(in_range(start), "beta_start", &start, "a value in (0, 1)")?;
                v.require(in_range(end) && end >= start, "beta_end", &end, "a value in [beta_start, 1)")?;
                if schedule == "linear" {
                    BetaSchedule::Linear { start, end }
                } else {
                    BetaSchedule::ScaledLinear { start, end }
                }
            }
            (None, other) => return Err(v.unsupported("beta_schedule", &other, "\"linear\" or \"scaled_linear\"")),
        };
        let prediction_type = match self.prediction_type.as_str() {
            "epsilon" => PredictionType::Epsilon,
            "v_prediction" => PredictionType::VPrediction,
            "sample" => PredictionType::Sample,
            other => {
                return Err(v.unsupported("prediction_type", &other, "\"epsilon\", \"v_prediction\" or \"sample\""))
            }
        };
        let timestep_spacing = match self.timestep_spacing.as_str() {
            "leading" => TimestepSpacing::Leading,
            "trailing" => TimestepSpacing::Trailing,
            "linspace" => TimestepSpacing::Linspace,
            other => {
                return Err(v.unsupported("timestep_spacing", &other, "\"leading\", \"trailing\" or \"linspace\""))
            }
        };
        v.require(
            self.steps_offset < steps,
            "steps_offset",
            &self.steps_offset,
            format!("less than num_train_timesteps ({steps})"),
        )?;
        let clip_sample = if self.clip_sample {
            v.require(
                self.clip_sample_range.is_finite() && self.clip_sample_range > 0.0,
                "clip_sample_range",
                &self.clip_sample_range,
                "a positive number",
            )?;
            Some(self.clip_sample_range as f32)
        } else {
            None
        };
        Ok(DdimConfig {
            num_train_timesteps: steps,
            betas,
            clip_sample,
            set_alpha_to_one: self.set_alpha_to_one,
            steps_offset: self.steps_offset,
            prediction_type,
            timestep_spacing,
        })
    }
}

/// How the training betas are laid out over the training steps.
#[derive(Debug, Clone, PartialEq)]
pub enum BetaSchedule {
    /// β_t evenly spaced from `start` to `end`.
    Linear {
        /// β of the first training step.
        start: f64,
        /// β of the last training step.
        end: f64,
    },
    /// √β_t evenly spaced from √start to √end (latent diffusion's schedule).
    ScaledLinear {
        /// β of the first training step.
        start: f64,
        /// β of the last training step.
        end: f64,
    },
    /// One β per training step, as given.
    Trained(Vec<f64>),
}

/// What the model predicts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PredictionType {
    /// The added noise ε (SD 1.x).
    Epsilon,
    /// v = √ᾱ·ε − √(1−ᾱ)·x0 (SD 2.x 768 px).
    VPrediction,
    /// x0 itself.
    Sample,
}

/// How inference timesteps are picked from the training steps (Table 2 of "Common Diffusion Noise
/// Schedules and Sample Steps are Flawed").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimestepSpacing {
    /// k · (T div n) + steps_offset for k = n−1 … 0 (SD 1.x: 901, 801, … 1 for 10 steps).
    Leading,
    /// round(T − k · T/n) − 1 for k = 0 … n−1.
    Trailing,
    /// round(linspace(0, T−1, n)) in reverse.
    Linspace,
}

/// The DDIM scheduler's settings, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct DdimConfig {
    /// Training diffusion steps T (default 1000).
    pub num_train_timesteps: usize,
    /// Training betas (SD 1.x: scaled_linear from 0.00085 to 0.012).
    pub betas: BetaSchedule,
    /// Clamp range for the predicted x0: Some(r) clamps to [−r, r], None leaves it (SD 1.x: None).
    pub clip_sample: Option<f32>,
    /// ᾱ past the last step is 1 when true, ᾱ₀ when false (SD 1.x: false).
    pub set_alpha_to_one: bool,
    /// Added to every leading-spaced timestep (SD 1.x: 1).
    pub steps_offset: usize,
    /// What the model predicts (default epsilon).
    pub prediction_type: PredictionType,
    /// How inference timesteps are spaced (default leading).
    pub timestep_spacing: TimestepSpacing,
}

impl DdimConfig {
    /// Reads and validates a scheduler/scheduler_config.json file of any class in
    /// [`CONVERTIBLE_SCHEDULERS`].
    pub fn from_file(path: &Path) -> Result<Self> {
        Ok(Self::read_file(path)?.0)
    }

    /// Parses and validates config text; `source_name` names it in errors.
    pub fn from_json(text: &str, source_name: &str) -> Result<Self> {
        Ok(Self::read_json(text, source_name)?.0)
    }

    /// [`DdimConfig::from_file`] with the class the file was written for.
    pub fn read_file(path: &Path) -> Result<(Self, SchedulerOrigin)> {
        let text = std::fs::read_to_string(path).map_err(|e| DiffusionError::io(path, e))?;
        Self::read_json(&text, &path.display().to_string())
    }

    /// [`DdimConfig::from_json`] with the class the text was written for. DDIM's own config is
    /// read strictly (an unknown key is an error); another class's is converted the way
    /// `DDIMScheduler.from_config` converts it: DDIM's keys keep their values, keys the file
    /// lacks (or lists as defaults taken) get DDIM's defaults, and the other class's keys are
    /// ignored.
    pub fn read_json(text: &str, source_name: &str) -> Result<(Self, SchedulerOrigin)> {
        let syntax = |source: Cause| DiffusionError::ConfigSyntax {
            source_name: source_name.to_string(),
            class: DdimSchedulerJson::CLASS,
            source,
        };
        let mut map = match serde_json::from_str::<Value>(text).map_err(|e| syntax(e.into()))? {
            Value::Object(map) => map,
            _ => return Err(syntax("the file is not a JSON object".into())),
        };
        let class = match map.get("_class_name") {
            None => DdimSchedulerJson::CLASS.to_string(),
            Some(Value::String(class)) => class.clone(),
            Some(other) => return Err(syntax(format!("`_class_name` is {other}, not a string").into())),
        };
        if !CONVERTIBLE_SCHEDULERS.contains(&class.as_str()) {
            return Err(Validator::new(source_name).unsupported(
                "_class_name",
                &class,
                format!("a scheduler whose config DDIM can take: {}", CONVERTIBLE_SCHEDULERS.join(", ")),
            ));
        }
        if let Some(Value::Array(defaults)) = map.remove(USED_DEFAULTS_KEY) {
            for key in defaults.iter().filter_map(Value::as_str) {
                map.remove(key);
            }
        }
        if class == DdimSchedulerJson::CLASS {
            let config = validated_from_json::<DdimSchedulerJson>(&Value::Object(map).to_string(), source_name)?;
            return Ok((config, SchedulerOrigin::native()));
        }
        let defaulted_keys =
            SCHEDULE_KEYS.iter().filter(|key| !map.contains_key(**key)).map(|key| key.to_string()).collect();
        map.insert("_class_name".into(), Value::String(DdimSchedulerJson::CLASS.into()));
        let mut raw: DdimSchedulerJson = serde_json::from_value(Value::Object(map)).map_err(|e| syntax(e.into()))?;
        let ignored_keys: Vec<String> = std::mem::take(&mut raw.other)
            .into_keys()
            .filter(|key| !DdimSchedulerJson::METADATA_KEYS.contains(&key.as_str()) && !key.starts_with('_'))
            .collect();
        Ok((raw.validate(source_name)?, SchedulerOrigin { class, ignored_keys, defaulted_keys }))
    }

    /// DDIM with Stable Diffusion v1.x's training schedule, as diffusers' pipelines run it.
    pub fn sd_v1_5() -> Self {
        Self {
            num_train_timesteps: 1000,
            betas: BetaSchedule::ScaledLinear { start: 0.00085, end: 0.012 },
            clip_sample: None,
            set_alpha_to_one: false,
            steps_offset: 1,
            prediction_type: PredictionType::Epsilon,
            timestep_spacing: TimestepSpacing::Leading,
        }
    }
}
