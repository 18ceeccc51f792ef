//! Batched matmul in both kernel forms: the portable form's four paths (strided, NT vec4, NN
//! vec4, TN vec4) and the tiled form's load modes (scalar or vec4, per operand), transposes, bias and
//! activation epilogues, batch broadcasting, (outer, inner) strided batches, randomised shapes.

use lfvoid::gpu::KernelForm;
use lfvoid::ops::matmul::{linear, matmul, matmul_with, strided_matmul, MatmulOptions, OperandLayout, StridedProduct};
use lfvoid::ops::Activation;
use lfvoid::{reference, Gpu};
use proptest::prelude::*;

use crate::common::{assert_close, data, forms, gpu, tensor_on};

/// f32 accumulation against an f64 reference: with inputs in [-1, 1] the partial sums grow like
/// sqrt(K) and each of the K additions rounds by up to u = 6e-8 of them, so the error grows like
/// u * K; 2e-7 * K (3.4 u * K) plus 1e-6 leaves a margin at every K tested (up to 4096).
pub fn tolerance(k: usize) -> f32 {
    2e-7 * k as f32 + 1e-6
}

fn check(gpu: &Gpu, batch: usize, m: usize, n: usize, k: usize, transpose_a: bool, transpose_b: bool) {
    let a = data(batch * m * k, (m * 31 + k) as u64);
    let b = data(batch * k * n, (n * 17 + k) as u64);
    let want = reference::matmul::matmul(&a, &b, batch, m, n, k);
    let a_stored = if transpose_a { reference::matmul::transpose(&a, batch, m, k) } else { a.clone() };
    let b_stored = if transpose_b { reference::matmul::transpose(&b, batch, k, n) } else { b.clone() };
    let a_dims = if transpose_a { [batch, k, m] } else { [batch, m, k] };
    let b_dims = if transpose_b { [batch, n, k] } else { [batch, k, n] };
    let options = MatmulOptions { transpose_a, transpose_b, ..Default::default() };
    let (a, b) = (tensor_on(gpu, &a_stored, &a_dims), tensor_on(gpu, &b_stored, &b_dims));
    let got = matmul_with(&a, &b, &options).unwrap();
    assert_eq!(got.dims(), &[batch, m, n]);
    let form = gpu.kernel_form();
    let what = format!("{form:?}: [{batch}] {m}x{k} @ {k}x{n} ta={transpose_a} tb={transpose_b}");
    assert_close(&what, &got.to_vec_f32().unwrap(), &want, 0.0, tolerance(k));
}

/// Between them the shapes and transposes take every portable path and every tiled load mode:
/// K and M, N multiples of 4 or not (vec4 or scalar loads), sizes below, at and past the 64 x 64
/// tile, K past many 16-deep steps (1000, 4096), batch 1, 2, 3 and 7. The TN path (A transposed,
/// M and N multiples of 4, any K) takes (2, 68, 36, 77) and (1, 132, 8, 1000).
#[test]
fn awkward_shapes_on_every_path() {
    let shapes = [
        (1, 1, 1, 1),
        (1, 3, 17, 5),
        (7, 17, 3, 77),
        (1, 77, 77, 64),
        (2, 65, 67, 1000),
        (1, 1, 1000, 3),
        (3, 64, 64, 64),
        (1, 129, 4, 4096),
        (2, 68, 36, 77),
        (1, 132, 8, 1000),
    ];
    let before = portable_matmul_dispatches(gpu());
    for gpu in forms() {
        for (batch, m, n, k) in shapes {
            for (ta, tb) in [(false, false), (false, true), (true, false), (true, true)] {
                check(&gpu, batch, m, n, k, ta, tb);
            }
        }
    }
    let after = portable_matmul_dispatches(gpu());
    for (entry, (was, now)) in PORTABLE_PATHS.iter().zip(before.iter().zip(&after)) {
        assert!(now > was, "the shapes never took the portable path {entry}");
    }
}

/// The portable form's matmul entry points.
const PORTABLE_PATHS: [&str; 4] = ["matmul_strided", "matmul_nt_vec4", "matmul_nn_vec4", "matmul_tn_vec4"];

/// Dispatches so far of each of [`PORTABLE_PATHS`].
fn portable_matmul_dispatches(gpu: &Gpu) -> [u64; 4] {
    let counts = gpu.dispatches_by_kernel();
    PORTABLE_PATHS.map(|entry| counts.iter().filter(|(kernel, _)| kernel.entry == entry).map(|(_, count)| count).sum())
}

