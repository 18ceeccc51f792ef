//! The U-Net's resolution levels: diffusers `CrossAttnDownBlock2D`, `DownBlock2D`,
//! `UNetMidBlock2DCrossAttn`, `CrossAttnUpBlock2D`, `UpBlock2D` (one type here: a block with or
//! without transformers), and the resamplers `Downsample2D`, `Upsample2D`.

use std::sync::Arc;

use crate::autograd::checkpoint;
use crate::diffusion::control::{AttentionHook, Location, Place};
use crate::nn::{Conv2d, Conv2dShape, Weights};
use crate::ops::conv::Conv2dOptions;
use crate::ops::layout::concat;
use crate::ops::resample::upsample_nearest;
use crate::{Result, Tensor};

use super::attention::{Transformer2DModel, TransformerShape};
use super::resnet::{conv3x3, ResnetBlock2D, ResnetShape};

/// diffusers `Downsample2D` with a convolution: 3×3, stride 2, symmetric `padding`.
pub struct Downsample2D {
    conv: Conv2d,
}

impl Downsample2D {
    /// Loads `conv` (`channels` → `channels`).
    pub fn new(w: &mut Weights<'_>, channels: usize, padding: usize) -> Result<Self> {
        let options = Conv2dOptions { stride: (2, 2), padding: (padding, padding), ..Default::default() };
        Ok(Self {
            conv: Conv2d::load(
                &mut w.at("conv"),
                Conv2dShape { in_channels: channels, out_channels: channels, kernel: (3, 3) },
                options,
                true,
            )?,
        })
    }

    /// [B, C, H, W] -> [B, C, H/2, W/2].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.conv.forward(x)
    }
}

/// diffusers `Upsample2D` with a convolution: nearest ×2, then a 3×3 convolution.
pub struct Upsample2D {
    conv: Conv2d,
}

impl Upsample2D {
    /// Loads `conv` (`channels` → `channels`).
    pub fn new(w: &mut Weights<'_>, channels: usize) -> Result<Self> {
        Ok(Self { conv: conv3x3(&mut w.at("conv"), channels, channels)? })
    }

    /// [B, C, H, W] -> [B, C, 2H, 2W].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.conv.forward(&upsample_nearest(x, 2)?)
    }
}

/// What the blocks of one U-Net share: normalisation, time width, text width, projection kind.
#[derive(Debug, Clone, Copy)]
pub struct BlockContext {
    /// Width of the time embedding.
    pub temb_channels: usize,
    /// GroupNorm groups.
    pub groups: usize,
    /// GroupNorm epsilon of the ResNets.
    pub eps: f32,
    /// Width of the text embeddings.
    pub context_dim: usize,
    /// Linear proj_in/proj_out in the transformers.
    pub linear_projection: bool,
}

impl BlockContext {
    fn resnet(&self, in_channels: usize, out_channels: usize, output_scale_factor: f32) -> ResnetShape {
        ResnetShape {
            in_channels,
            out_channels,
            temb_channels: Some(self.temb_channels),
            groups: self.groups,
            eps: self.eps,
            output_scale_factor,
        }
    }

    fn transformer(&self, channels: usize, heads: usize) -> TransformerShape {
        TransformerShape {
            channels,
            heads,
            context_dim: self.context_dim,
            groups: self.groups,
            linear_projection: self.linear_projection,
        }
    }
}

/// Layers of one down or up block: `resnets.{j}`, each followed by `attentions.{j}` when the block
/// has attention. Shared, so that a checkpointed layer's recomputation can hold them.
struct Layers {
    resnets: Vec<Arc<ResnetBlock2D>>,
    attentions: Vec<Arc<Transformer2DModel>>,
}

