//! Gradient checkpointing: a recomputed segment gives the gradients the recorded one gives, for
//! its inputs and for the parameters it captures, and keeps fewer tensors alive meanwhile.

use lfvoid::autograd::checkpoint;
use lfvoid::ops::activation::Activation;
use lfvoid::ops::matmul::{matmul_with, MatmulOptions};
use lfvoid::{Result, Tensor};

use crate::common::{check, data, gpu, tensor, Input, SMOOTH};

/// A two-layer segment: silu(x W1) W2 + x, the shape of a residual MLP block.
fn segment(x: &Tensor, w1: &Tensor, w2: &Tensor) -> Result<Tensor> {
    let hidden = matmul_with(x, w1, &MatmulOptions { activation: Activation::Silu, ..Default::default() })?;
    matmul_with(&hidden, w2, &MatmulOptions { residual: Some(x), ..Default::default() })
}

/// The segment checkpointed, its weights captured by the closure (as a model's layer holds them).
fn checkpointed(x: &Tensor, w1: &Tensor, w2: &Tensor) -> Result<Tensor> {
    let (w1, w2) = (w1.clone(), w2.clone());
    checkpoint("test segment", &[x], move |inputs| segment(&inputs[0], &w1, &w2))
}

#[test]
fn finite_differences_agree_through_a_checkpointed_segment() {
    let inputs = [Input::new(&[3, 5], 1), Input::new(&[5, 7], 2), Input::new(&[7, 5], 3)];
    check("checkpoint", &inputs, SMOOTH, |t| {
        let first = checkpointed(&t[0], &t[1], &t[2])?;
        checkpointed(&first, &t[1], &t[2])?.mul(&t[0])
    });
}

#[test]
fn checkpointing_changes_no_gradient_and_keeps_fewer_tensors() {
    let (rows, width, hidden) = (33, 17, 64);
    let x = tensor(&data(rows * width, 4, -1.0, 1.0), &[rows, width]).requires_grad();
    let w1 = tensor(&data(width * hidden, 5, -0.3, 0.3), &[width, hidden]).requires_grad();
    let w2 = tensor(&data(hidden * width, 6, -0.3, 0.3), &[hidden, width]).requires_grad();
    let run = |layer: &dyn Fn(&Tensor) -> Result<Tensor>| {
        gpu().synchronize().unwrap();
        let before = gpu().memory().live_bytes;
        let mut h = x.clone();
        for _ in 0..4 {
            h = layer(&h).unwrap();
        }
        gpu().synchronize().unwrap();
        let kept = gpu().memory().live_bytes - before;
        let grads = h.sum_all().unwrap().backward().unwrap();
        let values = [&x, &w1, &w2].map(|t| grads.get(t).expect("a gradient").to_vec_f32().unwrap());
        (kept, values)
    };
    let (kept_plain, plain) = run(&|h| segment(h, &w1, &w2));
    let (kept_checkpointed, recomputed) = run(&|h| checkpointed(h, &w1, &w2));
    for (name, (a, b)) in ["x", "w1", "w2"].iter().zip(plain.iter().zip(&recomputed)) {
        // The recomputation runs the same kernels on the same values: equal to the bit.
        assert_eq!(a, b, "d/d{name} changed under checkpointing");
    }
    // Recorded, each layer keeps its output and the [33, 64] hidden state before and after SiLU
    // (92160 bytes for four layers in the pool's size classes, measured); checkpointed, only the
    // four outputs [33, 17] (9216 bytes).
    assert!(
        kept_checkpointed * 2 < kept_plain,
        "checkpointing kept {kept_checkpointed} bytes, the recorded segments {kept_plain}"
    );
}
