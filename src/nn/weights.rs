//! Where layers get their parameters: a source of named tensors, addressed with checkpoint key
//! prefixes ("down_blocks.0.resnets.1" + "conv1.weight"), so a key can be grepped to its code.
//!
//! One stack for every model: safetensors files are mapped into memory and decoded to float32
//! ([`SafetensorsFile`]), held on the host by name ([`WeightStore`]), and handed to layers
//! through the [`WeightSource`] trait, either uploaded from a store ([`GpuWeights`]) or created
//! trainable ([`crate::nn::ParamStore`]).

mod decode;
mod safetensors_file;
mod store;
mod upload;

pub use safetensors_file::{read_tensors, HostTensors, Route, Routed, SafetensorsFile};
pub use store::{HostTensor, WeightStore};
pub use upload::GpuWeights;

pub(crate) use store::LISTED_KEYS;

use crate::{Result, Tensor};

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
        join_key(&self.prefix, name)
    }
}

/// `prefix.name`, the way checkpoints spell nested keys; `name` alone under an empty prefix.
pub fn join_key(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_join_with_a_dot_and_an_empty_prefix_adds_nothing() {
        assert_eq!(join_key("", "conv1.weight"), "conv1.weight");
        assert_eq!(join_key("down_blocks.0", "resnets.1"), "down_blocks.0.resnets.1");
    }
}
