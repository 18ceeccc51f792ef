//! 2-D convolution (NCHW) with stride, padding, dilation and groups, and its transpose.

use bytemuck::{Pod, Zeroable};

use super::activation::Activation;
use super::index::index_select;
use super::layout::permute;
use super::params::{count, signed};
use super::reduce::{reduce, ReduceOp};
use crate::autograd::{is_tracking, record};
use crate::gpu::{Grid, Kernel, KernelForm, Shader};
use crate::{DType, Error, Result, Shape, Tensor};

const CONV2D: Kernel = Kernel::new(Shader::Conv, "conv2d");
/// The [`KernelForm::Tiled`] forward: 64 output channels x 64 pixels per workgroup from tiles in
/// workgroup memory; any kernel size, stride, padding, dilation and groups.
const CONV2D_TILED: Kernel = Kernel::new(Shader::Conv, "conv2d_tiled");
/// Output channels and pixels per `conv2d_tiled` workgroup.
const TILE: usize = 64;
const CONV2D_WEIGHT_GRAD: Kernel = Kernel::new(Shader::Conv, "conv2d_weight_grad");
/// The weight gradient splits its (sample, output row) sum until about this many threads run.
const WEIGHT_GRAD_THREADS: usize = 16_384;
const CONV_TRANSPOSE2D: Kernel = Kernel::new(Shader::Conv, "conv_transpose2d");
const WG_X: usize = 16;
const WG_Y: usize = 8;

/// Geometry of a convolution, per spatial axis as (height, width).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Conv2dOptions {
    /// Step between applications (default 1).
    pub stride: (usize, usize),
    /// Zeros added on each side (default 0).
    pub padding: (usize, usize),
    /// Spacing between kernel taps (default 1).
    pub dilation: (usize, usize),
    /// Channel groups; input and output channels must both divide (default 1).
    pub groups: usize,
    /// Extra rows/columns on the bottom/right of a transposed convolution's output (default 0).
    pub output_padding: (usize, usize),
}

impl Default for Conv2dOptions {
    fn default() -> Self {
        Self { stride: (1, 1), padding: (0, 0), dilation: (1, 1), groups: 1, output_padding: (0, 0) }
    }
}

impl Conv2dOptions {
    /// Stride 1 with `padding` on every side: the U-Net's 3x3 convolutions use `same(1)`.
    pub fn same(padding: usize) -> Self {
        Self { padding: (padding, padding), ..Self::default() }
    }
}

/// The fused epilogue of a convolution: act(conv + bias + sample_bias) + residual, stored NCHW or
/// channels last. Every part is optional; fused parts save one dispatch each.
#[derive(Debug, Clone, Copy, Default)]
pub struct Epilogue<'a> {
    /// One value per output channel.
    pub bias: Option<&'a Tensor>,
    /// One value per (sample, output channel), [N, Cout]: a ResNet's projected time embedding.
    pub sample_bias: Option<&'a Tensor>,
    /// Applied after the biases.
    pub activation: Activation,
    /// Added last, shaped like the output: a residual connection.
    pub residual: Option<&'a Tensor>,
    /// Output [N, Ho·Wo, Cout] (each pixel a token, channels fastest) instead of
    /// [N, Cout, Ho, Wo]: a transformer's input projection without a permute after it.
    pub channels_last: bool,
}

impl Epilogue<'_> {
    /// Whether anything beyond the bias and the activation is asked for (the parts that only
    /// `conv2d`'s kernels fuse).
    fn has_extras(&self) -> bool {
        self.sample_bias.is_some() || self.residual.is_some() || self.channels_last
    }

    /// The extras applied by separate ops to `out`, the convolution with its bias (and nothing
    /// else) applied: the recorded form, whose backward each op supplies.
    fn apply_separately(&self, out: Tensor) -> Result<Tensor> {
        let [n, c, h, w] = [out.dims()[0], out.dims()[1], out.dims()[2], out.dims()[3]];
        let mut out = match self.sample_bias {
            Some(sample_bias) => out.add(&sample_bias.reshape([n, c, 1, 1])?)?,
            None => out,
        };
        if self.activation != Activation::Identity {
            out = out.activate(self.activation)?;
        }
        if self.channels_last {
            out = permute(&out, &[0, 2, 3, 1])?.reshape([n, h * w, c])?;
        }
        match self.residual {
            Some(residual) => out.add(residual),
            None => Ok(out),
        }
    }
}

