//! Scaled dot-product attention over [B, H, L, D] heads, by two paths: fused (online softmax, no
//! probability tensor; the fast path) and materialised (returns the probabilities, so an
//! attention controller can read or edit them before they multiply V).

use super::attention_params::{slot, AttentionParams};
use super::elementwise::{binary, BinaryOp};
use super::layout::{gather_strided, permute, scatter_strided};
use super::matmul::{matmul_with, strided_matmul, MatmulOptions, OperandLayout, StridedProduct};
use super::softmax::{softmax, softmax_backward};
use crate::autograd::record;
use crate::gpu::{Grid, Kernel, KernelForm, Shader, MAX_WORKGROUPS_PER_DIMENSION};
use crate::{DType, Error, Result, Shape, Tensor};

pub(super) const ATTENTION_FUSED: Kernel = Kernel::new(Shader::Attention, "attention_fused");
pub(super) const ATTENTION_FUSED_VEC4: Kernel = Kernel::new(Shader::Attention, "attention_fused_vec4");
pub(super) const ATTENTION_FUSED_TILED: Kernel = Kernel::new(Shader::Attention, "attention_fused_tiled");
/// The largest head width the fused kernel keeps in registers.
pub const MAX_HEAD_DIM: usize = 256;

/// How a [B, H, L, D] operand is laid out in its buffer: element (b, h, l, d) sits at
/// `b * strides[0] + h * strides[1] + l * strides[2] + d`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeadLayout {
    /// Batch, head and sequence strides in elements (the head width is contiguous).
    pub strides: [usize; 3],
}

impl HeadLayout {
    /// A contiguous [B, H, L, D] tensor.
    pub fn bhld(heads: usize, len: usize, dim: usize) -> Self {
        Self { strides: [heads * len * dim, len * dim, dim] }
    }

    /// A contiguous [B, L, H * D] tensor (a projection's output) read as heads without a copy.
    pub fn blhd(heads: usize, len: usize, dim: usize) -> Self {
        Self { strides: [len * heads * dim, dim, heads * dim] }
    }
}

/// Query, key and value heads: each a tensor, its layout and (batch, heads, len, dim).
#[derive(Debug, Clone, Copy)]
pub struct Heads<'a> {
    /// The tensor holding the heads.
    pub tensor: &'a Tensor,
    /// How heads are laid out in it.
    pub layout: HeadLayout,
    /// Sequence length.
    pub len: usize,
}

/// One attention call: shapes shared by q, k and v.
#[derive(Debug, Clone, Copy)]
pub struct AttentionInput<'a> {
    /// Batch size.
    pub batch: usize,
    /// Number of heads.
    pub heads: usize,
    /// Head width D.
    pub head_dim: usize,
    /// Queries [B, H, Lq, D].
    pub query: Heads<'a>,
    /// Keys [B, H, Lk, D].
    pub key: Heads<'a>,
    /// Values [B, H, Lk, D].
    pub value: Heads<'a>,
    /// Factor on the logits (usually 1 / sqrt(D)).
    pub scale: f32,
    /// Additive mask broadcastable to [B, H, Lq, Lk].
    pub mask: Option<&'a Tensor>,
    /// Mask keys after each query (causal language models).
    pub causal: bool,
}

/// Checks the operands and returns their shared float type.
fn check(input: &AttentionInput<'_>) -> Result<DType> {
    let dtype = input.query.tensor.expect_float("attention")?;
    for t in [input.key.tensor, input.value.tensor].into_iter().chain(input.mask) {
        t.expect_dtype("attention", dtype)?;
    }
    if input.key.len != input.value.len {
        return Err(Error::ShapeMismatch {
            op: "attention",
            lhs: Shape::new([input.key.len]),
            rhs: Shape::new([input.value.len]),
            why: "keys and values need the same length".into(),
        });
    }
    for heads in [&input.query, &input.key, &input.value] {
        let [sb, sh, sl] = heads.layout.strides;
        let last = (input.batch.max(1) - 1) * sb
            + (input.heads.max(1) - 1) * sh
            + (heads.len.max(1) - 1) * sl
            + input.head_dim;
        if heads.len > 0 && last > heads.tensor.numel() {
            return Err(Error::InvalidArgument {
                op: "attention",
                why: format!(
                    "a layout with strides {:?} over B={} H={} L={} D={} reads past the tensor of shape {}",
                    heads.layout.strides,
                    input.batch,
                    input.heads,
                    heads.len,
                    input.head_dim,
                    heads.tensor.shape()
                ),
            });
        }
    }
    Ok(dtype)
}

