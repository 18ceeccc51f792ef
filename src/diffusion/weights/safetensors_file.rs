//! Reading a `.safetensors` file into float32 host tensors, each key routed by a caller-given
//! name map before any data is converted.

use std::path::Path;

use half::{bf16, f16};
use indicatif::ProgressBar;
use safetensors::{Dtype, SafeTensors};

use super::store::HostTensor;
use crate::diffusion::error::{DiffusionError, Result};

/// Where a checkpoint key goes.
pub(crate) enum Route<T> {
    /// Keep it under `to`, with `shape` (the stored shape, or a reshape of the same size).
    Keep {
        /// The caller's destination (component and name).
        to: T,
        /// The shape it is stored with.
        shape: Vec<usize>,
    },
    /// A known key without a use (buffers, EMA copies): skipped without reading its data.
    Skip,
    /// A key the name map does not know.
    Unknown,
}

/// What a file held, by route.
pub(crate) struct Routed<T> {
    /// The kept tensors, converted to float32, with their destinations.
    pub kept: Vec<(T, HostTensor)>,
    /// The keys the name map did not know, sorted.
    pub unknown: Vec<String>,
}

/// Reads `path` and asks `route` about every key (with its stored shape) before converting it;
/// `progress` grows by the file's size and advances by each tensor's bytes.
pub(crate) fn read_routed<T>(
    path: &Path,
    progress: &ProgressBar,
    mut route: impl FnMut(&str, &[usize]) -> Route<T>,
) -> Result<Routed<T>> {
    let bytes = std::fs::read(path).map_err(|e| DiffusionError::io(path, e))?;
    match progress.length() {
        Some(_) => progress.inc_length(bytes.len() as u64),
        None => progress.set_length(bytes.len() as u64),
    }
    let file = SafeTensors::deserialize(&bytes)
        .map_err(|e| DiffusionError::CorruptWeights { path: path.to_path_buf(), message: e.to_string() })?;
    let mut names = file.names();
    let data_bytes: u64 = file.iter().map(|(_, view)| view.data().len() as u64).sum();
    names.sort();
    let mut kept = Vec::new();
    let mut unknown = Vec::new();
    for name in names {
        let view = file.tensor(name).map_err(|e| DiffusionError::CorruptWeights {
            path: path.to_path_buf(),
            message: format!("tensor `{name}`: {e}"),
        })?;
        progress.inc(view.data().len() as u64);
        match route(name, view.shape()) {
            Route::Skip => {}
            Route::Unknown => unknown.push(name.to_string()),
            Route::Keep { to, shape } => {
                let data = to_f32(view.dtype(), view.data()).ok_or_else(|| DiffusionError::UnsupportedDtype {
                    path: path.to_path_buf(),
                    key: name.to_string(),
                    dtype: format!("{:?}", view.dtype()),
                })?;
                debug_assert_eq!(shape.iter().product::<usize>(), data.len());
                kept.push((to, HostTensor { shape, data }));
            }
        }
    }
    // The header and alignment padding count as read too.
    progress.inc(bytes.len() as u64 - data_bytes);
    Ok(Routed { kept, unknown })
}

/// Little-endian F32/F16/BF16 bytes as float32; None for any other dtype.
fn to_f32(dtype: Dtype, bytes: &[u8]) -> Option<Vec<f32>> {
    match dtype {
        Dtype::F32 => Some(bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()),
        Dtype::F16 => Some(bytes.chunks_exact(2).map(|b| f16::from_le_bytes([b[0], b[1]]).to_f32()).collect()),
        Dtype::BF16 => Some(bytes.chunks_exact(2).map(|b| bf16::from_le_bytes([b[0], b[1]]).to_f32()).collect()),
        _ => None,
    }
}
