//! The U-Net's attention layers: diffusers `Attention`, `BasicTransformerBlock` (self-attention,
//! cross-attention, GEGLU feed-forward) and `Transformer2DModel` (the block on a feature map).

use crate::diffusion::control::{AttentionHook, Location};
use crate::diffusion::multi_head::multi_head_attention;
use crate::nn::{map_row_blocks, params_for, rows_per_binding, Conv2d, GroupNorm, LayerNorm, Linear, Weights};
use crate::ops::conv::Epilogue;
use crate::ops::gated::gated_activation;
use crate::ops::layout::permute;
use crate::ops::matmul::{matmul_with, MatmulOptions};
use crate::ops::Activation;
use crate::{Result, Tensor};

use super::resnet::conv1x1;

/// diffusers `Attention` with the default processor: to_q, to_k, to_v, softmax(QKᵀ/√d)V, to_out.0.
pub struct Attention {
    to_q: Linear,
    to_k: Linear,
    to_v: Linear,
    to_out: Linear,
    heads: usize,
}

/// Widths of an [`Attention`].
#[derive(Debug, Clone, Copy)]
pub struct AttentionShape {
    /// Width of the queries' input (and of the output).
    pub query_dim: usize,
    /// Width of the keys' and values' input: the text embeddings for cross-attention.
    pub context_dim: usize,
    /// Heads.
    pub heads: usize,
    /// Channels per head.
    pub head_dim: usize,
    /// Whether to_q, to_k, to_v have biases (the VAE's do, the U-Net's do not).
    pub qkv_bias: bool,
}

impl Attention {
    /// Loads `to_q`, `to_k`, `to_v` and `to_out.0`.
    pub fn new(w: &mut Weights<'_>, shape: AttentionShape) -> Result<Self> {
        let inner = shape.heads * shape.head_dim;
        Ok(Self {
            to_q: Linear::load(&mut w.at("to_q"), shape.query_dim, inner, shape.qkv_bias)?,
            to_k: Linear::load(&mut w.at("to_k"), shape.context_dim, inner, shape.qkv_bias)?,
            to_v: Linear::load(&mut w.at("to_v"), shape.context_dim, inner, shape.qkv_bias)?,
            to_out: Linear::load(&mut w.at("to_out.0"), inner, shape.query_dim, true)?,
            heads: shape.heads,
        })
    }

    /// Self-attention of x [B, L, query_dim] without a controller.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let (q, k, v) = (self.to_q.forward(x)?, self.to_k.forward(x)?, self.to_v.forward(x)?);
        self.to_out.forward(&multi_head_attention(&q, &k, &v, self.heads, false)?)
    }

    /// `residual` plus x [B, h·w, query_dim] attending to `context` (cross-attention) or to
    /// itself, asking `hook`; the residual add runs in to_out's kernel.
    pub fn forward_hooked(
        &self,
        x: &Tensor,
        context: Option<&Tensor>,
        residual: &Tensor,
        hook: &mut AttentionHook<'_>,
        site: (Location, (usize, usize)),
    ) -> Result<Tensor> {
        let source = context.unwrap_or(x);
        let (q, k, v) = (self.to_q.forward(x)?, self.to_k.forward(source)?, self.to_v.forward(source)?);
        let site = hook.site(site.0, context.is_some(), site.1, self.heads);
        self.to_out.forward_residual(&hook.attend(&site, &q, &k, &v)?, residual)
    }
}

/// diffusers `FeedForward` with `GEGLU`: proj to 2·inner, value · GELU(gate), back to dim.
struct GegluFeedForward {
    proj: Linear,
    out: Linear,
    inner: usize,
}

impl GegluFeedForward {
    fn new(w: &mut Weights<'_>, dim: usize) -> Result<Self> {
        let inner = 4 * dim;
        Ok(Self {
            proj: Linear::load(&mut w.at("net.0.proj"), dim, 2 * inner, true)?,
            out: Linear::load(&mut w.at("net.2"), inner, dim, true)?,
            inner,
        })
    }

