//! Reference reductions along one axis, accumulated in f64.

use super::split_at_axis;
use crate::ops::reduce::ReduceOp;

/// `x` viewed as [outer, len, inner] reduced over the middle axis.
pub fn reduce(x: &[f32], dims: &[usize], axis: usize, op: ReduceOp) -> Vec<f32> {
    let (outer, len, inner) = split_at_axis(dims, axis);
    let mut out = Vec::with_capacity(outer * inner);
    for o in 0..outer {
        for i in 0..inner {
            let values: Vec<f64> = (0..len).map(|j| x[(o * len + j) * inner + i] as f64).collect();
            let mean = values.iter().sum::<f64>() / len as f64;
            out.push(match op {
                ReduceOp::Sum => values.iter().sum::<f64>(),
                ReduceOp::Mean => mean,
                ReduceOp::Max => values.iter().cloned().fold(f64::MIN, f64::max),
                ReduceOp::Min => values.iter().cloned().fold(f64::MAX, f64::min),
                ReduceOp::Variance { correction } => {
                    values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (len as f64 - correction as f64)
                }
            } as f32);
        }
    }
    out
}

/// First index of the maximum along the middle axis of [outer, len, inner].
pub fn argmax(x: &[f32], dims: &[usize], axis: usize) -> Vec<u32> {
    let (outer, len, inner) = split_at_axis(dims, axis);
    let mut out = Vec::with_capacity(outer * inner);
    for o in 0..outer {
        for i in 0..inner {
            let mut best = 0;
            for j in 1..len {
                if x[(o * len + j) * inner + i] > x[(o * len + best) * inner + i] {
                    best = j;
                }
            }
            out.push(best as u32);
        }
    }
    out
}

/// Softmax (or log-softmax) of each row of length `len`, in f64.
pub fn softmax(x: &[f32], len: usize, log: bool) -> Vec<f32> {
    x.chunks(len)
        .flat_map(|row| {
            let max = row.iter().cloned().fold(f32::MIN, f32::max) as f64;
            let total: f64 = row.iter().map(|&v| (v as f64 - max).exp()).sum();
            row.iter()
                .map(
                    move |&v| {
                        if log {
                            (v as f64 - max - total.ln()) as f32
                        } else {
                            ((v as f64 - max).exp() / total) as f32
                        }
                    },
                )
                .collect::<Vec<_>>()
        })
        .collect()
}
