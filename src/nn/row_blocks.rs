//! Row-wise work in blocks of rows, for layers whose intermediates would outgrow one storage
//! binding of the adapter if every row ran at once (diffusers calls this forward chunking).

use crate::ops::layout::{concat, narrow};
use crate::{Error, Gpu, Tensor};

/// How many rows fit one binding when each row's largest intermediate takes `row_bytes`: all
/// `rows` where they fit, else as many as the binding holds (at least one).
pub fn rows_per_binding(gpu: &Gpu, rows: usize, row_bytes: u64) -> usize {
    let limit = gpu.limits().max_storage_buffer_binding_size;
    let fitting = (limit / row_bytes.max(1)).max(1);
    usize::try_from(fitting).unwrap_or(usize::MAX).min(rows)
}

/// `f` on `inputs` (each [rows, ..] over the same rows, the leading axis) in blocks of at most
/// `per_block` rows, the blocks' results joined along the rows again: the same result as `f` on
/// all rows for any row-wise `f`, and differentiable like the ops inside it.
pub fn map_row_blocks<E: From<Error>>(
    inputs: &[&Tensor],
    per_block: usize,
    f: impl Fn(&[Tensor]) -> Result<Tensor, E>,
) -> Result<Tensor, E> {
    let rows = inputs.first().map_or(0, |x| x.dims()[0]);
    if per_block == 0 || per_block >= rows {
        return f(&inputs.iter().map(|x| (*x).clone()).collect::<Vec<_>>());
    }
    let blocks = (0..rows)
        .step_by(per_block)
        .map(|start| {
            let len = per_block.min(rows - start);
            let parts = inputs.iter().map(|x| narrow(x, 0, start, len)).collect::<Result<Vec<_>, Error>>()?;
            f(&parts)
        })
        .collect::<Result<Vec<_>, E>>()?;
    Ok(concat(&blocks.iter().collect::<Vec<_>>(), 0)?)
}
