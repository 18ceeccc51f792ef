//! The gradient store a backward pass returns: one gradient per leaf, keyed by tensor identity.

use std::collections::HashMap;

use crate::tensor::TensorId;
use crate::Tensor;

/// Gradients of a loss with respect to the leaves (tensors marked with `requires_grad`) it
/// depends on. A leaf the loss does not depend on has no entry.
#[derive(Default)]
pub struct Gradients {
    map: HashMap<TensorId, Tensor>,
}

impl Gradients {
    /// The gradient of `tensor`, if the loss depends on it.
    pub fn get(&self, tensor: &Tensor) -> Option<&Tensor> {
        self.map.get(&tensor.id()?)
    }

    /// Takes the gradient of `tensor` out of the store.
    pub fn remove(&mut self, tensor: &Tensor) -> Option<Tensor> {
        self.map.remove(&tensor.id()?)
    }

    /// Sets the gradient of a tracked `tensor` (e.g. a clipped copy); untracked tensors are ignored.
    pub fn insert(&mut self, tensor: &Tensor, grad: Tensor) {
        if let Some(id) = tensor.id() {
            self.map.insert(id, grad);
        }
    }

    /// How many gradients the store holds.
    pub fn len(&self) -> usize {
        self.map.len()
    }

    /// Whether the store is empty.
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    /// Every (tensor identity, gradient) pair, consuming the store.
    pub(crate) fn into_entries(self) -> impl Iterator<Item = (TensorId, Tensor)> {
        self.map.into_iter()
    }

    pub(crate) fn by_id(&mut self) -> &mut HashMap<TensorId, Tensor> {
        &mut self.map
    }
}
