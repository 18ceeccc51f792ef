//! diffusers `UNet2DConditionModel` as SD 1.x configures it.

use crate::diffusion::config::UNetConfig;
use crate::diffusion::control::AttentionHook;
use crate::nn::{Conv2d, GroupNorm, Weights};
use crate::ops::Activation;
use crate::{DType, Error, Result, Tensor};

use super::blocks::{BlockContext, BlockInput, BlockShape, DownBlock, UNetMidBlock2DCrossAttn, UpBlock};
use super::embeddings::{timestep_table, TimestepEmbedding};
use super::is_feature_map;
use super::resnet::conv3x3;

/// diffusers `UNet2DConditionModel`: conv_in, timestep embedding, down blocks with skips, the
/// cross-attention mid block, up blocks, and GroupNorm/SiLU/conv_out, predicting ε (or v).
pub struct UNet2DConditionModel {
    config: UNetConfig,
    conv_in: Conv2d,
    time_embedding: TimestepEmbedding,
    down_blocks: Vec<DownBlock>,
    mid_block: UNetMidBlock2DCrossAttn,
    up_blocks: Vec<UpBlock>,
    conv_norm_out: GroupNorm,
    conv_out: Conv2d,
    gradient_checkpointing: bool,
    compute_dtype: DType,
}

/// The padding of the stride-2 downsampling convolutions (the only value the configs accept).
const DOWNSAMPLE_PADDING: usize = 1;

