//! Gathers by u32 ids: embedding lookup, index-select along an axis, one-hot encoding.

use bytemuck::{Pod, Zeroable};

use super::params::count;
use crate::autograd::record;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{DType, Error, Result, Tensor};

const INDEX_SELECT: Kernel = Kernel::new(Shader::Index, "index_select");
const INDEX_ADD: Kernel = Kernel::new(Shader::Index, "index_add");
const ONE_HOT: Kernel = Kernel::new(Shader::Index, "one_hot");

/// `index_select`'s and `index_add`'s parameters, mirrored by `GatherParams` in index.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct GatherParams {
    outer: u32,
    axis_len: u32,
    inner: u32,
    ids_len: u32,
}

impl GatherParams {
    fn new(outer: usize, axis_len: usize, inner: usize, ids_len: usize) -> Result<Self> {
        Ok(Self { outer: count(outer)?, axis_len: count(axis_len)?, inner: count(inner)?, ids_len: count(ids_len)? })
    }
}

/// `one_hot`'s parameters, mirrored by `OneHotParams` in index.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct OneHotParams {
    ids_len: u32,
    classes: u32,
}

/// index.wgsl's buffer bindings.
mod slot {
    pub(super) const DST: u32 = 1;
    pub(super) const SRC: u32 = 2;
    pub(super) const IDS: u32 = 3;
}

/// Entries of `x` along `axis` picked by `ids` (u32, any shape, flattened); the axis is replaced
/// by the ids' count. An id past the axis gives NaN entries.
pub fn index_select(x: &Tensor, axis: isize, ids: &Tensor) -> Result<Tensor> {
    let saved_ids = ids.detach();
    record(
        "index_select",
        &[x],
        || index_select_kernel(x, axis, ids),
        move |s| {
            let axis_len = s.inputs[0].dims()[s.inputs[0].shape().axis("index_select", axis)?];
            Ok(vec![Some(index_add(s.grad, axis, &saved_ids, axis_len)?)])
        },
    )
}

/// The adjoint of [`index_select`]: `values` [.., ids' count, ..] summed into a zero tensor with
/// `axis_len` entries along `axis`, slot j going to entry `ids[j]` (scatter-add; deterministic,
/// costing axis_len x ids per element).
pub fn index_add(values: &Tensor, axis: isize, ids: &Tensor, axis_len: usize) -> Result<Tensor> {
    let dtype = values.expect_float("index_add")?;
    ids.expect_dtype("index_add", DType::U32)?;
    let axis = values.shape().axis("index_add", axis)?;
    if values.dims()[axis] != ids.numel() {
        return Err(Error::InvalidArgument {
            op: "index_add",
            why: format!("axis {axis} of {} must have one entry per id ({})", values.shape(), ids.numel()),
        });
    }
    let outer: usize = values.dims()[..axis].iter().product();
    let inner: usize = values.dims()[axis + 1..].iter().product();
    let mut dims = values.dims().to_vec();
    dims[axis] = axis_len;
    let out = Tensor::empty(values.gpu(), dims, dtype)?;
    let params = GatherParams::new(outer, axis_len, inner, ids.numel())?;
    values.gpu().dispatch(
        INDEX_ADD.at(dtype),
        &[],
        &params,
        &[(slot::DST, out.buffer()), (slot::SRC, values.buffer()), (slot::IDS, ids.buffer())],
        Grid::covering(out.numel() as u64, 256),
    )?;
    Ok(out)
}

fn index_select_kernel(x: &Tensor, axis: isize, ids: &Tensor) -> Result<Tensor> {
    let dtype = x.expect_float("index_select")?;
    ids.expect_dtype("index_select", DType::U32)?;
    let axis = x.shape().axis("index_select", axis)?;
    let outer: usize = x.dims()[..axis].iter().product();
    let inner: usize = x.dims()[axis + 1..].iter().product();
    let mut dims = x.dims().to_vec();
    dims[axis] = ids.numel();
    let out = Tensor::empty(x.gpu(), dims, dtype)?;
    let params = GatherParams::new(outer, x.dims()[axis], inner, ids.numel())?;
    x.gpu().dispatch(
        INDEX_SELECT.at(dtype),
        &[],
        &params,
        &[(slot::DST, out.buffer()), (slot::SRC, x.buffer()), (slot::IDS, ids.buffer())],
        Grid::covering(out.numel() as u64, 256),
    )?;
    Ok(out)
}

/// Rows of `table` [V, D] for each id: output is the ids' shape + [D].
pub fn embedding(table: &Tensor, ids: &Tensor) -> Result<Tensor> {
    if table.rank() != 2 {
        return Err(Error::InvalidArgument {
            op: "embedding",
            why: format!("the table must be [V, D], got {}", table.shape()),
        });
    }
    let rows = index_select(table, 0, ids)?;
    let mut dims = ids.dims().to_vec();
    dims.push(table.dims()[1]);
    rows.reshape(dims)
}

/// 1.0 at each id's class and 0.0 elsewhere: ids' shape + [classes].
pub fn one_hot(ids: &Tensor, classes: usize) -> Result<Tensor> {
    ids.expect_dtype("one_hot", DType::U32)?;
    let mut dims = ids.dims().to_vec();
    dims.push(classes);
    let out = Tensor::empty(ids.gpu(), dims, DType::F32)?;
    let params = OneHotParams { ids_len: count(ids.numel())?, classes: count(classes)? };
    ids.gpu().dispatch(
        ONE_HOT,
        &[],
        &params,
        &[(slot::DST, out.buffer()), (slot::IDS, ids.buffer())],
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
        assert_params_mirror!(GatherParams, [INDEX_SELECT, INDEX_ADD], [outer, axis_len, inner, ids_len]);
        assert_params_mirror!(OneHotParams, [ONE_HOT], [ids_len, classes]);
    }
}
