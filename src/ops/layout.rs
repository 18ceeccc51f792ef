//! Layout changes as copy kernels: permute, transpose, narrow, concat, broadcast, fill.

use super::params::{check_rank, Params};
use crate::gpu::{Grid, Kernel, Shader};
use crate::{DType, Error, Gpu, Result, Shape, Tensor};

const STRIDED_COPY: Kernel = Kernel::new(Shader::Layout, "strided_copy");
const FILL: Kernel = Kernel::new(Shader::Layout, "fill");
const WG: u64 = 256;

/// Where a region of elements comes from and goes to, in elements.
struct Region<'a> {
    dims: &'a [usize],
    src_offset: usize,
    src_strides: &'a [usize],
    dst_offset: usize,
    dst_strides: &'a [usize],
}

fn copy_region(src: &Tensor, dst: &Tensor, region: Region<'_>) -> Result<()> {
    check_rank("copy", region.dims.len())?;
    let count: usize = region.dims.iter().product();
    let params = Params::new()
        .counts(&[count, region.dims.len(), region.src_offset, region.dst_offset])?
        .padded(region.dims)?
        .padded(region.src_strides)?
        .padded(region.dst_strides)?;
    src.gpu().dispatch(
        STRIDED_COPY,
        &[],
        params.words(),
        &[(1, dst.buffer()), (2, src.buffer())],
        Grid::covering(count as u64, WG),
    )
}

/// Reorders axes: output axis i is input axis `axes[i]`.
pub fn permute(x: &Tensor, axes: &[usize]) -> Result<Tensor> {
    let mut seen = vec![false; x.rank()];
    let valid = axes.len() == x.rank()
        && axes.iter().all(|&a| a < x.rank() && !std::mem::replace(&mut seen[a], true));
    if !valid {
        return Err(Error::InvalidArgument {
            op: "permute",
            why: format!("{axes:?} is not a permutation of the {} axes of {}", x.rank(), x.shape()),
        });
    }
    let strides = x.shape().strides();
    let dims: Vec<usize> = axes.iter().map(|&a| x.dims()[a]).collect();
    let src_strides: Vec<usize> = axes.iter().map(|&a| strides[a]).collect();
    let out = Tensor::empty(x.gpu(), dims.clone(), x.dtype())?;
    let dst_strides = out.shape().strides();
    copy_region(x, &out, Region { dims: &dims, src_offset: 0, src_strides: &src_strides, dst_offset: 0, dst_strides: &dst_strides })?;
    Ok(out)
}

/// Swaps two axes (negative counts from the end).
pub fn transpose(x: &Tensor, a: isize, b: isize) -> Result<Tensor> {
    let a = x.shape().axis("transpose", a)?;
    let b = x.shape().axis("transpose", b)?;
    let mut axes: Vec<usize> = (0..x.rank()).collect();
    axes.swap(a, b);
    permute(x, &axes)
}

/// `len` entries of `axis` starting at `start`.
pub fn narrow(x: &Tensor, axis: isize, start: usize, len: usize) -> Result<Tensor> {
    let axis = x.shape().axis("narrow", axis)?;
    let size = x.dims()[axis];
    if start + len > size {
        return Err(Error::InvalidArgument {
            op: "narrow",
            why: format!("range {start}..{} exceeds axis {axis} of size {size} in {}", start + len, x.shape()),
        });
    }
    let mut dims = x.dims().to_vec();
    dims[axis] = len;
    let strides = x.shape().strides();
    let out = Tensor::empty(x.gpu(), dims.clone(), x.dtype())?;
    let dst_strides = out.shape().strides();
    copy_region(x, &out, Region { dims: &dims, src_offset: start * strides[axis], src_strides: &strides, dst_offset: 0, dst_strides: &dst_strides })?;
    Ok(out)
}

/// Joins tensors along `axis`; all other dimensions must agree.
pub fn concat(parts: &[&Tensor], axis: isize) -> Result<Tensor> {
    let first = parts.first().ok_or(Error::InvalidArgument { op: "concat", why: "no tensors to join".into() })?;
    let axis = first.shape().axis("concat", axis)?;
    let mut dims = first.dims().to_vec();
    dims[axis] = 0;
    for part in parts {
        let fits = part.rank() == first.rank()
            && part.dtype() == first.dtype()
            && (0..first.rank()).all(|d| d == axis || part.dims()[d] == first.dims()[d]);
        if !fits {
            return Err(Error::ShapeMismatch {
                op: "concat",
                lhs: first.shape().clone(),
                rhs: part.shape().clone(),
                why: format!("all dimensions but axis {axis} (and the dtype) must agree"),
            });
        }
        dims[axis] += part.dims()[axis];
    }
    let out = Tensor::empty(first.gpu(), dims, first.dtype())?;
    let dst_strides = out.shape().strides();
    let mut offset = 0;
    for part in parts {
        copy_region(part, &out, Region {
            dims: part.dims(),
            src_offset: 0,
            src_strides: &part.shape().strides(),
            dst_offset: offset * dst_strides[axis],
            dst_strides: &dst_strides,
        })?;
        offset += part.dims()[axis];
    }
    Ok(out)
}

/// Materialises `x` broadcast to `shape` (numpy rules).
pub fn broadcast_to(x: &Tensor, shape: impl Into<Shape>) -> Result<Tensor> {
    let shape = shape.into();
    if Shape::broadcast("broadcast_to", x.shape(), &shape)? != shape {
        return Err(Error::ShapeMismatch {
            op: "broadcast_to",
            lhs: x.shape().clone(),
            rhs: shape,
            why: "the target must be at least as large as the tensor in every dimension".into(),
        });
    }
    let src_strides = x.shape().broadcast_strides(&shape);
    let out = Tensor::empty(x.gpu(), shape.clone(), x.dtype())?;
    let dst_strides = shape.strides();
    copy_region(x, &out, Region { dims: shape.dims(), src_offset: 0, src_strides: &src_strides, dst_offset: 0, dst_strides: &dst_strides })?;
    Ok(out)
}

/// A tensor with every element `value`.
pub fn full(gpu: &Gpu, shape: impl Into<Shape>, value: f32) -> Result<Tensor> {
    let out = Tensor::empty(gpu, shape, DType::F32)?;
    let params = Params::new().count(out.numel())?.float(value);
    gpu.dispatch(FILL, &[], params.words(), &[(1, out.buffer())], Grid::covering(out.numel() as u64, WG))?;
    Ok(out)
}
