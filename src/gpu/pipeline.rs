//! Compiled compute pipelines, built once per (shader, entry point, overridable constants).

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use super::kernel::{Kernel, Precision, Reductions, Shader};
use crate::{Error, Result};

/// Values for a kernel's `override` constants (tile sizes, op selectors).
pub type Constants = [(&'static str, f64)];

type PipelineKey = (Kernel, Vec<(&'static str, u64)>);

/// Shader modules and pipelines, compiled lazily and kept for the life of the device.
#[derive(Default)]
pub struct PipelineCache {
    modules: Mutex<HashMap<(Shader, Precision, Reductions), Arc<wgpu::ShaderModule>>>,
    pipelines: Mutex<HashMap<PipelineKey, Arc<wgpu::ComputePipeline>>>,
}

impl PipelineCache {
    /// The pipeline for `kernel` specialised with `constants`, compiling it on first use.
    pub fn get(
        &self,
        device: &wgpu::Device,
        kernel: Kernel,
        constants: &Constants,
    ) -> Result<Arc<wgpu::ComputePipeline>> {
        let key: PipelineKey = (kernel, constants.iter().map(|(n, v)| (*n, v.to_bits())).collect());
        if let Some(pipeline) = self.pipelines.lock().expect("pipeline cache poisoned").get(&key) {
            return Ok(pipeline.clone());
        }
        let module = self.module(device, kernel.shader, kernel.precision, kernel.reductions)?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(kernel.entry),
            layout: None,
            module: &module,
            entry_point: Some(kernel.entry),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                zero_initialize_workgroup_memory: false,
            },
            cache: None,
        });
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(Error::Gpu {
                during: "pipeline creation",
                source: format!("{}::{}: {error}", kernel.shader.file_name(), kernel.entry).into(),
            });
        }
        let pipeline = Arc::new(pipeline);
        self.pipelines.lock().expect("pipeline cache poisoned").insert(key, pipeline.clone());
        Ok(pipeline)
    }

    /// The compiled module of a shader file at one precision with one form of reduction.
    pub fn module(
        &self,
        device: &wgpu::Device,
        shader: Shader,
        precision: Precision,
        reductions: Reductions,
    ) -> Result<Arc<wgpu::ShaderModule>> {
        let key = (shader, precision, reductions);
        let mut modules = self.modules.lock().expect("module cache poisoned");
        if let Some(module) = modules.get(&key) {
            return Ok(module.clone());
        }
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(shader.file_name()),
            source: wgpu::ShaderSource::Wgsl(shader.source(precision, reductions)),
        });
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(Error::Gpu {
                during: "shader compilation",
                source: format!(
                    "{} ({}, {} reductions): {error}",
                    shader.file_name(),
                    precision.name(),
                    reductions.name()
                )
                .into(),
            });
        }
        let module = Arc::new(module);
        modules.insert(key, module.clone());
        Ok(module)
    }
}
