//! Every kernel family at f16 precision against the f32 reference on awkward shapes, where the
//! adapter has `SHADER_F16` (each test says why it skipped elsewhere).
//!
//! Inputs are rounded to f16 on the host first, so the reference sees exactly the values the
//! kernel reads. Kernels widen every load to f32, accumulate in f32 and round once on store, so
//! the error is the store's rounding, at most half an f16 ulp (2^-11 ≈ 4.9e-4 relative), plus the
//! f32 accumulation error each family's own tests bound: `rtol` 1e-3 (twice the rounding) and
//! that family's f32 `atol`. Values whose rounding direction matters (max, argmax, copies) must
//! come back exact.

use lfvoid::ops::attention::{attention_fused, AttentionInput, HeadLayout, Heads};
use lfvoid::ops::conv::{conv2d, conv_transpose2d, Conv2dOptions, Epilogue};
use lfvoid::ops::index::embedding;
use lfvoid::ops::layout::{concat, full, narrow, permute};
use lfvoid::ops::matmul::{matmul_with, MatmulOptions};
use lfvoid::ops::norm::{group_norm_activated, layer_norm, Affine};
use lfvoid::ops::reduce::{argmax, ReduceOp};
use lfvoid::ops::resample::{pool2d, upsample_nearest, Pool2dOptions, PoolKind};
use lfvoid::ops::softmax::softmax;
use lfvoid::ops::Activation;
use lfvoid::reference::attention::HeadDims;
use lfvoid::reference::conv::ConvDims;
use lfvoid::{reference, DType, Gpu, Tensor};

use crate::common::{assert_close, data, forms, gpu};

/// Twice the f16 store's rounding (half an ulp, 2^-11 relative).
pub const RTOL: f32 = 1e-3;

/// Whether this adapter runs f16 kernels; prints why a test skips where it does not.
fn has_f16(test: &str) -> bool {
    let has = gpu().features().contains(wgpu::Features::SHADER_F16);
    if !has {
        eprintln!("{test}: skipped, the adapter has no SHADER_F16");
    }
    has
}

/// Values rounded to the nearest f16, as the kernel will read them.
pub fn halves(n: usize, salt: u64) -> Vec<f32> {
    data(n, salt).into_iter().map(|v| half::f16::from_f32(v).to_f32()).collect()
}

/// Uploads `values` (already f16-exact) as an f16 tensor whose ops run on `gpu`'s kernel form.
fn half_on(gpu: &Gpu, values: &[f32], dims: &[usize]) -> Tensor {
    Tensor::from_f32_as(gpu, values, dims, DType::F16).expect("upload")
}

/// Reads an f16 result, checking that it stayed f16.
fn read(t: &Tensor) -> Vec<f32> {
    assert_eq!(t.dtype(), DType::F16, "the result left f16");
    t.to_vec_f32().unwrap()
}

#[test]
fn casts_round_to_nearest_and_widen_exactly() {
    if !has_f16("casts") {
        return;
    }
    let values: Vec<f32> = data(1001, 1).iter().map(|v| v * 70000.0).collect();
    let wide = Tensor::from_f32(gpu(), &values, [1001]).unwrap();
    let half = wide.to_dtype(DType::F16).unwrap();
    let want: Vec<f32> = values.iter().map(|&v| half::f16::from_f32(v).to_f32()).collect();
    assert_eq!(read(&half), want, "f32 to f16 rounds to nearest, overflowing to infinity");
    assert_eq!(half.to_dtype(DType::F32).unwrap().to_vec_f32().unwrap(), want, "f16 to f32 is exact");
}

#[test]
fn matmul_in_both_forms_with_epilogues() {
    if !has_f16("matmul") {
        return;
    }
    for gpu in forms() {
        for (batch, m, n, k) in [(1, 1, 1, 1), (3, 17, 5, 77), (1, 65, 67, 1000), (2, 64, 64, 64)] {
            let (a, b) = (halves(batch * m * k, 2), halves(batch * k * n, 3));
            let bias = halves(n, 4);
            let residual = halves(batch * m * n, 5);
            let product = reference::matmul::matmul(&a, &b, batch, m, n, k);
            let want: Vec<f32> = product
                .iter()
                .enumerate()
                .map(|(i, &v)| reference::elementwise::activate(Activation::Silu, v + bias[i % n]) + residual[i])
                .collect();
            let (bias_t, residual_t) = (half_on(&gpu, &bias, &[n]), half_on(&gpu, &residual, &[batch, m, n]));
            let options = MatmulOptions {
                bias: Some(&bias_t),
                activation: Activation::Silu,
                residual: Some(&residual_t),
                ..Default::default()
            };
            let got =
                matmul_with(&half_on(&gpu, &a, &[batch, m, k]), &half_on(&gpu, &b, &[batch, k, n]), &options).unwrap();
            let what = format!("{:?} f16 [{batch}] {m}x{k} @ {k}x{n}", gpu.kernel_form());
            assert_close(&what, &read(&got), &want, RTOL, crate::matmul::tolerance(k));
        }
    }
}

