//! Reference elementwise maps.

use crate::ops::elementwise::{BinaryOp, CompareOp, UnaryOp};
use crate::ops::Activation;
use crate::Shape;

/// erf to f64 precision (Abramowitz & Stegun 7.1.26 is the kernel's; this is the exact series
/// for |x| < 3 and the asymptotic tail beyond, accurate to ~1e-12).
pub fn erf(x: f64) -> f64 {
    if x.abs() > 3.0 {
        let t = 1.0 / (x * x);
        let tail = (-x * x).exp() / (x.abs() * std::f64::consts::PI.sqrt())
            * (1.0 - 0.5 * t + 0.75 * t * t - 1.875 * t * t * t);
        return x.signum() * (1.0 - tail);
    }
    let mut sum = 0.0;
    let mut term = x;
    let mut n = 0.0;
    while term.abs() > 1e-17 {
        sum += term / (2.0 * n + 1.0);
        n += 1.0;
        term *= -x * x / n;
    }
    sum * 2.0 / std::f64::consts::PI.sqrt()
}

/// An activation at f64 precision.
pub fn activate(activation: Activation, x: f32) -> f32 {
    let x = x as f64;
    let sigmoid = |v: f64| 1.0 / (1.0 + (-v).exp());
    (match activation {
        Activation::Identity => x,
        Activation::Relu => x.max(0.0),
        Activation::Sigmoid => sigmoid(x),
        Activation::Tanh => x.tanh(),
        Activation::Silu => x * sigmoid(x),
        Activation::GeluErf => 0.5 * x * (1.0 + erf(x / std::f64::consts::SQRT_2)),
        Activation::GeluTanh => {
            0.5 * x * (1.0 + ((2.0 / std::f64::consts::PI).sqrt() * (x + 0.044715 * x.powi(3))).tanh())
        }
        Activation::QuickGelu => x * sigmoid(1.702 * x),
    }) as f32
}

/// One unary op.
pub fn unary(op: UnaryOp, x: f32) -> f32 {
    match op {
        UnaryOp::Activation(a) => activate(a, x),
        UnaryOp::Neg => -x,
        UnaryOp::Exp => x.exp(),
        UnaryOp::Log => x.ln(),
        UnaryOp::Sqrt => x.sqrt(),
        UnaryOp::Rsqrt => 1.0 / x.sqrt(),
        UnaryOp::Abs => x.abs(),
        UnaryOp::Pow(p) => x.powf(p),
        UnaryOp::Clamp { min, max } => x.clamp(min, max),
        UnaryOp::LeakyRelu(slope) => {
            if x >= 0.0 {
                x
            } else {
                slope * x
            }
        }
        UnaryOp::Affine { mul, add } => x * mul + add,
        UnaryOp::Recip => 1.0 / x,
        UnaryOp::Square => x * x,
        UnaryOp::Sin => x.sin(),
        UnaryOp::Cos => x.cos(),
    }
}

/// One binary op.
pub fn binary_op(op: BinaryOp, a: f32, b: f32) -> f32 {
    match op {
        BinaryOp::Add => a + b,
        BinaryOp::Sub => a - b,
        BinaryOp::Mul => a * b,
        BinaryOp::Div => a / b,
        BinaryOp::Pow => a.powf(b),
        BinaryOp::Maximum => a.max(b),
        BinaryOp::Minimum => a.min(b),
    }
}

/// One comparison as 1.0 / 0.0.
pub fn compare_op(op: CompareOp, a: f32, b: f32) -> f32 {
    let holds = match op {
        CompareOp::Eq => a == b,
        CompareOp::Ne => a != b,
        CompareOp::Lt => a < b,
        CompareOp::Le => a <= b,
        CompareOp::Gt => a > b,
        CompareOp::Ge => a >= b,
    };
    if holds {
        1.0
    } else {
        0.0
    }
}

