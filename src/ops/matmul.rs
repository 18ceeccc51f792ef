//! Batched matrix multiply with transposed operands and a fused epilogue: bias (per column or
//! per row), activation and a residual add.

use bytemuck::{Pod, Zeroable};

use super::activation::Activation;
use super::layout::broadcast_to;
use super::params::count;
use crate::autograd::{is_tracking, no_backward, record};
use crate::gpu::{Grid, Kernel, KernelForm, Shader};
use crate::{DType, Error, Result, Shape, Tensor};

const MATMUL_STRIDED: Kernel = Kernel::new(Shader::Matmul, "matmul_strided");
const MATMUL_NT_VEC4: Kernel = Kernel::new(Shader::Matmul, "matmul_nt_vec4");
const MATMUL_NN_VEC4: Kernel = Kernel::new(Shader::Matmul, "matmul_nn_vec4");
const MATMUL_TN_VEC4: Kernel = Kernel::new(Shader::Matmul, "matmul_tn_vec4");
/// The [`KernelForm::Tiled`] kernel: 64x64 blocks of C from 16-deep tiles in workgroup memory.
/// Every layout tiles (scalar loads where vec4 loads do not fit), so it never falls back.
const MATMUL_TILED: Kernel = Kernel::new(Shader::Matmul, "matmul_tiled");
/// The [`KernelForm::Coopmat`] kernel for f16 tensors: 32x32 blocks of C from f16 16x16x16
/// cooperative-matrix products accumulating in f32.
const MATMUL_COOPMAT: Kernel = Kernel::new(Shader::MatmulCoopmat, "matmul_coopmat");
/// The side of the block of C one `matmul_coopmat` workgroup computes.
const COOPMAT_BLOCK: usize = 32;
/// Threads per workgroup along N and M; each thread computes a 4x4 block (both forms).
const WG_X: usize = 16;
const WG_Y: usize = 16;

/// An operand's element strides, mirrored by `OperandStrides` in matmul.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct OperandStrides {
    row: u32,
    col: u32,
    batch_outer: u32,
    batch_inner: u32,
}

impl OperandStrides {
    fn new(layout: &OperandLayout) -> Result<Self> {
        Ok(Self {
            row: count(layout.row_stride)?,
            col: count(layout.col_stride)?,
            batch_outer: count(layout.batch_strides[0])?,
            batch_inner: count(layout.batch_strides[1])?,
        })
    }
}

/// Every matmul.wgsl kernel's parameters, mirrored by `MatmulParams` there.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct MatmulParams {
    m: u32,
    n: u32,
    k: u32,
    batch_inner: u32,
    a: OperandStrides,
    b: OperandStrides,
    alpha: f32,
}

/// matmul.wgsl's buffer bindings; `LHS4` and `RHS4` are vec4 views of the operands.
mod slot {
    pub(super) const DST: u32 = 1;
    pub(super) const LHS: u32 = 2;
    pub(super) const RHS: u32 = 3;
    pub(super) const BIAS: u32 = 4;
    pub(super) const LHS4: u32 = 5;
    pub(super) const RHS4: u32 = 6;
    pub(super) const RESIDUAL: u32 = 7;
}

/// Options of [`matmul_with`].
#[derive(Debug, Clone, Copy)]
pub struct MatmulOptions<'a> {
    /// Use the last two axes of `a` swapped (a^T).
    pub transpose_a: bool,
    /// Use the last two axes of `b` swapped (b^T), e.g. a Linear weight stored [out, in].
    pub transpose_b: bool,
    /// Factor on the product (default 1).
    pub alpha: f32,
    /// Added to every row of the result (length N), or with `bias_rows` to every column (length M).
    pub bias: Option<&'a Tensor>,
    /// The bias holds one value per row of the result: C = W Xᵀ with channels as rows, e.g. a
    /// 1×1 projection written straight back to [channels, pixels].
    pub bias_rows: bool,
    /// Applied after the bias.
    pub activation: Activation,
    /// Added last, shaped like the result: a residual connection.
    pub residual: Option<&'a Tensor>,
}

impl Default for MatmulOptions<'_> {
    fn default() -> Self {
        Self {
            transpose_a: false,
            transpose_b: false,
            alpha: 1.0,
            bias: None,
            bias_rows: false,
            activation: Activation::Identity,
            residual: None,
        }
    }
}

/// How one operand is read: element (row, col) of batch (outer, inner) lives at
/// `outer * batch_strides[0] + inner * batch_strides[1] + row * row_stride + col * col_stride`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OperandLayout {
    /// Elements between consecutive rows.
    pub row_stride: usize,
    /// Elements between consecutive columns.
    pub col_stride: usize,
    /// Elements between consecutive (outer, inner) batch entries.
    pub batch_strides: [usize; 2],
}

