//! diffusers `AutoencoderKL` as SD 1.x configures it: the encoder to the latent posterior (mean
//! and std) and the decoder back to the image.

use crate::diffusion::config::VaeConfig;
use crate::diffusion::unet::attention::{Attention, AttentionShape};
use crate::diffusion::unet::blocks::Upsample2D;
use crate::diffusion::unet::is_feature_map;
use crate::diffusion::unet::resnet::{conv1x1, conv3x3, ResnetBlock2D, ResnetShape};
use crate::nn::{map_row_blocks, Conv2d, Conv2dShape, GroupNorm, Weights};
use crate::ops::conv::Conv2dOptions;
use crate::ops::elementwise::{unary, UnaryOp};
use crate::ops::layout::{concat, full, narrow, permute};
use crate::ops::random::{random, Distribution, RandomKey};
use crate::ops::Activation;
use crate::{DType, Error, Result, Tensor};

/// GroupNorm epsilon everywhere in the VAE (diffusers' value).
const VAE_NORM_EPS: f32 = 1e-6;
/// The posterior's log-variance is clamped to this range before the std is taken (diffusers).
const LOGVAR_RANGE: (f32, f32) = (-30.0, 20.0);

fn resnet_shape(cfg: &VaeConfig, in_channels: usize, out_channels: usize) -> ResnetShape {
    ResnetShape {
        in_channels,
        out_channels,
        temb_channels: None,
        groups: cfg.norm_num_groups,
        eps: VAE_NORM_EPS,
        output_scale_factor: 1.0,
    }
}

/// diffusers `Attention` as the VAE's mid block uses it: GroupNorm, one head over the channels,
/// biased projections, plus the input.
struct VaeAttention {
    group_norm: GroupNorm,
    attention: Attention,
}