#[test]
fn bias_activation_and_alpha_fuse() {
    for gpu in forms() {
        bias_activation_and_alpha_fuse_on(&gpu);
    }
}

fn bias_activation_and_alpha_fuse_on(gpu: &Gpu) {
    let tensor = |values: &[f32], dims: &[usize]| tensor_on(gpu, values, dims);
    let (m, n, k) = (33, 20, 48);
    let (x, w, bias) = (data(m * k, 1), data(n * k, 2), data(n, 3));
    let wt = reference::matmul::transpose(&w, 1, n, k);
    let product = reference::matmul::matmul(&x, &wt, 1, m, n, k);
    for activation in Activation::ALL {
        let got = linear(&tensor(&x, &[m, k]), &tensor(&w, &[n, k]), Some(&tensor(&bias, &[n])), activation).unwrap();
        let want: Vec<f32> = product
            .iter()
            .enumerate()
            .map(|(i, &v)| reference::elementwise::activate(activation, v + bias[i % n]))
            .collect();
        assert_close(&format!("linear {activation:?}"), &got.to_vec_f32().unwrap(), &want, 1e-6, tolerance(k));
    }
    let scaled =
        matmul_with(&tensor(&x, &[m, k]), &tensor(&wt, &[k, n]), &MatmulOptions { alpha: -0.5, ..Default::default() })
            .unwrap();
    let want: Vec<f32> = product.iter().map(|v| -0.5 * v).collect();
    assert_close("alpha", &scaled.to_vec_f32().unwrap(), &want, 0.0, tolerance(k));
}

#[test]
fn batch_axes_broadcast() {
    for gpu in forms() {
        batch_axes_broadcast_on(&gpu);
    }
}

fn batch_axes_broadcast_on(gpu: &Gpu) {
    let tensor = |values: &[f32], dims: &[usize]| tensor_on(gpu, values, dims);
    let (m, n, k) = (5, 6, 7);
    let a = data(2 * 3 * m * k, 4);
    let b = data(k * n, 5);
    let got = matmul(&tensor(&a, &[2, 3, m, k]), &tensor(&b, &[k, n])).unwrap();
    assert_eq!(got.dims(), &[2, 3, m, n]);
    let b_repeated: Vec<f32> = (0..6).flat_map(|_| b.clone()).collect();
    assert_close(
        "weight broadcast",
        &got.to_vec_f32().unwrap(),
        &reference::matmul::matmul(&a, &b_repeated, 6, m, n, k),
        0.0,
        tolerance(k),
    );
    let b2 = data(3 * k * n, 6);
    let got = matmul(&tensor(&a, &[2, 3, m, k]), &tensor(&b2, &[1, 3, k, n])).unwrap();
    let b2_repeated: Vec<f32> = (0..2).flat_map(|_| b2.clone()).collect();
    assert_close(
        "partial broadcast",
        &got.to_vec_f32().unwrap(),
        &reference::matmul::matmul(&a, &b2_repeated, 6, m, n, k),
        0.0,
        tolerance(k),
    );
}

