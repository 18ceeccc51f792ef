//! Batched matmul on all three kernel paths (strided, NT vec4, NN vec4), transposes, bias and
//! activation epilogues, batch broadcasting, randomised shapes.

use lfvoid::ops::matmul::{linear, matmul, matmul_with, MatmulOptions};
use lfvoid::ops::Activation;
use lfvoid::reference;
use proptest::prelude::*;

use crate::common::{assert_close, data, tensor};

/// f32 accumulation against an f64 reference: with inputs in [-1, 1] the partial sums grow like
/// sqrt(K) and each of the K additions rounds by up to u = 6e-8 of them, so the error grows like
/// u * K; 2e-7 * K (3.4 u * K) plus 1e-6 leaves a margin at every K tested (up to 4096).
pub fn tolerance(k: usize) -> f32 {
    2e-7 * k as f32 + 1e-6
}

fn check(batch: usize, m: usize, n: usize, k: usize, transpose_a: bool, transpose_b: bool) {
    let a = data(batch * m * k, (m * 31 + k) as u64);
    let b = data(batch * k * n, (n * 17 + k) as u64);
    let want = reference::matmul::matmul(&a, &b, batch, m, n, k);
    let a_stored = if transpose_a { reference::matmul::transpose(&a, batch, m, k) } else { a.clone() };
    let b_stored = if transpose_b { reference::matmul::transpose(&b, batch, k, n) } else { b.clone() };
    let a_dims = if transpose_a { [batch, k, m] } else { [batch, m, k] };
    let b_dims = if transpose_b { [batch, n, k] } else { [batch, k, n] };
    let options = MatmulOptions { transpose_a, transpose_b, ..Default::default() };
    let got = matmul_with(&tensor(&a_stored, &a_dims), &tensor(&b_stored, &b_dims), &options).unwrap();
    assert_eq!(got.dims(), &[batch, m, n]);
    let what = format!("[{batch}] {m}x{k} @ {k}x{n} ta={transpose_a} tb={transpose_b}");
    assert_close(&what, &got.to_vec_f32().unwrap(), &want, 0.0, tolerance(k));
}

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
    ];
    for (batch, m, n, k) in shapes {
        for (ta, tb) in [(false, false), (false, true), (true, false), (true, true)] {
            check(batch, m, n, k, ta, tb);
        }
    }
}

#[test]
fn bias_activation_and_alpha_fuse() {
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

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn random_shapes(batch in 1usize..4, m in 1usize..80, n in 1usize..80, k in 1usize..300, ta: bool, tb: bool) {
        check(batch, m, n, k, ta, tb);
    }
}