fn mask_strides(input: &AttentionInput<'_>) -> Result<[usize; 4]> {
    let Some(mask) = input.mask else { return Ok([0; 4]) };
    let full = Shape::new([input.batch, input.heads, input.query.len, input.key.len]);
    if Shape::broadcast("attention mask", mask.shape(), &full)? != full {
        return Err(Error::ShapeMismatch {
            op: "attention mask",
            lhs: mask.shape().clone(),
            rhs: full,
            why: "the mask must broadcast to [B, H, Lq, Lk]".into(),
        });
    }
    let s = mask.shape().broadcast_strides(&full);
    Ok([s[0], s[1], s[2], s[3]])
}

/// One operand's heads without the borrow, for backward rules: layout, length, and the
/// (batch, heads, head width) they share.
#[derive(Debug, Clone, Copy)]
struct HeadsOf {
    layout: HeadLayout,
    len: usize,
    batch: usize,
    heads: usize,
    dim: usize,
}

impl HeadsOf {
    fn new(heads: &Heads<'_>, batch: usize, count: usize, dim: usize) -> Self {
        Self { layout: heads.layout, len: heads.len, batch, heads: count, dim }
    }

    fn strides(&self) -> [usize; 4] {
        let [b, h, l] = self.layout.strides;
        [b, h, l, 1]
    }

    /// The heads of `tensor` as a contiguous [B, H, L, D] tensor.
    fn gather(&self, tensor: &Tensor) -> Result<Tensor> {
        gather_strided(tensor, &[self.batch, self.heads, self.len, self.dim], &self.strides())
    }

    /// A [B, H, L, D] gradient written back into a tensor shaped and laid out like `like`.
    fn scatter(&self, grad: &Tensor, like: &Tensor) -> Result<Tensor> {
        scatter_strided(grad, like.shape(), &self.strides())
    }
}

/// Gradients of the probabilities and of V from the output gradient of `probabilities @ V`.
fn attend_grads(
    probabilities: &Tensor,
    grad: &Tensor,
    value: &Tensor,
    v: &HeadsOf,
    need_v: bool,
) -> Result<(Tensor, Option<Tensor>)> {
    let vc = v.gather(value)?;
    let d_probabilities = matmul_with(grad, &vc, &MatmulOptions { transpose_b: true, ..Default::default() })?;
    let dv = need_v
        .then(|| {
            v.scatter(
                &matmul_with(probabilities, grad, &MatmulOptions { transpose_a: true, ..Default::default() })?,
                value,
            )
        })
        .transpose()?;
    Ok((d_probabilities, dv))
}

/// Gradients of Q and K from the probabilities P and their gradient: dS = P (dP - sum(dP P)),
/// dQ = scale dS K, dK = scale dS^T Q.
fn score_grads(
    p: &Tensor,
    dp: &Tensor,
    tensors: [&Tensor; 2],
    heads: [&HeadsOf; 2],
    scale: f32,
    needs: [bool; 2],
) -> Result<[Option<Tensor>; 2]> {
    let ds = softmax_backward(p, dp)?;
    let [query, key] = tensors;
    let [q, k] = heads;
    let dq = needs[0]
        .then(|| {
            q.scatter(&matmul_with(&ds, &k.gather(key)?, &MatmulOptions { alpha: scale, ..Default::default() })?, query)
        })
        .transpose()?;
    let dk = needs[1]
        .then(|| {
            k.scatter(
                &matmul_with(
                    &ds,
                    &q.gather(query)?,
                    &MatmulOptions { transpose_a: true, alpha: scale, ..Default::default() },
                )?,
                key,
            )
        })
        .transpose()?;
    Ok([dq, dk])
}

