//! A pooled GPU buffer that goes back to its pool when the last tensor using it is dropped.

use crate::{Error, Gpu, Result};

pub(super) struct Storage {
    buffer: Option<wgpu::Buffer>,
    gpu: Gpu,
}

impl Storage {
    /// A buffer of at least `bytes` for a kernel to write.
    pub(super) fn new(gpu: &Gpu, bytes: u64) -> Self {
        let buffer = gpu.pool().acquire(gpu.device(), bytes, false, "tensor");
        Self { buffer: Some(buffer), gpu: gpu.clone() }
    }

    /// A fresh buffer holding `data`, written through a mapping at creation so the upload is
    /// ordered before every later use without a queue write.
    pub(super) fn with_data(gpu: &Gpu, data: &[u8]) -> Result<Self> {
        let buffer = gpu.pool().acquire(gpu.device(), data.len() as u64, true, "upload");
        let storage = Self { buffer: Some(buffer), gpu: gpu.clone() };
        {
            let mut view = storage
                .buffer()
                .slice(..)
                .get_mapped_range_mut()
                .map_err(|e| Error::Gpu { during: "upload", source: e.into() })?;
            view.slice(..data.len()).copy_from_slice(data);
        }
        storage.buffer().unmap();
        Ok(storage)
    }

    pub(super) fn buffer(&self) -> &wgpu::Buffer {
        self.buffer.as_ref().expect("storage buffer is present until drop")
    }

    pub(super) fn gpu(&self) -> &Gpu {
        &self.gpu
    }
}

impl Drop for Storage {
    fn drop(&mut self) {
        if let Some(buffer) = self.buffer.take() {
            self.gpu.pool().release(buffer);
        }
    }
}
