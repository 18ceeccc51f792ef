//! scheduler/scheduler_config.json: diffusers' `DDIMScheduler` config, read strictly and validated
//! into the noise schedule and sampling options the DDIM scheduler runs.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use serde_json::Value;

use super::json::{validated_from_file, validated_from_json, ConfigJson, Validator};
use crate::diffusion::error::Result;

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
            "\"DDIMScheduler\"; DDIM reuses any SD 1.x noise schedule, so for a PNDMScheduler or \
             other scheduler config set `_class_name` to \"DDIMScheduler\" here and the scheduler \
             entry of model_index.json to [\"diffusers\", \"DDIMScheduler\"]",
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
    /// Reads and validates a scheduler/scheduler_config.json file.
    pub fn from_file(path: &Path) -> Result<Self> {
        validated_from_file::<DdimSchedulerJson>(path)
    }

    /// Parses and validates config text; `source_name` names it in errors.
    pub fn from_json(text: &str, source_name: &str) -> Result<Self> {
        validated_from_json::<DdimSchedulerJson>(text, source_name)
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
