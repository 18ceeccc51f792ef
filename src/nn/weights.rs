//! Where layers get their parameters: a source of named tensors, addressed with checkpoint key
//! prefixes ("down_blocks.0.resnets.1" + "conv1.weight"), so a key can be grepped to its code.

use std::collections::{BTreeMap, BTreeSet};

use crate::{Error, Gpu, Result, Shape, Tensor};

/// Anything that can hand out named tensors of a known shape: a loaded checkpoint, a parameter
/// store being trained, a test's map.
pub trait WeightSource {
    /// The tensor stored under the full key `name`, which must have `shape`.
    fn tensor(&mut self, name: &str, shape: &[usize]) -> Result<Tensor>;

    /// The [rows, columns] table under `name` as blocks of consecutive rows, in order, for
    /// tables too large to bind as one buffer (SD-1.5's token embedding on the software
    /// adapter); one block wherever the source keeps whole tensors.
    fn table(&mut self, name: &str, shape: [usize; 2]) -> Result<Vec<Tensor>> {
        Ok(vec![self.tensor(name, &shape)?])
    }
}

/// A [`WeightSource`] seen through a key prefix.
pub struct Weights<'a> {
    source: &'a mut dyn WeightSource,
    prefix: String,
}

impl<'a> Weights<'a> {
    /// The whole source, no prefix.
    pub fn new(source: &'a mut dyn WeightSource) -> Self {
        Self { source, prefix: String::new() }
    }

    /// The part under `name` (joined with a dot).
    pub fn at(&mut self, name: impl std::fmt::Display) -> Weights<'_> {
        let prefix = self.key(&name.to_string());
        Weights { source: &mut *self.source, prefix }
    }

    /// The tensor `name` under this prefix.
    pub fn get(&mut self, name: &str, shape: &[usize]) -> Result<Tensor> {
        let key = self.key(name);
        self.source.tensor(&key, shape)
    }

    /// The table `name` under this prefix, in blocks of rows ([`WeightSource::table`]).
    pub fn get_table(&mut self, name: &str, shape: [usize; 2]) -> Result<Vec<Tensor>> {
        let key = self.key(name);
        self.source.table(&key, shape)
    }

    /// The full key of `name` under this prefix.
    pub fn key(&self, name: &str) -> String {
        if self.prefix.is_empty() {
            name.to_string()
        } else {
            format!("{}.{name}", self.prefix)
        }
    }
}

/// Named f32 arrays in host memory, uploaded when a layer asks for them; remembers which keys
/// were used so that leftovers can be reported.
pub struct HostWeights {
    gpu: Gpu,
    tensors: BTreeMap<String, (Vec<usize>, Vec<f32>)>,
    used: BTreeSet<String>,
}

impl HostWeights {
    /// An empty map on `gpu`.
    pub fn new(gpu: &Gpu) -> Self {
        Self { gpu: gpu.clone(), tensors: BTreeMap::new(), used: BTreeSet::new() }
    }

    /// Adds (or replaces) a tensor.
    pub fn insert(&mut self, name: impl Into<String>, dims: Vec<usize>, data: Vec<f32>) {
        self.tensors.insert(name.into(), (dims, data));
    }

    /// Keys no layer asked for: usually a sign of a config that does not match the checkpoint.
    pub fn unused(&self) -> Vec<&str> {
        self.tensors.keys().filter(|k| !self.used.contains(*k)).map(String::as_str).collect()
    }
}

impl WeightSource for HostWeights {
    fn tensor(&mut self, name: &str, shape: &[usize]) -> Result<Tensor> {
        let (dims, data) = self.tensors.get(name).ok_or_else(|| Error::MissingWeight {
            name: name.to_string(),
            hint: nearest_keys(self.tensors.keys(), name),
        })?;
        if dims.as_slice() != shape {
            return Err(Error::WeightShape {
                name: name.to_string(),
                expected: Shape::new(shape),
                found: Shape::new(dims.clone()),
            });
        }
        self.used.insert(name.to_string());
        Tensor::from_f32(&self.gpu, data, shape)
    }
}

/// Up to three stored keys sharing the longest prefix with `name`, to help spot a naming mismatch.
pub fn nearest_keys<'k>(keys: impl Iterator<Item = &'k String>, name: &str) -> String {
    let mut scored: Vec<(usize, &String)> =
        keys.map(|k| (k.chars().zip(name.chars()).take_while(|(a, b)| a == b).count(), k)).collect();
    scored.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(b.1)));
    let near: Vec<&str> = scored.iter().take(3).map(|(_, k)| k.as_str()).collect();
    if near.is_empty() {
        "the source is empty".to_string()
    } else {
        format!("nearest keys: {}", near.join(", "))
    }
}
