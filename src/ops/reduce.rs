//! Reductions along one axis: sum, mean, max, min, variance, argmax.

use bytemuck::{Pod, Zeroable};

use super::elementwise::{compare, CompareOp};
use super::layout::broadcast_to;
use super::params::count;
use crate::autograd::record;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{DType, Error, Result, Shape, Tensor};

const REDUCE_ROWS: Kernel = Kernel::new(Shader::Reduce, "reduce_rows");
const REDUCE_STRIDED: Kernel = Kernel::new(Shader::Reduce, "reduce_strided");
const ARGMAX_ROWS: Kernel = Kernel::new(Shader::Reduce, "argmax_rows");
const ARGMAX_STRIDED: Kernel = Kernel::new(Shader::Reduce, "argmax_strided");
const WG: u64 = 256;

/// Every reduce.wgsl kernel's parameters, mirrored by `ReduceParams` there: the source viewed as
/// [outer, len, inner] with `outputs` = outer * inner, and variance's divisor len - `correction`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct ReduceParams {
    outputs: u32,
    len: u32,
    inner: u32,
    correction: f32,
}

impl ReduceParams {
    fn new(outer: usize, len: usize, inner: usize, correction: f32) -> Result<Self> {
        Ok(Self { outputs: count(outer * inner)?, len: count(len)?, inner: count(inner)?, correction })
    }
}

/// reduce.wgsl's buffer bindings.
mod slot {
    pub(super) const DST: u32 = 1;
    pub(super) const SRC: u32 = 2;
    pub(super) const INDICES: u32 = 3;
}

/// What to reduce an axis to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReduceOp {
    /// The sum.
    Sum,
    /// The mean.
    Mean,
    /// The largest element.
    Max,
    /// The smallest element.
    Min,
    /// sum((x - mean)^2) / (n - correction): 0 for the population variance (normalisation
    /// layers), 1 for the unbiased estimate (torch.var's default).
    Variance {
        /// Subtracted from the count in the denominator.
        correction: f32,
    },
}

impl ReduceOp {
    fn code(self) -> (u32, f32) {
        match self {
            ReduceOp::Sum => (0, 0.0),
            ReduceOp::Mean => (1, 0.0),
            ReduceOp::Max => (2, 0.0),
            ReduceOp::Min => (3, 0.0),
            ReduceOp::Variance { correction } => (4, correction),
        }
    }
}

/// The tensor as [outer, len, inner] around `axis`, and the reduced shape.
fn split_at_axis(
    x: &Tensor,
    axis: isize,
    keep_dim: bool,
    op: &'static str,
) -> Result<(usize, usize, usize, Vec<usize>)> {
    let axis = x.shape().axis(op, axis)?;
    let dims = x.dims();
    let outer: usize = dims[..axis].iter().product();
    let inner: usize = dims[axis + 1..].iter().product();
    let mut out_dims = dims.to_vec();
    if keep_dim {
        out_dims[axis] = 1;
    } else {
        out_dims.remove(axis);
    }
    Ok((outer, dims[axis], inner, out_dims))
}

/// Reduces `axis` (negative counts from the end); `keep_dim` leaves it as size 1.
pub fn reduce(x: &Tensor, op: ReduceOp, axis: isize, keep_dim: bool) -> Result<Tensor> {
    record(
        "reduce",
        &[x],
        || reduce_kernel(x, op, axis, keep_dim),
        move |s| {
            let x = &s.inputs[0];
            let axis = x.shape().axis("reduce", axis)?;
            let mut kept = x.dims().to_vec();
            kept[axis] = 1;
            let (g, out) = (s.grad.reshape(kept.clone())?, s.output.reshape(kept)?);
            let len = x.dims()[axis] as f32;
            let dx = match op {
                ReduceOp::Sum => broadcast_to(&g, x.shape().clone())?,
                ReduceOp::Mean => broadcast_to(&g.scale(1.0 / len)?, x.shape().clone())?,
                ReduceOp::Max | ReduceOp::Min => {
                    // Ties share the gradient evenly.
                    let hits = compare(x, &out, CompareOp::Eq)?;
                    let count = reduce_kernel(&hits, ReduceOp::Sum, axis as isize, true)?;
                    hits.mul(&g.div(&count)?)?
                }
                ReduceOp::Variance { correction } => {
                    let mean = reduce_kernel(x, ReduceOp::Mean, axis as isize, true)?;
                    x.sub(&mean)?.mul(&g.scale(2.0 / (len - correction))?)?
                }
            };
            Ok(vec![Some(dx)])
        },
    )
}

