//! `.safetensors` files mapped into memory, never read whole: the header is parsed in place and
//! each tensor is routed by a caller-given name map before its bytes are decoded to float32.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use memmap2::Mmap;
use safetensors::SafeTensors;

use super::decode::to_f32;
use super::store::HostTensor;
use crate::error::Cause;
use crate::{Error, Result};

/// Where a file's key goes.
pub enum Route<T> {
    /// Keep it under `to`, with `shape` (the stored shape, or a reshape of the same size).
    Keep {
        /// The caller's destination (e.g. a component and a name).
        to: T,
        /// The shape it is kept with.
        shape: Vec<usize>,
    },
    /// A known key without a use (buffers, EMA copies): skipped without decoding its data.
    Skip,
    /// A key the name map does not know.
    Unknown,
}

/// What a file held, by route.
pub struct Routed<T> {
    /// The kept tensors, as float32, with their destinations, in key order.
    pub kept: Vec<(T, HostTensor)>,
    /// The keys the name map did not know, sorted.
    pub unknown: Vec<String>,
}

/// Tensors read from a file by key, with the header's metadata.
pub struct HostTensors {
    /// The tensors by key.
    pub tensors: BTreeMap<String, HostTensor>,
    /// The header's string metadata.
    pub metadata: HashMap<String, String>,
}

/// A `.safetensors` file mapped into memory: only the tensors a caller keeps are decoded, and
/// the file's pages are read as they are touched.
pub struct SafetensorsFile {
    path: PathBuf,
    map: Mmap,
}

impl SafetensorsFile {
    /// Maps `path`; an unreadable path is an error naming it.
    pub fn open(path: &Path) -> Result<Self> {
        let read_error = |source| Error::ReadWeights { path: path.to_path_buf(), source };
        let file = File::open(path).map_err(read_error)?;
        // SAFETY: the map is only read, and checkpoint files are not written while a model loads
        // from them (the writers replace files by renaming, which leaves this mapping intact).
        let map = unsafe { Mmap::map(&file) }.map_err(read_error)?;
        Ok(Self { path: path.to_path_buf(), map })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The header's string metadata (empty when it has none).
    pub fn metadata(&self) -> Result<HashMap<String, String>> {
        let (_, header) = SafeTensors::read_metadata(&self.map).map_err(|e| self.corrupt(e))?;
        Ok(header.metadata().clone().unwrap_or_default())
    }

    /// Asks `route` about every key (with its stored shape, in key order) and decodes the kept
    /// ones; `progress` grows by the file's size and advances by each tensor's bytes.
    pub fn read<T>(
        &self,
        progress: &ProgressBar,
        mut route: impl FnMut(&str, &[usize]) -> Route<T>,
    ) -> Result<Routed<T>> {
        let size = self.map.len() as u64;
        match progress.length() {
            Some(_) => progress.inc_length(size),
            None => progress.set_length(size),
        }
        let file = SafeTensors::deserialize(&self.map).map_err(|e| self.corrupt(e))?;
        let mut names = file.names();
        names.sort();
        let mut data_bytes = 0;
        let mut kept = Vec::new();
        let mut unknown = Vec::new();
        for name in names {
            let view = file.tensor(name).map_err(|e| self.corrupt(format!("tensor `{name}`: {e}")))?;
            let bytes = view.data().len() as u64;
            data_bytes += bytes;
            progress.inc(bytes);
            match route(name, view.shape()) {
                Route::Skip => {}
                Route::Unknown => unknown.push(name.to_string()),
                Route::Keep { to, shape } => {
                    let data = to_f32(view.dtype(), view.data()).ok_or_else(|| Error::UnsupportedDtype {
                        path: self.path.clone(),
                        key: name.to_string(),
                        dtype: format!("{:?}", view.dtype()),
                    })?;
                    debug_assert_eq!(shape.iter().product::<usize>(), data.len());
                    kept.push((to, HostTensor { shape, data }));
                }
            }
        }
        // The header and alignment padding count as read too.
        progress.inc(size - data_bytes);
        Ok(Routed { kept, unknown })
    }

    fn corrupt(&self, source: impl Into<Cause>) -> Error {
        Error::CorruptWeights { path: self.path.clone(), source: source.into() }
    }
}

/// Reads the tensors of `path` whose keys pass `keep` (F32, F16 or BF16, as float32), with the
/// file's metadata: a checkpoint, a latents file, reference outputs.
pub fn read_tensors(path: &Path, keep: impl Fn(&str) -> bool) -> Result<HostTensors> {
    let file = SafetensorsFile::open(path)?;
    let routed = file.read(&ProgressBar::hidden(), |key, shape| {
        if keep(key) {
            Route::Keep { to: key.to_string(), shape: shape.to_vec() }
        } else {
            Route::Skip
        }
    })?;
    Ok(HostTensors { tensors: routed.kept.into_iter().collect(), metadata: file.metadata()? })
}
