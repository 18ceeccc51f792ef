//! lfvoid: visual goals for robots from a pre-trained text-to-image model, and visual RL from
//! those goals alone, on a wgpu compute engine that runs on any adapter, the CPU's included.
//!
//! Layers, bottom up: [`gpu`] (device, pipelines, buffers, command recording), [`tensor`]
//! (shaped GPU buffers), [`ops`] (WGSL kernels with typed fronts), and [`reference`] (plain-Rust
//! implementations of every kernel, the ground truth the kernels are tested against).

pub mod autograd;
pub mod demo;
pub mod diagnostics;
pub mod diffusion;
pub mod error;
pub mod goals;
pub mod gpu;
pub mod nn;
pub mod ops;
pub mod philox;
pub mod reference;
pub mod report;
pub mod rl;
pub mod tensor;

pub use error::{Error, Result};
pub use gpu::Gpu;
pub use tensor::{DType, Shape, Tensor};