/// `x` summed over the axes that `shape` lacks or has as 1: the adjoint of broadcasting `shape` to
/// x's shape. A tensor with `shape`'s element count is only reshaped.
pub fn sum_to_shape(x: &Tensor, shape: &Shape) -> Result<Tensor> {
    if x.shape() == shape {
        return Ok(x.clone());
    }
    if x.numel() == shape.numel() {
        return x.reshape(shape.clone());
    }
    let mismatch = || Error::ShapeMismatch {
        op: "sum_to_shape",
        lhs: x.shape().clone(),
        rhs: shape.clone(),
        why: "the target must broadcast to the tensor's shape".into(),
    };
    let offset = x.rank().checked_sub(shape.rank()).ok_or_else(mismatch)?;
    let mut total = x.clone();
    for axis in 0..x.rank() {
        let target = if axis < offset { 1 } else { shape.dims()[axis - offset] };
        if target == 1 && total.dims()[axis] != 1 {
            total = reduce(&total, ReduceOp::Sum, axis as isize, true)?;
        } else if target != total.dims()[axis] {
            return Err(mismatch());
        }
    }
    total.reshape(shape.clone())
}

fn reduce_kernel(x: &Tensor, op: ReduceOp, axis: isize, keep_dim: bool) -> Result<Tensor> {
    let dtype = x.expect_float("reduce")?;
    let (outer, len, inner, out_dims) = split_at_axis(x, axis, keep_dim, "reduce")?;
    let (code, correction) = op.code();
    let out = Tensor::empty(x.gpu(), out_dims, dtype)?;
    let constants = [("OP", code as f64)];
    let bindings = [(slot::DST, out.buffer()), (slot::SRC, x.buffer())];
    let params = ReduceParams::new(outer, len, inner, correction)?;
    if inner == 1 {
        x.gpu().dispatch(REDUCE_ROWS.at(dtype), &constants, &params, &bindings, Grid::Linear(outer as u64))?;
    } else {
        x.gpu().dispatch(
            REDUCE_STRIDED.at(dtype),
            &constants,
            &params,
            &bindings,
            Grid::covering((outer * inner) as u64, WG),
        )?;
    }
    Ok(out)
}

/// The index of the largest element along `axis` (the first one on ties), as u32.
pub fn argmax(x: &Tensor, axis: isize, keep_dim: bool) -> Result<Tensor> {
    let dtype = x.expect_float("argmax")?;
    let (outer, len, inner, out_dims) = split_at_axis(x, axis, keep_dim, "argmax")?;
    let out = Tensor::empty(x.gpu(), out_dims, DType::U32)?;
    let bindings = [(slot::SRC, x.buffer()), (slot::INDICES, out.buffer())];
    let params = ReduceParams::new(outer, len, inner, 0.0)?;
    if inner == 1 {
        x.gpu().dispatch(ARGMAX_ROWS.at(dtype), &[("OP", 5.0)], &params, &bindings, Grid::Linear(outer as u64))?;
    } else {
        x.gpu().dispatch(
            ARGMAX_STRIDED.at(dtype),
            &[("OP", 5.0)],
            &params,
            &bindings,
            Grid::covering((outer * inner) as u64, WG),
        )?;
    }
    Ok(out)
}

/// Reduction methods.
impl Tensor {
    /// Sum over `axis`.
    pub fn sum(&self, axis: isize, keep_dim: bool) -> Result<Tensor> {
        reduce(self, ReduceOp::Sum, axis, keep_dim)
    }

    /// Mean over `axis`.
    pub fn mean(&self, axis: isize, keep_dim: bool) -> Result<Tensor> {
        reduce(self, ReduceOp::Mean, axis, keep_dim)
    }

    /// Sum of every element, as a one-element tensor.
    pub fn sum_all(&self) -> Result<Tensor> {
        self.reshape([self.numel()])?.sum(0, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(
            ReduceParams,
            [REDUCE_ROWS, REDUCE_STRIDED, ARGMAX_ROWS, ARGMAX_STRIDED],
            [outputs, len, inner, correction]
        );
    }
}