/// softmax(Q K^T scale + mask) V without materialising the probabilities; output [B, H, Lq, D].
/// Its backward recomputes each probability from its logit (nothing but the inputs is kept and
/// no [Lq, Lk] map is ever made); the mask gets no gradient.
pub fn attention_fused(input: &AttentionInput<'_>) -> Result<Tensor> {
    fused_with_output(input, OutputLayout::Heads)
}

/// [`attention_fused`] with the heads merged as a projection reads them: output [B, Lq, H·D],
/// written in that layout by the kernel, so no permute follows the attention.
pub fn attention_fused_merged(input: &AttentionInput<'_>) -> Result<Tensor> {
    fused_with_output(input, OutputLayout::Merged)
}

/// How the fused kernel lays out its output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum OutputLayout {
    /// [B, H, Lq, D].
    Heads,
    /// [B, Lq, H·D].
    Merged,
}

fn fused_with_output(input: &AttentionInput<'_>, output: OutputLayout) -> Result<Tensor> {
    let (b, h, d) = (input.batch, input.heads, input.head_dim);
    let heads = [&input.query, &input.key, &input.value].map(|x| HeadsOf::new(x, b, h, d));
    let (scale, causal, mask) = (input.scale, input.causal, input.mask.map(Tensor::detach));
    let inputs = [input.query.tensor, input.key.tensor, input.value.tensor];
    let lq = input.query.len;
    record(
        "attention_fused",
        &inputs,
        || attention_fused_kernel(input, output),
        move |s| {
            let grad = match output {
                OutputLayout::Heads => s.grad.clone(),
                OutputLayout::Merged => permute(&s.grad.reshape([b, lq, h, d])?, &[0, 2, 1, 3])?,
            };
            let recomputed = FusedBackward { heads, scale, causal, mask: mask.clone() };
            recomputed.grads([&s.inputs[0], &s.inputs[1], &s.inputs[2]], &grad, s.needs)
        },
    )
}

/// Bytes one block of a materialised attention map may take where a caller splits the map by
/// blocks of queries (the VAE's 512-wide head): no map then outgrows an adapter's binding limit
/// (128 MiB on the software adapter; one 4096-query map of 8 heads is 512 MiB).
pub const MAP_BLOCK_BYTES: usize = 32 << 20;

pub(super) const ATTENTION_BACKWARD_QUERY: Kernel = Kernel::new(Shader::Attention, "attention_backward_query");
pub(super) const ATTENTION_BACKWARD_KEY: Kernel = Kernel::new(Shader::Attention, "attention_backward_key");
pub(super) const ATTENTION_BACKWARD_VALUE: Kernel = Kernel::new(Shader::Attention, "attention_backward_value");
/// The tiled form's backward: each kernel's workgroup takes 64 rows of one (batch, head) and
/// shares the rows they all sweep through workgroup memory.
pub(super) const ATTENTION_BACKWARD_QUERY_TILED: Kernel =
    Kernel::new(Shader::Attention, "attention_backward_query_tiled");
pub(super) const ATTENTION_BACKWARD_KEY_TILED: Kernel = Kernel::new(Shader::Attention, "attention_backward_key_tiled");
pub(super) const ATTENTION_BACKWARD_VALUE_TILED: Kernel =
    Kernel::new(Shader::Attention, "attention_backward_value_tiled");

/// The tiled kernels' grid axis over the `b` × `h` heads (one workgroup row per head).
fn heads_axis(b: usize, h: usize, op: &'static str) -> Result<u32> {
    u32::try_from(b * h)
        .ok()
        .filter(|&n| n <= MAX_WORKGROUPS_PER_DIMENSION)
        .ok_or_else(|| Error::InvalidArgument { op, why: format!("{b} × {h} heads exceed one grid axis") })
}