impl VaeAttention {
    fn new(w: &mut Weights<'_>, cfg: &VaeConfig, channels: usize) -> Result<Self> {
        Ok(Self {
            group_norm: GroupNorm::load(&mut w.at("group_norm"), cfg.norm_num_groups, channels, VAE_NORM_EPS)?,
            attention: Attention::new(
                w,
                AttentionShape {
                    query_dim: channels,
                    context_dim: channels,
                    heads: 1,
                    head_dim: channels,
                    qkv_bias: true,
                },
            )?,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let [b, c, h, w] = [x.dims()[0], x.dims()[1], x.dims()[2], x.dims()[3]];
        let tokens = permute(&self.group_norm.forward(x)?, &[0, 2, 3, 1])?.reshape([b, h * w, c])?;
        let out = self.attention.forward(&tokens)?;
        permute(&out.reshape([b, h, w, c])?, &[0, 3, 1, 2])?.add(x)
    }
}

/// diffusers `UNetMidBlock2D` of the VAE: ResNet, attention, ResNet.
struct VaeMidBlock {
    resnet_in: ResnetBlock2D,
    attention: VaeAttention,
    resnet_out: ResnetBlock2D,
}

impl VaeMidBlock {
    fn new(w: &mut Weights<'_>, cfg: &VaeConfig, channels: usize) -> Result<Self> {
        Ok(Self {
            resnet_in: ResnetBlock2D::new(&mut w.at("resnets.0"), resnet_shape(cfg, channels, channels))?,
            attention: VaeAttention::new(&mut w.at("attentions.0"), cfg, channels)?,
            resnet_out: ResnetBlock2D::new(&mut w.at("resnets.1"), resnet_shape(cfg, channels, channels))?,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let h = self.resnet_in.forward(x, None)?;
        self.resnet_out.forward(&self.attention.forward(&h)?, None)
    }
}

/// GroupNorm, SiLU, 3×3 conv: the end of encoder and decoder.
struct OutputHead {
    conv_norm_out: GroupNorm,
    conv_out: Conv2d,
}

impl OutputHead {
    fn new(w: &mut Weights<'_>, cfg: &VaeConfig, channels: usize, out_channels: usize) -> Result<Self> {
        Ok(Self {
            conv_norm_out: GroupNorm::load(&mut w.at("conv_norm_out"), cfg.norm_num_groups, channels, VAE_NORM_EPS)?,
            conv_out: conv3x3(&mut w.at("conv_out"), channels, out_channels)?,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.conv_out.forward(&self.conv_norm_out.forward_with(x, Activation::Silu)?)
    }
}

/// diffusers `Downsample2D` with padding 0 as the VAE encoder uses it: one zero row and column
/// added at the bottom and right, then a 3×3 stride-2 convolution.
struct PaddedDownsample {
    conv: Conv2d,
}

impl PaddedDownsample {
    fn new(w: &mut Weights<'_>, channels: usize) -> Result<Self> {
        let options = Conv2dOptions { stride: (2, 2), ..Default::default() };
        Ok(Self {
            conv: Conv2d::load(
                &mut w.at("conv"),
                Conv2dShape { in_channels: channels, out_channels: channels, kernel: (3, 3) },
                options,
                true,
            )?,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let [n, c, h, w] = [x.dims()[0], x.dims()[1], x.dims()[2], x.dims()[3]];
        let x = concat(&[x, &full(x.gpu(), [n, c, h, 1], 0.0, x.dtype())?], 3)?;
        let x = concat(&[&x, &full(x.gpu(), [n, c, 1, w + 1], 0.0, x.dtype())?], 2)?;
        self.conv.forward(&x)
    }
}

/// diffusers `DownEncoderBlock2D` / `UpDecoderBlock2D`: ResNets, then a resampler except at the end.
struct CoderBlock<R> {
    resnets: Vec<ResnetBlock2D>,
    resampler: Option<R>,
}

impl<R> CoderBlock<R> {
    fn new(
        w: &mut Weights<'_>,
        cfg: &VaeConfig,
        layers: usize,
        in_channels: usize,
        out_channels: usize,
    ) -> Result<Self> {
        let resnets = (0..layers)
            .map(|j| {
                ResnetBlock2D::new(
                    &mut w.at(format!("resnets.{j}")),
                    resnet_shape(cfg, if j == 0 { in_channels } else { out_channels }, out_channels),
                )
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { resnets, resampler: None })
    }

    fn forward(&self, x: &Tensor, resample: impl Fn(&R, &Tensor) -> Result<Tensor>) -> Result<Tensor> {
        let mut h = x.clone();
        for resnet in &self.resnets {
            h = resnet.forward(&h, None)?;
        }
        match &self.resampler {
            Some(r) => resample(r, &h),
            None => Ok(h),
        }
    }
}

/// The posterior of an image: a diagonal Gaussian over the (unscaled) latents.
#[derive(Debug, Clone)]
pub struct LatentPosterior {
    /// Mean [B, latent, h, w].
    pub mean: Tensor,
    /// Standard deviation [B, latent, h, w].
    pub std: Tensor,
}

impl LatentPosterior {
    /// A draw mean + std · ε with ε standard normal from `key` (diffusers `DiagonalGaussianDistribution.sample`).
    pub fn sample(&self, key: RandomKey) -> Result<Tensor> {
        let noise = random(self.mean.gpu(), self.mean.shape().clone(), Distribution::Normal, key)?;
        self.mean.add(&self.std.mul(&noise)?)
    }
}

/// diffusers `Encoder` (+ `quant_conv`).
struct VaeEncoder {
    conv_in: Conv2d,
    down_blocks: Vec<CoderBlock<PaddedDownsample>>,
    mid_block: VaeMidBlock,
    head: OutputHead,
    quant_conv: Conv2d,
}

/// diffusers `Decoder` (after `post_quant_conv`).
struct VaeDecoder {
    post_quant_conv: Conv2d,
    conv_in: Conv2d,
    mid_block: VaeMidBlock,
    up_blocks: Vec<CoderBlock<Upsample2D>>,
    head: OutputHead,
}

/// diffusers `AutoencoderKL`: images in [-1, 1] to latent posteriors and latents back to images.
pub struct AutoencoderKL {
    config: VaeConfig,
    encoder: VaeEncoder,
    decoder: VaeDecoder,
}

impl AutoencoderKL {
    /// Loads `encoder.*`, `quant_conv`, `post_quant_conv` and `decoder.*` as `cfg` describes.
    pub fn new(w: &mut Weights<'_>, cfg: &VaeConfig) -> Result<Self> {
        let channels = &cfg.block_out_channels;
        let levels = channels.len();
        let latent = cfg.latent_channels;
        let mut e = w.at("encoder");
        let down_blocks = (0..levels)
            .map(|i| {
                let mut b = e.at(format!("down_blocks.{i}"));
                let mut block = CoderBlock::new(
                    &mut b,
                    cfg,
                    cfg.layers_per_block,
                    if i == 0 { channels[0] } else { channels[i - 1] },
                    channels[i],
                )?;
                if i + 1 < levels {
                    block.resampler = Some(PaddedDownsample::new(&mut b.at("downsamplers.0"), channels[i])?);
                }
                Ok(block)
            })
            .collect::<Result<Vec<_>>>()?;
        let encoder = VaeEncoder {
            conv_in: conv3x3(&mut e.at("conv_in"), cfg.in_channels, channels[0])?,
            down_blocks,
            mid_block: VaeMidBlock::new(&mut e.at("mid_block"), cfg, channels[levels - 1])?,
            head: OutputHead::new(&mut e, cfg, channels[levels - 1], 2 * latent)?,
            quant_conv: conv1x1(&mut w.at("quant_conv"), 2 * latent, 2 * latent)?,
        };
        let reversed: Vec<usize> = channels.iter().rev().copied().collect();
        let post_quant_conv = conv1x1(&mut w.at("post_quant_conv"), latent, latent)?;
        let mut d = w.at("decoder");
        let up_blocks = (0..levels)
            .map(|i| {
                let mut b = d.at(format!("up_blocks.{i}"));
                let mut block = CoderBlock::new(
                    &mut b,
                    cfg,
                    cfg.layers_per_block + 1,
                    if i == 0 { reversed[0] } else { reversed[i - 1] },
                    reversed[i],
                )?;
                if i + 1 < levels {
                    block.resampler = Some(Upsample2D::new(&mut b.at("upsamplers.0"), reversed[i])?);
                }
                Ok(block)
            })
            .collect::<Result<Vec<_>>>()?;
        let decoder = VaeDecoder {
            post_quant_conv,
            conv_in: conv3x3(&mut d.at("conv_in"), latent, reversed[0])?,
            mid_block: VaeMidBlock::new(&mut d.at("mid_block"), cfg, reversed[0])?,
            up_blocks,
            head: OutputHead::new(&mut d, cfg, reversed[levels - 1], cfg.out_channels)?,
        };
        Ok(Self { config: cfg.clone(), encoder, decoder })
    }

    /// The architecture.
    pub fn config(&self) -> &VaeConfig {
        &self.config
    }

    /// Pixels per latent pixel along each side: 2^(levels − 1) (8 in SD 1.x).
    pub fn scale_factor(&self) -> usize {
        1 << (self.config.block_out_channels.len() - 1)
    }

    fn check(&self, x: &Tensor, channels: usize, multiple: usize, what: &str) -> Result<()> {
        if !is_feature_map(x.dims(), channels, multiple) {
            return Err(Error::InvalidArgument {
                op: "VAE",
                why: format!(
                    "{what} must be [B, {channels}, H, W] with H and W multiples of {multiple}; got {}",
                    x.shape()
                ),
            });
        }
        Ok(())
    }

    /// The float type of the weights, which every activation inside the model shares.
    pub fn dtype(&self) -> DType {
        self.encoder.conv_in.weight.dtype()
    }

    /// The posterior of `image` [B, 3, H, W] in [-1, 1] (H, W multiples of the scale factor), in
    /// f32 whatever the model's own float type.
    pub fn encode(&self, image: &Tensor) -> Result<LatentPosterior> {
        self.check(image, self.config.in_channels, self.scale_factor(), "the image")?;
        let e = &self.encoder;
        let mut h = e.conv_in.forward(&image.to_dtype(self.dtype())?)?;
        for block in &e.down_blocks {
            h = block.forward(&h, |down, x| down.forward(x))?;
        }
        let moments = e.quant_conv.forward(&e.head.forward(&e.mid_block.forward(&h)?)?)?.to_dtype(DType::F32)?;
        let latent = self.config.latent_channels;
        let mean = narrow(&moments, 1, 0, latent)?;
        let logvar =
            unary(&narrow(&moments, 1, latent, latent)?, UnaryOp::Clamp { min: LOGVAR_RANGE.0, max: LOGVAR_RANGE.1 })?;
        Ok(LatentPosterior { mean, std: logvar.scale(0.5)?.exp()? })
    }

    /// The image [B, 3, H, W] (about [-1, 1], f32) of unscaled latents `z` [B, latent, h, w].
    /// The images decode one at a time (diffusers' VAE slicing, the same values): at SD-1.5's
    /// 512 px one decoder pass holds 1.7 GiB, a batch of 4 at once 6.8 GiB.
    pub fn decode(&self, z: &Tensor) -> Result<Tensor> {
        self.check(z, self.config.latent_channels, 1, "the latents")?;
        map_row_blocks(&[z], 1, |one| {
            let d = &self.decoder;
            let z = one[0].to_dtype(self.dtype())?;
            let mut h = d.mid_block.forward(&d.conv_in.forward(&d.post_quant_conv.forward(&z)?)?)?;
            for block in &d.up_blocks {
                h = block.forward(&h, |up, x| up.forward(x))?;
            }
            d.head.forward(&h)?.to_dtype(DType::F32)
        })
    }
}
