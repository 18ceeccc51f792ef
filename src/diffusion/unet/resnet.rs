//! diffusers `ResnetBlock2D`, shared by the U-Net (with a time embedding) and the VAE (without).

use crate::nn::{Conv2d, Conv2dShape, GroupNorm, Linear, Weights};
use crate::ops::conv::{Conv2dOptions, Epilogue};
use crate::ops::Activation;
use crate::{Result, Tensor};

/// Widths and normalisation of one [`ResnetBlock2D`].
#[derive(Debug, Clone, Copy)]
pub struct ResnetShape {
    /// Input channels.
    pub in_channels: usize,
    /// Output channels; a 1×1 `conv_shortcut` maps the input when they differ.
    pub out_channels: usize,
    /// Width of the time embedding, None in the VAE (no `time_emb_proj`).
    pub temb_channels: Option<usize>,
    /// GroupNorm groups.
    pub groups: usize,
    /// GroupNorm epsilon.
    pub eps: f32,
    /// The output is (shortcut + h) / this factor.
    pub output_scale_factor: f32,
}

/// diffusers `ResnetBlock2D` with the default time-embedding mode (an added per-channel bias):
/// norm1, SiLU, conv1, + time_emb_proj(SiLU(temb)), norm2, SiLU, conv2, plus the shortcut.
pub struct ResnetBlock2D {
    norm1: GroupNorm,
    conv1: Conv2d,
    time_emb_proj: Option<Linear>,
    norm2: GroupNorm,
    conv2: Conv2d,
    conv_shortcut: Option<Conv2d>,
    output_scale_factor: f32,
}

/// A 3×3, stride-1, padding-1 convolution with bias (the U-Net's and VAE's usual conv).
pub fn conv3x3(w: &mut Weights<'_>, in_channels: usize, out_channels: usize) -> Result<Conv2d> {
    Conv2d::load(w, Conv2dShape { in_channels, out_channels, kernel: (3, 3) }, Conv2dOptions::same(1), true)
}

/// A 1×1 convolution with bias.
pub fn conv1x1(w: &mut Weights<'_>, in_channels: usize, out_channels: usize) -> Result<Conv2d> {
    Conv2d::load(w, Conv2dShape { in_channels, out_channels, kernel: (1, 1) }, Conv2dOptions::default(), true)
}

impl ResnetBlock2D {
    /// Loads `norm1`, `conv1`, `time_emb_proj`, `norm2`, `conv2` and `conv_shortcut` as `shape` needs.
    pub fn new(w: &mut Weights<'_>, shape: ResnetShape) -> Result<Self> {
        let ResnetShape { in_channels, out_channels, groups, eps, .. } = shape;
        Ok(Self {
            norm1: GroupNorm::load(&mut w.at("norm1"), groups, in_channels, eps)?,
            conv1: conv3x3(&mut w.at("conv1"), in_channels, out_channels)?,
            time_emb_proj: match shape.temb_channels {
                Some(t) => Some(Linear::load(&mut w.at("time_emb_proj"), t, out_channels, true)?),
                None => None,
            },
            norm2: GroupNorm::load(&mut w.at("norm2"), groups, out_channels, eps)?,
            conv2: conv3x3(&mut w.at("conv2"), out_channels, out_channels)?,
            conv_shortcut: if in_channels != out_channels {
                Some(conv1x1(&mut w.at("conv_shortcut"), in_channels, out_channels)?)
            } else {
                None
            },
            output_scale_factor: shape.output_scale_factor,
        })
    }

    /// x [B, in, H, W] (and SiLU of the time embedding, [B, T], where the block has a
    /// projection: every ResNet of a U-Net call projects the same activated embedding, so the
    /// U-Net activates it once) -> [B, out, H, W]. The time embedding's add and the shortcut's
    /// add run inside the convolutions' kernels.
    pub fn forward(&self, x: &Tensor, activated_temb: Option<&Tensor>) -> Result<Tensor> {
        let projected = match (&self.time_emb_proj, activated_temb) {
            (Some(proj), Some(temb)) => Some(proj.forward(temb)?),
            _ => None,
        };
        let normed = self.norm1.forward_with(x, Activation::Silu)?;
        let h =
            self.conv1.forward_fused(&normed, Epilogue { sample_bias: projected.as_ref(), ..Epilogue::default() })?;
        let shortcut = match &self.conv_shortcut {
            Some(conv) => conv.forward(x)?,
            None => x.clone(),
        };
        let normed = self.norm2.forward_with(&h, Activation::Silu)?;
        if self.output_scale_factor == 1.0 {
            self.conv2.forward_fused(&normed, Epilogue { residual: Some(&shortcut), ..Epilogue::default() })
        } else {
            shortcut.add(&self.conv2.forward(&normed)?)?.scale(1.0 / self.output_scale_factor)
        }
    }
}
