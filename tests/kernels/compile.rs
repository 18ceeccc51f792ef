//! Every shader file compiles on this adapter at f32 and, where the adapter has `SHADER_F16`, at
//! f16, with workgroup-memory reductions and, where it has `SUBGROUP`, subgroup reductions; and
//! every entry point builds a pipeline (each binds its own parameter struct at binding 0).

use lfvoid::gpu::{Kernel, Precision, Reductions, Shader};
use wgpu::naga;

use crate::common::gpu;

/// The precisions and reduction forms this adapter compiles.
fn variants() -> Vec<(Precision, Reductions)> {
    let features = gpu().features();
    let mut precisions = vec![Precision::F32];
    if features.contains(wgpu::Features::SHADER_F16) {
        precisions.push(Precision::F16);
    } else {
        eprintln!("skipping f16: the adapter has no SHADER_F16");
    }
    let mut reductions = vec![Reductions::Workgroup];
    if features.contains(wgpu::Features::SUBGROUP) {
        reductions.push(Reductions::Subgroup);
    } else {
        eprintln!("skipping subgroup reductions: the adapter has no SUBGROUP");
    }
    precisions.iter().flat_map(|&p| reductions.iter().map(move |&r| (p, r))).collect()
}

#[test]
fn every_shader_compiles() {
    for (precision, reductions) in variants() {
        for shader in Shader::ALL {
            gpu().pipelines().module(gpu().device(), shader, precision, reductions).unwrap_or_else(|e| {
                panic!("{} ({}, {} reductions): {e}", shader.file_name(), precision.name(), reductions.name())
            });
        }
    }
}

#[test]
fn every_entry_point_builds_a_pipeline() {
    for (precision, reductions) in variants() {
        for shader in Shader::ALL {
            let source = shader.source(precision, reductions);
            let module = naga::front::wgsl::parse_str(&source)
                .unwrap_or_else(|e| panic!("{}: {}", shader.file_name(), e.emit_to_string(&source)));
            for entry in &module.entry_points {
                let name: &'static str = Box::leak(entry.name.clone().into_boxed_str());
                let kernel = Kernel { precision, ..Kernel::new(shader, name) }.reducing(reductions);
                gpu().pipelines().get(gpu().device(), kernel, &[]).unwrap_or_else(|e| panic!("{e}"));
            }
        }
    }
}
