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