fn invalid(why: String) -> Error {
    Error::InvalidArgument { op: "conv2d", why }
}

fn output_size(input: usize, kernel: usize, stride: usize, padding: usize, dilation: usize) -> Option<usize> {
    let span = dilation * (kernel - 1) + 1;
    (input + 2 * padding).checked_sub(span).map(|v| v / stride + 1)
}

/// The geometry every conv.wgsl kernel reads, mirrored by `ConvParams` there: input
/// [n, cin, h, w], output [n, cout, ho, wo], a kh x kw kernel with stride (sh, sw), padding
/// (ph, pw) and dilation (dh, dw).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct ConvParams {
    n: u32,
    cin: u32,
    h: u32,
    w: u32,
    cout: u32,
    ho: u32,
    wo: u32,
    kh: u32,
    kw: u32,
    sh: i32,
    sw: i32,
    ph: i32,
    pw: i32,
    dh: i32,
    dw: i32,
    groups: u32,
}

/// `conv2d_weight_grad`'s parameters, mirrored by `WeightGradParams` in conv.wgsl: the geometry
/// and the (sample, output row) pairs each split sums.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct WeightGradParams {
    conv: ConvParams,
    chunk: u32,
}

/// conv.wgsl's buffer bindings; `WEIGHT4` is a vec4 view of the weight.
mod slot {
    pub(super) const DST: u32 = 1;
    pub(super) const INPUT: u32 = 2;
    pub(super) const WEIGHT: u32 = 3;
    pub(super) const BIAS: u32 = 4;
    pub(super) const OUT_GRAD: u32 = 5;
    pub(super) const WEIGHT4: u32 = 6;
    pub(super) const SAMPLE_BIAS: u32 = 7;
    pub(super) const RESIDUAL: u32 = 8;
}

fn geometry(
    x: &Tensor,
    in_channels: usize,
    out_channels: usize,
    kernel: (usize, usize),
    out: (usize, usize),
    o: &Conv2dOptions,
) -> Result<ConvParams> {
    let d = x.dims();
    Ok(ConvParams {
        n: count(d[0])?,
        cin: count(in_channels)?,
        h: count(d[2])?,
        w: count(d[3])?,
        cout: count(out_channels)?,
        ho: count(out.0)?,
        wo: count(out.1)?,
        kh: count(kernel.0)?,
        kw: count(kernel.1)?,
        sh: signed(o.stride.0)?,
        sw: signed(o.stride.1)?,
        ph: signed(o.padding.0)?,
        pw: signed(o.padding.1)?,
        dh: signed(o.dilation.0)?,
        dw: signed(o.dilation.1)?,
        groups: count(o.groups)?,
    })
}

fn check_common(
    x: &Tensor,
    weight: &Tensor,
    epilogue: &Epilogue<'_>,
    channels_out: usize,
    o: &Conv2dOptions,
) -> Result<DType> {
    let dtype = x.expect_float("conv2d")?;
    let extras = [epilogue.bias, epilogue.sample_bias, epilogue.residual];
    for t in std::iter::once(weight).chain(extras.into_iter().flatten()) {
        t.expect_dtype("conv2d", dtype)?;
    }
    if x.rank() != 4 || weight.rank() != 4 {
        return Err(Error::ShapeMismatch {
            op: "conv2d",
            lhs: x.shape().clone(),
            rhs: weight.shape().clone(),
            why: "input must be [N, C, H, W] and weight 4-D".into(),
        });
    }
    if o.groups == 0 || o.stride.0 == 0 || o.stride.1 == 0 || o.dilation.0 == 0 || o.dilation.1 == 0 {
        return Err(invalid(format!("groups, stride and dilation must be positive, got {o:?}")));
    }
    if let Some(bias) = epilogue.bias {
        if bias.numel() != channels_out {
            return Err(Error::ShapeMismatch {
                op: "conv2d bias",
                lhs: bias.shape().clone(),
                rhs: Shape::new([channels_out]),
                why: "the bias needs one value per output channel".into(),
            });
        }
    }
    Ok(dtype)
}

