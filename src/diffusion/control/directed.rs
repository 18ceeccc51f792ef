//! Directed Diffusion's edit of cross-attention maps: inside a box, the maps of chosen tokens and
//! of trailing end-of-text tokens are scaled down and a Gaussian is added (strengthening); every
//! other entry is multiplied by a weakening factor.

use super::steps::as_written;
use super::words::PromptTokens;
use super::{BoundingBox, DirectedSpec};
use crate::diffusion::tokenizer::CONTEXT_LENGTH;
use crate::diffusion::{DiffusionError, Result};
use crate::ops::edit_args::BoxCells;

/// Checks a structure edit: box edges finite, in [0, 1] and increasing; token indices below 77;
/// a finite weakening factor.
pub fn validate(spec: &DirectedSpec) -> Result<()> {
    let BoundingBox { x0, x1, y0, y1 } = spec.bbox;
    for (edge, value) in [("x0", x0), ("x1", x1), ("y0", y0), ("y1", y1)] {
        if value.is_nan() {
            return Err(DiffusionError::NotFinite { name: format!("box edge {edge}"), value });
        }
        if !(0.0..=1.0).contains(&value) {
            return Err(DiffusionError::BoxOutside { edge, value });
        }
    }
    for (axis, lo, hi) in [("x", x0, x1), ("y", y0, y1)] {
        if lo >= hi {
            return Err(DiffusionError::BoxOrder { axis, lo, hi });
        }
    }
    if let Some(&index) = spec.tokens.iter().find(|&&i| i >= CONTEXT_LENGTH) {
        return Err(DiffusionError::TokenIndex { index });
    }
    if !spec.weaken.is_finite() {
        return Err(DiffusionError::NotFinite { name: "the weakening factor".into(), value: spec.weaken });
    }
    Ok(())
}

/// The box's cells on a map of `res` = (height, width): left = int(width · x0), right =
/// int(width · x1), top = int(height · y0), bottom = int(height · y1) (rows go with y, columns
/// with x). The box may cover no cell at a coarse resolution.
pub fn box_cells(bbox: &BoundingBox, res: (usize, usize)) -> BoxCells {
    let at = |side: usize, edge: f32| (side as f64 * as_written(edge)) as usize;
    let (left, right) = (at(res.1, bbox.x0), at(res.1, bbox.x1));
    let (top, bottom) = (at(res.0, bbox.y0), at(res.0, bbox.y1));
    BoxCells { top, left, height: bottom - top, width: right - left }
}

/// Directed Diffusion's Gaussian over a box of `height` × `width` cells, row-major:
/// G = 1/(2π sx sy) · exp(−((x − mx)²/(2 sx²) + (y − my)²/(2 sy²))) with x = linspace(0, height,
/// height) down the rows, y = linspace(0, width, width) along the columns, mx = int(height/2),
/// my = int(width/2), sx = height/2, sy = width/2; computed in f64.
pub fn gaussian(height: usize, width: usize) -> Vec<f32> {
    let axis = |n: usize| -> Vec<f64> { (0..n).map(|i| linspace(0.0, n as f64, n, i)).collect() };
    let (xs, ys) = (axis(height), axis(width));
    let (mx, my) = ((height / 2) as f64, (width / 2) as f64);
    let (sx, sy) = (height as f64 / 2.0, width as f64 / 2.0);
    let norm = 1.0 / (2.0 * std::f64::consts::PI * sx * sy);
    let mut out = Vec::with_capacity(height * width);
    for x in &xs {
        for y in &ys {
            let e = (x - mx).powi(2) / (2.0 * sx * sx) + (y - my).powi(2) / (2.0 * sy * sy);
            out.push((norm * (-e).exp()) as f32);
        }
    }
    out
}

/// The factor on the strengthened maps at edit step `step` of `steps`: 0.5 · τ with
/// τ = `linspace(9, 0, steps)[step]`.
pub fn strength(step: usize, steps: usize) -> f32 {
    (0.5 * linspace(9.0, 0.0, steps, step)) as f32
}

/// Element `i` of `n` points evenly from `start` to `end` (the first when n = 1).
fn linspace(start: f64, end: f64, n: usize, i: usize) -> f64 {
    if n <= 1 {
        start
    } else {
        start + (end - start) * i as f64 / (n - 1) as f64
    }
}

/// 1 at the tokens strengthened in `target`: the chosen indices and `trailing` positions from
/// the first end-of-text token on, capped at index 76; 0 elsewhere.
pub fn token_mask(target: &PromptTokens, spec: &DirectedSpec) -> Vec<f32> {
    let mut mask = vec![0.0; CONTEXT_LENGTH];
    let trailing = target.eos..(target.eos + spec.trailing).min(CONTEXT_LENGTH);
    for index in spec.tokens.iter().copied().chain(trailing) {
        mask[index] = 1.0;
    }
    mask
}
