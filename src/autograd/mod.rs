//! Reverse-mode automatic differentiation on engine tensors.
//!
//! A tensor made by an op whose inputs track gradients (while grad mode is on) records the op and
//! its inputs; [`Tensor::requires_grad`] marks the leaves. [`Tensor::backward`] walks the recorded
//! graph from a loss in reverse topological order, computing every gradient with ordinary tensor
//! ops (so on the GPU), and returns a [`Gradients`] store keyed by tensor identity. Each op's rule
//! lives beside its forward in `crate::ops`; [`no_grad`] turns recording off for a scope;
//! [`checkpoint`] recomputes a segment in the backward instead of keeping its activations.

mod backward;
mod checkpoint;
mod gradients;
mod mode;
mod node;

pub(crate) use crate::tensor::Saved;
pub use crate::tensor::TensorId;
pub use checkpoint::checkpoint;
pub use gradients::Gradients;
pub use mode::{is_grad_enabled, no_grad};
pub(crate) use node::{is_tracking, no_backward, record};
