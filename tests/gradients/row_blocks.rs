//! Row blocks (`nn::map_row_blocks`, the feed-forward's answer to the binding limit): a row-wise
//! layer run in blocks gives the values and gradients it gives on all rows at once, and finite
//! differences agree through it.

use lfvoid::nn::map_row_blocks;
use lfvoid::ops::activation::Activation;
use lfvoid::ops::matmul::{matmul_with, MatmulOptions};
use lfvoid::{Result, Tensor};

use crate::common::{check, data, tensor, Input, SMOOTH};

/// gelu(x W1) W2 + r: the feed-forward's shape, row-wise in x and r.
fn layer(x: &Tensor, residual: &Tensor, w1: &Tensor, w2: &Tensor) -> Result<Tensor> {
    let hidden = matmul_with(x, w1, &MatmulOptions { activation: Activation::GeluErf, ..Default::default() })?;
    matmul_with(&hidden, w2, &MatmulOptions { residual: Some(residual), ..Default::default() })
}

#[test]
fn blocks_of_rows_give_the_values_and_gradients_of_all_rows() {
    let (rows, width, hidden) = (29, 6, 24);
    let x = tensor(&data(rows * width, 1, -1.0, 1.0), &[rows, width]).requires_grad();
    let r = tensor(&data(rows * width, 2, -1.0, 1.0), &[rows, width]).requires_grad();
    let w1 = tensor(&data(width * hidden, 3, -0.5, 0.5), &[width, hidden]).requires_grad();
    let w2 = tensor(&data(hidden * width, 4, -0.5, 0.5), &[hidden, width]).requires_grad();
    let run = |per_block: usize| {
        let out = map_row_blocks(&[&x, &r], per_block, |b| layer(&b[0], &b[1], &w1, &w2)).unwrap();
        assert_eq!(out.dims(), &[rows, width]);
        let grads = out.sum_all().unwrap().backward().unwrap();
        let grad = |t: &Tensor| grads.get(t).expect("a gradient").to_vec_f32().unwrap();
        (out.to_vec_f32().unwrap(), [grad(&x), grad(&r), grad(&w1), grad(&w2)])
    };
    let (whole, whole_grads) = run(rows);
    // Blocks of 1, of a size that leaves a short last block, and of more than all rows.
    for per_block in [1, 4, 7, 100] {
        let (blocked, blocked_grads) = run(per_block);
        // Each row's kernels read the same values in the same order: equal to the bit.
        assert_eq!(blocked, whole, "values in blocks of {per_block}");
        for (name, (a, b)) in ["x", "r", "w1", "w2"].iter().zip(whole_grads.iter().zip(&blocked_grads)) {
            let worst = a.iter().zip(b).map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max);
            // The weights' gradients sum over rows block by block: f32 reassociation only.
            assert!(worst <= 1e-5, "d/d{name} in blocks of {per_block}: {worst:e}");
        }
    }
}

#[test]
fn finite_differences_agree_through_row_blocks() {
    let inputs = [Input::new(&[7, 3], 5), Input::new(&[7, 3], 6), Input::new(&[3, 8], 7), Input::new(&[8, 3], 8)];
    check("row blocks", &inputs, SMOOTH, |t| map_row_blocks(&[&t[0], &t[1]], 3, |b| layer(&b[0], &b[1], &t[2], &t[3])));
}
