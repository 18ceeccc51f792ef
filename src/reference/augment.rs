//! Reference replicate padding and bilinear translation, with their adjoints by scattering.

/// [planes, h, w] padded by `pad` with edge copies.
pub fn pad_replicate(x: &[f32], planes: usize, h: usize, w: usize, pad: usize) -> Vec<f32> {
    let (hp, wp) = (h + 2 * pad, w + 2 * pad);
    let mut out = Vec::with_capacity(planes * hp * wp);
    for p in 0..planes {
        for y in 0..hp {
            for xx in 0..wp {
                let sy = y.saturating_sub(pad).min(h - 1);
                let sx = xx.saturating_sub(pad).min(w - 1);
                out.push(x[(p * h + sy) * w + sx]);
            }
        }
    }
    out
}

/// The adjoint of [`pad_replicate`]: each padded gradient added to the pixel it copied.
pub fn pad_replicate_backward(grad: &[f32], planes: usize, h: usize, w: usize, pad: usize) -> Vec<f32> {
    let (hp, wp) = (h + 2 * pad, w + 2 * pad);
    let mut out = vec![0.0f64; planes * h * w];
    for p in 0..planes {
        for y in 0..hp {
            for xx in 0..wp {
                let sy = y.saturating_sub(pad).min(h - 1);
                let sx = xx.saturating_sub(pad).min(w - 1);
                out[(p * h + sy) * w + sx] += grad[(p * hp + y) * wp + xx] as f64;
            }
        }
    }
    out.iter().map(|&v| v as f32).collect()
}

/// The four (row, column, weight) taps of a bilinear sample at (y, x).
fn taps(y: f64, x: f64) -> [(isize, isize, f64); 4] {
    let (y0, x0) = (y.floor(), x.floor());
    let (fy, fx) = (y - y0, x - x0);
    let (y0, x0) = (y0 as isize, x0 as isize);
    [
        (y0, x0, (1.0 - fy) * (1.0 - fx)),
        (y0, x0 + 1, (1.0 - fy) * fx),
        (y0 + 1, x0, fy * (1.0 - fx)),
        (y0 + 1, x0 + 1, fy * fx),
    ]
}

/// Dims of a translation: input [n, c, h, w], output (ho, wo).
#[derive(Debug, Clone, Copy)]
pub struct TranslateDims {
    /// The input's [N, C, H, W].
    pub input: [usize; 4],
    /// The output's (height, width).
    pub out: (usize, usize),
}

/// Visits every (output index, input index, weight) of a translation's bilinear taps that lands
/// inside the input.
fn for_each_tap(offsets: &[f32], dims: TranslateDims, mut visit: impl FnMut(usize, usize, f64)) {
    let [n, c, h, w] = dims.input;
    let (ho, wo) = dims.out;
    for plane in 0..n * c {
        let sample = plane / c;
        for i in 0..ho {
            for j in 0..wo {
                let at = taps(i as f64 + offsets[2 * sample] as f64, j as f64 + offsets[2 * sample + 1] as f64);
                for (y, x, weight) in at {
                    if y >= 0 && x >= 0 && (y as usize) < h && (x as usize) < w {
                        visit((plane * ho + i) * wo + j, (plane * h + y as usize) * w + x as usize, weight);
                    }
                }
            }
        }
    }
}

/// x sampled bilinearly at (i + offsets[n][0], j + offsets[n][1]), zero outside.
pub fn translate_bilinear(x: &[f32], offsets: &[f32], dims: TranslateDims) -> Vec<f32> {
    let [n, c, _, _] = dims.input;
    let mut out = vec![0.0f64; n * c * dims.out.0 * dims.out.1];
    for_each_tap(offsets, dims, |o, i, weight| out[o] += weight * x[i] as f64);
    out.iter().map(|&v| v as f32).collect()
}

/// The adjoint of [`translate_bilinear`]: each output gradient spread over its taps.
pub fn translate_bilinear_backward(grad: &[f32], offsets: &[f32], dims: TranslateDims) -> Vec<f32> {
    let [n, c, h, w] = dims.input;
    let mut out = vec![0.0f64; n * c * h * w];
    for_each_tap(offsets, dims, |o, i, weight| out[i] += weight * grad[o] as f64);
    out.iter().map(|&v| v as f32).collect()
}