/// A batched product over strided views: `batch = [outer, inner]`, A is M x K and B is K x N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StridedProduct {
    /// Outer and inner batch counts.
    pub batch: [usize; 2],
    /// Rows of A and C.
    pub m: usize,
    /// Columns of B and C.
    pub n: usize,
    /// The contracted dimension.
    pub k: usize,
    /// How A is read.
    pub a: OperandLayout,
    /// How B is read.
    pub b: OperandLayout,
}

impl StridedProduct {
    fn kernel(&self) -> Kernel {
        let aligned = |v: usize| v.is_multiple_of(4);
        let batch_aligned = self.a.batch_strides.iter().chain(&self.b.batch_strides).all(|&s| aligned(s));
        let a_rows_k = self.a.col_stride == 1 && aligned(self.a.row_stride);
        let b_rows_n = self.b.col_stride == 1 && aligned(self.b.row_stride) && aligned(self.n);
        if aligned(self.k) && batch_aligned && a_rows_k {
            if self.b.row_stride == 1 && aligned(self.b.col_stride) {
                return MATMUL_NT_VEC4;
            }
            if b_rows_n {
                return MATMUL_NN_VEC4;
            }
        }
        let a_cols_m = self.a.row_stride == 1 && aligned(self.a.col_stride) && aligned(self.m);
        if batch_aligned && a_cols_m && b_rows_n {
            return MATMUL_TN_VEC4;
        }
        MATMUL_STRIDED
    }

    /// How `matmul_tiled` loads each operand's tiles (`A_LOAD`, `B_LOAD` in matmul.wgsl).
    fn tile_loads(&self) -> [u32; 2] {
        let (a, b) = (&self.a, &self.b);
        [
            tile_load(a.col_stride, a.row_stride, self.k, self.m, a.batch_strides),
            tile_load(b.row_stride, b.col_stride, self.k, self.n, b.batch_strides),
        ]
    }
}

/// The load mode of one operand of `matmul_tiled` from its stride along K, its stride along the
/// other axis (M for A, N for B) and their lengths: 2 or 3 load vec4s along K or the other axis
/// where that axis is contiguous and every offset stays a multiple of 4; 1 and 0 load scalars
/// with K or the other axis fastest.
fn tile_load(k_stride: usize, other_stride: usize, k: usize, other: usize, batch_strides: [usize; 2]) -> u32 {
    let aligned = |v: usize| v.is_multiple_of(4);
    let batch_aligned = batch_strides.iter().all(|&s| aligned(s));
    if k_stride == 1 {
        if batch_aligned && aligned(other_stride) && aligned(k) {
            2
        } else {
            1
        }
    } else if other_stride == 1 && batch_aligned && aligned(k_stride) && aligned(other) {
        3
    } else {
        0
    }
}

/// C [outer * inner, M, N] = act(alpha * A @ B + bias) over strided views of `a` and `b`'s buffers.
/// The entry point for callers that already know their layout (attention heads, convolution
/// backward); [`matmul_with`] derives the layout from shapes. Raw layouts have no backward: the
/// ops built on this one (attention) carry their own.
pub fn strided_matmul(a: &Tensor, b: &Tensor, product: &StridedProduct, options: &MatmulOptions<'_>) -> Result<Tensor> {
    let mut inputs = vec![a, b];
    inputs.extend(options.bias);
    record("strided_matmul", &inputs, || strided_kernel(a, b, product, options), no_backward("strided_matmul"))
}

