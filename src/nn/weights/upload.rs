//! The bridge from a host [`WeightStore`] to the GPU layers: model parts load through
//! [`super::Weights`] over a [`GpuWeights`], which uploads each tensor as it is asked for.

use super::store::WeightStore;
use super::WeightSource;
use crate::{DType, Gpu, Result, Tensor};

/// A model's weights handed to the GPU one tensor at a time; each key can be taken once, so
/// [`GpuWeights::finish`] can report what the model never used.
pub struct GpuWeights {
    gpu: Gpu,
    store: WeightStore,
    dtype: DType,
}

impl GpuWeights {
    /// Weights from `store`, uploaded to `gpu` on demand as f32.
    pub fn new(gpu: &Gpu, store: WeightStore) -> Self {
        Self { gpu: gpu.clone(), store, dtype: DType::F32 }
    }

    /// The same weights uploaded as the float type `dtype` (a half-precision model stores f16).
    pub fn with_dtype(self, dtype: DType) -> Self {
        Self { dtype, ..self }
    }

    /// The tensors not asked for yet.
    pub fn store(&self) -> &WeightStore {
        &self.store
    }

    /// Ends loading: an error naming the file and the keys no layer asked for (a config that
    /// describes a smaller model than the checkpoint).
    pub fn finish(self) -> Result<()> {
        self.store.finish()
    }
}

impl WeightSource for GpuWeights {
    fn tensor(&mut self, name: &str, shape: &[usize]) -> Result<Tensor> {
        let host = self.store.take(name, shape)?;
        Tensor::from_f32_as(&self.gpu, &host.data, shape, self.dtype)
    }

    /// Blocks of as many rows as one buffer binding holds.
    fn table(&mut self, name: &str, shape: [usize; 2]) -> Result<Vec<Tensor>> {
        let data = self.store.take(name, &shape)?.data;
        let [rows, columns] = shape;
        let row_bytes = (columns * self.dtype.size()).max(1) as u64;
        let per_block = (self.gpu.limits().max_storage_buffer_binding_size / row_bytes).max(1) as usize;
        (0..rows.max(1))
            .step_by(per_block)
            .map(|start| {
                let count = per_block.min(rows - start);
                let rows = &data[start * columns..(start + count) * columns];
                Tensor::from_f32_as(&self.gpu, rows, [count, columns], self.dtype)
            })
            .collect()
    }
}