/// Checks the extras of `epilogue` against the output [N, Cout, Ho, Wo] they apply to.
fn check_extras(epilogue: &Epilogue<'_>, [n, cout, ho, wo]: [usize; 4]) -> Result<()> {
    if let Some(sample_bias) = epilogue.sample_bias {
        if sample_bias.numel() != n * cout {
            return Err(Error::ShapeMismatch {
                op: "conv2d sample bias",
                lhs: sample_bias.shape().clone(),
                rhs: Shape::new([n, cout]),
                why: "the sample bias needs one value per sample and output channel".into(),
            });
        }
    }
    if let Some(residual) = epilogue.residual {
        let want = if epilogue.channels_last { Shape::new([n, ho * wo, cout]) } else { Shape::new([n, cout, ho, wo]) };
        if residual.numel() != want.numel() {
            return Err(Error::ShapeMismatch {
                op: "conv2d residual",
                lhs: residual.shape().clone(),
                rhs: want,
                why: "the residual must be shaped like the output".into(),
            });
        }
    }
    Ok(())
}

fn bindings<'a>(
    out: &'a Tensor,
    x: &'a Tensor,
    weight: &'a Tensor,
    epilogue: &Epilogue<'a>,
) -> Vec<(u32, &'a wgpu::Buffer)> {
    // The kernels never read a binding whose part is off, but their layouts still have the slot.
    let bias = epilogue.bias.unwrap_or(x);
    vec![
        (slot::DST, out.buffer()),
        (slot::INPUT, x.buffer()),
        (slot::WEIGHT, weight.buffer()),
        (slot::BIAS, bias.buffer()),
    ]
}

/// The sample bias and residual bindings of `conv2d`'s kernels (x where absent).
fn extra_bindings<'a>(x: &'a Tensor, epilogue: &Epilogue<'a>) -> [(u32, &'a wgpu::Buffer); 2] {
    [
        (slot::SAMPLE_BIAS, epilogue.sample_bias.unwrap_or(x).buffer()),
        (slot::RESIDUAL, epilogue.residual.unwrap_or(x).buffer()),
    ]
}

fn constants(epilogue: &Epilogue<'_>) -> [(&'static str, f64); 4] {
    [
        ("WG_X", WG_X as f64),
        ("WG_Y", WG_Y as f64),
        ("ACT", epilogue.activation.code() as f64),
        ("BIAS", if epilogue.bias.is_some() { 1.0 } else { 0.0 }),
    ]
}

/// The override constants of `conv2d`'s extras.
fn extra_constants(epilogue: &Epilogue<'_>) -> [(&'static str, f64); 3] {
    let flag = |on: bool| if on { 1.0 } else { 0.0 };
    [
        ("SAMPLE_BIAS", flag(epilogue.sample_bias.is_some())),
        ("RESIDUAL", flag(epilogue.residual.is_some())),
        ("CHANNELS_LAST", flag(epilogue.channels_last)),
    ]
}

/// Inputs of a convolution op for recording: x, weight and the bias when there is one.
fn conv_inputs<'a>(x: &'a Tensor, weight: &'a Tensor, epilogue: &Epilogue<'a>) -> Vec<&'a Tensor> {
    let mut inputs = vec![x, weight];
    inputs.extend(epilogue.bias);
    inputs
}

/// Every tensor `epilogue` reads besides the bias, for the tracking check.
fn extra_inputs<'a>(epilogue: &Epilogue<'a>) -> impl Iterator<Item = &'a Tensor> {
    epilogue.sample_bias.into_iter().chain(epilogue.residual)
}

/// The bias gradient: the output gradient summed over samples and pixels.
fn bias_grad(grad: &Tensor) -> Result<Tensor> {
    let d = grad.dims();
    grad.reshape([d[0], d[1], d[2] * d[3]])?.sum(2, false)?.sum(0, false)
}

