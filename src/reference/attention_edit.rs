//! Reference attention editing on a CFG batch of probabilities [B, H, Lq, Lk]: rows before and at
//! `cond_start` (the unconditional half and the conditional source) pass through unchanged; each
//! conditional target row cond_start + 1 + t is rewritten from itself and the source row.
//! The argument types are the kernels' own ([`crate::ops::edit_args`]), here with `T` = `&[f32]`.

use crate::ops::edit_args::{BlendDims, CrossEdit, ProbsDims};

/// Row `b`, head `h`, query `q` of `probs`: its Lk entries.
fn row(probs: &[f32], dims: ProbsDims, b: usize, h: usize, q: usize) -> &[f32] {
    let start = ((b * dims.heads + h) * dims.lq + q) * dims.lk;
    &probs[start..start + dims.lk]
}

/// The target rows of a cross-attention call rewritten by `edit`.
pub fn edit_cross(probs: &[f32], dims: ProbsDims, edit: &CrossEdit<&[f32]>) -> Vec<f32> {
    let lk = dims.lk;
    let mut out = probs.to_vec();
    for t in 0..dims.targets() {
        let tokens = &edit.tokens[t * 3 * lk..(t + 1) * 3 * lk];
        let (alpha, weight, strengthened) = (&tokens[..lk], &tokens[lk..2 * lk], &tokens[2 * lk..]);
        for h in 0..dims.heads {
            for q in 0..dims.lq {
                let own = row(probs, dims, dims.cond_start + 1 + t, h, q);
                let source = row(probs, dims, dims.cond_start, h, q);
                let start = (((dims.cond_start + 1 + t) * dims.heads + h) * dims.lq + q) * lk;
                for n in 0..lk {
                    let mut v = own[n];
                    if let Some(mapper) = edit.mapper {
                        let replaced: f32 = (0..lk).map(|w| source[w] * mapper[(t * lk + w) * lk + n]).sum();
                        v = alpha[n] * replaced + (1.0 - alpha[n]) * v;
                    }
                    v *= weight[n];
                    if let Some(d) = &edit.directed {
                        let (y, x) = (q / d.map_width, q % d.map_width);
                        v = if strengthened[n] != 0.0 && d.cells.contains(y, x) {
                            v * d.strength + d.gauss[(y - d.cells.top) * d.cells.width + (x - d.cells.left)]
                        } else {
                            v * d.weaken
                        };
                    }
                    out[start + n] = v;
                }
            }
        }
    }
    out
}

/// Self-attention injection: every target row becomes a copy of the source row.
pub fn inject_self(probs: &[f32], dims: ProbsDims) -> Vec<f32> {
    let plane = dims.heads * dims.lq * dims.lk;
    let mut out = probs.to_vec();
    let source = dims.cond_start * plane..(dims.cond_start + 1) * plane;
    for b in dims.cond_start + 1..dims.batch {
        out.copy_within(source.clone(), b * plane);
    }
    out
}

/// LocalBlend's running sum [P, Lq] (P = 1 + T conditional prompts) plus this call's
/// Σ_heads Σ_n weights[p, n] · probs[cond_start + p, h, q, n].
pub fn blend_accumulate(sum: &[f32], probs: &[f32], dims: ProbsDims, weights: &[f32]) -> Vec<f32> {
    let prompts = dims.batch - dims.cond_start;
    let mut out = sum.to_vec();
    for p in 0..prompts {
        for q in 0..dims.lq {
            let mut acc = sum[p * dims.lq + q];
            for h in 0..dims.heads {
                let entries = row(probs, dims, dims.cond_start + p, h, q);
                for (n, &a) in entries.iter().enumerate() {
                    acc += a * weights[p * dims.lk + n];
                }
            }
            out[p * dims.lq + q] = acc;
        }
    }
    out
}

/// The 3×3 max-pooled (stride 1, padding 1) map of prompt `p` at the map cell nearest to latent
/// cell (y, x) (source index = ⌊dst · in / out⌋).
pub fn pooled_at(sums: &[f32], dims: BlendDims, p: usize, y: usize, x: usize) -> f32 {
    let (h, w) = dims.map;
    let (sy, sx) = (y * h / dims.latent.0, x * w / dims.latent.1);
    let mut best = f32::NEG_INFINITY;
    for yy in sy.saturating_sub(1)..(sy + 2).min(h) {
        for xx in sx.saturating_sub(1)..(sx + 2).min(w) {
            best = best.max(sums[(p * h + yy) * w + xx]);
        }
    }
    best
}

/// LocalBlend: each prompt's mask is pooled / max(pooled) > threshold on the latent grid (empty
/// where the maximum is 0); target
/// t's mask is the union with the source's, and its latents become x_src + mask · (x_t − x_src).
/// Returns the blended latents and the masks [T, H, W] (1 or 0).
pub fn local_blend(latents: &[f32], sums: &[f32], dims: BlendDims, threshold: f32) -> (Vec<f32>, Vec<f32>) {
    let (lh, lw) = dims.latent;
    let maxima: Vec<f32> = (0..dims.prompts)
        .map(|p| (0..lh * lw).map(|i| pooled_at(sums, dims, p, i / lw, i % lw)).fold(f32::NEG_INFINITY, f32::max))
        .collect();
    let above =
        |p: usize, y: usize, x: usize| maxima[p] > 0.0 && pooled_at(sums, dims, p, y, x) / maxima[p] > threshold;
    let plane = dims.channels * lh * lw;
    let mut out = latents.to_vec();
    let mut masks = Vec::with_capacity((dims.prompts - 1) * lh * lw);
    for p in 1..dims.prompts {
        for i in 0..lh * lw {
            masks.push(if above(0, i / lw, i % lw) || above(p, i / lw, i % lw) { 1.0 } else { 0.0 });
        }
        let mask = &masks[(p - 1) * lh * lw..];
        for c in 0..dims.channels {
            for i in 0..lh * lw {
                let (src, own) = (latents[c * lh * lw + i], latents[p * plane + c * lh * lw + i]);
                out[p * plane + c * lh * lw + i] = src + mask[i] * (own - src);
            }
        }
    }
    (out, masks)
}
