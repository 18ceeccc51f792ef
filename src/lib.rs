//! lfvoid: visual goals for robots from a pre-trained text-to-image model, and visual RL from
//! those goals alone, on a wgpu compute engine that runs on any adapter, the CPU's included.
//!
//! Layers, bottom up:
//! - the engine: [`gpu`] (device, pipelines, buffers, command recording, dispatch counts),
//!   [`tensor`] (shaped GPU buffers; their [`tensor_meta`], shape and element type, below the
//!   error), [`ops`] (WGSL kernels with typed fronts), [`autograd`] (reverse-mode
//!   differentiation, gradient checkpointing), [`philox`] (host random numbers bit-equal to the
//!   kernels'), [`reference`](mod@reference) (plain-Rust implementations of every kernel, the
//!   ground truth the kernels are tested against), [`diagnostics`] (`lfvoid info`'s self-check)
//!   and [`error`];
//! - [`nn`]: layers named like checkpoint keys, weight sources, optimisers;
//! - [`diffusion`]: Stable Diffusion 1.x, CLIP and InstructPix2Pix models and their sampling loops;
//! - [`jobs`]: the commands on files (generate, invert, edit, attention maps, InstructPix2Pix,
//!   DreamBooth, and a task's resumable goal set);
//! - [`rl`]: DrQ-v2 from goal images, the CLIP reward and the reward-curve check;
//! - [`report`]: figures; [`demo`]: the method end to end on one task.

pub mod autograd;
pub mod demo;
pub mod diagnostics;
pub mod diffusion;
pub mod error;
pub mod gpu;
pub mod jobs;
pub mod nn;
pub mod ops;
pub mod philox;
pub mod reference;
pub mod report;
pub mod rl;
pub mod tensor;
pub mod tensor_meta;

pub use error::{Error, Result};
pub use gpu::Gpu;
pub use tensor::{DType, Shape, Tensor};
