//! A multi-layer perceptron laid out as torch.nn.Sequential(Linear, act, Linear, act, ..., Linear),
//! so its keys are "0.weight", "2.weight", ... as in DrQ-v2's `utils.mlp` checkpoints.

use super::layers::Linear;
use super::weights::Weights;
use crate::ops::Activation;
use crate::{Error, Result, Tensor};

/// Linear layers with an activation between each pair (none after the last).
#[derive(Debug, Clone)]
pub struct Mlp {
    /// The layers, first to last.
    pub layers: Vec<Linear>,
    /// Applied after every layer but the last.
    pub activation: Activation,
}

impl Mlp {
    /// Reads layers of widths `widths[0] -> widths[1] -> ...` under keys 0, 2, 4, ... (the
    /// Sequential's indices, activations taking the odd ones).
    pub fn load(w: &mut Weights<'_>, widths: &[usize], activation: Activation) -> Result<Self> {
        if widths.len() < 2 {
            return Err(Error::InvalidArgument {
                op: "Mlp::load",
                why: format!("needs at least an input and an output width, got {widths:?}"),
            });
        }
        let layers = widths
            .windows(2)
            .enumerate()
            .map(|(i, pair)| Linear::load(&mut w.at(2 * i), pair[0], pair[1], true))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { layers, activation })
    }

    /// x [..., in] -> [..., out].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().try_fold(x.clone(), |h, (i, layer)| {
            layer.forward_with(&h, if i < last { self.activation } else { Activation::Identity })
        })
    }
}