fn strided_kernel(a: &Tensor, b: &Tensor, product: &StridedProduct, options: &MatmulOptions<'_>) -> Result<Tensor> {
    let dtype = a.expect_float("matmul")?;
    for t in [Some(b), options.bias, options.residual].into_iter().flatten() {
        t.expect_dtype("matmul", dtype)?;
    }
    let StridedProduct { batch, m, n, k, a: la, b: lb } = *product;
    let batches = batch[0] * batch[1];
    check_epilogue(options, batches, m, n)?;
    let out = Tensor::empty(a.gpu(), [batches, m, n], dtype)?;
    if batches == 0 || m == 0 || n == 0 {
        return Ok(out);
    }
    let params = MatmulParams {
        m: count(m)?,
        n: count(n)?,
        k: count(k)?,
        batch_inner: count(batch[1].max(1))?,
        a: OperandStrides::new(&la)?,
        b: OperandStrides::new(&lb)?,
        alpha: options.alpha,
    };
    // The kernel never reads the bias or residual slot with that part off, but its layout has them.
    let bias = options.bias.unwrap_or(a);
    let residual = options.residual.unwrap_or(a);
    let mut bindings =
        vec![(slot::DST, out.buffer()), (slot::BIAS, bias.buffer()), (slot::RESIDUAL, residual.buffer())];
    let flag = |on: bool| if on { 1.0 } else { 0.0 };
    let mut constants = vec![
        ("WG_X", WG_X as f64),
        ("WG_Y", WG_Y as f64),
        ("ACT", options.activation.code() as f64),
        ("BIAS", flag(options.bias.is_some())),
        ("BIAS_ROWS", flag(options.bias_rows)),
        ("RESIDUAL", flag(options.residual.is_some())),
    ];
    // One workgroup per 4 WG_Y x 4 WG_X block of C in the portable and tiled forms (matmul_tiled's
    // 64 x 64), per 32 x 32 block in the cooperative-matrix one.
    let mut block = (4 * WG_X, 4 * WG_Y);
    let kernel = match a.gpu().kernel_form() {
        KernelForm::Portable => {
            let kernel = product.kernel();
            let (a_slot, b_slot) =
                if kernel == MATMUL_STRIDED { (slot::LHS, slot::RHS) } else { (slot::LHS4, slot::RHS4) };
            bindings.extend([(a_slot, a.buffer()), (b_slot, b.buffer())]);
            kernel
        }
        KernelForm::Coopmat if dtype == DType::F16 => {
            bindings.extend([(slot::LHS, a.buffer()), (slot::RHS, b.buffer())]);
            block = (COOPMAT_BLOCK, COOPMAT_BLOCK);
            MATMUL_COOPMAT
        }
        KernelForm::Tiled | KernelForm::Coopmat => {
            // Both views of each operand are in the layout; the load modes pick one.
            bindings.extend([
                (slot::LHS, a.buffer()),
                (slot::RHS, b.buffer()),
                (slot::LHS4, a.buffer()),
                (slot::RHS4, b.buffer()),
            ]);
            let [a_load, b_load] = product.tile_loads();
            constants.extend([("A_LOAD", a_load as f64), ("B_LOAD", b_load as f64)]);
            MATMUL_TILED
        }
    };
    let grid = Grid::Dims([
        n.div_ceil(block.0) as u32,
        m.div_ceil(block.1) as u32,
        u32::try_from(batches).unwrap_or(u32::MAX),
    ]);
    a.gpu().dispatch(kernel.at(dtype), &constants, &params, &bindings, grid)?;
    Ok(out)
}

/// Checks the bias and residual of `options` against a result of `batches` M x N matrices.
fn check_epilogue(options: &MatmulOptions<'_>, batches: usize, m: usize, n: usize) -> Result<()> {
    if let Some(bias) = options.bias {
        let (len, along) = if options.bias_rows { (m, "row") } else { (n, "column") };
        if bias.numel() != len {
            return Err(Error::ShapeMismatch {
                op: "matmul bias",
                lhs: bias.shape().clone(),
                rhs: Shape::new([len]),
                why: format!("the bias needs one value per output {along}"),
            });
        }
    }
    if let Some(residual) = options.residual {
        if residual.numel() != batches * m * n {
            return Err(Error::ShapeMismatch {
                op: "matmul residual",
                lhs: residual.shape().clone(),
                rhs: Shape::new([batches, m, n]),
                why: "the residual must be shaped like the result".into(),
            });
        }
    }
    Ok(())
}

/// a @ b over the last two axes, with leading batch axes broadcast (numpy's matmul rules).
pub fn matmul(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    matmul_with(a, b, &MatmulOptions::default())
}

/// [`matmul`] with transposes, scaling, bias, activation and residual. While recording, the
/// activation, a per-row bias and the residual run as their own ops so that each backward sees
/// its own input.
pub fn matmul_with(a: &Tensor, b: &Tensor, options: &MatmulOptions<'_>) -> Result<Tensor> {
    let mut inputs = vec![a, b];
    inputs.extend(options.bias);
    let tracking = is_tracking(&inputs) || options.residual.is_some_and(|r| is_tracking(&[r]));
    if !tracking {
        return matmul_kernel(a, b, options);
    }
    let column_bias = if options.bias_rows { None } else { options.bias };
    let linear_part = MatmulOptions { activation: Activation::Identity, bias: column_bias, residual: None, ..*options };
    let mut inputs = vec![a, b];
    inputs.extend(column_bias);
    let (ta, tb, alpha) = (options.transpose_a, options.transpose_b, options.alpha);
    let product = record(
        "matmul",
        &inputs,
        || matmul_kernel(a, b, &linear_part),
        move |s| {
            let (g, a, b) = (s.grad, &s.inputs[0], &s.inputs[1]);
            let with =
                |transpose_a, transpose_b| MatmulOptions { transpose_a, transpose_b, alpha, ..Default::default() };
            // C = op(A) op(B): d op(A) = G op(B)^T and d op(B) = op(A)^T G, transposed back for a
            // transposed operand; broadcast batch axes are summed by the engine.
            let da = s.needs[0]
                .then(|| if ta { matmul_kernel(b, g, &with(tb, true)) } else { matmul_kernel(g, b, &with(false, !tb)) })
                .transpose()?;
            let db = s.needs[1]
                .then(|| if tb { matmul_kernel(g, a, &with(true, ta)) } else { matmul_kernel(a, g, &with(!ta, false)) })
                .transpose()?;
            Ok(vec![da, db, Some(g.clone())])
        },
    )?;
    let product = match options.bias {
        Some(bias) if options.bias_rows => product.add(&bias.reshape([bias.numel(), 1])?)?,
        _ => product,
    };
    let product = match options.activation {
        Activation::Identity => product,
        activation => product.activate(activation)?,
    };
    match options.residual {
        Some(residual) => product.add(&residual.reshape(product.shape().clone())?),
        None => Ok(product),
    }
}

