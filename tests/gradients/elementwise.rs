//! Every unary op and activation, broadcasting binary ops, `where`.

use lfvoid::ops::elementwise::{binary, compare, unary, where_, BinaryOp, CompareOp, UnaryOp};
use lfvoid::ops::Activation;

use crate::common::{check, Input, SMOOTH};

/// Values with |x| in [0.1, 1): more than the step away from the kinks at 0.
fn away_from_zero(dims: &[usize], salt: u64) -> Input {
    let mut input = Input::within(dims, salt, 0.1, 1.0);
    input.values.iter_mut().enumerate().for_each(|(i, v)| {
        if i % 3 != 1 {
            *v = -*v
        }
    });
    input
}

#[test]
fn unary_ops_and_activations() {
    let dims = [3, 7];
    let mut ops: Vec<(UnaryOp, Input)> =
        Activation::ALL.iter().map(|&a| (UnaryOp::Activation(a), away_from_zero(&dims, 1))).collect();
    ops.extend([
        (UnaryOp::Neg, Input::new(&dims, 2)),
        (UnaryOp::Exp, Input::new(&dims, 3)),
        (UnaryOp::Log, Input::within(&dims, 4, 0.2, 2.0)),
        (UnaryOp::Sqrt, Input::within(&dims, 5, 0.2, 2.0)),
        (UnaryOp::Rsqrt, Input::within(&dims, 6, 0.2, 2.0)),
        (UnaryOp::Abs, away_from_zero(&dims, 7)),
        (UnaryOp::Pow(2.5), Input::within(&dims, 8, 0.2, 2.0)),
        (UnaryOp::Clamp { min: -2.0, max: 0.05 }, away_from_zero(&dims, 9)),
        (UnaryOp::LeakyRelu(0.1), away_from_zero(&dims, 10)),
        (UnaryOp::Affine { mul: -1.5, add: 0.25 }, Input::new(&dims, 11)),
        (UnaryOp::Recip, away_from_zero(&dims, 12)),
        (UnaryOp::Square, Input::new(&dims, 13)),
        (UnaryOp::Sin, Input::new(&dims, 14)),
        (UnaryOp::Cos, Input::new(&dims, 15)),
    ]);
    for (op, input) in ops {
        check(&format!("{op:?}"), &[input], SMOOTH, |x| unary(&x[0], op));
    }
}

#[test]
fn binary_ops_broadcast() {
    for op in [BinaryOp::Add, BinaryOp::Sub, BinaryOp::Mul, BinaryOp::Div] {
        let b = if op == BinaryOp::Div { Input::within(&[3, 1], 2, 0.5, 1.5) } else { Input::new(&[3, 1], 2) };
        check(&format!("{op:?}"), &[Input::new(&[2, 3, 4], 1), b], SMOOTH, |t| binary(&t[0], &t[1], op));
    }
    check("Pow", &[Input::within(&[4, 5], 3, 0.3, 2.0), Input::new(&[5], 4)], SMOOTH, |t| {
        binary(&t[0], &t[1], BinaryOp::Pow)
    });
    // b = a +- 0.3, so no pair is within the step of a tie.
    let a = Input::new(&[2, 9], 5);
    let b_values: Vec<f32> =
        a.values.iter().enumerate().map(|(i, v)| v + if i % 2 == 0 { 0.3 } else { -0.3 }).collect();
    for op in [BinaryOp::Maximum, BinaryOp::Minimum] {
        let b = Input { dims: vec![2, 9], values: b_values.clone() };
        check(&format!("{op:?}"), &[Input { dims: a.dims.clone(), values: a.values.clone() }, b], SMOOTH, |t| {
            binary(&t[0], &t[1], op)
        });
    }
}

#[test]
fn where_routes_gradients_to_the_chosen_side() {
    let inputs = [Input::new(&[3, 4], 1), Input::new(&[3, 4], 2), Input::new(&[4], 3)];
    check("where", &inputs, SMOOTH, |t| {
        let condition = compare(&t[0].detach(), &t[1].detach(), CompareOp::Gt)?;
        where_(&condition, &t[1], &t[2])?.add(&t[0])
    });
}

#[test]
fn gated_activation_for_every_activation() {
    use lfvoid::ops::gated::gated_activation;
    for activation in Activation::ALL {
        // Gates away from the kinks at 0; a batch axis in front of rows of 2 x 3.
        check(&format!("gated {activation:?}"), &[away_from_zero(&[2, 3, 6], 21)], SMOOTH, |x| {
            gated_activation(&x[0], activation)
        });
    }
}

/// Through f16 and back: the gradient is the identity's, carried back to f32. The finite
/// difference sees the f16 rounding of the perturbed output (at most 2^-12 for |x| < 1, twice
/// over a central difference of step 2 · 1e-2 against weights |r| ≤ 1): 0.025 absolute, so 0.03.
/// A dropped or doubled gradient is off by |r|, which the eight coordinates' weights exceed.
#[test]
fn precision_round_trip() {
    if !crate::common::gpu().features().contains(wgpu::Features::SHADER_F16) {
        eprintln!("skipped: the adapter has no SHADER_F16");
        return;
    }
    let rounding = crate::common::Tolerance { rtol: 0.0, atol: 0.03 };
    check("f32 -> f16 -> f32", &[Input::new(&[5, 7], 31)], rounding, |t| {
        t[0].to_dtype(lfvoid::DType::F16)?.to_dtype(lfvoid::DType::F32)
    });
}