/// Applies `f` to the operands broadcast together; returns the values and the broadcast shape.
pub fn broadcast_map(inputs: &[(&[f32], &[usize])], f: impl Fn(&[f32]) -> f32) -> (Vec<f32>, Vec<usize>) {
    let mut shape = Shape::new(inputs[0].1);
    for (_, dims) in &inputs[1..] {
        shape = Shape::broadcast("reference", &shape, &Shape::new(*dims)).expect("reference operands broadcast");
    }
    let strides: Vec<Vec<usize>> = inputs.iter().map(|(_, d)| Shape::new(*d).broadcast_strides(&shape)).collect();
    let out_strides = shape.strides();
    let values = (0..shape.numel())
        .map(|i| {
            let args: Vec<f32> = inputs
                .iter()
                .zip(&strides)
                .map(|((data, _), st)| {
                    let offset: usize = (0..shape.rank()).map(|d| (i / out_strides[d]) % shape.dims()[d] * st[d]).sum();
                    data[offset]
                })
                .collect();
            f(&args)
        })
        .collect();
    (values, shape.dims().to_vec())
}

/// d op(x) / dx at f64 precision (the backward kernel's twin); clamp passes inside and at its
/// ends, abs has derivative 0 at 0, relu 0 at 0.
pub fn unary_derivative(op: UnaryOp, x: f32) -> f32 {
    let x = x as f64;
    let sigmoid = |v: f64| 1.0 / (1.0 + (-v).exp());
    let sqrt_2_over_pi = (2.0 / std::f64::consts::PI).sqrt();
    (match op {
        UnaryOp::Activation(Activation::Identity) => 1.0,
        UnaryOp::Activation(Activation::Relu) => {
            if x > 0.0 {
                1.0
            } else {
                0.0
            }
        }
        UnaryOp::Activation(Activation::Sigmoid) => sigmoid(x) * (1.0 - sigmoid(x)),
        UnaryOp::Activation(Activation::Tanh) => 1.0 - x.tanh().powi(2),
        UnaryOp::Activation(Activation::Silu) => sigmoid(x) * (1.0 + x * (1.0 - sigmoid(x))),
        UnaryOp::Activation(Activation::GeluErf) => {
            0.5 * (1.0 + erf(x / std::f64::consts::SQRT_2))
                + x * (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt()
        }
        UnaryOp::Activation(Activation::GeluTanh) => {
            let t = (sqrt_2_over_pi * (x + 0.044715 * x.powi(3))).tanh();
            0.5 * (1.0 + t) + 0.5 * x * (1.0 - t * t) * sqrt_2_over_pi * (1.0 + 3.0 * 0.044715 * x * x)
        }
        UnaryOp::Activation(Activation::QuickGelu) => {
            sigmoid(1.702 * x) * (1.0 + 1.702 * x * (1.0 - sigmoid(1.702 * x)))
        }
        UnaryOp::Neg => -1.0,
        UnaryOp::Exp => x.exp(),
        UnaryOp::Log => 1.0 / x,
        UnaryOp::Sqrt => 0.5 / x.sqrt(),
        UnaryOp::Rsqrt => -0.5 * x.powf(-1.5),
        UnaryOp::Abs => {
            if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else {
                0.0
            }
        }
        UnaryOp::Pow(p) => p as f64 * x.powf(p as f64 - 1.0),
        UnaryOp::Clamp { min, max } => {
            if x >= min as f64 && x <= max as f64 {
                1.0
            } else {
                0.0
            }
        }
        UnaryOp::LeakyRelu(slope) => {
            if x >= 0.0 {
                1.0
            } else {
                slope as f64
            }
        }
        UnaryOp::Affine { mul, .. } => mul as f64,
        UnaryOp::Recip => -1.0 / (x * x),
        UnaryOp::Square => 2.0 * x,
        UnaryOp::Sin => x.cos(),
        UnaryOp::Cos => -x.sin(),
    }) as f32
}

/// The gated activation over rows of `2 * half` values: value · act(gate) per row (the `gated`
/// kernel's twin).
pub fn gated(h: &[f32], half: usize, activation: Activation) -> Vec<f32> {
    h.chunks(2 * half).flat_map(|row| (0..half).map(move |j| row[j] * activate(activation, row[half + j]))).collect()
}