/// What the fused attention's backward recomputes from: the operands' layouts and the call's
/// scale, causality and mask.
struct FusedBackward {
    heads: [HeadsOf; 3],
    scale: f32,
    causal: bool,
    mask: Option<Tensor>,
}

impl FusedBackward {
    /// The gradients of q, k and v (where `needs` says; q's statistics pass always runs) from
    /// the output gradient `grad` [B, H, Lq, D], by kernels that recompute each probability from
    /// its logit, so nothing larger than the operands is ever allocated.
    fn grads(&self, [query, key, value]: [&Tensor; 3], grad: &Tensor, needs: &[bool]) -> Result<Vec<Option<Tensor>>> {
        let [q, k, v] = &self.heads;
        let input = AttentionInput {
            batch: q.batch,
            heads: q.heads,
            head_dim: q.dim,
            query: Heads { tensor: query, layout: q.layout, len: q.len },
            key: Heads { tensor: key, layout: k.layout, len: k.len },
            value: Heads { tensor: value, layout: v.layout, len: v.len },
            scale: self.scale,
            mask: self.mask.as_ref(),
            causal: self.causal,
        };
        let dtype = check(&input)?;
        let gpu = query.gpu();
        let (b, h) = (q.batch, q.heads);
        let params = AttentionParams::new(&input, [0; 3], mask_strides(&input)?)?;
        let constants = [
            ("HAS_MASK", if self.mask.is_some() { 1.0 } else { 0.0 }),
            ("CAUSAL", if self.causal { 1.0 } else { 0.0 }),
        ];
        // Without HAS_MASK the kernels never read the mask, but their layouts still have the slot.
        let mask = self.mask.as_ref().unwrap_or(query);
        let stats = Tensor::empty(gpu, [b * h * q.len.max(1), 3], DType::F32)?;
        let dq = Tensor::zeros(gpu, query.shape().clone(), dtype)?;
        let shared = [
            (slot::QUERY, query.buffer()),
            (slot::KEY, key.buffer()),
            (slot::MASK, mask.buffer()),
            (slot::OUT_GRAD, grad.buffer()),
            (slot::ROW_STATS, stats.buffer()),
        ];
        let tiled = gpu.kernel_form().tiles();
        // One thread per row (`rows` = len of every head), or a workgroup per 64 rows of a head.
        let grid = |len: usize| -> Result<Grid> {
            if !tiled {
                return Ok(Grid::covering((b * h * len) as u64, 64));
            }
            Ok(Grid::Dims([len.div_ceil(64) as u32, heads_axis(b, h, "attention backward")?, 1]))
        };
        let run = |kernels: [Kernel; 2], out: &Tensor, len: usize, with_value: bool| -> Result<()> {
            let mut bindings = vec![(slot::DST, out.buffer())];
            bindings.extend(shared);
            if with_value {
                bindings.push((slot::VALUE, value.buffer()));
            }
            let kernel = kernels[usize::from(tiled)];
            gpu.dispatch(kernel.at(dtype), &constants, &params, &bindings, grid(len)?)
        };
        run([ATTENTION_BACKWARD_QUERY, ATTENTION_BACKWARD_QUERY_TILED], &dq, q.len, true)?;
        let dk = needs[1]
            .then(|| -> Result<Tensor> {
                let dk = Tensor::zeros(gpu, key.shape().clone(), dtype)?;
                run([ATTENTION_BACKWARD_KEY, ATTENTION_BACKWARD_KEY_TILED], &dk, k.len, true)?;
                Ok(dk)
            })
            .transpose()?;
        let dv = needs[2]
            .then(|| -> Result<Tensor> {
                let dv = Tensor::zeros(gpu, value.shape().clone(), dtype)?;
                run([ATTENTION_BACKWARD_VALUE, ATTENTION_BACKWARD_VALUE_TILED], &dv, k.len, false)?;
                Ok(dv)
            })
            .transpose()?;
        Ok(vec![needs[0].then_some(dq), dk, dv])
    }
}