    /// `residual` plus the feed-forward of x [.., dim]; the add runs in the last layer's kernel.
    /// The projection's 2·inner wide rows run in blocks where all of them would outgrow one
    /// binding (SD-1.5's 64 × 64 level at 8 rows of a guided batch on the software adapter).
    fn forward(&self, x: &Tensor, residual: &Tensor) -> Result<Tensor> {
        let dims = x.dims().to_vec();
        let width = dims.last().copied().unwrap_or(1);
        let rows = x.numel() / width.max(1);
        let per_block = rows_per_binding(x.gpu(), rows, (2 * self.inner * x.dtype().size()) as u64);
        let (x, residual) = (x.reshape([rows, width])?, residual.reshape([rows, width])?);
        let out = map_row_blocks(&[&x, &residual], per_block, |block| {
            let gated = gated_activation(&self.proj.forward(&block[0])?, Activation::GeluErf)?;
            self.out.forward_residual(&gated, &block[1])
        })?;
        out.reshape(dims)
    }
}

/// diffusers `BasicTransformerBlock` (SD 1.x settings): pre-LayerNorm self-attention,
/// cross-attention to the text and GEGLU feed-forward, each residual.
pub struct BasicTransformerBlock {
    norm1: LayerNorm,
    attn1: Attention,
    norm2: LayerNorm,
    attn2: Attention,
    norm3: LayerNorm,
    ff: GegluFeedForward,
}

/// LayerNorm epsilon inside the transformer block (diffusers' default).
const TRANSFORMER_NORM_EPS: f32 = 1e-5;

impl BasicTransformerBlock {
    /// Loads norm1..3, attn1 (self), attn2 (cross, keys from `context_dim`) and ff.
    pub fn new(w: &mut Weights<'_>, dim: usize, heads: usize, context_dim: usize) -> Result<Self> {
        let shape =
            |context_dim| AttentionShape { query_dim: dim, context_dim, heads, head_dim: dim / heads, qkv_bias: false };
        Ok(Self {
            norm1: LayerNorm::load(&mut w.at("norm1"), dim, TRANSFORMER_NORM_EPS)?,
            attn1: Attention::new(&mut w.at("attn1"), shape(dim))?,
            norm2: LayerNorm::load(&mut w.at("norm2"), dim, TRANSFORMER_NORM_EPS)?,
            attn2: Attention::new(&mut w.at("attn2"), shape(context_dim))?,
            norm3: LayerNorm::load(&mut w.at("norm3"), dim, TRANSFORMER_NORM_EPS)?,
            ff: GegluFeedForward::new(&mut w.at("ff"), dim)?,
        })
    }

    /// x [B, h·w, dim] with text embeddings `context` [B, 77, context_dim].
    pub fn forward(
        &self,
        x: &Tensor,
        context: &Tensor,
        hook: &mut AttentionHook<'_>,
        at: Location,
        res: (usize, usize),
    ) -> Result<Tensor> {
        let x = self.attn1.forward_hooked(&self.norm1.forward(x)?, None, x, hook, (at, res))?;
        let x = self.attn2.forward_hooked(&self.norm2.forward(&x)?, Some(context), &x, hook, (at, res))?;
        self.ff.forward(&self.norm3.forward(&x)?, &x)
    }
}

/// proj_in / proj_out: 1×1 convolutions on [B, C, h, w] (SD 1.x) or Linear on [B, h·w, C] (SD 2.x).
enum Projection {
    Conv(Conv2d),
    Linear(Linear),
}

impl Projection {
    fn new(w: &mut Weights<'_>, linear: bool, in_dim: usize, out_dim: usize) -> Result<Self> {
        Ok(if linear {
            Self::Linear(Linear::load(w, in_dim, out_dim, true)?)
        } else {
            Self::Conv(conv1x1(w, in_dim, out_dim)?)
        })
    }
}