impl UNet2DConditionModel {
    /// Builds the architecture `config` describes from the weights in `w`.
    pub fn new(w: &mut Weights<'_>, config: &UNetConfig) -> Result<Self> {
        let channels = &config.block_out_channels;
        let levels = channels.len();
        for (i, (&c, &heads)) in channels.iter().zip(&config.attention_heads).enumerate() {
            if heads == 0 || c % heads != 0 {
                return Err(Error::InvalidArgument {
                    op: "U-Net config",
                    why: format!(
                        "block {i} has {c} channels, which {heads} attention heads (attention_head_dim) do not divide"
                    ),
                });
            }
        }
        let ctx = BlockContext {
            temb_channels: config.time_embed_dim(),
            groups: config.norm_num_groups,
            eps: config.norm_eps,
            context_dim: config.cross_attention_dim,
            linear_projection: config.use_linear_projection,
        };
        let heads_if = |attention: bool, heads: usize| attention.then_some(heads);
        let down_blocks = config
            .down_block_types
            .iter()
            .enumerate()
            .map(|(i, kind)| {
                let shape = BlockShape {
                    index: i,
                    in_channels: if i == 0 { channels[0] } else { channels[i - 1] },
                    out_channels: channels[i],
                    layers: config.layers_per_block,
                    heads: heads_if(kind.has_attention(), config.attention_heads[i]),
                    resample: i + 1 < levels,
                };
                DownBlock::new(&mut w.at(format!("down_blocks.{i}")), &ctx, shape, DOWNSAMPLE_PADDING)
            })
            .collect::<Result<Vec<_>>>()?;
        let deepest = channels[levels - 1];
        let mid_block = UNetMidBlock2DCrossAttn::new(
            &mut w.at("mid_block"),
            &ctx,
            deepest,
            config.mid_block_heads(),
            config.mid_block_scale_factor,
        )?;
        let reversed: Vec<usize> = channels.iter().rev().copied().collect();
        let up_blocks = config
            .up_block_types
            .iter()
            .enumerate()
            .map(|(i, kind)| {
                let out = reversed[i];
                let below = reversed[(i + 1).min(levels - 1)];
                let layers = config.layers_per_block + 1;
                let shape = BlockShape {
                    index: i,
                    in_channels: if i == 0 { reversed[0] } else { reversed[i - 1] },
                    out_channels: out,
                    layers,
                    heads: heads_if(kind.has_attention(), config.up_block_heads(i)),
                    resample: i + 1 < levels,
                };
                UpBlock::new(&mut w.at(format!("up_blocks.{i}")), &ctx, shape, |j| {
                    if j + 1 == layers {
                        below
                    } else {
                        out
                    }
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let conv_in = conv3x3(&mut w.at("conv_in"), config.in_channels, channels[0])?;
        Ok(Self {
            config: config.clone(),
            compute_dtype: conv_in.weight.dtype(),
            conv_in,
            time_embedding: TimestepEmbedding::new(&mut w.at("time_embedding"), channels[0], config.time_embed_dim())?,
            down_blocks,
            mid_block,
            up_blocks,
            conv_norm_out: GroupNorm::load(
                &mut w.at("conv_norm_out"),
                config.norm_num_groups,
                channels[0],
                config.norm_eps,
            )?,
            conv_out: conv3x3(&mut w.at("conv_out"), channels[0], config.out_channels)?,
            gradient_checkpointing: false,
        })
    }

    /// Turns gradient checkpointing on or off: while recording without an attention controller,
    /// each ResNet with its transformer is one segment whose activations the backward recomputes
    /// instead of keeping (diffusers' `enable_gradient_checkpointing`), for training in less
    /// memory at the cost of about one more forward pass.
    pub fn set_gradient_checkpointing(&mut self, enabled: bool) {
        self.gradient_checkpointing = enabled;
    }

    /// The architecture.
    pub fn config(&self) -> &UNetConfig {
        &self.config
    }

    /// How many times the latent side is halved: latent height and width must be multiples of this.
    pub fn size_multiple(&self) -> usize {
        1 << (self.config.block_out_channels.len() - 1)
    }

    /// Sets the float type activations run at; weights of another type meet them as
    /// differentiable copies (f32 master weights under an f16 forward: mixed-precision training).
    /// By default the weights' own type.
    pub fn set_compute_dtype(&mut self, dtype: DType) {
        self.compute_dtype = dtype;
    }

    /// The float type every activation inside the model has.
    pub fn dtype(&self) -> DType {
        self.compute_dtype
    }

    /// The model output (ε for SD 1.x) for `sample` [B, in, h, w] at `timesteps` (one per batch
    /// entry, or one for all) with text embeddings `context` [B, 77, D], asking `hook` at every
    /// attention layer. Inputs of any float type are converted to the model's; the output is f32
    /// (the sampler's arithmetic stays at full precision).
    pub fn forward(
        &self,
        sample: &Tensor,
        timesteps: &[f32],
        context: &Tensor,
        hook: &mut AttentionHook<'_>,
    ) -> Result<Tensor> {
        let dims = sample.dims();
        let multiple = self.size_multiple();
        if !is_feature_map(dims, self.config.in_channels, multiple) {
            return Err(Error::InvalidArgument {
                op: "U-Net",
                why: format!(
                    "the sample must be [B, {}, h, w] with h and w multiples of {multiple}; got {}",
                    self.config.in_channels,
                    sample.shape()
                ),
            });
        }
        let batch = dims[0];
        let timesteps: Vec<f32> = match timesteps.len() {
            1 => vec![timesteps[0]; batch],
            n if n == batch => timesteps.to_vec(),
            n => {
                return Err(Error::InvalidArgument {
                    op: "U-Net",
                    why: format!("{n} timesteps for a batch of {batch}; give one or one per entry"),
                })
            }
        };
        let c0 = self.config.block_out_channels[0];
        let table = timestep_table(sample.gpu(), &timesteps, c0, self.config.flip_sin_to_cos, self.config.freq_shift)?;
        let dtype = self.dtype();
        let (sample, context) = (&sample.to_dtype(dtype)?, &context.to_dtype(dtype)?);
        let activated_temb = self.time_embedding.forward_activated(&table.to_dtype(dtype)?)?;
        let checkpoint = self.gradient_checkpointing && !hook.has_control() && crate::autograd::is_grad_enabled();
        let mut input = BlockInput { activated_temb: &activated_temb, context, hook, checkpoint };

        let mut h = self.conv_in.forward(sample)?;
        let mut skips = vec![h.clone()];
        for block in &self.down_blocks {
            h = block.forward(&h, &mut input, &mut skips)?;
        }
        h = self.mid_block.forward(&h, &mut input)?;
        for block in &self.up_blocks {
            h = block.forward(&h, &mut input, &mut skips)?;
        }
        let h = self.conv_norm_out.forward_with(&h, Activation::Silu)?;
        self.conv_out.forward(&h)?.to_dtype(DType::F32)
    }
}