fn attention_fused_kernel(input: &AttentionInput<'_>, output: OutputLayout) -> Result<Tensor> {
    let dtype = check(input)?;
    if input.head_dim > MAX_HEAD_DIM {
        return Err(Error::InvalidArgument {
            op: "attention_fused",
            why: format!("head width {} exceeds {MAX_HEAD_DIM}; use attention_materialised", input.head_dim),
        });
    }
    let m = mask_strides(input)?;
    let (b, h, lq, d) = (input.batch, input.heads, input.query.len, input.head_dim);
    let gpu = input.query.tensor.gpu();
    let (out, o) = match output {
        OutputLayout::Heads => (Tensor::empty(gpu, [b, h, lq, d], dtype)?, HeadLayout::bhld(h, lq, d)),
        OutputLayout::Merged => (Tensor::empty(gpu, [b, lq, h * d], dtype)?, HeadLayout::blhd(h, lq, d)),
    };
    let params = AttentionParams::new(input, o.strides, m)?;
    // Without HAS_MASK the kernel never reads the mask, but its layout still has the slot.
    let mask = input.mask.unwrap_or(input.query.tensor);
    let aligned = |layout: &HeadLayout| layout.strides.iter().all(|s| s % 4 == 0);
    let vec4 = d % 4 == 0 && aligned(&input.key.layout) && aligned(&input.value.layout);
    let rows = Grid::covering((b * h * lq) as u64, 64);
    let (kernel, key_slot, value_slot, grid) = match gpu.kernel_form() {
        // One workgroup per 64 queries of one (batch, head), which share each K/V tile.
        KernelForm::Tiled | KernelForm::Coopmat => {
            let heads = heads_axis(b, h, "attention_fused")?;
            (ATTENTION_FUSED_TILED, slot::KEY, slot::VALUE, Grid::Dims([lq.div_ceil(64) as u32, heads, 1]))
        }
        KernelForm::Portable if vec4 => (ATTENTION_FUSED_VEC4, slot::KEY4, slot::VALUE4, rows),
        KernelForm::Portable => (ATTENTION_FUSED, slot::KEY, slot::VALUE, rows),
    };
    let bindings = [
        (slot::DST, out.buffer()),
        (slot::QUERY, input.query.tensor.buffer()),
        (key_slot, input.key.tensor.buffer()),
        (value_slot, input.value.tensor.buffer()),
        (slot::MASK, mask.buffer()),
    ];
    let constants = [
        ("HAS_MASK", if input.mask.is_some() { 1.0 } else { 0.0 }),
        ("CAUSAL", if input.causal { 1.0 } else { 0.0 }),
        ("HEAD_DIM", d as f64),
    ];
    out.gpu().dispatch(kernel.at(dtype), &constants, &params, &bindings, grid)?;
    Ok(out)
}

/// The attention probabilities softmax(Q K^T scale + mask), [B, H, Lq, Lk]; the mask gets no
/// gradient.
pub fn attention_probabilities(input: &AttentionInput<'_>) -> Result<Tensor> {
    let (b, h, d) = (input.batch, input.heads, input.head_dim);
    let heads = [&input.query, &input.key].map(|x| HeadsOf::new(x, b, h, d));
    let scale = input.scale;
    record(
        "attention_probabilities",
        &[input.query.tensor, input.key.tensor],
        || probabilities_kernel(input),
        move |s| {
            let [dq, dk] = score_grads(
                s.output,
                s.grad,
                [&s.inputs[0], &s.inputs[1]],
                [&heads[0], &heads[1]],
                scale,
                [s.needs[0], s.needs[1]],
            )?;
            Ok(vec![dq, dk])
        },
    )
}

