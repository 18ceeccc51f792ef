//! The bridge from a CPU [`WeightStore`] to the GPU layers: model parts load through
//! [`crate::nn::Weights`] over a [`GpuWeights`], which uploads each tensor as it is asked for.

use crate::diffusion::weights::WeightStore;
use crate::nn::{nearest_keys, WeightSource};
use crate::{Error, Gpu, Result, Shape, Tensor};

/// A component's weights handed to the GPU one tensor at a time; each key can be taken once, so
/// [`GpuWeights::finish`] can report what the model never used.
pub struct GpuWeights {
    gpu: Gpu,
    store: WeightStore,
}

impl GpuWeights {
    /// Weights from `store`, uploaded to `gpu` on demand.
    pub fn new(gpu: &Gpu, store: WeightStore) -> Self {
        Self { gpu: gpu.clone(), store }
    }

    /// Ends loading: an error naming the file and the keys no layer asked for (a config that
    /// describes a smaller model than the checkpoint).
    pub fn finish(self) -> crate::diffusion::Result<()> {
        self.store.finish()
    }
}

impl GpuWeights {
    /// The host tensor `name` of `shape`, taken from the store, or an error naming the file and
    /// the nearest keys.
    fn take(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let source = self.store.source().display().to_string();
        match self.store.shape(name) {
            None => {
                let keys: Vec<String> = self.store.keys().map(str::to_string).collect();
                Err(Error::MissingWeight {
                    name: name.to_string(),
                    hint: format!("in {source}; {}", nearest_keys(keys.iter(), name)),
                })
            }
            Some(found) if found != shape => Err(Error::WeightShape {
                name: format!("{name} in {source}"),
                expected: Shape::new(shape),
                found: Shape::new(found),
            }),
            Some(_) => Ok(self
                .store
                .take(name, shape)
                .map_err(|e| Error::InvalidArgument { op: "weight upload", why: e.to_string() })?
                .data),
        }
    }
}

impl WeightSource for GpuWeights {
    fn tensor(&mut self, name: &str, shape: &[usize]) -> Result<Tensor> {
        let data = self.take(name, shape)?;
        Tensor::from_f32(&self.gpu, &data, shape)
    }

    /// Blocks of as many rows as one buffer binding holds.
    fn table(&mut self, name: &str, shape: [usize; 2]) -> Result<Vec<Tensor>> {
        let data = self.take(name, &shape)?;
        let [rows, columns] = shape;
        let row_bytes = (columns * std::mem::size_of::<f32>()).max(1) as u64;
        let per_block = (self.gpu.limits().max_storage_buffer_binding_size / row_bytes).max(1) as usize;
        (0..rows.max(1))
            .step_by(per_block)
            .map(|start| {
                let count = per_block.min(rows - start);
                Tensor::from_f32(&self.gpu, &data[start * columns..(start + count) * columns], [count, columns])
            })
            .collect()
    }
}
