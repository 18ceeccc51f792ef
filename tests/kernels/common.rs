//! Shared test fixtures: one GPU context per test binary, deterministic data, tolerant comparison.

use std::sync::OnceLock;

use lfvoid::gpu::KernelForm;
use lfvoid::{Gpu, Tensor};

/// The context every test in this binary shares (creating a device per test is slow).
pub fn gpu() -> &'static Gpu {
    static GPU: OnceLock<Gpu> = OnceLock::new();
    GPU.get_or_init(|| Gpu::from_env().expect("a GPU or the software adapter (see README)"))
}

/// Both kernel forms on the shared context's device, to run one test body on each.
pub fn forms() -> [Gpu; 2] {
    [KernelForm::Portable, KernelForm::Tiled].map(|form| gpu().with_kernel_form(form))
}

/// Deterministic values in [-1, 1).
pub fn data(n: usize, salt: u64) -> Vec<f32> {
    (0..n).map(|i| lfvoid::reference::random::uniform(i as u32, 0xdada, salt) * 2.0 - 1.0).collect()
}

/// Uploads `data` as a tensor.
pub fn tensor(values: &[f32], dims: &[usize]) -> Tensor {
    tensor_on(gpu(), values, dims)
}

/// Uploads `data` as a tensor whose ops run on `gpu`'s kernel form.
pub fn tensor_on(gpu: &Gpu, values: &[f32], dims: &[usize]) -> Tensor {
    Tensor::from_f32(gpu, values, dims).expect("upload")
}

/// Asserts |got - want| <= atol + rtol * |want| everywhere, naming the worst element.
pub fn assert_close(what: &str, got: &[f32], want: &[f32], rtol: f32, atol: f32) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let mut worst = (0usize, 0.0f32);
    for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
        let excess = (g - w).abs() - (atol + rtol * w.abs());
        // A NaN excess is the worst there is: `partial_cmp` is None for it.
        let worse = !matches!(excess.partial_cmp(&worst.1), Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal));
        if worse || (g.is_nan() != w.is_nan()) {
            worst = (i, if excess.is_nan() { f32::INFINITY } else { excess });
        }
    }
    let (i, excess) = worst;
    assert!(
        excess <= 0.0 || (got[i].is_nan() && want[i].is_nan()),
        "{what}: element {i} is {} but the reference is {} (rtol {rtol}, atol {atol})",
        got[i],
        want[i]
    );
}
