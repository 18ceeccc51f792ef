//! Reference upsampling and pooling.

use crate::ops::resample::{Pool2dOptions, PoolKind};

/// Nearest upsampling of [planes, h, w] by `f`.
pub fn upsample_nearest(x: &[f32], planes: usize, h: usize, w: usize, f: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(x.len() * f * f);
    for p in 0..planes {
        for y in 0..h * f {
            for xx in 0..w * f {
                out.push(x[(p * h + y / f) * w + xx / f]);
            }
        }
    }
    out
}

/// Pooling of [planes, h, w]; returns the output and (ho, wo).
pub fn pool2d(
    x: &[f32],
    planes: usize,
    h: usize,
    w: usize,
    kind: PoolKind,
    o: &Pool2dOptions,
) -> (Vec<f32>, (usize, usize)) {
    let ho = (h + 2 * o.padding.0 - o.kernel.0) / o.stride.0 + 1;
    let wo = (w + 2 * o.padding.1 - o.kernel.1) / o.stride.1 + 1;
    let mut out = Vec::with_capacity(planes * ho * wo);
    for p in 0..planes {
        for oy in 0..ho {
            for ox in 0..wo {
                let mut best = f32::MIN;
                let mut sum = 0.0f64;
                for ky in 0..o.kernel.0 {
                    for kx in 0..o.kernel.1 {
                        let y = (oy * o.stride.0 + ky) as isize - o.padding.0 as isize;
                        let xx = (ox * o.stride.1 + kx) as isize - o.padding.1 as isize;
                        if y < 0 || xx < 0 || y >= h as isize || xx >= w as isize {
                            continue;
                        }
                        let v = x[(p * h + y as usize) * w + xx as usize];
                        best = best.max(v);
                        sum += v as f64;
                    }
                }
                out.push(match kind {
                    PoolKind::Max => best,
                    PoolKind::Average => (sum / (o.kernel.0 * o.kernel.1) as f64) as f32,
                });
            }
        }
    }
    (out, (ho, wo))
}

/// The gradient of [`pool2d`]'s input [planes, h, w] from the output gradient; max pooling sends
/// each window's gradient to its first maximum in row-major order.
pub fn pool2d_backward(
    x: &[f32],
    grad: &[f32],
    planes: usize,
    h: usize,
    w: usize,
    kind: PoolKind,
    o: &Pool2dOptions,
) -> Vec<f32> {
    let ho = (h + 2 * o.padding.0 - o.kernel.0) / o.stride.0 + 1;
    let wo = (w + 2 * o.padding.1 - o.kernel.1) / o.stride.1 + 1;
    let mut out = vec![0.0f64; planes * h * w];
    for p in 0..planes {
        for oy in 0..ho {
            for ox in 0..wo {
                let g = grad[(p * ho + oy) * wo + ox] as f64;
                let mut best: Option<(f32, usize)> = None;
                for ky in 0..o.kernel.0 {
                    for kx in 0..o.kernel.1 {
                        let y = (oy * o.stride.0 + ky) as isize - o.padding.0 as isize;
                        let xx = (ox * o.stride.1 + kx) as isize - o.padding.1 as isize;
                        if y < 0 || xx < 0 || y >= h as isize || xx >= w as isize {
                            continue;
                        }
                        let at = (p * h + y as usize) * w + xx as usize;
                        match kind {
                            PoolKind::Average => out[at] += g / (o.kernel.0 * o.kernel.1) as f64,
                            PoolKind::Max => {
                                if best.is_none_or(|(v, _)| x[at] > v) {
                                    best = Some((x[at], at));
                                }
                            }
                        }
                    }
                }
                if let Some((_, at)) = best {
                    out[at] += g;
                }
            }
        }
    }
    out.iter().map(|&v| v as f32).collect()
}