fn matmul_kernel(a: &Tensor, b: &Tensor, options: &MatmulOptions<'_>) -> Result<Tensor> {
    if a.rank() < 2 || b.rank() < 2 {
        return Err(Error::ShapeMismatch {
            op: "matmul",
            lhs: a.shape().clone(),
            rhs: b.shape().clone(),
            why: "both operands need at least two axes".into(),
        });
    }
    let (ar, ac) = (a.dims()[a.rank() - 2], a.dims()[a.rank() - 1]);
    let (br, bc) = (b.dims()[b.rank() - 2], b.dims()[b.rank() - 1]);
    let (m, k) = if options.transpose_a { (ac, ar) } else { (ar, ac) };
    let (kb, n) = if options.transpose_b { (bc, br) } else { (br, bc) };
    if k != kb {
        return Err(Error::ShapeMismatch {
            op: "matmul",
            lhs: a.shape().clone(),
            rhs: b.shape().clone(),
            why: format!(
                "the contracted dimensions differ: {k} against {kb} (transpose_a {}, transpose_b {})",
                options.transpose_a, options.transpose_b
            ),
        });
    }
    let a_batch = Shape::new(&a.dims()[..a.rank() - 2]);
    let b_batch = Shape::new(&b.dims()[..b.rank() - 2]);
    let batch = Shape::broadcast("matmul", &a_batch, &b_batch).map_err(|_| Error::ShapeMismatch {
        op: "matmul",
        lhs: a.shape().clone(),
        rhs: b.shape().clone(),
        why: "the batch axes do not broadcast".into(),
    })?;
    let a = batched_operand(a, &a_batch, &batch)?;
    let b = batched_operand(b, &b_batch, &batch)?;
    let layout = |rows: usize, cols: usize, transpose: bool, batched: bool| {
        let (row_stride, col_stride) = if transpose { (1, cols) } else { (cols, 1) };
        OperandLayout { row_stride, col_stride, batch_strides: [0, if batched { rows * cols } else { 0 }] }
    };
    let a_layout = layout(ar, ac, options.transpose_a, a.1);
    let b_layout = layout(br, bc, options.transpose_b, b.1);
    let product = StridedProduct { batch: [1, batch.numel()], m, n, k, a: a_layout, b: b_layout };
    let out = strided_kernel(&a.0, &b.0, &product, options)?;
    let mut dims = batch.dims().to_vec();
    dims.extend([m, n]);
    out.reshape(dims)
}

/// The operand, materialised when it is only partly broadcast, and whether it has a batch stride.
fn batched_operand(t: &Tensor, own: &Shape, batch: &Shape) -> Result<(Tensor, bool)> {
    if own.numel() == 1 {
        return Ok((t.clone(), false));
    }
    if own.numel() == batch.numel() {
        return Ok((t.clone(), true));
    }
    let mut dims = batch.dims().to_vec();
    dims.extend_from_slice(&t.dims()[t.rank() - 2..]);
    Ok((broadcast_to(t, dims)?, true))
}

/// x @ weight^T + bias with weight stored [out, in] as PyTorch's Linear keeps it.
pub fn linear(x: &Tensor, weight: &Tensor, bias: Option<&Tensor>, activation: Activation) -> Result<Tensor> {
    matmul_with(x, weight, &MatmulOptions { transpose_b: true, bias, activation, ..Default::default() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(
            MatmulParams,
            [MATMUL_STRIDED, MATMUL_NT_VEC4, MATMUL_NN_VEC4, MATMUL_TN_VEC4, MATMUL_TILED],
            [m, n, k, batch_inner, a, b, alpha]
        );
    }
}
