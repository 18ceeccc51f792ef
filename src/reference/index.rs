//! Reference gathers.

/// Entries of `x` ([outer, axis_len, inner]) along the middle axis picked by `ids`; NaN for ids
/// past the axis.
pub fn index_select(x: &[f32], outer: usize, axis_len: usize, inner: usize, ids: &[u32]) -> Vec<f32> {
    let mut out = Vec::with_capacity(outer * ids.len() * inner);
    for o in 0..outer {
        for &id in ids {
            for c in 0..inner {
                let id = id as usize;
                out.push(if id < axis_len { x[(o * axis_len + id) * inner + c] } else { f32::NAN });
            }
        }
    }
    out
}

/// One-hot rows.
pub fn one_hot(ids: &[u32], classes: usize) -> Vec<f32> {
    ids.iter().flat_map(|&id| (0..classes).map(move |c| if c == id as usize { 1.0 } else { 0.0 })).collect()
}

/// The adjoint of [`index_select`]: `values` [outer, ids, inner] summed into [outer, axis_len,
/// inner] at each id.
pub fn index_add(values: &[f32], outer: usize, axis_len: usize, inner: usize, ids: &[u32]) -> Vec<f32> {
    let mut out = vec![0.0f64; outer * axis_len * inner];
    for o in 0..outer {
        for (slot, &id) in ids.iter().enumerate() {
            for c in 0..inner {
                out[(o * axis_len + id as usize) * inner + c] += values[(o * ids.len() + slot) * inner + c] as f64;
            }
        }
    }
    out.iter().map(|&v| v as f32).collect()
}
