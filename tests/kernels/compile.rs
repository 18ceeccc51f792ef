//! Every shader file compiles on this adapter.

use lfvoid::gpu::Shader;

use crate::common::gpu;

#[test]
fn every_shader_compiles() {
    for shader in Shader::ALL {
        gpu().pipelines().module(gpu().device(), shader).unwrap_or_else(|e| panic!("{}: {e}", shader.file_name()));
    }
}
