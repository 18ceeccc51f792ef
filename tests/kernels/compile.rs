//! Every shader file compiles on this adapter, and every entry point builds a pipeline (each
//! binds its own parameter struct at binding 0).

use lfvoid::gpu::{Kernel, Shader};
use wgpu::naga;

use crate::common::gpu;

#[test]
fn every_shader_compiles() {
    for shader in Shader::ALL {
        gpu().pipelines().module(gpu().device(), shader).unwrap_or_else(|e| panic!("{}: {e}", shader.file_name()));
    }
}

#[test]
fn every_entry_point_builds_a_pipeline() {
    for shader in Shader::ALL {
        let module = naga::front::wgsl::parse_str(&shader.source())
            .unwrap_or_else(|e| panic!("{}: {}", shader.file_name(), e.emit_to_string(&shader.source())));
        for entry in &module.entry_points {
            let name: &'static str = Box::leak(entry.name.clone().into_boxed_str());
            gpu().pipelines().get(gpu().device(), Kernel::new(shader, name), &[]).unwrap_or_else(|e| panic!("{e}"));
        }
    }
}