#[test]
fn convolutions_in_both_forms() {
    if !has_f16("conv") {
        return;
    }
    let cases = [
        ([1, 3, 7, 9], [5, 3, 3, 3], Conv2dOptions { padding: (1, 1), ..Default::default() }),
        ([2, 8, 9, 6], [6, 4, 3, 3], Conv2dOptions { stride: (2, 2), groups: 2, ..Default::default() }),
        ([1, 4, 5, 5], [7, 4, 1, 1], Conv2dOptions::default()),
    ];
    for gpu in forms() {
        for (input, weight, options) in cases {
            let (x, w) = (halves(input.iter().product(), 6), halves(weight.iter().product(), 7));
            let bias = halves(weight[0], 8);
            let dims = ConvDims { input, weight };
            let (want, out) = reference::conv::conv2d(&x, &w, Some(&bias), dims, &options);
            let bias_t = half_on(&gpu, &bias, &[weight[0]]);
            let epilogue = Epilogue { bias: Some(&bias_t), ..Default::default() };
            let got = conv2d(&half_on(&gpu, &x, &input), &half_on(&gpu, &w, &weight), &options, &epilogue).unwrap();
            assert_eq!(got.dims(), out.as_slice());
            let taps = weight[1] * weight[2] * weight[3];
            let what = format!("{:?} f16 conv {input:?} * {weight:?}", gpu.kernel_form());
            assert_close(&what, &read(&got), &want, RTOL, crate::matmul::tolerance(taps));
        }
    }
    let (input, weight) = ([1, 4, 5, 3], [4, 3, 3, 3]);
    let options = Conv2dOptions { stride: (2, 2), padding: (1, 1), output_padding: (1, 0), ..Default::default() };
    let (x, w) = (halves(60, 9), halves(108, 10));
    let (want, _) = reference::conv::conv_transpose2d(&x, &w, None, ConvDims { input, weight }, &options);
    let got =
        conv_transpose2d(&half_on(gpu(), &x, &input), &half_on(gpu(), &w, &weight), &options, &Epilogue::default())
            .unwrap();
    assert_close("f16 conv_transpose", &read(&got), &want, RTOL, crate::matmul::tolerance(36));
}

#[test]
fn fused_attention_scalar_and_vec4() {
    if !has_f16("attention") {
        return;
    }
    for (b, h, lq, lk, d) in [(1, 1, 1, 1, 3), (2, 3, 17, 77, 8), (1, 2, 65, 9, 40)] {
        let (q, k, v) = (halves(b * h * lq * d, 11), halves(b * h * lk * d, 12), halves(b * h * lk * d, 13));
        let scale = 1.0 / (d as f32).sqrt();
        let dims = HeadDims { bh: b * h, lq, lk, d };
        let (want, _) = reference::attention::attention(&q, &k, &v, dims, scale, None);
        let upload = |x: &[f32], l: usize| half_on(gpu(), x, &[b, h, l, d]);
        let (qt, kt, vt) = (upload(&q, lq), upload(&k, lk), upload(&v, lk));
        let input = AttentionInput {
            batch: b,
            heads: h,
            head_dim: d,
            query: Heads { tensor: &qt, layout: HeadLayout::bhld(h, lq, d), len: lq },
            key: Heads { tensor: &kt, layout: HeadLayout::bhld(h, lk, d), len: lk },
            value: Heads { tensor: &vt, layout: HeadLayout::bhld(h, lk, d), len: lk },
            scale,
            mask: None,
            causal: false,
        };
        let got = attention_fused(&input).unwrap();
        assert_close(&format!("f16 attention {b}x{h} {lq}x{lk} d{d}"), &read(&got), &want, RTOL, 5e-6);
    }
}