/// Attention-style operands read in place: Q [B, L, H, D] as (outer B, inner H) batches of L x D
/// (rows H * D apart, heads D apart) against K [B, H, L, D] read transposed, with a bias and an
/// activation; head sizes 5 (scalar loads) and 8 (vec4 loads in the tiled form).
#[test]
fn outer_inner_batches_read_in_place() {
    let (batch, heads, len_q, len_k) = (2, 3, 19, 70);
    for head_dim in [5, 8] {
        let q = data(batch * len_q * heads * head_dim, head_dim as u64);
        let k = data(batch * heads * len_k * head_dim, 40 + head_dim as u64);
        let bias = data(len_k, 9);
        // Contiguous [B * H, L, D] copies for the reference.
        let mut q_heads = Vec::with_capacity(q.len());
        for b in 0..batch {
            for h in 0..heads {
                for l in 0..len_q {
                    let at = ((b * len_q + l) * heads + h) * head_dim;
                    q_heads.extend_from_slice(&q[at..at + head_dim]);
                }
            }
        }
        let k_t = reference::matmul::transpose(&k, batch * heads, len_k, head_dim);
        let product = reference::matmul::matmul(&q_heads, &k_t, batch * heads, len_q, len_k, head_dim);
        let want: Vec<f32> = product
            .iter()
            .enumerate()
            .map(|(i, &v)| reference::elementwise::activate(Activation::GeluErf, 0.5 * v + bias[i % len_k]))
            .collect();
        let product = StridedProduct {
            batch: [batch, heads],
            m: len_q,
            n: len_k,
            k: head_dim,
            a: OperandLayout {
                row_stride: heads * head_dim,
                col_stride: 1,
                batch_strides: [len_q * heads * head_dim, head_dim],
            },
            b: OperandLayout {
                row_stride: 1,
                col_stride: head_dim,
                batch_strides: [heads * len_k * head_dim, len_k * head_dim],
            },
        };
        for gpu in forms() {
            let bias_tensor = tensor_on(&gpu, &bias, &[len_k]);
            let options = MatmulOptions {
                alpha: 0.5,
                bias: Some(&bias_tensor),
                activation: Activation::GeluErf,
                ..Default::default()
            };
            let (qt, kt) = (tensor_on(&gpu, &q, &[q.len()]), tensor_on(&gpu, &k, &[k.len()]));
            let got = strided_matmul(&qt, &kt, &product, &options).unwrap();
            let what = format!("{:?}: heads read in place, D {head_dim}", gpu.kernel_form());
            assert_close(&what, &got.to_vec_f32().unwrap(), &want, 1e-6, tolerance(head_dim));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    #[test]
    fn random_shapes(batch in 1usize..4, m in 1usize..80, n in 1usize..80, k in 1usize..300, ta: bool, tb: bool,
                     tiled: bool) {
        let form = if tiled { KernelForm::Tiled } else { KernelForm::Portable };
        check(&gpu().with_kernel_form(form), batch, m, n, k, ta, tb);
    }
}

/// The epilogue's bias per row and residual: C = act(A Bᵀ + bias_rows) + R, as a 1×1 projection
/// of tokens back to [channels, pixels] runs it, with the weight broadcast over the batch, on
/// shapes below and past the tile, in both forms.
#[test]
fn row_bias_and_residual() {
    for gpu in forms() {
        for (batch, m, n, k) in [(1, 1, 1, 1), (2, 5, 7, 3), (3, 65, 67, 40), (1, 64, 130, 320)] {
            let (a, b, bias) = (data(m * k, 1), data(batch * n * k, 2), data(m, 3));
            let residual = data(batch * m * n, 4);
            let b_t: Vec<f32> = reference::matmul::transpose(&b, batch, n, k);
            let a_batched: Vec<f32> = (0..batch).flat_map(|_| a.clone()).collect();
            let product = reference::matmul::matmul(&a_batched, &b_t, batch, m, n, k);
            let want: Vec<f32> = product
                .iter()
                .enumerate()
                .map(|(i, v)| reference::elementwise::activate(Activation::Relu, v + bias[(i / n) % m]) + residual[i])
                .collect();
            let (at, bt) = (tensor_on(&gpu, &a, &[m, k]), tensor_on(&gpu, &b, &[batch, n, k]));
            let (bias_t, residual_t) = (tensor_on(&gpu, &bias, &[m]), tensor_on(&gpu, &residual, &[batch, m, n]));
            let options = MatmulOptions {
                transpose_b: true,
                bias: Some(&bias_t),
                bias_rows: true,
                activation: Activation::Relu,
                residual: Some(&residual_t),
                ..Default::default()
            };
            let got = matmul_with(&at, &bt, &options).unwrap();
            assert_eq!(got.dims(), &[batch, m, n]);
            let what = format!("{:?}: row bias + residual [{batch}] {m}x{k} @ {k}x{n}", gpu.kernel_form());
            assert_close(&what, &got.to_vec_f32().unwrap(), &want, 0.0, tolerance(k));
        }
    }
    let gpu = gpu();
    let (a, b) = (tensor_on(gpu, &data(6, 1), &[2, 3]), tensor_on(gpu, &data(12, 2), &[4, 3]));
    let wrong = tensor_on(gpu, &data(4, 3), &[4]);
    let options = MatmulOptions { transpose_b: true, bias: Some(&wrong), bias_rows: true, ..Default::default() };
    let error = matmul_with(&a, &b, &options).unwrap_err().to_string();
    assert!(error.contains("per output row"), "{error}");
    let options = MatmulOptions { transpose_b: true, residual: Some(&wrong), ..Default::default() };
    let error = matmul_with(&a, &b, &options).unwrap_err().to_string();
    assert!(error.contains("shaped like the result"), "{error}");
}