/// GroupNorm epsilon of the transformer's input norm (diffusers' fixed value).
const TRANSFORMER_GROUP_NORM_EPS: f32 = 1e-6;

/// diffusers `Transformer2DModel` with one `BasicTransformerBlock`: GroupNorm, proj_in, the block
/// on the h·w tokens, proj_out, plus the input.
pub struct Transformer2DModel {
    norm: GroupNorm,
    proj_in: Projection,
    block: BasicTransformerBlock,
    proj_out: Projection,
}

/// Widths of a [`Transformer2DModel`].
#[derive(Debug, Clone, Copy)]
pub struct TransformerShape {
    /// Channels of the feature map, also the transformer's width.
    pub channels: usize,
    /// Attention heads.
    pub heads: usize,
    /// Width of the text embeddings.
    pub context_dim: usize,
    /// GroupNorm groups of the input norm.
    pub groups: usize,
    /// Linear proj_in/proj_out instead of 1×1 convolutions.
    pub linear_projection: bool,
}

impl Transformer2DModel {
    /// Loads `norm`, `proj_in`, `transformer_blocks.0` and `proj_out`.
    pub fn new(w: &mut Weights<'_>, shape: TransformerShape) -> Result<Self> {
        let c = shape.channels;
        Ok(Self {
            norm: GroupNorm::load(&mut w.at("norm"), shape.groups, c, TRANSFORMER_GROUP_NORM_EPS)?,
            proj_in: Projection::new(&mut w.at("proj_in"), shape.linear_projection, c, c)?,
            block: BasicTransformerBlock::new(&mut w.at("transformer_blocks.0"), c, shape.heads, shape.context_dim)?,
            proj_out: Projection::new(&mut w.at("proj_out"), shape.linear_projection, c, c)?,
        })
    }

    /// x [B, C, h, w] with text embeddings [B, 77, context_dim] -> [B, C, h, w]. SD 1.x's 1×1
    /// projections run as kernels that read and write the feature map's layout directly: proj_in
    /// writes tokens, proj_out reads them and adds the input.
    pub fn forward(&self, x: &Tensor, context: &Tensor, hook: &mut AttentionHook<'_>, at: Location) -> Result<Tensor> {
        let [b, c, h, w] = [x.dims()[0], x.dims()[1], x.dims()[2], x.dims()[3]];
        let normed = self.norm.forward(x)?;
        let tokens = |t: &Tensor| permute(t, &[0, 2, 3, 1])?.reshape([b, h * w, c]);
        let inner = match &self.proj_in {
            Projection::Conv(conv) => {
                conv.forward_fused(&normed, Epilogue { channels_last: true, ..Epilogue::default() })?
            }
            Projection::Linear(linear) => linear.forward(&tokens(&normed)?)?,
        };
        let inner = self.block.forward(&inner, context, hook, at, (h, w))?;
        match &self.proj_out {
            Projection::Conv(conv) => project_tokens_back(conv, &inner, x),
            Projection::Linear(linear) => {
                permute(&linear.forward(&inner)?.reshape([b, h, w, c])?, &[0, 3, 1, 2])?.add(x)
            }
        }
    }
}

/// `x` plus a 1×1 convolution of `tokens` [B, h·w, C] read as the feature map [B, C, h, w] they
/// came from: W tokensᵀ per sample, with the bias per row and the residual in the kernel.
fn project_tokens_back(conv: &Conv2d, tokens: &Tensor, x: &Tensor) -> Result<Tensor> {
    let [c_out, c_in] = [conv.weight.dims()[0], conv.weight.dims()[1]];
    let (weight, bias) = params_for(&conv.weight, conv.bias.as_ref(), tokens)?;
    let weight = weight.reshape([c_out, c_in])?;
    let options = MatmulOptions {
        transpose_b: true,
        bias: bias.as_ref(),
        bias_rows: true,
        residual: Some(x),
        ..Default::default()
    };
    matmul_with(&weight, tokens, &options)?.reshape(x.shape().clone())
}