#[test]
fn norms_and_softmax_keep_f32_statistics() {
    if !has_f16("norms") {
        return;
    }
    // Values far from zero: the mean must be taken in f32, or the variance would lose them.
    let x: Vec<f32> = halves(2 * 6 * 35, 14).iter().map(|v| half::f16::from_f32(v + 40.0).to_f32()).collect();
    let (gamma, beta) = (halves(6, 15), halves(6, 16));
    let want: Vec<f32> = reference::norm::normalize_groups(&x, 2, 35, 3, 1e-5, Some((&gamma, &beta)))
        .into_iter()
        .map(|v| reference::elementwise::activate(Activation::Silu, v))
        .collect();
    let (g, b) = (half_on(gpu(), &gamma, &[6]), half_on(gpu(), &beta, &[6]));
    let affine = Some(Affine { weight: &g, bias: &b });
    let got = group_norm_activated(&half_on(gpu(), &x, &[2, 6, 5, 7]), 3, 1e-5, affine, Activation::Silu).unwrap();
    // The inputs' own f16 spacing at 40 (2^-5) is resolved exactly; the outputs are of order one.
    assert_close("f16 group norm + silu", &read(&got), &want, RTOL, 1e-4);

    let rows = halves(3 * 77, 17);
    let want = reference::norm::normalize_groups(&rows, 1, 77, 1, 1e-5, None);
    let got = layer_norm(&half_on(gpu(), &rows, &[3, 77]), 1e-5, None).unwrap();
    assert_close("f16 layer norm", &read(&got), &want, RTOL, 1e-4);
    let want = reference::reduce::softmax(&rows, 77, false);
    let got = softmax(&half_on(gpu(), &rows, &[3, 77])).unwrap();
    assert_close("f16 softmax", &read(&got), &want, RTOL, 1e-6);
}

#[test]
fn elementwise_reductions_and_gathers() {
    if !has_f16("elementwise") {
        return;
    }
    let (a, b) = (halves(5 * 7, 18), halves(7, 19));
    let (at, bt) = (half_on(gpu(), &a, &[5, 7]), half_on(gpu(), &b, &[7]));
    // Two ops, two stores: the product is rounded to f16 before the sum.
    let round = |v: f32| half::f16::from_f32(v).to_f32();
    let want: Vec<f32> = a.iter().enumerate().map(|(i, &x)| round(x * b[i % 7]) + x).collect();
    assert_close("f16 broadcast mul + add", &read(&at.mul(&bt).unwrap().add(&at).unwrap()), &want, RTOL, 1e-6);
    let want: Vec<f32> = a.iter().map(|&x| x.exp()).collect();
    assert_close("f16 exp", &read(&at.exp().unwrap()), &want, RTOL, 1e-6);
    let want = reference::reduce::reduce(&a, &[5, 7], 1, ReduceOp::Mean);
    assert_close("f16 mean", &read(&at.mean(1, false).unwrap()), &want, RTOL, 1e-6);
    let want = reference::reduce::reduce(&a, &[5, 7], 0, ReduceOp::Sum);
    assert_close("f16 strided sum", &read(&at.sum(0, false).unwrap()), &want, RTOL, 1e-6);
    assert_eq!(
        argmax(&at, 1, false).unwrap().to_vec_u32().unwrap(),
        reference::reduce::argmax(&a, &[5, 7], 1),
        "f16 argmax"
    );
    let ids = Tensor::from_u32(gpu(), &[4, 0, 4, 2], [4]).unwrap();
    let want = reference::index::index_select(&a, 1, 5, 7, &[4, 0, 4, 2]);
    assert_eq!(read(&embedding(&at, &ids).unwrap()), want, "f16 embedding rows are copies");
}

#[test]
fn layout_copies_and_resampling_are_exact() {
    if !has_f16("layout") {
        return;
    }
    // Odd element counts: two f16 values share each 32-bit word of the buffers.
    let x = halves(3 * 5 * 7, 20);
    let t = half_on(gpu(), &x, &[3, 5, 7]);
    assert_eq!(read(&permute(&t, &[2, 0, 1]).unwrap()), reference::layout::permute(&x, &[3, 5, 7], &[2, 0, 1]));
    assert_eq!(read(&narrow(&t, 2, 1, 3).unwrap()), reference::layout::narrow(&x, &[3, 5, 7], 2, 1, 3));
    let both = concat(&[&t, &t], 1).unwrap();
    assert_eq!(read(&both), reference::layout::concat(&[(&x, &[3, 5, 7]), (&x, &[3, 5, 7])], 1));
    assert_eq!(read(&full(gpu(), [3], -2.5, DType::F16).unwrap()), vec![-2.5; 3], "f16 fill");
    let image = half_on(gpu(), &x, &[1, 3, 5, 7]);
    assert_eq!(read(&upsample_nearest(&image, 2).unwrap()), reference::resample::upsample_nearest(&x, 3, 5, 7, 2));
    let window = Pool2dOptions { kernel: (2, 2), stride: (2, 2), padding: (0, 0) };
    let (want, _) = reference::resample::pool2d(&x, 3, 5, 7, PoolKind::Max, &window);
    assert_eq!(read(&pool2d(&image, PoolKind::Max, &window).unwrap()), want, "f16 max pooling");
}

#[test]
fn mixed_precisions_are_refused_with_the_fix() {
    if !has_f16("mixed precisions") {
        return;
    }
    let a = Tensor::from_f32(gpu(), &[1.0, 2.0], [2]).unwrap();
    let b = a.to_dtype(DType::F16).unwrap();
    let message = a.add(&b).unwrap_err().to_string();
    assert!(message.contains("to_dtype"), "{message}");
}
