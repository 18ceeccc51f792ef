//! Reference convolutions, direct loops in f64.

use crate::ops::conv::Conv2dOptions;

/// Dimensions of a convolution's operands.
#[derive(Debug, Clone, Copy)]
pub struct ConvDims {
    /// Input [N, C, H, W].
    pub input: [usize; 4],
    /// Weight: [Cout, Cin / g, KH, KW] for conv2d, [Cin, Cout / g, KH, KW] for the transpose.
    pub weight: [usize; 4],
}

/// conv2d; returns the output and its dims.
pub fn conv2d(x: &[f32], w: &[f32], bias: Option<&[f32]>, dims: ConvDims, o: &Conv2dOptions) -> (Vec<f32>, [usize; 4]) {
    let [n, cin, h, wd] = dims.input;
    let [cout, cin_g, kh, kw] = dims.weight;
    let g = o.groups;
    let cout_g = cout / g;
    let size = |input: usize, k: usize, s: usize, p: usize, d: usize| (input + 2 * p - d * (k - 1) - 1) / s + 1;
    let (ho, wo) =
        (size(h, kh, o.stride.0, o.padding.0, o.dilation.0), size(wd, kw, o.stride.1, o.padding.1, o.dilation.1));
    let mut out = vec![0.0; n * cout * ho * wo];
    for b in 0..n {
        for co in 0..cout {
            let group = co / cout_g;
            for oy in 0..ho {
                for ox in 0..wo {
                    let mut acc = bias.map_or(0.0, |bias| bias[co] as f64);
                    for ci in 0..cin_g {
                        let c = group * cin_g + ci;
                        for ky in 0..kh {
                            let iy = (oy * o.stride.0 + ky * o.dilation.0) as isize - o.padding.0 as isize;
                            if iy < 0 || iy >= h as isize {
                                continue;
                            }
                            for kx in 0..kw {
                                let ix = (ox * o.stride.1 + kx * o.dilation.1) as isize - o.padding.1 as isize;
                                if ix < 0 || ix >= wd as isize {
                                    continue;
                                }
                                let xv = x[((b * cin + c) * h + iy as usize) * wd + ix as usize] as f64;
                                let wv = w[((co * cin_g + ci) * kh + ky) * kw + kx] as f64;
                                acc += xv * wv;
                            }
                        }
                    }
                    out[((b * cout + co) * ho + oy) * wo + ox] = acc as f32;
                }
            }
        }
    }
    (out, [n, cout, ho, wo])
}

/// conv_transpose2d by scattering each input element; returns the output and its dims.
pub fn conv_transpose2d(
    x: &[f32],
    w: &[f32],
    bias: Option<&[f32]>,
    dims: ConvDims,
    o: &Conv2dOptions,
) -> (Vec<f32>, [usize; 4]) {
    let [n, cin, h, wd] = dims.input;
    let [_, cout_g, kh, kw] = dims.weight;
    let g = o.groups;
    let cin_g = cin / g;
    let cout = cout_g * g;
    let size = |input: usize, k: usize, s: usize, p: usize, d: usize, extra: usize| {
        (input - 1) * s + d * (k - 1) + extra + 1 - 2 * p
    };
    let ho = size(h, kh, o.stride.0, o.padding.0, o.dilation.0, o.output_padding.0);
    let wo = size(wd, kw, o.stride.1, o.padding.1, o.dilation.1, o.output_padding.1);
    let mut acc = vec![0.0f64; n * cout * ho * wo];
    for b in 0..n {
        for c in 0..cin {
            let group = c / cin_g;
            for iy in 0..h {
                for ix in 0..wd {
                    let xv = x[((b * cin + c) * h + iy) * wd + ix] as f64;
                    for co in 0..cout_g {
                        for ky in 0..kh {
                            let oy = (iy * o.stride.0 + ky * o.dilation.0) as isize - o.padding.0 as isize;
                            if oy < 0 || oy >= ho as isize {
                                continue;
                            }
                            for kx in 0..kw {
                                let ox = (ix * o.stride.1 + kx * o.dilation.1) as isize - o.padding.1 as isize;
                                if ox < 0 || ox >= wo as isize {
                                    continue;
                                }
                                let wv = w[((c * cout_g + co) * kh + ky) * kw + kx] as f64;
                                let channel = group * cout_g + co;
                                acc[((b * cout + channel) * ho + oy as usize) * wo + ox as usize] += xv * wv;
                            }
                        }
                    }
                }
            }
        }
    }
    let out = acc
        .iter()
        .enumerate()
        .map(|(i, v)| (v + bias.map_or(0.0, |bias| bias[(i / (ho * wo)) % cout] as f64)) as f32)
        .collect();
    (out, [n, cout, ho, wo])
}

/// conv2d's weight gradient [Cout, Cin / g, KH, KW] from its input x and output gradient `grad`
/// (dims: the input's, and the weight's).
pub fn conv2d_weight_grad(x: &[f32], grad: &[f32], dims: ConvDims, o: &Conv2dOptions) -> Vec<f32> {
    let [n, cin, h, wd] = dims.input;
    let [cout, cin_g, kh, kw] = dims.weight;
    let cout_g = cout / o.groups;
    let ho = (h + 2 * o.padding.0 - o.dilation.0 * (kh - 1) - 1) / o.stride.0 + 1;
    let wo = (wd + 2 * o.padding.1 - o.dilation.1 * (kw - 1) - 1) / o.stride.1 + 1;
    let mut out = vec![0.0f32; cout * cin_g * kh * kw];
    for co in 0..cout {
        let group = co / cout_g;
        for ci in 0..cin_g {
            let c = group * cin_g + ci;
            for ky in 0..kh {
                for kx in 0..kw {
                    let mut acc = 0.0f64;
                    for b in 0..n {
                        for oy in 0..ho {
                            let iy = (oy * o.stride.0 + ky * o.dilation.0) as isize - o.padding.0 as isize;
                            if iy < 0 || iy >= h as isize {
                                continue;
                            }
                            for ox in 0..wo {
                                let ix = (ox * o.stride.1 + kx * o.dilation.1) as isize - o.padding.1 as isize;
                                if ix < 0 || ix >= wd as isize {
                                    continue;
                                }
                                acc += grad[((b * cout + co) * ho + oy) * wo + ox] as f64
                                    * x[((b * cin + c) * h + iy as usize) * wd + ix as usize] as f64;
                            }
                        }
                    }
                    out[((co * cin_g + ci) * kh + ky) * kw + kx] = acc as f32;
                }
            }
        }
    }
    out
}