fn probabilities_kernel(input: &AttentionInput<'_>) -> Result<Tensor> {
    check(input)?;
    let (b, h, lq, lk) = (input.batch, input.heads, input.query.len, input.key.len);
    let [qb, qh, ql] = input.query.layout.strides;
    let [kb, kh, kl] = input.key.layout.strides;
    let product = StridedProduct {
        batch: [b, h],
        m: lq,
        n: lk,
        k: input.head_dim,
        a: OperandLayout { row_stride: ql, col_stride: 1, batch_strides: [qb, qh] },
        b: OperandLayout { row_stride: 1, col_stride: kl, batch_strides: [kb, kh] },
    };
    let scores = strided_matmul(
        input.query.tensor,
        input.key.tensor,
        &product,
        &MatmulOptions { alpha: input.scale, ..Default::default() },
    )?
    .reshape([b, h, lq, lk])?;
    let mut scores = match input.mask {
        Some(mask) => {
            mask_strides(input)?;
            binary(&scores, mask, BinaryOp::Add)?
        }
        None => scores,
    };
    if input.causal {
        let causal = causal_mask(scores.gpu(), lq, lk)?;
        scores = binary(&scores, &causal, BinaryOp::Add)?;
    }
    softmax(&scores)
}

/// An additive [Lq, Lk] mask: 0 where key <= query, the lowest f32 elsewhere.
pub fn causal_mask(gpu: &crate::Gpu, lq: usize, lk: usize) -> Result<Tensor> {
    let data: Vec<f32> = (0..lq * lk).map(|i| if i % lk <= i / lk { 0.0 } else { f32::MIN }).collect();
    Tensor::from_f32(gpu, &data, [lq, lk])
}

/// probabilities [B, H, Lq, Lk] @ V: the second half of the materialised path, [B, H, Lq, D].
pub fn attend(probabilities: &Tensor, value: &Heads<'_>, head_dim: usize) -> Result<Tensor> {
    let dims = probabilities.dims();
    let v = (dims.len() == 4).then(|| HeadsOf::new(value, dims[0], dims[1], head_dim));
    record(
        "attend",
        &[probabilities, value.tensor],
        || attend_kernel(probabilities, value, head_dim),
        move |s| {
            let v = v
                .as_ref()
                .ok_or(Error::Autograd { why: "attend recorded without [B, H, Lq, Lk] probabilities".into() })?;
            let (dp, dv) = attend_grads(&s.inputs[0], s.grad, &s.inputs[1], v, s.needs[1])?;
            Ok(vec![Some(dp), dv])
        },
    )
}

fn attend_kernel(probabilities: &Tensor, value: &Heads<'_>, head_dim: usize) -> Result<Tensor> {
    let dims = probabilities.dims();
    if dims.len() != 4 || dims[3] != value.len {
        return Err(Error::ShapeMismatch {
            op: "attend",
            lhs: probabilities.shape().clone(),
            rhs: Shape::new([value.len, head_dim]),
            why: "probabilities must be [B, H, Lq, Lk] with Lk the values' length".into(),
        });
    }
    let (b, h, lq, lk) = (dims[0], dims[1], dims[2], dims[3]);
    let [vb, vh, vl] = value.layout.strides;
    let product = StridedProduct {
        batch: [b, h],
        m: lq,
        n: head_dim,
        k: lk,
        a: OperandLayout { row_stride: lk, col_stride: 1, batch_strides: [h * lq * lk, lq * lk] },
        b: OperandLayout { row_stride: vl, col_stride: 1, batch_strides: [vb, vh] },
    };
    strided_matmul(probabilities, value.tensor, &product, &MatmulOptions::default())?.reshape([b, h, lq, head_dim])
}

/// The materialised path in one call: probabilities, then their product with V.
pub fn attention_materialised(input: &AttentionInput<'_>) -> Result<(Tensor, Tensor)> {
    let probabilities = attention_probabilities(input)?;
    let out = attend(&probabilities, &input.value, input.head_dim)?;
    Ok((out, probabilities))
}
