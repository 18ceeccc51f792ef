//! Layout changes as copy kernels: permute, transpose, narrow, concat, broadcast, fill, and the
//! widening of packed bytes to floats.

use bytemuck::{Pod, Zeroable};

use super::params::{check_rank, count, padded, MAX_RANK};
use crate::autograd::record;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{DType, Error, Gpu, Result, Shape, Tensor};

const STRIDED_COPY: Kernel = Kernel::new(Shader::Layout, "strided_copy");
const FILL: Kernel = Kernel::new(Shader::Layout, "fill");
const UNPACK_U8: Kernel = Kernel::new(Shader::Layout, "unpack_u8");
const WG: u64 = 256;

/// `strided_copy`'s parameters, mirrored by `CopyParams` in layout.wgsl: the first `rank` entries
/// of each array are the region's dims and strides.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CopyParams {
    count: u32,
    rank: u32,
    src_offset: u32,
    dst_offset: u32,
    dims: [u32; MAX_RANK],
    src_strides: [u32; MAX_RANK],
    dst_strides: [u32; MAX_RANK],
}

/// `fill`'s parameters, mirrored by `FillParams` in layout.wgsl: `bits` is the element's 32-bit
/// pattern.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct FillParams {
    count: u32,
    bits: u32,
}

/// `unpack_u8`'s parameters, mirrored by `UnpackParams` in layout.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct UnpackParams {
    count: u32,
}

/// layout.wgsl's buffer bindings.
mod slot {
    pub(super) const DST: u32 = 1;
    pub(super) const SRC: u32 = 2;
}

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
    let elements: usize = region.dims.iter().product();
    let params = CopyParams {
        count: count(elements)?,
        rank: count(region.dims.len())?,
        src_offset: count(region.src_offset)?,
        dst_offset: count(region.dst_offset)?,
        dims: padded(region.dims)?,
        src_strides: padded(region.src_strides)?,
        dst_strides: padded(region.dst_strides)?,
    };
    dst.expect_dtype("copy", src.dtype())?;
    src.gpu().dispatch(
        STRIDED_COPY.at(src.dtype()),
        &[],
        &params,
        &[(slot::DST, dst.buffer()), (slot::SRC, src.buffer())],
        Grid::covering(elements as u64, WG),
    )
}

/// Reorders axes: output axis i is input axis `axes[i]`.
pub fn permute(x: &Tensor, axes: &[usize]) -> Result<Tensor> {
    let owned = axes.to_vec();
    record(
        "permute",
        &[x],
        || permute_kernel(x, axes),
        move |s| {
            let mut inverse = vec![0; owned.len()];
            for (i, &a) in owned.iter().enumerate() {
                inverse[a] = i;
            }
            Ok(vec![Some(permute_kernel(s.grad, &inverse)?)])
        },
    )
}

fn permute_kernel(x: &Tensor, axes: &[usize]) -> Result<Tensor> {
    let mut seen = vec![false; x.rank()];
    let valid = axes.len() == x.rank() && axes.iter().all(|&a| a < x.rank() && !std::mem::replace(&mut seen[a], true));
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
    copy_region(
        x,
        &out,
        Region { dims: &dims, src_offset: 0, src_strides: &src_strides, dst_offset: 0, dst_strides: &dst_strides },
    )?;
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
    record(
        "narrow",
        &[x],
        || narrow_kernel(x, axis, start, len),
        move |s| {
            let x = &s.inputs[0];
            let axis = x.shape().axis("narrow", axis)?;
            let out = Tensor::zeros(x.gpu(), x.shape().clone(), s.grad.dtype())?;
            let dst_strides = x.shape().strides();
            let src_strides = s.grad.shape().strides();
            copy_region(
                s.grad,
                &out,
                Region {
                    dims: s.grad.dims(),
                    src_offset: 0,
                    src_strides: &src_strides,
                    dst_offset: start * dst_strides[axis],
                    dst_strides: &dst_strides,
                },
            )?;
            Ok(vec![Some(out)])
        },
    )
}

fn narrow_kernel(x: &Tensor, axis: isize, start: usize, len: usize) -> Result<Tensor> {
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
    copy_region(
        x,
        &out,
        Region {
            dims: &dims,
            src_offset: start * strides[axis],
            src_strides: &strides,
            dst_offset: 0,
            dst_strides: &dst_strides,
        },
    )?;
    Ok(out)
}

/// Joins tensors along `axis`; all other dimensions must agree.
pub fn concat(parts: &[&Tensor], axis: isize) -> Result<Tensor> {
    let sizes: Vec<usize> = parts.iter().map(|p| p.shape().axis("concat", axis).map_or(0, |a| p.dims()[a])).collect();
    record(
        "concat",
        parts,
        || concat_kernel(parts, axis),
        move |s| {
            let mut start = 0;
            let mut grads = Vec::with_capacity(sizes.len());
            for (&size, &needed) in sizes.iter().zip(s.needs) {
                grads.push(needed.then(|| narrow_kernel(s.grad, axis, start, size)).transpose()?);
                start += size;
            }
            Ok(grads)
        },
    )
}

fn concat_kernel(parts: &[&Tensor], axis: isize) -> Result<Tensor> {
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
        copy_region(
            part,
            &out,
            Region {
                dims: part.dims(),
                src_offset: 0,
                src_strides: &part.shape().strides(),
                dst_offset: offset * dst_strides[axis],
                dst_strides: &dst_strides,
            },
        )?;
        offset += part.dims()[axis];
    }
    Ok(out)
}

