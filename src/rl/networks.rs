//! DrQ-v2's networks (drqv2.py's Encoder, Actor and Critic), with parameter keys spelled like its
//! checkpoints ("encoder.convnet.0.weight", "critic.Q1.2.bias", ...).

use serde::{Deserialize, Serialize};

use crate::nn::{Conv2d, Conv2dShape, LayerNorm, Linear, Mlp, Weights};
use crate::ops::conv::Conv2dOptions;
use crate::ops::layout::concat;
use crate::ops::Activation;
use crate::{Error, Result, Tensor};

/// Network sizes (DrQ-v2's defaults in brackets).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NetworkConfig {
    /// A stacked observation: [frames * channels, height, width] ([9, 84, 84]).
    pub obs: [usize; 3],
    /// Action components.
    pub action_dim: usize,
    /// Channels of every encoder convolution ([`Self::DRQ_V2_CONV_CHANNELS`]).
    pub conv_channels: usize,
    /// Width of the actor's and critic's trunk output ([`Self::DRQ_V2_FEATURE_DIM`]).
    pub feature_dim: usize,
    /// Width of the hidden layers of the policy and Q MLPs ([`Self::DRQ_V2_HIDDEN_DIM`]).
    pub hidden_dim: usize,
}

impl NetworkConfig {
    /// DrQ-v2's channels of every encoder convolution.
    pub const DRQ_V2_CONV_CHANNELS: usize = 32;

    /// DrQ-v2's width of the trunk output that actor and critic read.
    pub const DRQ_V2_FEATURE_DIM: usize = 50;

    /// DrQ-v2's width of the policy's and Q functions' hidden layers.
    pub const DRQ_V2_HIDDEN_DIM: usize = 1024;

    /// The side of the encoder's output: one stride-2 and three stride-1 valid 3x3 convolutions.
    fn conv_side(side: usize) -> Option<usize> {
        side.checked_sub(3).map(|s| s / 2 + 1).and_then(|s| s.checked_sub(6)).filter(|&s| s > 0)
    }

    /// Width of the flattened encoder output (32 * 35 * 35 at 84x84).
    pub fn repr_dim(&self) -> Result<usize> {
        let [_, h, w] = self.obs;
        match (Self::conv_side(h), Self::conv_side(w)) {
            (Some(ho), Some(wo)) => Ok(self.conv_channels * ho * wo),
            _ => Err(Error::InvalidArgument {
                op: "NetworkConfig",
                why: format!("observations of {h}x{w} are too small for the encoder; they need at least 17x17 pixels"),
            }),
        }
    }
}

/// The convolutional encoder shared by actor, critic and the discriminators: obs / 255 - 0.5,
/// a 3x3 stride-2 convolution and three 3x3 stride-1 ones, each followed by ReLU, flattened.
#[derive(Debug, Clone)]
pub struct Encoder {
    /// The four convolutions.
    pub convs: Vec<Conv2d>,
    /// Width of the output.
    pub repr_dim: usize,
}

impl Encoder {
    /// Reads `convnet.{0,2,4,6}` from `w`.
    pub fn load(w: &mut Weights<'_>, config: &NetworkConfig) -> Result<Self> {
        let mut convs = Vec::new();
        for i in 0..4 {
            let (in_channels, stride) = if i == 0 { (config.obs[0], 2) } else { (config.conv_channels, 1) };
            let options = Conv2dOptions { stride: (stride, stride), ..Default::default() };
            let shape = Conv2dShape { in_channels, out_channels: config.conv_channels, kernel: (3, 3) };
            convs.push(Conv2d::load(&mut w.at(format!("convnet.{}", 2 * i)), shape, options, true)?);
        }
        Ok(Self { convs, repr_dim: config.repr_dim()? })
    }

    /// Pixels [B, C, H, W] in 0..=255 to features [B, repr_dim].
    pub fn forward(&self, obs: &Tensor) -> Result<Tensor> {
        let mut h = obs.affine(1.0 / 255.0, -0.5)?;
        for conv in &self.convs {
            h = conv.forward_with(&h, Activation::Relu)?;
        }
        h.reshape([obs.dims()[0], self.repr_dim])
    }
}

