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

impl WeightSource for GpuWeights {
    fn tensor(&mut self, name: &str, shape: &[usize]) -> Result<Tensor> {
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
            Some(_) => {
                let host = self
                    .store
                    .take(name, shape)
                    .map_err(|e| Error::InvalidArgument { op: "weight upload", why: e.to_string() })?;
                Tensor::from_f32(&self.gpu, &host.data, shape)
            }
        }
    }
}
