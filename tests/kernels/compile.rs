//! Every shader file compiles on this adapter at f32 and, where the adapter has `SHADER_F16`, at
//! f16, and every entry point builds a pipeline (each binds its own parameter struct at binding 0).

use lfvoid::gpu::{Kernel, Precision, Shader};
use wgpu::naga;

use crate::common::gpu;

/// The precisions this adapter compiles.
fn precisions() -> Vec<Precision> {
    let mut precisions = vec![Precision::F32];
    if gpu().features().contains(wgpu::Features::SHADER_F16) {
        precisions.push(Precision::F16);
    } else {
        eprintln!("skipping f16: the adapter has no SHADER_F16");
    }
    precisions
}

#[test]
fn every_shader_compiles() {
    for precision in precisions() {
        for shader in Shader::ALL {
            gpu()
                .pipelines()
                .module(gpu().device(), shader, precision)
                .unwrap_or_else(|e| panic!("{} ({}): {e}", shader.file_name(), precision.name()));
        }
    }
}

#[test]
fn every_entry_point_builds_a_pipeline() {
    for precision in precisions() {
        for shader in Shader::ALL {
            let source = shader.source(precision);
            let module = naga::front::wgsl::parse_str(&source)
                .unwrap_or_else(|e| panic!("{}: {}", shader.file_name(), e.emit_to_string(&source)));
            for entry in &module.entry_points {
                let name: &'static str = Box::leak(entry.name.clone().into_boxed_str());
                let kernel = Kernel { precision, ..Kernel::new(shader, name) };
                gpu().pipelines().get(gpu().device(), kernel, &[]).unwrap_or_else(|e| panic!("{e}"));
            }
        }
    }
}
