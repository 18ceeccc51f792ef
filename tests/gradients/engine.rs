//! The graph's own behaviour: accumulation, no_grad, detach, consumed graphs and typed errors.

use lfvoid::autograd::no_grad;
use lfvoid::ops::matmul::{strided_matmul, MatmulOptions, OperandLayout, StridedProduct};
use lfvoid::Error;

use crate::common::tensor;

#[test]
fn a_tensor_used_twice_accumulates() {
    let x = tensor(&[1.0, -2.0, 0.5], &[3]).requires_grad();
    let y = x.mul(&x).unwrap().add(&x).unwrap().sum_all().unwrap();
    let grads = y.backward().unwrap();
    assert_eq!(grads.get(&x).unwrap().to_vec_f32().unwrap(), vec![3.0, -3.0, 2.0], "d(x^2 + x) = 2x + 1");
    assert_eq!(grads.len(), 1, "only leaves keep gradients");
}

#[test]
fn no_grad_and_detach_stop_tracking() {
    let x = tensor(&[1.0, 2.0], &[2]).requires_grad();
    assert!(!no_grad(|| x.exp().unwrap()).tracks_grad());
    assert!(!x.detach().exp().unwrap().tracks_grad());
    let y = x.detach().mul(&x).unwrap().sum_all().unwrap();
    assert_eq!(
        y.backward().unwrap().get(&x).unwrap().to_vec_f32().unwrap(),
        vec![1.0, 2.0],
        "the detached factor is a constant"
    );
}

#[test]
fn a_consumed_graph_is_an_error() {
    let x = tensor(&[1.0], &[1]).requires_grad();
    let y = x.exp().unwrap().sum_all().unwrap();
    y.backward().unwrap();
    match y.backward() {
        Err(Error::Autograd { why }) => assert!(why.contains("already consumed"), "{why}"),
        other => panic!("expected a consumed-graph error, got {:?}", other.map(|g| g.len())),
    }
    assert!(matches!(tensor(&[1.0], &[1]).backward(), Err(Error::Autograd { .. })), "an untracked loss is an error");
}

#[test]
fn an_op_without_backward_is_a_typed_error() {
    let a = tensor(&[1.0, 2.0, 3.0, 4.0], &[2, 2]).requires_grad();
    let layout = OperandLayout { row_stride: 2, col_stride: 1, batch_strides: [0, 0] };
    let product = StridedProduct { batch: [1, 1], m: 2, n: 2, k: 2, a: layout, b: layout };
    let c = strided_matmul(&a, &a, &product, &MatmulOptions::default()).unwrap();
    match c.sum_all().unwrap().backward() {
        Err(Error::NoBackward { op, .. }) => assert_eq!(op, "strided_matmul"),
        other => panic!("expected NoBackward, got {:?}", other.map(|g| g.len())),
    }
}
