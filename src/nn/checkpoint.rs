//! Safetensors files of named tensors (f32 or f16), written whole or not at all through the
//! one atomic writer ([`lfvoid_envs::output::write_file`]: a synced temporary file beside the
//! target, renamed), so a crash never leaves half a checkpoint; and the strict load of a
//! [`ParamStore`] (with its optimiser's state) from one.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::Write;
use std::path::Path;

use half::f16;
use safetensors::tensor::TensorView;
use safetensors::Dtype;

use super::optim::Optimizer;
use super::store::{write_in_place, ParamStore};
use super::weights::{read_tensors, HostTensor, HostTensors};
use crate::{Error, Result, Shape, Tensor};

/// The element type a checkpoint stores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FileDType {
    /// 32-bit floats: exact, for resuming training.
    #[default]
    F32,
    /// 16-bit floats: half the size, for shipping weights.
    F16,
}

fn file_error(path: &Path, why: impl std::fmt::Display) -> Error {
    Error::Checkpoint { path: path.to_path_buf(), why: why.to_string() }
}

/// Writes `tensors` (read back from the GPU) with `metadata` to `path` atomically.
pub fn save_tensors(
    path: &Path,
    tensors: &BTreeMap<String, Tensor>,
    metadata: HashMap<String, String>,
    dtype: FileDType,
) -> Result<()> {
    let mut encoded: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::with_capacity(tensors.len());
    for (name, tensor) in tensors {
        let values = tensor.to_vec_f32()?;
        let bytes = match dtype {
            FileDType::F32 => values.iter().flat_map(|v| v.to_le_bytes()).collect(),
            FileDType::F16 => values.iter().flat_map(|v| f16::from_f32(*v).to_le_bytes()).collect(),
        };
        encoded.push((name.clone(), tensor.dims().to_vec(), bytes));
    }
    let file_dtype = match dtype {
        FileDType::F32 => Dtype::F32,
        FileDType::F16 => Dtype::F16,
    };
    let views = encoded
        .iter()
        .map(|(name, dims, bytes)| {
            Ok((name.as_str(), TensorView::new(file_dtype, dims.clone(), bytes).map_err(|e| file_error(path, e))?))
        })
        .collect::<Result<Vec<_>>>()?;
    let bytes = safetensors::serialize(views, Some(metadata)).map_err(|e| file_error(path, e))?;
    write_bytes(path, |w| w.write_all(&bytes))
}

/// Writes what `fill` produces to `path` through the atomic writer: `path` holds all of it or is
/// left as it was, and no temporary file stays behind.
fn write_bytes(path: &Path, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    lfvoid_envs::output::write_file(path, fill).map_err(|e| file_error(path, format!("cannot write: {e}")))
}

/// The optimiser's keys in a checkpoint start with this.
pub const OPTIMIZER_PREFIX: &str = "optimizer.";

/// Saves the parameters (and the optimiser's state, so that training resumes exactly) to `path`,
/// with `notes`: a trainer's own counters (steps taken, a loss scale) kept in the same file, so
/// they can never disagree with the weights.
pub fn save_checkpoint(
    path: &Path,
    params: &ParamStore,
    optimizer: Option<&dyn Optimizer>,
    dtype: FileDType,
    notes: &HashMap<String, String>,
) -> Result<()> {
    let mut tensors: BTreeMap<String, Tensor> = params.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
    let mut metadata = notes.clone();
    if let Some(optimizer) = optimizer {
        for (key, tensor) in optimizer.state_tensors() {
            tensors.insert(format!("{OPTIMIZER_PREFIX}{key}"), tensor);
        }
        metadata.insert(format!("{OPTIMIZER_PREFIX}steps"), optimizer.steps().to_string());
    }
    save_tensors(path, &tensors, metadata, dtype)
}

/// Loads `path` into the parameters in place (layers built on them see the values) and, when
/// given, the optimiser's state; returns the notes saved with them. Keys must match exactly: the
/// error lists the missing and the unknown ones.
pub fn load_checkpoint(
    path: &Path,
    params: &ParamStore,
    optimizer: Option<&mut dyn Optimizer>,
) -> Result<HashMap<String, String>> {
    let HostTensors { mut tensors, mut metadata } = read_tensors(path, |_| true)?;
    let optimizer_keys: Vec<String> = tensors.keys().filter(|k| k.starts_with(OPTIMIZER_PREFIX)).cloned().collect();
    let optimizer_state: BTreeMap<String, HostTensor> = optimizer_keys
        .iter()
        .filter_map(|k| tensors.remove_entry(k))
        .map(|(k, v)| (k[OPTIMIZER_PREFIX.len()..].to_string(), v))
        .collect();
    let wanted: BTreeSet<String> = params.names().into_iter().collect();
    let found: BTreeSet<String> = tensors.keys().cloned().collect();
    let missing: Vec<String> = wanted.difference(&found).cloned().collect();
    let mut unknown: Vec<String> = found.difference(&wanted).cloned().collect();
    if optimizer.is_none() {
        unknown.extend(optimizer_keys);
    }
    if !missing.is_empty() || !unknown.is_empty() {
        return Err(Error::CheckpointKeys { path: path.to_path_buf(), missing, unknown });
    }
    for (name, HostTensor { shape, data }) in &tensors {
        let param = params.get(name).expect("keys checked above");
        if param.dims() != shape.as_slice() {
            return Err(Error::WeightShape {
                name: name.clone(),
                expected: param.shape().clone(),
                found: Shape::new(shape.clone()),
            });
        }
        write_in_place(param, data);
    }
    if let Some(optimizer) = optimizer {
        let steps = match metadata.remove(&format!("{OPTIMIZER_PREFIX}steps")) {
            Some(text) => {
                text.parse().map_err(|_| file_error(path, format!("optimizer.steps is `{text}`, not a count")))?
            }
            None => 0,
        };
        optimizer.restore(params, steps, optimizer_state).map_err(|e| match e {
            Error::CheckpointKeys { missing, unknown, .. } => {
                Error::CheckpointKeys { path: path.to_path_buf(), missing, unknown }
            }
            other => other,
        })?;
    }
    Ok(metadata)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fill that writes part of a file, then fails as an interrupted save would.
    fn failing_fill(w: &mut dyn Write) -> std::io::Result<()> {
        w.write_all(b"half a checkpoint")?;
        Err(std::io::Error::other("interrupted"))
    }

    fn entries(dir: &Path) -> Vec<std::path::PathBuf> {
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect()
    }

    #[test]
    fn a_failing_save_leaves_neither_the_file_nor_a_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("model.safetensors");
        let err = write_bytes(&path, failing_fill).unwrap_err();
        assert!(matches!(&err, Error::Checkpoint { path: p, .. } if *p == path), "{err}");
        assert!(entries(dir.path()).is_empty(), "left behind: {:?}", entries(dir.path()));
    }

    #[test]
    fn a_failing_save_leaves_an_existing_checkpoint_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("model.safetensors");
        std::fs::write(&path, b"the previous checkpoint").unwrap();
        write_bytes(&path, failing_fill).unwrap_err();
        assert_eq!(std::fs::read(&path).unwrap(), b"the previous checkpoint");
        assert_eq!(entries(dir.path()), [path]);
    }

    #[test]
    fn a_folder_is_refused_before_anything_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let err = write_bytes(dir.path(), |w| w.write_all(b"bytes")).unwrap_err();
        assert!(err.to_string().contains("folder"), "{err}");
        assert!(entries(dir.path()).is_empty());
    }
}
