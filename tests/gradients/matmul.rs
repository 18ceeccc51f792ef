//! Matmul on both operands with every transpose, batch broadcasting, bias and fused activation.

use lfvoid::ops::matmul::{linear, matmul_with, MatmulOptions};
use lfvoid::ops::Activation;

use crate::common::{check, Input, SMOOTH};

#[test]
fn both_operands_every_transpose() {
    let (m, n, k) = (5, 3, 6);
    for (ta, tb) in [(false, false), (false, true), (true, false), (true, true)] {
        let a = if ta { [2, k, m] } else { [2, m, k] };
        let b = if tb { [n, k] } else { [k, n] };
        let options = MatmulOptions { transpose_a: ta, transpose_b: tb, alpha: 0.7, ..Default::default() };
        check(&format!("matmul ta={ta} tb={tb}"), &[Input::new(&a, 1), Input::new(&b, 2)], SMOOTH, |t| {
            matmul_with(&t[0], &t[1], &options)
        });
    }
}

#[test]
fn batched_with_bias_and_activation() {
    let inputs = [Input::new(&[2, 1, 4, 7], 3), Input::new(&[3, 7, 5], 4), Input::new(&[5], 5)];
    check("batched bias tanh", &inputs, SMOOTH, |t| {
        matmul_with(
            &t[0],
            &t[1],
            &MatmulOptions { bias: Some(&t[2]), activation: Activation::Tanh, ..Default::default() },
        )
    });
    let inputs = [Input::new(&[9, 13], 6), Input::new(&[4, 13], 7), Input::new(&[4], 8)];
    check("linear silu", &inputs, SMOOTH, |t| linear(&t[0], &t[1], Some(&t[2]), Activation::Silu));
}

#[test]
fn row_bias_and_residual() {
    // A weight [4, 6] against tokens [2, 5, 6] read transposed: C [2, 4, 5] + bias per row + R.
    let inputs =
        [Input::new(&[4, 6], 11), Input::new(&[2, 5, 6], 12), Input::new(&[4], 13), Input::new(&[2, 4, 5], 14)];
    check("row bias, silu, residual", &inputs, SMOOTH, |t| {
        let options = MatmulOptions {
            transpose_b: true,
            bias: Some(&t[2]),
            bias_rows: true,
            activation: Activation::Silu,
            residual: Some(&t[3]),
            ..Default::default()
        };
        matmul_with(&t[0], &t[1], &options)
    });
}