/// Materialises `x` broadcast to `shape` (numpy rules).
pub fn broadcast_to(x: &Tensor, shape: impl Into<Shape>) -> Result<Tensor> {
    let shape = shape.into();
    // The engine sums the output-shaped gradient back to the input's shape.
    record("broadcast_to", &[x], || broadcast_kernel(x, shape), |s| Ok(vec![Some(s.grad.clone())]))
}

fn broadcast_kernel(x: &Tensor, shape: Shape) -> Result<Tensor> {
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
    copy_region(
        x,
        &out,
        Region {
            dims: shape.dims(),
            src_offset: 0,
            src_strides: &src_strides,
            dst_offset: 0,
            dst_strides: &dst_strides,
        },
    )?;
    Ok(out)
}

/// A float tensor of `dtype` with every element `value`.
pub fn full(gpu: &Gpu, shape: impl Into<Shape>, value: f32, dtype: DType) -> Result<Tensor> {
    let bits = match dtype {
        DType::F32 => value.to_bits(),
        DType::F16 => u32::from(half::f16::from_f32(value).to_bits()),
        DType::U32 => {
            return Err(Error::DType { op: "full", expected: DType::F32, got: dtype });
        }
    };
    let out = Tensor::empty(gpu, shape, dtype)?;
    let params = FillParams { count: count(out.numel())?, bits };
    gpu.dispatch(FILL.at(dtype), &[], &params, &[(slot::DST, out.buffer())], Grid::covering(out.numel() as u64, WG))?;
    Ok(out)
}

/// Bytes (u8 pixels) as an f32 tensor of `shape`, each byte its value 0..=255: uploaded packed four
/// to a word and widened by a kernel, so a batch of frames crosses to the GPU as a quarter of the
/// host floats it would take. `bytes.len()` must equal the shape's element count.
pub fn unpack_u8(gpu: &Gpu, bytes: &[u8], shape: impl Into<Shape>) -> Result<Tensor> {
    let shape = shape.into();
    if bytes.len() != shape.numel() {
        return Err(Error::ShapeMismatch {
            op: "unpack_u8",
            lhs: Shape::new([bytes.len()]),
            rhs: shape,
            why: "one byte per element".into(),
        });
    }
    let mut words = vec![0u32; bytes.len().div_ceil(4).max(1)];
    for (i, &b) in bytes.iter().enumerate() {
        words[i / 4] |= (b as u32) << (8 * (i % 4));
    }
    let packed = Tensor::from_u32(gpu, &words, [words.len()])?;
    let out = Tensor::empty(gpu, shape, DType::F32)?;
    let params = UnpackParams { count: count(out.numel())? };
    gpu.dispatch(
        UNPACK_U8,
        &[],
        &params,
        &[(slot::DST, out.buffer()), (slot::SRC, packed.buffer())],
        Grid::covering(out.numel() as u64, WG),
    )?;
    Ok(out)
}

/// The elements of `x`'s buffer at `strides` over `dims`, as a contiguous tensor (untracked).
pub(crate) fn gather_strided(x: &Tensor, dims: &[usize], strides: &[usize]) -> Result<Tensor> {
    let out = Tensor::empty(x.gpu(), dims.to_vec(), x.dtype())?;
    let dst_strides = out.shape().strides();
    copy_region(
        x,
        &out,
        Region { dims, src_offset: 0, src_strides: strides, dst_offset: 0, dst_strides: &dst_strides },
    )?;
    Ok(out)
}

/// The adjoint of [`gather_strided`]: a zero tensor of `shape` with contiguous `values` written
/// at `strides`, which must not send two elements to one place (untracked).
pub(crate) fn scatter_strided(values: &Tensor, shape: &Shape, strides: &[usize]) -> Result<Tensor> {
    let mut axes: Vec<(usize, usize)> =
        strides.iter().copied().zip(values.dims().iter().copied()).filter(|a| a.1 > 1).collect();
    axes.sort();
    let mut reach = 1;
    for &(stride, dim) in &axes {
        if stride < reach {
            return Err(Error::NoBackward {
                op: "strided view",
                why: format!(
                    "strides {strides:?} over {} overlap, so their gradient would need a sum; use a contiguous copy",
                    values.shape()
                ),
            });
        }
        reach = stride * dim;
    }
    let out = Tensor::zeros(values.gpu(), shape.clone(), values.dtype())?;
    let src_strides = values.shape().strides();
    copy_region(
        values,
        &out,
        Region { dims: values.dims(), src_offset: 0, src_strides: &src_strides, dst_offset: 0, dst_strides: strides },
    )?;
    Ok(out)
}

impl Tensor {
    /// The same data under another shape with the same element count.
    pub fn reshape(&self, shape: impl Into<Shape>) -> Result<Self> {
        let shape = shape.into();
        if shape.numel() != self.numel() {
            return Err(Error::ShapeMismatch {
                op: "reshape",
                lhs: self.shape().clone(),
                rhs: shape,
                why: "a reshape keeps the element count".into(),
            });
        }
        // The gradient of a view is the output's gradient under the input's shape, which the
        // engine's shape fitting does on its own.
        record("reshape", &[self], || Ok(self.detach().with_shape(shape)), |s| Ok(vec![Some(s.grad.clone())]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(
            CopyParams,
            [STRIDED_COPY],
            [count, rank, src_offset, dst_offset, dims, src_strides, dst_strides]
        );
        assert_params_mirror!(FillParams, [FILL], [count, bits]);
        assert_params_mirror!(UnpackParams, [UNPACK_U8], [count]);
    }
}
