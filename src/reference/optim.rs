//! Reference optimiser steps, the same f32 arithmetic as the fused kernels (and PyTorch's
//! single-tensor implementation), one element at a time.

use crate::ops::optim::{AdamStep, SgdStep};

/// One Adam/AdamW step on slices, in place.
pub fn adam_step(param: &mut [f32], grad: &[f32], exp_avg: &mut [f32], exp_avg_sq: &mut [f32], s: &AdamStep) {
    let t = s.step as i32;
    let step_size = (s.lr as f64 / (1.0 - (s.beta1 as f64).powi(t))) as f32;
    let correction2_sqrt = (1.0 - (s.beta2 as f64).powi(t)).sqrt() as f32;
    for i in 0..param.len() {
        let mut p = param[i];
        let mut g = grad[i];
        if s.decoupled {
            p *= 1.0 - s.lr * s.weight_decay;
        } else {
            g += s.weight_decay * p;
        }
        exp_avg[i] += (1.0 - s.beta1) * (g - exp_avg[i]);
        exp_avg_sq[i] = exp_avg_sq[i] * s.beta2 + (1.0 - s.beta2) * g * g;
        param[i] = p - step_size * (exp_avg[i] / (exp_avg_sq[i].sqrt() / correction2_sqrt + s.eps));
    }
}

/// One SGD step on slices, in place.
pub fn sgd_step(param: &mut [f32], grad: &[f32], buffer: &mut [f32], s: &SgdStep) {
    for i in 0..param.len() {
        let mut d = grad[i] + s.weight_decay * param[i];
        if s.momentum != 0.0 {
            buffer[i] = if s.first { d } else { s.momentum * buffer[i] + (1.0 - s.dampening) * d };
            d = buffer[i];
        }
        param[i] -= s.lr * d;
    }
}