impl Layers {
    /// `in_channels(j)` gives resnet j's input width.
    fn new(
        w: &mut Weights<'_>,
        ctx: &BlockContext,
        count: usize,
        out: usize,
        heads: Option<usize>,
        in_channels: impl Fn(usize) -> usize,
    ) -> Result<Self> {
        let resnets = (0..count)
            .map(|j| {
                ResnetBlock2D::new(&mut w.at(format!("resnets.{j}")), ctx.resnet(in_channels(j), out, 1.0))
                    .map(Arc::new)
            })
            .collect::<Result<Vec<_>>>()?;
        let attentions = match heads {
            Some(heads) => (0..count)
                .map(|j| {
                    Transformer2DModel::new(&mut w.at(format!("attentions.{j}")), ctx.transformer(out, heads))
                        .map(Arc::new)
                })
                .collect::<Result<Vec<_>>>()?,
            None => Vec::new(),
        };
        Ok(Self { resnets, attentions })
    }

    fn layer(&self, j: usize, h: &Tensor, input: &mut BlockInput<'_, '_, '_>, at: Location) -> Result<Tensor> {
        resnet_then_attention(&self.resnets[j], self.attentions.get(j), h, input, Location { layer: j, ..at })
    }
}

/// A ResNet and the transformer after it (if any) on `h`; one checkpointed segment when
/// `input.checkpoint` asks for it, as diffusers checkpoints each of a block's layers.
fn resnet_then_attention(
    resnet: &Arc<ResnetBlock2D>,
    attention: Option<&Arc<Transformer2DModel>>,
    h: &Tensor,
    input: &mut BlockInput<'_, '_, '_>,
    at: Location,
) -> Result<Tensor> {
    if input.checkpoint {
        let (resnet, attention) = (resnet.clone(), attention.cloned());
        return checkpoint("U-Net layer", &[h, input.activated_temb, input.context], move |x| {
            let h = resnet.forward(&x[0], Some(&x[1]))?;
            match &attention {
                Some(attention) => attention.forward(&h, &x[2], &mut AttentionHook::none(), at),
                None => Ok(h),
            }
        });
    }
    let h = resnet.forward(h, Some(input.activated_temb))?;
    match attention {
        Some(attention) => attention.forward(&h, input.context, input.hook, at),
        None => Ok(h),
    }
}

/// The U-Net's inputs shared by every block in one evaluation.
pub struct BlockInput<'t, 'h, 'a> {
    /// SiLU of the time embedding, [B, T]: what every ResNet projects.
    pub activated_temb: &'t Tensor,
    /// Text embeddings [B, 77, D].
    pub context: &'t Tensor,
    /// The attention controller.
    pub hook: &'h mut AttentionHook<'a>,
    /// Whether each layer is a checkpointed segment (training with gradient checkpointing, no
    /// controller): its activations are recomputed in the backward instead of kept.
    pub checkpoint: bool,
}

/// diffusers `CrossAttnDownBlock2D` (with `heads`) or `DownBlock2D` (without), with a
/// `Downsample2D` except at the lowest resolution.
pub struct DownBlock {
    layers: Layers,
    downsampler: Option<Downsample2D>,
    index: usize,
}

/// Widths of a down or up block.
#[derive(Debug, Clone, Copy)]
pub struct BlockShape {
    /// Index of the block within its place.
    pub index: usize,
    /// Input channels (for an up block: the previous up block's output).
    pub in_channels: usize,
    /// Output channels.
    pub out_channels: usize,
    /// ResNet (and transformer) layers.
    pub layers: usize,
    /// Attention heads when the block has transformers.
    pub heads: Option<usize>,
    /// Whether the block ends with a resampler.
    pub resample: bool,
}

impl DownBlock {
    /// Loads `resnets.*`, `attentions.*` and `downsamplers.0` (stride-2 conv with `padding`).
    pub fn new(w: &mut Weights<'_>, ctx: &BlockContext, shape: BlockShape, padding: usize) -> Result<Self> {
        let out = shape.out_channels;
        let layers =
            Layers::new(w, ctx, shape.layers, out, shape.heads, |j| if j == 0 { shape.in_channels } else { out })?;
        let downsampler =
            if shape.resample { Some(Downsample2D::new(&mut w.at("downsamplers.0"), out, padding)?) } else { None };
        Ok(Self { layers, downsampler, index: shape.index })
    }

