//! The backward pass: a reverse topological walk from the loss that applies each op's rule and
//! accumulates the gradients of tensors used more than once.

use std::collections::{HashMap, HashSet};
use std::sync::Arc;

use super::gradients::Gradients;
use super::mode::no_grad;
use crate::ops::layout::full;
use crate::ops::reduce::sum_to_shape;
use crate::tensor::{Node, Saved, State, TensorId};
use crate::{Error, Result, Tensor};

/// Backward passes.
impl Tensor {
    /// Gradients of this tensor's sum with respect to every leaf it depends on (for a scalar
    /// loss, d loss / d leaf). The graph is consumed: a second call on it is an error.
    pub fn backward(&self) -> Result<Gradients> {
        let seed = full(self.gpu(), self.shape().clone(), 1.0, self.dtype())?;
        self.backward_with(&seed)
    }

    /// Backward from an explicit output gradient `grad` of this tensor's shape (a vector-Jacobian
    /// product).
    pub fn backward_with(&self, grad: &Tensor) -> Result<Gradients> {
        let root = self.node().ok_or_else(|| Error::Autograd {
            why: "backward on a tensor that does not track gradients; mark its inputs with requires_grad".into(),
        })?;
        if grad.shape() != self.shape() {
            return Err(Error::ShapeMismatch {
                op: "backward",
                lhs: self.shape().clone(),
                rhs: grad.shape().clone(),
                why: "the output gradient needs the output's shape".into(),
            });
        }
        no_grad(|| run(root, grad.detach()))
    }
}

/// Nodes reachable from `root`, every node after all the nodes that use it.
fn topological_order(root: &Arc<Node>) -> Vec<Arc<Node>> {
    let mut order = Vec::new();
    let mut seen: HashSet<TensorId> = HashSet::new();
    let mut stack: Vec<(Arc<Node>, bool)> = vec![(root.clone(), false)];
    while let Some((node, expanded)) = stack.pop() {
        if expanded {
            order.push(node);
            continue;
        }
        if !seen.insert(node.id) {
            continue;
        }
        let inputs: Vec<Arc<Node>> = match &*node.lock() {
            State::Op(recorded) => recorded.inputs.iter().filter_map(|t| t.node().cloned()).collect(),
            _ => Vec::new(),
        };
        stack.push((node, true));
        stack.extend(inputs.into_iter().filter(|n| !seen.contains(&n.id)).map(|n| (n, false)));
    }
    order.reverse();
    order
}

fn run(root: &Arc<Node>, seed: Tensor) -> Result<Gradients> {
    let order = topological_order(root);
    let mut store = Gradients::default();
    let grads: &mut HashMap<TensorId, Tensor> = store.by_id();
    grads.insert(root.id, seed);
    for node in order {
        let state = std::mem::replace(&mut *node.lock(), State::Leaf);
        let recorded = match state {
            State::Leaf => continue,
            State::Freed(op) => {
                *node.lock() = State::Freed(op);
                return Err(Error::Autograd {
                    why: format!(
                        "the graph through `{op}` was already consumed by a backward pass; run the forward again"
                    ),
                });
            }
            State::Op(recorded) => recorded,
        };
        *node.lock() = State::Freed(recorded.op);
        let Some(grad) = grads.remove(&node.id) else { continue };
        let inputs: Vec<Tensor> = recorded.inputs.iter().map(Tensor::detach).collect();
        let needs: Vec<bool> = recorded.inputs.iter().map(Tensor::tracks_grad).collect();
        let mut leaf_grads = Vec::new();
        let saved = Saved {
            grad: &grad,
            inputs: &inputs,
            output: &recorded.output,
            needs: &needs,
            leaf_grads: &mut leaf_grads,
        };
        let input_grads = (recorded.rule)(saved)?;
        for ((input, needed), input_grad) in recorded.inputs.iter().zip(needs).zip(input_grads) {
            let (Some(id), true, Some(input_grad)) = (input.id(), needed, input_grad) else { continue };
            accumulate(grads, id, sum_to_shape(&input_grad, input.shape())?)?;
        }
        for (id, leaf_grad) in leaf_grads {
            accumulate(grads, id, leaf_grad)?;
        }
    }
    Ok(store)
}

/// Adds `grad` to what `grads` holds for `id` (a tensor used more than once sums its gradients).
fn accumulate(grads: &mut HashMap<TensorId, Tensor>, id: TensorId, grad: Tensor) -> Result<()> {
    let total = match grads.remove(&id) {
        Some(previous) => previous.add(&grad)?,
        None => grad,
    };
    grads.insert(id, total);
    Ok(())
}