/// Runs a convolution `forward` under recording with the epilogue past its bias as separate ops,
/// so the activation's backward sees the pre-activation and each extra has its own backward.
fn tracked_conv(
    inputs: &[&Tensor],
    epilogue: &Epilogue<'_>,
    forward: impl FnOnce(&Epilogue<'_>) -> Result<Tensor>,
    rule: impl FnOnce(crate::autograd::Saved<'_>) -> Result<Vec<Option<Tensor>>> + Send + 'static,
) -> Result<Tensor> {
    let linear_part = Epilogue { bias: epilogue.bias, ..Epilogue::default() };
    let out = record("conv", inputs, || forward(&linear_part), rule)?;
    epilogue.apply_separately(out)
}

/// Convolution of x [N, Cin, H, W] with weight [Cout, Cin / groups, KH, KW] (torch's conv2d).
pub fn conv2d(x: &Tensor, weight: &Tensor, options: &Conv2dOptions, epilogue: &Epilogue<'_>) -> Result<Tensor> {
    let inputs = conv_inputs(x, weight, epilogue);
    let every_input: Vec<&Tensor> = inputs.iter().copied().chain(extra_inputs(epilogue)).collect();
    if !is_tracking(&every_input) {
        return conv2d_kernel(x, weight, options, epilogue);
    }
    let o = *options;
    tracked_conv(
        &inputs,
        epilogue,
        |e| conv2d_kernel(x, weight, options, e),
        move |s| {
            let (g, x, w) = (s.grad, &s.inputs[0], &s.inputs[1]);
            let dx = s.needs[0]
                .then(|| {
                    // The adjoint of a strided conv may need extra rows and columns to reach x's size.
                    let (stride, padding, dilation) =
                        ([o.stride.0, o.stride.1], [o.padding.0, o.padding.1], [o.dilation.0, o.dilation.1]);
                    let extra = |i: usize| {
                        let natural = (g.dims()[2 + i] - 1) * stride[i] + dilation[i] * (w.dims()[2 + i] - 1) + 1;
                        (x.dims()[2 + i] + 2 * padding[i]).saturating_sub(natural)
                    };
                    input_grad(g, w, &Conv2dOptions { output_padding: (extra(0), extra(1)), ..o })
                })
                .transpose()?;
            let dw = s.needs[1].then(|| conv2d_weight_grad(x, g, (w.dims()[2], w.dims()[3]), &o)).transpose()?;
            let db = s.needs.get(2).copied().unwrap_or(false).then(|| bias_grad(g)).transpose()?;
            Ok(vec![dx, dw, db])
        },
    )
}

/// conv2d's input gradient: the transposed convolution of the output gradient. With stride 1
/// and one group that is a plain convolution with the weight's channels swapped and its taps
/// flipped, which runs on the faster forward kernel.
fn input_grad(g: &Tensor, w: &Tensor, o: &Conv2dOptions) -> Result<Tensor> {
    let (kh, kw) = (w.dims()[2], w.dims()[3]);
    let reach = (o.dilation.0 * (kh - 1), o.dilation.1 * (kw - 1));
    let as_conv = o.stride == (1, 1)
        && o.groups == 1
        && o.output_padding == (0, 0)
        && reach.0 >= o.padding.0
        && reach.1 >= o.padding.1;
    if !as_conv {
        return conv_transpose2d_kernel(g, w, o, &Epilogue::default());
    }
    let reversed = |len: usize| Tensor::from_u32(g.gpu(), &(0..len as u32).rev().collect::<Vec<_>>(), [len]);
    let swapped = permute(w, &[1, 0, 2, 3])?;
    let flipped = index_select(&index_select(&swapped, 2, &reversed(kh)?)?, 3, &reversed(kw)?)?;
    let options = Conv2dOptions { padding: (reach.0 - o.padding.0, reach.1 - o.padding.1), ..*o };
    conv2d_kernel(g, &flipped, &options, &Epilogue::default())
}

/// The gradient of [`conv2d`]'s weight [Cout, Cin / groups, KH, KW] from its input x and the
/// output gradient `grad` [N, Cout, Ho, Wo] under the same `options`.
pub fn conv2d_weight_grad(
    x: &Tensor,
    grad: &Tensor,
    kernel: (usize, usize),
    options: &Conv2dOptions,
) -> Result<Tensor> {
    let dtype = x.expect_float("conv2d_weight_grad")?;
    grad.expect_dtype("conv2d_weight_grad", dtype)?;
    let g = options.groups;
    let fits = x.rank() == 4
        && grad.rank() == 4
        && x.dims()[0] == grad.dims()[0]
        && g > 0
        && x.dims()[1].is_multiple_of(g)
        && grad.dims()[1].is_multiple_of(g);
    if !fits {
        return Err(Error::ShapeMismatch {
            op: "conv2d_weight_grad",
            lhs: x.shape().clone(),
            rhs: grad.shape().clone(),
            why: format!("needs x [N, Cin, H, W] and grad [N, Cout, Ho, Wo] with channels divisible by {g} groups"),
        });
    }
    let (n, cin, cout) = (x.dims()[0], x.dims()[1], grad.dims()[1]);
    let (ho, wo) = (grad.dims()[2], grad.dims()[3]);
    let k_len = cin / g * kernel.0 * kernel.1;
    let tiles = k_len.div_ceil(4 * WG_X) * (cout / g).div_ceil(4 * WG_Y) * g;
    let threads = tiles * WG_X * WG_Y;
    let rows = n * ho;
    let splits = (WEIGHT_GRAD_THREADS / threads.max(1)).clamp(1, rows.max(1));
    let chunk = rows.div_ceil(splits);
    let partial = Tensor::empty(x.gpu(), [splits, cout, k_len], dtype)?;
    let params = WeightGradParams { conv: geometry(x, cin, cout, kernel, (ho, wo), options)?, chunk: count(chunk)? };
    let grid = Grid::Dims([
        k_len.div_ceil(4 * WG_X) as u32,
        (cout / g).div_ceil(4 * WG_Y) as u32,
        u32::try_from(splits * g).unwrap_or(u32::MAX),
    ]);
    let bindings = [(slot::DST, partial.buffer()), (slot::INPUT, x.buffer()), (slot::OUT_GRAD, grad.buffer())];
    let constants = [("WG_X", WG_X as f64), ("WG_Y", WG_Y as f64)];
    x.gpu().dispatch(CONV2D_WEIGHT_GRAD.at(dtype), &constants, &params, &bindings, grid)?;
    let summed = if splits == 1 { partial } else { reduce(&partial, ReduceOp::Sum, 0, false)? };
    summed.reshape([cout, cin / g, kernel.0, kernel.1])
}

fn conv2d_kernel(x: &Tensor, weight: &Tensor, options: &Conv2dOptions, epilogue: &Epilogue<'_>) -> Result<Tensor> {
    let dtype = check_common(x, weight, epilogue, weight.dims().first().copied().unwrap_or(0), options)?;
    let [n, cin, h, w] = [x.dims()[0], x.dims()[1], x.dims()[2], x.dims()[3]];
    let [cout, cin_g, kh, kw] = [weight.dims()[0], weight.dims()[1], weight.dims()[2], weight.dims()[3]];
    let g = options.groups;
    if cin % g != 0 || cout % g != 0 || cin_g * g != cin {
        return Err(Error::ShapeMismatch {
            op: "conv2d",
            lhs: x.shape().clone(),
            rhs: weight.shape().clone(),
            why: format!("with {g} groups the weight's second axis must be Cin / groups = {}", cin / g.max(1)),
        });
    }
    let ho = output_size(h, kh, options.stride.0, options.padding.0, options.dilation.0);
    let wo = output_size(w, kw, options.stride.1, options.padding.1, options.dilation.1);
    let (Some(ho), Some(wo)) = (ho, wo) else {
        return Err(invalid(format!("a {kh}x{kw} kernel does not fit the padded {h}x{w} input ({options:?})")));
    };
    check_extras(epilogue, [n, cout, ho, wo])?;
    let out = if epilogue.channels_last {
        Tensor::empty(x.gpu(), [n, ho * wo, cout], dtype)?
    } else {
        Tensor::empty(x.gpu(), [n, cout, ho, wo], dtype)?
    };
    let params = geometry(x, cin, cout, (kh, kw), (ho, wo), options)?;
    let mut bindings = bindings(&out, x, weight, epilogue);
    bindings.extend(extra_bindings(x, epilogue));
    let mut constants = constants(epilogue).to_vec();
    constants.extend(extra_constants(epilogue));
    let (kernel, block) = match x.gpu().kernel_form() {
        KernelForm::Portable => (CONV2D, (4 * WG_X, 4 * WG_Y)),
        KernelForm::Tiled | KernelForm::Coopmat => {
            // weight4 aliases the weight; vec4 loads need rows of a multiple of 4 taps.
            bindings.push((slot::WEIGHT4, weight.buffer()));
            constants.push(("W_VEC4", if (cin_g * kh * kw).is_multiple_of(4) { 1.0 } else { 0.0 }));
            (CONV2D_TILED, (TILE, TILE))
        }
    };
    let grid = Grid::Dims([
        (ho * wo).div_ceil(block.0) as u32,
        (cout / g).div_ceil(block.1) as u32,
        u32::try_from(n * g).unwrap_or(u32::MAX),
    ]);
    x.gpu().dispatch(kernel.at(dtype), &constants, &params, &bindings, grid)?;
    Ok(out)
}

/// Transposed convolution of x [N, Cin, H, W] with weight [Cin, Cout / groups, KH, KW]
/// (torch's conv_transpose2d): the adjoint of [`conv2d`] with the same geometry.
pub fn conv_transpose2d(
    x: &Tensor,
    weight: &Tensor,
    options: &Conv2dOptions,
    epilogue: &Epilogue<'_>,
) -> Result<Tensor> {
    let inputs = conv_inputs(x, weight, epilogue);
    let every_input: Vec<&Tensor> = inputs.iter().copied().chain(extra_inputs(epilogue)).collect();
    if !is_tracking(&every_input) && !epilogue.has_extras() {
        return conv_transpose2d_kernel(x, weight, options, epilogue);
    }
    let o = Conv2dOptions { output_padding: (0, 0), ..*options };
    tracked_conv(
        &inputs,
        epilogue,
        |e| conv_transpose2d_kernel(x, weight, options, e),
        move |s| {
            let (g, x, w) = (s.grad, &s.inputs[0], &s.inputs[1]);
            // The adjoint of the transposed conv is the conv; its weight gradient is conv2d's with the
            // roles of input and output gradient swapped.
            let dx = s.needs[0].then(|| conv2d_kernel(g, w, &o, &Epilogue::default())).transpose()?;
            let dw = s.needs[1].then(|| conv2d_weight_grad(g, x, (w.dims()[2], w.dims()[3]), &o)).transpose()?;
            let db = s.needs.get(2).copied().unwrap_or(false).then(|| bias_grad(g)).transpose()?;
            Ok(vec![dx, dw, db])
        },
    )
}

fn conv_transpose2d_kernel(
    x: &Tensor,
    weight: &Tensor,
    options: &Conv2dOptions,
    epilogue: &Epilogue<'_>,
) -> Result<Tensor> {
    let g = options.groups;
    let dtype = check_common(x, weight, epilogue, weight.dims().get(1).copied().unwrap_or(0) * g, options)?;
    let [n, cin, h, w] = [x.dims()[0], x.dims()[1], x.dims()[2], x.dims()[3]];
    let [wcin, cout_g, kh, kw] = [weight.dims()[0], weight.dims()[1], weight.dims()[2], weight.dims()[3]];
    if wcin != cin || cin % g != 0 {
        return Err(Error::ShapeMismatch {
            op: "conv_transpose2d",
            lhs: x.shape().clone(),
            rhs: weight.shape().clone(),
            why: format!("the weight's first axis must be Cin = {cin}, divisible by {g} groups"),
        });
    }
    let (s, p, d, op) = (options.stride, options.padding, options.dilation, options.output_padding);
    let size = |input: usize, k: usize, s: usize, p: usize, d: usize, op: usize| {
        ((input - 1) * s + d * (k - 1) + op + 1).checked_sub(2 * p)
    };
    let (Some(ho), Some(wo)) = (size(h, kh, s.0, p.0, d.0, op.0), size(w, kw, s.1, p.1, d.1, op.1)) else {
        return Err(Error::InvalidArgument {
            op: "conv_transpose2d",
            why: format!("padding {p:?} removes the whole {h}x{w} output"),
        });
    };
    let cout = cout_g * g;
    let out = Tensor::empty(x.gpu(), [n, cout, ho, wo], dtype)?;
    let params = geometry(x, cin, cout, (kh, kw), (ho, wo), options)?;
    x.gpu().dispatch(
        CONV_TRANSPOSE2D.at(dtype),
        &constants(epilogue),
        &params,
        &bindings(&out, x, weight, epilogue),
        Grid::covering(out.numel() as u64, 256),
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(
            ConvParams,
            [CONV2D, CONV2D_TILED, CONV_TRANSPOSE2D],
            [n, cin, h, w, cout, ho, wo, kh, kw, sh, sw, ph, pw, dh, dw, groups]
        );
        assert_params_mirror!(WeightGradParams, [CONV2D_WEIGHT_GRAD], [conv, chunk]);
    }
}
