//! Reference attention on contiguous [B, H, L, D] heads, in f64.

/// The sizes of contiguous attention heads: `bh` heads (batch times heads) of `lq` queries and `lk`
/// keys, each `d` wide.
#[derive(Clone, Copy, Debug)]
pub struct HeadDims {
    /// Heads over the batch (B * H).
    pub bh: usize,
    /// Queries per head.
    pub lq: usize,
    /// Keys (and values) per head.
    pub lk: usize,
    /// Head width.
    pub d: usize,
}

/// softmax(q k^T scale + mask) v and the probabilities; `mask` is a full [B, H, Lq, Lk] tensor.
pub fn attention(
    q: &[f32],
    k: &[f32],
    v: &[f32],
    dims: HeadDims,
    scale: f32,
    mask: Option<&[f32]>,
) -> (Vec<f32>, Vec<f32>) {
    let HeadDims { bh, lq, lk, d } = dims;
    let mut out = vec![0.0; bh * lq * d];
    let mut probs = vec![0.0; bh * lq * lk];
    for z in 0..bh {
        for i in 0..lq {
            let scores: Vec<f64> = (0..lk)
                .map(|j| {
                    let dot: f64 =
                        (0..d).map(|c| q[(z * lq + i) * d + c] as f64 * k[(z * lk + j) * d + c] as f64).sum();
                    dot * scale as f64 + mask.map_or(0.0, |m| m[(z * lq + i) * lk + j] as f64)
                })
                .collect();
            let max = scores.iter().cloned().fold(f64::MIN, f64::max);
            let total: f64 = scores.iter().map(|s| (s - max).exp()).sum();
            for j in 0..lk {
                let p = (scores[j] - max).exp() / total;
                probs[(z * lq + i) * lk + j] = p as f32;
                for c in 0..d {
                    out[(z * lq + i) * d + c] += (p * v[(z * lk + j) * d + c] as f64) as f32;
                }
            }
        }
    }
    (out, probs)
}

/// The gradients (dq, dk, dv) of [`attention`]'s output for the output gradient `grad`
/// [B·H, Lq, D]: dS = P ∘ (dP − rowsum(dP ∘ P)) with dP = grad vᵀ, dq = scale dS k,
/// dk = scale dSᵀ q, dv = Pᵀ grad, in f64.
pub fn attention_backward(
    (q, k, v): (&[f32], &[f32], &[f32]),
    grad: &[f32],
    dims: HeadDims,
    scale: f32,
    mask: Option<&[f32]>,
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let HeadDims { bh, lq, lk, d } = dims;
    let (_, probs) = attention(q, k, v, dims, scale, mask);
    let (mut dq, mut dk, mut dv) = (vec![0f64; bh * lq * d], vec![0f64; bh * lk * d], vec![0f64; bh * lk * d]);
    let at = |x: &[f32], i: usize| f64::from(x[i]);
    for z in 0..bh {
        for i in 0..lq {
            let g = |c: usize| at(grad, (z * lq + i) * d + c);
            let p = |j: usize| at(&probs, (z * lq + i) * lk + j);
            let dp: Vec<f64> = (0..lk).map(|j| (0..d).map(|c| g(c) * at(v, (z * lk + j) * d + c)).sum()).collect();
            let mean: f64 = (0..lk).map(|j| p(j) * dp[j]).sum();
            for j in 0..lk {
                let ds = p(j) * (dp[j] - mean) * f64::from(scale);
                for c in 0..d {
                    dq[(z * lq + i) * d + c] += ds * at(k, (z * lk + j) * d + c);
                    dk[(z * lk + j) * d + c] += ds * at(q, (z * lq + i) * d + c);
                    dv[(z * lk + j) * d + c] += p(j) * g(c);
                }
            }
        }
    }
    let narrow = |x: Vec<f64>| x.into_iter().map(|v| v as f32).collect();
    (narrow(dq), narrow(dk), narrow(dv))
}
