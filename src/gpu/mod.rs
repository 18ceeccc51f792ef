//! The wgpu runtime: adapter choice, the shared context, pipelines, buffers and dispatch.

mod adapter;
mod context;
mod form;
mod grid;
mod info;
mod kernel;
mod pipeline;
mod pool;

pub use adapter::{AdapterChoice, ADAPTER_ENV};
pub use context::{Gpu, GpuOptions, WANTED_FEATURES};
pub use form::{CoopmatSupport, KernelForm, KERNELS_ENV};
pub use grid::{Grid, MAX_WORKGROUPS_PER_DIMENSION};
pub use info::GpuReport;
pub use kernel::{Kernel, Precision, Reductions, Shader};
pub use pipeline::{Constants, PipelineCache};
pub use pool::{size_class, BufferPool, PoolStats};
