//! The cooperative-matrix matmul (`LFVOID_KERNELS=coopmat`): its shader passes naga's validation
//! and translates to SPIR-V on every machine; where the adapter can run it, it matches the
//! reference over awkward shapes, transposes, batches and the epilogue; elsewhere the run test
//! prints why it skipped (the software adapter has no cooperative matrices).
//!
//! Operands are f16-exact on the host and the tensor cores multiply f16 exactly and accumulate
//! in f32, so the bound is the f16 tests' one: the store's rounding (`half::RTOL`) plus f32
//! accumulation over K.

use lfvoid::gpu::{GpuOptions, KernelForm, Precision, Reductions, Shader};
use lfvoid::ops::matmul::{matmul_with, MatmulOptions};
use lfvoid::ops::Activation;
use lfvoid::{reference, DType, Error, Gpu, Tensor};
use wgpu::naga;

use crate::common::assert_close;
use crate::half::halves;

#[test]
fn the_shader_validates_and_translates_to_spirv() {
    let source = Shader::MatmulCoopmat.source(Precision::F16, Reductions::Workgroup);
    let module = naga::front::wgsl::parse_str(&source).unwrap_or_else(|e| panic!("{}", e.emit_to_string(&source)));
    let capabilities = naga::valid::Capabilities::COOPERATIVE_MATRIX
        | naga::valid::Capabilities::SHADER_FLOAT16
        | naga::valid::Capabilities::SHADER_FLOAT16_IN_FLOAT32;
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), capabilities)
        .validate(&module)
        .unwrap_or_else(|e| panic!("matmul_coopmat.wgsl: {e:?}"));
    let entry = module.entry_points.iter().find(|ep| ep.name == "matmul_coopmat").expect("the entry point");
    assert_eq!(entry.workgroup_size, [32, 1, 1], "one workgroup is one subgroup of 32");
    // The overrides (tile sizes, epilogue switches) at their defaults, as a pipeline with no
    // constants would have them.
    let stage = Some((naga::ShaderStage::Compute, "matmul_coopmat"));
    let (module, info) = naga::back::pipeline_constants::process_overrides(&module, &info, stage, &Default::default())
        .expect("overrides");
    let options = naga::back::spv::Options::default();
    let words = naga::back::spv::write_vec(&module, &info, &options, None).expect("SPIR-V");
    assert!(words.len() > 100);
}

/// The coopmat context, or `None` with the reason printed where the adapter cannot run it.
fn coopmat_gpu() -> Option<Gpu> {
    match Gpu::new(&GpuOptions { kernel_form: Some(KernelForm::Coopmat), ..Default::default() }) {
        Ok(gpu) => Some(gpu),
        Err(Error::Unavailable { why, .. }) => {
            eprintln!("skipping the cooperative-matrix matmul: {why}");
            None
        }
        Err(other) => panic!("{other}"),
    }
}

#[test]
fn matches_the_reference_where_the_adapter_has_cooperative_matrices() {
    let Some(gpu) = coopmat_gpu() else { return };
    let shapes = [(1, 1, 1, 1), (3, 17, 5, 77), (1, 65, 67, 1000), (2, 32, 32, 16), (1, 129, 33, 4096), (7, 5, 40, 3)];
    for (batch, m, n, k) in shapes {
        for (transpose_a, transpose_b) in [(false, false), (false, true), (true, false), (true, true)] {
            let (a, b) = (halves(batch * m * k, 2), halves(batch * k * n, 3));
            let (bias, residual) = (halves(n, 4), halves(batch * m * n, 5));
            let want: Vec<f32> = reference::matmul::matmul(&a, &b, batch, m, n, k)
                .iter()
                .enumerate()
                .map(|(i, &v)| reference::elementwise::activate(Activation::Silu, 0.5 * v + bias[i % n]) + residual[i])
                .collect();
            let a_stored = if transpose_a { reference::matmul::transpose(&a, batch, m, k) } else { a.clone() };
            let b_stored = if transpose_b { reference::matmul::transpose(&b, batch, k, n) } else { b.clone() };
            let a_dims = if transpose_a { [batch, k, m] } else { [batch, m, k] };
            let b_dims = if transpose_b { [batch, n, k] } else { [batch, k, n] };
            let upload = |values: &[f32], dims: &[usize]| Tensor::from_f32_as(&gpu, values, dims, DType::F16).unwrap();
            let (bias_t, residual_t) = (upload(&bias, &[n]), upload(&residual, &[batch, m, n]));
            let options = MatmulOptions {
                transpose_a,
                transpose_b,
                alpha: 0.5,
                bias: Some(&bias_t),
                activation: Activation::Silu,
                residual: Some(&residual_t),
                ..Default::default()
            };
            let got = matmul_with(&upload(&a_stored, &a_dims), &upload(&b_stored, &b_dims), &options).unwrap();
            let what = format!("coopmat [{batch}] {m}x{k} @ {k}x{n} ta={transpose_a} tb={transpose_b}");
            assert_close(&what, &got.to_vec_f32().unwrap(), &want, crate::half::RTOL, crate::matmul::tolerance(k));
        }
    }
    let ran = gpu.dispatches_by_kernel().iter().any(|(kernel, _)| kernel.entry == "matmul_coopmat");
    assert!(ran, "the cooperative-matrix kernel ran");
}
