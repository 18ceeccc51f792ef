//! `--dtype`: the float type a job's models keep their weights and activations in, and the one
//! way jobs load a pipeline at it.

use std::path::Path;

use indicatif::ProgressBar;

use crate::diffusion::pipeline::StableDiffusion;
use crate::diffusion::{DiffusionError, Result};
use crate::{DType, Gpu};

/// A model precision asked for on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelDType {
    /// Half precision: half the memory of the weights and activations (kernels still compute
    /// in f32).
    F16,
    /// Full precision: the reference numbers, bit for bit the same run to run.
    F32,
}

/// The float type models run at: `asked`, or else f16 where the adapter has `SHADER_F16` and f32
/// where it has not. Asking for f16 on an adapter without it is an error naming the fix.
pub fn model_dtype(gpu: &Gpu, asked: Option<ModelDType>) -> Result<DType> {
    let has_f16 = gpu.features().contains(wgpu::Features::SHADER_F16);
    match asked {
        Some(ModelDType::F32) => Ok(DType::F32),
        Some(ModelDType::F16) if !has_f16 => Err(DiffusionError::Request {
            what: "--dtype",
            message: format!("the adapter {} has no SHADER_F16 feature; use --dtype f32", gpu.adapter_info().name),
        }),
        Some(ModelDType::F16) => Ok(DType::F16),
        None if has_f16 => Ok(DType::F16),
        None => Ok(DType::F32),
    }
}

/// Loads the diffusers folder `dir` at the precision [`model_dtype`] settles; `progress` counts
/// weight bytes read.
pub fn load_model(gpu: &Gpu, dir: &Path, asked: Option<ModelDType>, progress: &ProgressBar) -> Result<StableDiffusion> {
    StableDiffusion::load_as(gpu, dir, model_dtype(gpu, asked)?, progress)
}
