//! Reuse of freed GPU buffers by size class, so that a diffusion loop allocates nothing after its
//! first step.

use std::collections::HashMap;
use std::sync::Mutex;

/// Usage every tensor buffer gets: bound as storage, copied in and out.
pub const TENSOR_USAGE: wgpu::BufferUsages =
    wgpu::BufferUsages::STORAGE.union(wgpu::BufferUsages::COPY_SRC).union(wgpu::BufferUsages::COPY_DST);

/// Rounds a request up to its size class: multiples of 256 bytes, then eight classes per doubling,
/// so a reused buffer wastes at most 12.5%.
pub fn size_class(bytes: u64) -> u64 {
    let bytes = bytes.max(4).div_ceil(256) * 256;
    if bytes <= 2048 {
        return bytes;
    }
    let step = 1u64 << (63 - bytes.leading_zeros() - 3);
    bytes.div_ceil(step) * step
}

/// How much memory the pool holds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PoolStats {
    /// Bytes in buffers that tensors hold now.
    pub live_bytes: u64,
    /// Bytes in freed buffers kept for reuse.
    pub idle_bytes: u64,
    /// The largest `live_bytes + idle_bytes` seen: the device memory the engine has asked for.
    pub peak_bytes: u64,
    /// Bytes of every buffer created (reuses not counted): how much allocation a job costs.
    pub allocated_bytes: u64,
}

/// Freed buffers by size class.
#[derive(Default)]
pub struct BufferPool {
    state: Mutex<PoolState>,
}

#[derive(Default)]
struct PoolState {
    idle: HashMap<u64, Vec<wgpu::Buffer>>,
    stats: PoolStats,
}

impl BufferPool {
    /// A buffer of at least `bytes` (its size class), reused when one is free; `mapped` asks for
    /// a fresh buffer mapped for writing, so an upload never touches a buffer the queue may still
    /// be reading.
    pub fn acquire(&self, device: &wgpu::Device, bytes: u64, mapped: bool, label: &str) -> wgpu::Buffer {
        let class = size_class(bytes);
        let mut state = self.state.lock().expect("buffer pool poisoned");
        let reused = if mapped { None } else { state.idle.get_mut(&class).and_then(Vec::pop) };
        let buffer = match reused {
            Some(buffer) => {
                state.stats.idle_bytes -= class;
                buffer
            }
            None => {
                state.stats.allocated_bytes += class;
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size: class,
                    usage: TENSOR_USAGE,
                    mapped_at_creation: mapped,
                })
            }
        };
        state.stats.live_bytes += class;
        let total = state.stats.live_bytes + state.stats.idle_bytes;
        state.stats.peak_bytes = state.stats.peak_bytes.max(total);
        buffer
    }

    /// Takes a buffer back for reuse.
    pub fn release(&self, buffer: wgpu::Buffer) {
        let class = buffer.size();
        let mut state = self.state.lock().expect("buffer pool poisoned");
        state.stats.live_bytes -= class;
        state.stats.idle_bytes += class;
        state.idle.entry(class).or_default().push(buffer);
    }

    /// Frees every idle buffer (e.g. between jobs of very different sizes).
    pub fn trim(&self) {
        let mut state = self.state.lock().expect("buffer pool poisoned");
        state.idle.clear();
        state.stats.idle_bytes = 0;
    }

    /// Starts the peak afresh from what the pool holds now, so the next peak is one phase's.
    pub fn reset_peak(&self) {
        let mut state = self.state.lock().expect("buffer pool poisoned");
        state.stats.peak_bytes = state.stats.live_bytes + state.stats.idle_bytes;
    }

    /// Current and peak memory.
    pub fn stats(&self) -> PoolStats {
        self.state.lock().expect("buffer pool poisoned").stats
    }
}

#[cfg(test)]
mod tests {
    use super::size_class;

    #[test]
    fn size_classes_round_up_within_an_eighth() {
        assert_eq!(size_class(1), 256);
        assert_eq!(size_class(256), 256);
        assert_eq!(size_class(257), 512);
        assert_eq!(size_class(2048), 2048);
        assert_eq!(size_class(2049), 2304);
        for bytes in [3000u64, 65_537, 1 << 20, (1 << 20) + 1, 123_456_789] {
            let class = size_class(bytes);
            assert!(class >= bytes, "{bytes} -> {class}");
            assert!((class - bytes) as f64 <= bytes as f64 / 8.0 + 256.0, "{bytes} -> {class}");
            assert_eq!(size_class(class), class, "classes are fixed points");
        }
    }
}