/// Linear -> LayerNorm -> tanh: the trunk that narrows encoder features for actor and critic.
#[derive(Debug, Clone)]
pub struct Trunk {
    /// repr_dim -> feature_dim.
    pub linear: Linear,
    /// Over the feature_dim outputs.
    pub norm: LayerNorm,
}

impl Trunk {
    fn load(w: &mut Weights<'_>, config: &NetworkConfig) -> Result<Self> {
        Ok(Self {
            linear: Linear::load(&mut w.at("trunk.0"), config.repr_dim()?, config.feature_dim, true)?,
            norm: LayerNorm::load(&mut w.at("trunk.1"), config.feature_dim, 1e-5)?,
        })
    }

    fn forward(&self, features: &Tensor) -> Result<Tensor> {
        self.norm.forward(&self.linear.forward(features)?)?.activate(Activation::Tanh)
    }

    fn detached(&self) -> Self {
        Self { linear: detach_linear(&self.linear), norm: detach_norm(&self.norm) }
    }
}

fn detach_linear(l: &Linear) -> Linear {
    Linear { weight: l.weight.detach(), bias: l.bias.as_ref().map(Tensor::detach) }
}

fn detach_norm(n: &LayerNorm) -> LayerNorm {
    LayerNorm { eps: n.eps, weight: n.weight.detach(), bias: n.bias.detach() }
}

fn detach_mlp(m: &Mlp) -> Mlp {
    Mlp { layers: m.layers.iter().map(detach_linear).collect(), activation: m.activation }
}

/// The deterministic policy: trunk, then an MLP feature -> hidden -> hidden -> action, tanh.
#[derive(Debug, Clone)]
pub struct Actor {
    /// Narrows the features.
    pub trunk: Trunk,
    /// The policy head.
    pub policy: Mlp,
}

impl Actor {
    /// Reads `trunk.*` and `policy.*` from `w`.
    pub fn load(w: &mut Weights<'_>, config: &NetworkConfig) -> Result<Self> {
        let widths = [config.feature_dim, config.hidden_dim, config.hidden_dim, config.action_dim];
        Ok(Self { trunk: Trunk::load(w, config)?, policy: Mlp::load(&mut w.at("policy"), &widths, Activation::Relu)? })
    }

    /// The mean action in (-1, 1) for features [B, repr_dim].
    pub fn forward(&self, features: &Tensor) -> Result<Tensor> {
        self.policy.forward(&self.trunk.forward(features)?)?.activate(Activation::Tanh)
    }
}

/// Twin Q functions on a shared trunk: Q1, Q2 = MLP([trunk(features), action]).
#[derive(Debug, Clone)]
pub struct Critic {
    /// Narrows the features.
    pub trunk: Trunk,
    /// The first Q head.
    pub q1: Mlp,
    /// The second Q head.
    pub q2: Mlp,
}

impl Critic {
    /// Reads `trunk.*`, `Q1.*` and `Q2.*` from `w`.
    pub fn load(w: &mut Weights<'_>, config: &NetworkConfig) -> Result<Self> {
        let widths = [config.feature_dim + config.action_dim, config.hidden_dim, config.hidden_dim, 1];
        Ok(Self {
            trunk: Trunk::load(w, config)?,
            q1: Mlp::load(&mut w.at("Q1"), &widths, Activation::Relu)?,
            q2: Mlp::load(&mut w.at("Q2"), &widths, Activation::Relu)?,
        })
    }

    /// (Q1, Q2), each [B, 1], for features [B, repr_dim] and actions [B, A].
    pub fn forward(&self, features: &Tensor, action: &Tensor) -> Result<(Tensor, Tensor)> {
        let joined = concat(&[&self.trunk.forward(features)?, action], -1)?;
        Ok((self.q1.forward(&joined)?, self.q2.forward(&joined)?))
    }

    /// The same critic on detached parameters: gradients flow to its inputs only (the actor's
    /// update needs dQ/da, not the critic's own gradients).
    pub fn detached(&self) -> Self {
        Self { trunk: self.trunk.detached(), q1: detach_mlp(&self.q1), q2: detach_mlp(&self.q2) }
    }
}
