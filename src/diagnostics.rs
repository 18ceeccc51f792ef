//! A quick end-to-end check that the adapter computes correctly: a few kernels against their
//! references, for `lfvoid info`.

use std::time::Instant;

use crate::ops::{attention, conv, matmul, softmax};
use crate::reference;
use crate::reference::attention::HeadDims;
use crate::{DType, Gpu, Result, Tensor};

/// One kernel's agreement with its reference.
#[derive(Debug, Clone)]
pub struct KernelCheck {
    /// What ran.
    pub name: String,
    /// max |gpu - reference| / max |reference|.
    pub relative_error: f32,
    /// The largest relative error that passes.
    pub tolerance: f32,
    /// Wall time of the GPU run including its first compile and readback.
    pub millis: f64,
}

/// Tolerance of the f32 checks: f32 accumulation over K <= 1024 terms stays well below it.
pub const SELF_CHECK_TOLERANCE: f32 = 1e-4;

/// Tolerance of the f16 check: each stored f16 rounds by up to 2^-11 (4.9e-4) of itself, on
/// f16-exact inputs accumulated in f32.
pub const HALF_CHECK_TOLERANCE: f32 = 1e-3;

fn relative_error(got: &[f32], want: &[f32]) -> f32 {
    let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(f32::MIN_POSITIVE);
    got.iter().zip(want).fold(0.0f32, |m, (g, w)| m.max((g - w).abs())) / scale
}

fn pseudo_random(n: usize, salt: u32) -> Vec<f32> {
    (0..n).map(|i| reference::random::uniform(i as u32, 0x5eed, salt as u64) * 2.0 - 1.0).collect()
}

fn timed(name: &str, run: impl FnOnce() -> Result<(Vec<f32>, Vec<f32>)>) -> Result<KernelCheck> {
    timed_within(name, SELF_CHECK_TOLERANCE, run)
}

fn timed_within(name: &str, tolerance: f32, run: impl FnOnce() -> Result<(Vec<f32>, Vec<f32>)>) -> Result<KernelCheck> {
    let start = Instant::now();
    let (got, want) = run()?;
    Ok(KernelCheck {
        name: name.to_string(),
        relative_error: relative_error(&got, &want),
        tolerance,
        millis: start.elapsed().as_secs_f64() * 1e3,
    })
}

/// Runs a matmul, a convolution, an attention call, a softmax (a workgroup reduction) and, where
/// the device has `SHADER_F16`, an f16 matmul (the cooperative-matrix one where that form runs),
/// and compares each with its reference.
pub fn self_check(gpu: &Gpu) -> Result<Vec<KernelCheck>> {
    let mut checks = Vec::new();
    let (m, n, k) = (192, 160, 256);
    let (a, b) = (pseudo_random(m * k, 1), pseudo_random(k * n, 2));
    checks.push(timed(&format!("matmul {m}x{k} @ {k}x{n}"), || {
        let c = matmul::matmul(&Tensor::from_f32(gpu, &a, [m, k])?, &Tensor::from_f32(gpu, &b, [k, n])?)?;
        Ok((c.to_vec_f32()?, reference::matmul::matmul(&a, &b, 1, m, n, k)))
    })?);
    let (x, w) = (pseudo_random(2 * 8 * 20 * 20, 3), pseudo_random(16 * 8 * 9, 4));
    checks.push(timed("conv2d 3x3, 8->16 channels, 20x20", || {
        let options = conv::Conv2dOptions::same(1);
        let y = conv::conv2d(
            &Tensor::from_f32(gpu, &x, [2, 8, 20, 20])?,
            &Tensor::from_f32(gpu, &w, [16, 8, 3, 3])?,
            &options,
            &conv::Epilogue::default(),
        )?;
        let dims = reference::conv::ConvDims { input: [2, 8, 20, 20], weight: [16, 8, 3, 3] };
        Ok((y.to_vec_f32()?, reference::conv::conv2d(&x, &w, None, dims, &options).0))
    })?);
    let (bh, l, d) = (4, 77, 40);
    let (q, kk, v) = (pseudo_random(bh * l * d, 5), pseudo_random(bh * l * d, 6), pseudo_random(bh * l * d, 7));
    checks.push(timed("attention 4 heads, 77 tokens, d 40", || {
        let (qt, kt, vt) = (
            Tensor::from_f32(gpu, &q, [1, bh, l, d])?,
            Tensor::from_f32(gpu, &kk, [1, bh, l, d])?,
            Tensor::from_f32(gpu, &v, [1, bh, l, d])?,
        );
        let layout = attention::HeadLayout::bhld(bh, l, d);
        let heads = |t| attention::Heads { tensor: t, layout, len: l };
        let input = attention::AttentionInput {
            batch: 1,
            heads: bh,
            head_dim: d,
            query: heads(&qt),
            key: heads(&kt),
            value: heads(&vt),
            scale: 1.0 / (d as f32).sqrt(),
            mask: None,
            causal: false,
        };
        let out = attention::attention_fused(&input)?;
        let want = reference::attention::attention(
            &q,
            &kk,
            &v,
            HeadDims { bh, lq: l, lk: l, d },
            1.0 / (d as f32).sqrt(),
            None,
        )
        .0;
        Ok((out.to_vec_f32()?, want))
    })?);
    let (rows, len) = (64, 300);
    let logits = pseudo_random(rows * len, 8);
    checks.push(timed(&format!("softmax {rows} rows of {len}"), || {
        let p = softmax::softmax(&Tensor::from_f32(gpu, &logits, [rows, len])?)?;
        Ok((p.to_vec_f32()?, reference::reduce::softmax(&logits, len, false)))
    })?);
    if gpu.features().contains(wgpu::Features::SHADER_F16) {
        // f16-exact operands, so the reference sees what the kernel reads.
        let exact = |v: Vec<f32>| -> Vec<f32> { v.into_iter().map(|x| half::f16::from_f32(x).to_f32()).collect() };
        let (a, b) = (exact(a), exact(b));
        checks.push(timed_within(&format!("matmul {m}x{k} @ {k}x{n} at f16"), HALF_CHECK_TOLERANCE, || {
            let upload = |values: &[f32], dims: [usize; 2]| Tensor::from_f32_as(gpu, values, dims, DType::F16);
            let c = matmul::matmul(&upload(&a, [m, k])?, &upload(&b, [k, n])?)?;
            Ok((c.to_vec_f32()?, reference::matmul::matmul(&a, &b, 1, m, n, k)))
        })?);
    }
    Ok(checks)
}