    /// Runs the block on `h`, pushing each layer's output (and the downsampled map) onto `skips`.
    pub fn forward(&self, h: &Tensor, input: &mut BlockInput<'_, '_, '_>, skips: &mut Vec<Tensor>) -> Result<Tensor> {
        let at = Location { place: Place::Down, block: self.index, layer: 0 };
        let mut h = h.clone();
        for j in 0..self.layers.resnets.len() {
            h = self.layers.layer(j, &h, input, at)?;
            skips.push(h.clone());
        }
        if let Some(down) = &self.downsampler {
            h = down.forward(&h)?;
            skips.push(h.clone());
        }
        Ok(h)
    }
}

/// diffusers `CrossAttnUpBlock2D` (with `heads`) or `UpBlock2D` (without): each layer reads the
/// input concatenated with one skip, deepest skip first; an `Upsample2D` except at the end.
pub struct UpBlock {
    layers: Layers,
    upsampler: Option<Upsample2D>,
    index: usize,
}

impl UpBlock {
    /// Loads `resnets.*`, `attentions.*` and `upsamplers.0`; `skip_channels(j)` is the width of
    /// the skip layer j reads.
    pub fn new(
        w: &mut Weights<'_>,
        ctx: &BlockContext,
        shape: BlockShape,
        skip_channels: impl Fn(usize) -> usize,
    ) -> Result<Self> {
        let out = shape.out_channels;
        let layers = Layers::new(w, ctx, shape.layers, out, shape.heads, |j| {
            (if j == 0 { shape.in_channels } else { out }) + skip_channels(j)
        })?;
        let upsampler = if shape.resample { Some(Upsample2D::new(&mut w.at("upsamplers.0"), out)?) } else { None };
        Ok(Self { layers, upsampler, index: shape.index })
    }

    /// Runs the block on `h`, popping one skip per layer from `skips`.
    pub fn forward(&self, h: &Tensor, input: &mut BlockInput<'_, '_, '_>, skips: &mut Vec<Tensor>) -> Result<Tensor> {
        let at = Location { place: Place::Up, block: self.index, layer: 0 };
        let mut h = h.clone();
        for j in 0..self.layers.resnets.len() {
            let skip = skips.pop().ok_or_else(|| crate::Error::InvalidArgument {
                op: "U-Net up block",
                why: "ran out of skip connections; the down and up blocks do not match".into(),
            })?;
            h = concat(&[&h, &skip], 1)?;
            h = self.layers.layer(j, &h, input, at)?;
        }
        match &self.upsampler {
            Some(up) => up.forward(&h),
            None => Ok(h),
        }
    }
}

/// diffusers `UNetMidBlock2DCrossAttn`: ResNet, transformer, ResNet at the lowest resolution.
pub struct UNetMidBlock2DCrossAttn {
    resnet_in: Arc<ResnetBlock2D>,
    attention: Arc<Transformer2DModel>,
    resnet_out: Arc<ResnetBlock2D>,
}

impl UNetMidBlock2DCrossAttn {
    /// Loads `resnets.0`, `attentions.0` and `resnets.1`; the ResNets divide by `output_scale_factor`.
    pub fn new(
        w: &mut Weights<'_>,
        ctx: &BlockContext,
        channels: usize,
        heads: usize,
        output_scale_factor: f32,
    ) -> Result<Self> {
        let resnet = |w: &mut Weights<'_>, name: &str| {
            ResnetBlock2D::new(&mut w.at(name), ctx.resnet(channels, channels, output_scale_factor)).map(Arc::new)
        };
        Ok(Self {
            resnet_in: resnet(w, "resnets.0")?,
            attention: Arc::new(Transformer2DModel::new(&mut w.at("attentions.0"), ctx.transformer(channels, heads))?),
            resnet_out: resnet(w, "resnets.1")?,
        })
    }

    /// [B, C, h, w] -> [B, C, h, w].
    pub fn forward(&self, h: &Tensor, input: &mut BlockInput<'_, '_, '_>) -> Result<Tensor> {
        let at = Location { place: Place::Mid, block: 0, layer: 0 };
        let h = resnet_then_attention(&self.resnet_in, Some(&self.attention), h, input, at)?;
        resnet_then_attention(&self.resnet_out, None, &h, input, at)
    }
}
