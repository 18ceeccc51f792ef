//! The output folder's contents: the trained U-Net and, when trained, text encoder, everything
//! else of the base folder copied unchanged, and the loss log, written into the folder the job
//! builds beside OUT and swaps in when complete ([`lfvoid_envs::output::swap_in_folder`]).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use super::step::StepReport;
use super::trainable::TrainableModels;
use crate::diffusion::component::Component;
use crate::diffusion::{DiffusionError, Result};
use crate::nn::{save_tensors, FileDType};
use crate::Tensor;
use lfvoid_envs::output::write_bytes;

/// The loss log's file name inside the output.
pub const TRAIN_LOG: &str = "train.jsonl";

/// One JSON line per step: step, loss, instance_loss, prior_loss, grad_norm, and in mixed
/// precision loss_scale and skipped.
#[derive(Debug, Default)]
pub struct TrainLog {
    lines: Vec<String>,
}

impl TrainLog {
    /// Appends the line of step `step` (counted from 1).
    pub fn push(&mut self, step: usize, report: &StepReport) {
        let line = serde_json::json!({
            "step": step,
            "loss": report.loss,
            "instance_loss": report.instance_loss,
            "prior_loss": report.prior_loss,
            "grad_norm": report.grad_norm,
        });
        let mut line = line.as_object().cloned().unwrap_or_default();
        if let Some(scale) = report.loss_scale {
            line.insert("loss_scale".into(), scale.into());
            line.insert("skipped".into(), report.skipped.into());
        }
        self.lines.push(serde_json::Value::Object(line).to_string());
    }

    /// The first `steps` lines of the log in `dir` (a resumed run continues after them). The
    /// job writes the log before each checkpoint, so it holds at least the checkpoint's steps.
    pub fn read(dir: &Path, steps: usize) -> Result<Self> {
        let path = dir.join(TRAIN_LOG);
        let text = std::fs::read_to_string(&path).map_err(DiffusionError::file(&path, "read the loss log"))?;
        let lines: Vec<String> = text.lines().take(steps).map(str::to_string).collect();
        if lines.len() < steps {
            let why = format!(
                "it holds {} lines but the checkpoint is at step {steps}; delete the partial folder to start over",
                lines.len()
            );
            return Err(DiffusionError::Blocked { path, doing: "resume the loss log", why });
        }
        Ok(Self { lines })
    }

    /// Writes the log to `dir`/train.jsonl, whole or not at all.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let text: String = self.lines.iter().map(|l| format!("{l}\n")).collect();
        Ok(write_bytes(&dir.join(TRAIN_LOG), text.as_bytes())?)
    }
}

/// Writes the trained models: the U-Net as `dir`/unet/diffusion_pytorch_model.safetensors
/// (diffusers' key names) and, when trained, the text encoder as
/// `dir`/text_encoder/model.safetensors (transformers' key names, spelled as in the base
/// folder), both float32.
pub fn write_models(dir: &Path, models: &TrainableModels) -> Result<()> {
    write_component(dir, Component::Unet, &models.unet_tensors())?;
    if models.text_encoder().is_none() {
        return Ok(());
    }
    write_component(dir, Component::TextEncoder, &models.text_encoder_tensors())
}

fn write_component(dir: &Path, component: Component, tensors: &BTreeMap<String, Tensor>) -> Result<()> {
    let folder = dir.join(component.dir_name());
    std::fs::create_dir_all(&folder).map_err(DiffusionError::file(&folder, "create the folder"))?;
    let path = folder.join(format!("{}.safetensors", component.file_stem()));
    let metadata = HashMap::from([("format".to_string(), "pt".to_string())]);
    Ok(save_tensors(&path, tensors, metadata, FileDType::F32)?)
}

/// Copies every file of the base folder `model` into `dir` byte for byte, except the weight
/// files of the `trained` components (replaced by the trained ones) and files already there.
pub fn copy_model(model: &Path, dir: &Path, trained: &[Component]) -> Result<()> {
    let replaced = |path: &Path| {
        trained.iter().any(|component| {
            path.parent() == Some(model.join(component.dir_name()).as_path())
                && path.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with(component.file_stem()))
        })
    };
    copy_tree(model, dir, &replaced)
}

fn copy_tree(from: &Path, to: &Path, skip: &dyn Fn(&Path) -> bool) -> Result<()> {
    std::fs::create_dir_all(to).map_err(DiffusionError::file(to, "create the folder"))?;
    for entry in std::fs::read_dir(from).map_err(DiffusionError::file(from, "read the folder"))? {
        let path = entry.map_err(DiffusionError::file(from, "read the folder"))?.path();
        let target = to.join(path.file_name().unwrap_or_default());
        if path.is_dir() {
            copy_tree(&path, &target, skip)?;
        } else if !skip(&path) && !target.exists() {
            std::fs::copy(&path, &target).map_err(DiffusionError::file(&target, "copy the base model's file"))?;
        }
    }
    Ok(())
}
