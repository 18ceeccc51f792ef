//! Trainable parameters by checkpoint key: the [`WeightSource`] that layers load from when a
//! model is built for training, creating each parameter with its init scheme on first request.

use std::collections::BTreeMap;

use super::init::{stream_of, Init};
use super::weights::{nearest_keys, WeightSource};
use crate::{Error, Gpu, Result, Shape, Tensor};

/// Picks the init scheme of a parameter from its key and shape (see [`super::init::drq_v2`]).
pub type InitPolicy = fn(&str, &[usize]) -> Init;

/// Named leaf tensors that track gradients. Layers built from the store share its tensors, so an
/// optimiser's in-place update is what the next forward sees.
pub struct ParamStore {
    gpu: Gpu,
    seed: u64,
    policy: InitPolicy,
    params: BTreeMap<String, Tensor>,
}

impl ParamStore {
    /// An empty store that creates missing parameters with `policy`, seeded by `seed`.
    pub fn new(gpu: &Gpu, seed: u64, policy: InitPolicy) -> Self {
        Self { gpu: gpu.clone(), seed, policy, params: BTreeMap::new() }
    }

    /// The parameter under `name`.
    pub fn get(&self, name: &str) -> Option<&Tensor> {
        self.params.get(name)
    }

    /// Every parameter in key order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Tensor)> {
        self.params.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// The keys, sorted.
    pub fn names(&self) -> Vec<String> {
        self.params.keys().cloned().collect()
    }

    /// Number of parameters (tensors).
    pub fn len(&self) -> usize {
        self.params.len()
    }

    /// Whether the store holds no parameter.
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// Total number of scalars.
    pub fn numel(&self) -> usize {
        self.params.values().map(Tensor::numel).sum()
    }

    /// The context parameters live on.
    pub fn gpu(&self) -> &Gpu {
        &self.gpu
    }

    /// Overwrites the values of the parameter `name` in place (layers holding it see the change),
    /// after the work already recorded. `data` must have the parameter's element count.
    pub fn write(&self, name: &str, data: &[f32]) -> Result<()> {
        let param = self.params.get(name).ok_or_else(|| Error::MissingWeight {
            name: name.to_string(),
            hint: nearest_keys(self.params.keys(), name),
        })?;
        if data.len() != param.numel() {
            return Err(Error::WeightShape {
                name: name.to_string(),
                expected: param.shape().clone(),
                found: Shape::new([data.len()]),
            });
        }
        write_in_place(param, data);
        Ok(())
    }
}

/// Writes `data` into `tensor`'s buffer, ordered after everything recorded so far.
pub(crate) fn write_in_place(tensor: &Tensor, data: &[f32]) {
    let gpu = tensor.gpu();
    gpu.flush();
    gpu.queue().write_buffer(tensor.buffer(), 0, bytemuck::cast_slice(data));
}

impl WeightSource for ParamStore {
    fn tensor(&mut self, name: &str, shape: &[usize]) -> Result<Tensor> {
        if let Some(existing) = self.params.get(name) {
            if existing.dims() != shape {
                return Err(Error::WeightShape {
                    name: name.to_string(),
                    expected: Shape::new(shape),
                    found: existing.shape().clone(),
                });
            }
            return Ok(existing.clone());
        }
        let values = (self.policy)(name, shape).values(shape, self.seed, stream_of(name));
        let param = Tensor::from_f32(&self.gpu, &values, shape)?.requires_grad();
        self.params.insert(name.to_string(), param.clone());
        Ok(param)
    }
}
