//! The host-side weight store: checkpoint name → float32 tensor, each handed out once with a
//! shape check, so that whatever the model never asked for can be reported.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::nearest_keys;
use crate::{Error, Result, Shape};

/// How many keys an error lists by name (the count is always given).
pub(crate) const LISTED_KEYS: usize = 10;

/// A float32 tensor in host memory, row-major, in PyTorch's layout (weights `[out, in, …]`).
#[derive(Debug, Clone, PartialEq)]
pub struct HostTensor {
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// `shape.iter().product()` values.
    pub data: Vec<f32>,
}

/// The weights of one model, keyed by its checkpoint's parameter names
/// (e.g. `down_blocks.0.resnets.0.conv1.weight`), named in errors by what they belong to and
/// the file they came from.
#[derive(Debug, Clone)]
pub struct WeightStore {
    what: String,
    source: PathBuf,
    stripped_prefix: &'static str,
    tensors: BTreeMap<String, HostTensor>,
}

impl WeightStore {
    /// An empty store for the weights of `what` (e.g. "U-Net"), which come from `source`.
    pub fn new(what: impl Into<String>, source: impl Into<PathBuf>) -> Self {
        Self { what: what.into(), source: source.into(), stripped_prefix: "", tensors: BTreeMap::new() }
    }

    /// The store with a note that its file spelled every key with `prefix` in front, which the
    /// loader took off (so a model written back can be spelled as the file was).
    pub fn with_stripped_prefix(mut self, prefix: &'static str) -> Self {
        self.stripped_prefix = prefix;
        self
    }

    /// The key prefix the file had and the loader took off ("" when none).
    pub fn stripped_prefix(&self) -> &'static str {
        self.stripped_prefix
    }

    /// Adds a tensor; a key already present is an error.
    pub fn insert(&mut self, key: impl Into<String>, tensor: HostTensor) -> Result<()> {
        let key = key.into();
        if self.tensors.contains_key(&key) {
            return Err(Error::DuplicateWeight { path: self.source.clone(), what: self.what.clone(), key });
        }
        self.tensors.insert(key, tensor);
        Ok(())
    }

    /// What these weights belong to.
    pub fn what(&self) -> &str {
        &self.what
    }

    /// The file the weights were read from.
    pub fn source(&self) -> &Path {
        &self.source
    }

    /// How many tensors have not been taken yet.
    pub fn len(&self) -> usize {
        self.tensors.len()
    }

    /// Whether every tensor has been taken.
    pub fn is_empty(&self) -> bool {
        self.tensors.is_empty()
    }

    /// Whether `key` is still in the store.
    pub fn contains(&self, key: &str) -> bool {
        self.tensors.contains_key(key)
    }

    /// The shape of `key`, if it is still in the store.
    pub fn shape(&self, key: &str) -> Option<&[usize]> {
        self.tensors.get(key).map(|t| t.shape.as_slice())
    }

    /// A 64-bit fingerprint (16 hex digits) of every tensor not taken yet: names, shapes and
    /// values. It tells two checkpoints apart (a fine-tuned U-Net from its base) so that files
    /// made with one model are not used with another; not a cryptographic hash.
    pub fn fingerprint(&self) -> String {
        // FNV-1a over 32-bit words: names and shapes, then each value's bits.
        const PRIME: u64 = 0x0000_0100_0000_01b3;
        let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
        let mut mix = |word: u64| hash = (hash ^ word).wrapping_mul(PRIME);
        for (key, tensor) in &self.tensors {
            key.bytes().for_each(|b| mix(u64::from(b)));
            tensor.shape.iter().for_each(|&d| mix(d as u64));
            tensor.data.iter().for_each(|v| mix(u64::from(v.to_bits())));
        }
        format!("{hash:016x}")
    }

    /// The keys not taken yet, sorted.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.tensors.keys().map(String::as_str)
    }

    /// Removes and returns `key`, checking that its shape is `shape`; a missing key is an error
    /// naming the file and the nearest keys, another shape one naming both shapes.
    pub fn take(&mut self, key: &str, shape: &[usize]) -> Result<HostTensor> {
        let source = self.source.display();
        let found = match self.tensors.get(key) {
            None => {
                return Err(Error::MissingWeight {
                    name: key.to_string(),
                    hint: format!("in {source}; {}", nearest_keys(self.tensors.keys(), key)),
                })
            }
            Some(tensor) => &tensor.shape,
        };
        if found != shape {
            return Err(Error::WeightShape {
                name: format!("{key} in {source}"),
                expected: Shape::new(shape),
                found: Shape::new(found.clone()),
            });
        }
        Ok(self.tensors.remove(key).expect("present: looked up above"))
    }

    /// Ends loading: an error listing the tensors the model never took, if any.
    pub fn finish(self) -> Result<()> {
        if self.tensors.is_empty() {
            return Ok(());
        }
        Err(Error::UnusedWeights {
            what: self.what,
            path: self.source,
            count: self.tensors.len(),
            keys: self.tensors.into_keys().take(LISTED_KEYS).collect(),
        })
    }
}
