//! The layers models are built from, each a struct with `load` (parameters by checkpoint key)
//! and `forward`; names and weight layouts follow PyTorch's modules of the same name.

use super::weights::Weights;
use crate::ops::conv::{conv2d, Conv2dOptions, Epilogue};
use crate::ops::index::embedding;
use crate::ops::matmul::{linear, matmul_with, MatmulOptions};
use crate::ops::norm::{group_norm_activated, layer_norm, Affine};
use crate::ops::Activation;
use crate::{Result, Tensor};

/// A layer's weight and bias as the float type of the activation `x` they meet: f32 master
/// weights in an f16 forward (mixed-precision training) become differentiable f16 copies, whose
/// gradients flow back to the f32 originals; otherwise the tensors themselves.
pub fn params_for(weight: &Tensor, bias: Option<&Tensor>, x: &Tensor) -> Result<(Tensor, Option<Tensor>)> {
    let dtype = x.dtype();
    Ok((weight.to_dtype(dtype)?, bias.map(|b| b.to_dtype(dtype)).transpose()?))
}

/// torch.nn.Linear: y = x W^T + b, W stored [out, in].
#[derive(Debug, Clone)]
pub struct Linear {
    /// [out_features, in_features].
    pub weight: Tensor,
    /// [out_features], if the layer has one.
    pub bias: Option<Tensor>,
}

impl Linear {
    /// Reads `weight` (and `bias` when `with_bias`).
    pub fn load(w: &mut Weights<'_>, in_features: usize, out_features: usize, with_bias: bool) -> Result<Self> {
        let weight = w.get("weight", &[out_features, in_features])?;
        let bias = if with_bias { Some(w.get("bias", &[out_features])?) } else { None };
        Ok(Self { weight, bias })
    }

    /// x [..., in] -> [..., out].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.forward_with(x, Activation::Identity)
    }

    /// The layer followed by `activation`, fused into one kernel.
    pub fn forward_with(&self, x: &Tensor, activation: Activation) -> Result<Tensor> {
        let (weight, bias) = params_for(&self.weight, self.bias.as_ref(), x)?;
        linear(x, &weight, bias.as_ref(), activation)
    }

    /// `residual + layer(x)` in one kernel: a residual connection closed by this layer;
    /// `residual` is shaped like the output.
    pub fn forward_residual(&self, x: &Tensor, residual: &Tensor) -> Result<Tensor> {
        let (weight, bias) = params_for(&self.weight, self.bias.as_ref(), x)?;
        let options =
            MatmulOptions { transpose_b: true, bias: bias.as_ref(), residual: Some(residual), ..Default::default() };
        matmul_with(x, &weight, &options)
    }
}

/// torch.nn.Conv2d on NCHW tensors, weight [out, in / groups, kh, kw].
#[derive(Debug, Clone)]
pub struct Conv2d {
    /// [out_channels, in_channels / groups, kh, kw].
    pub weight: Tensor,
    /// [out_channels], if the layer has one.
    pub bias: Option<Tensor>,
    /// Stride, padding, dilation, groups.
    pub options: Conv2dOptions,
}

/// Channels and kernel of a [`Conv2d`].
#[derive(Debug, Clone, Copy)]
pub struct Conv2dShape {
    /// Input channels.
    pub in_channels: usize,
    /// Output channels.
    pub out_channels: usize,
    /// (height, width) of the kernel.
    pub kernel: (usize, usize),
}

impl Conv2d {
    /// Reads `weight` and `bias` (when `with_bias`).
    pub fn load(w: &mut Weights<'_>, shape: Conv2dShape, options: Conv2dOptions, with_bias: bool) -> Result<Self> {
        let groups = options.groups.max(1);
        let weight =
            w.get("weight", &[shape.out_channels, shape.in_channels / groups, shape.kernel.0, shape.kernel.1])?;
        let bias = if with_bias { Some(w.get("bias", &[shape.out_channels])?) } else { None };
        Ok(Self { weight, bias, options })
    }

    /// x [N, in, H, W] -> [N, out, Ho, Wo].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.forward_with(x, Activation::Identity)
    }

    /// The convolution followed by `activation`, fused into one kernel.
    pub fn forward_with(&self, x: &Tensor, activation: Activation) -> Result<Tensor> {
        self.forward_fused(x, Epilogue { activation, ..Epilogue::default() })
    }

    /// The convolution with `epilogue` fused into its kernel (a per-sample bias, a residual
    /// connection, channels-last output); the layer's own bias replaces `epilogue.bias`.
    pub fn forward_fused(&self, x: &Tensor, epilogue: Epilogue<'_>) -> Result<Tensor> {
        let (weight, bias) = params_for(&self.weight, self.bias.as_ref(), x)?;
        conv2d(x, &weight, &self.options, &Epilogue { bias: bias.as_ref(), ..epilogue })
    }
}

/// torch.nn.GroupNorm with affine parameters.
#[derive(Debug, Clone)]
pub struct GroupNorm {
    /// Number of channel groups.
    pub groups: usize,
    /// Added to the variance.
    pub eps: f32,
    /// [channels] scale.
    pub weight: Tensor,
    /// [channels] shift.
    pub bias: Tensor,
}

impl GroupNorm {
    /// Reads `weight` and `bias`.
    pub fn load(w: &mut Weights<'_>, groups: usize, channels: usize, eps: f32) -> Result<Self> {
        Ok(Self { groups, eps, weight: w.get("weight", &[channels])?, bias: w.get("bias", &[channels])? })
    }

    /// Normalises x [N, C, ...].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.forward_with(x, Activation::Identity)
    }

    /// Normalises x [N, C, ...] and applies `activation` in the same dispatch (GroupNorm + SiLU).
    pub fn forward_with(&self, x: &Tensor, activation: Activation) -> Result<Tensor> {
        let (weight, bias) = (self.weight.to_dtype(x.dtype())?, self.bias.to_dtype(x.dtype())?);
        let affine = Affine { weight: &weight, bias: &bias };
        group_norm_activated(x, self.groups, self.eps, Some(affine), activation)
    }
}

/// torch.nn.LayerNorm over the last axis, with affine parameters.
#[derive(Debug, Clone)]
pub struct LayerNorm {
    /// Added to the variance.
    pub eps: f32,
    /// [width] scale.
    pub weight: Tensor,
    /// [width] shift.
    pub bias: Tensor,
}

impl LayerNorm {
    /// Reads `weight` and `bias`.
    pub fn load(w: &mut Weights<'_>, width: usize, eps: f32) -> Result<Self> {
        Ok(Self { eps, weight: w.get("weight", &[width])?, bias: w.get("bias", &[width])? })
    }

    /// Normalises the last axis.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let (weight, bias) = (self.weight.to_dtype(x.dtype())?, self.bias.to_dtype(x.dtype())?);
        layer_norm(x, self.eps, Some(Affine { weight: &weight, bias: &bias }))
    }
}

/// torch.nn.Embedding: a [count, width] table looked up by u32 ids, held in blocks of rows
/// where one buffer binding cannot hold it all (SD-1.5's 49408 × 768 token embedding is 152 MB;
/// the software adapter binds 128 MiB).
#[derive(Debug, Clone)]
pub struct Embedding {
    /// The table's consecutive row blocks [rows_k, width] (one block where it fits).
    blocks: Vec<Tensor>,
}

impl Embedding {
    /// Reads `weight`.
    pub fn load(w: &mut Weights<'_>, count: usize, width: usize) -> Result<Self> {
        Self::from_blocks(w.get_table("weight", [count, width])?)
    }

    /// A table from its consecutive row blocks, each [rows_k, width].
    pub fn from_blocks(blocks: Vec<Tensor>) -> Result<Self> {
        let width = blocks.first().map(|b| b.dims().get(1).copied().unwrap_or(0));
        if blocks.is_empty() || blocks.iter().any(|b| b.rank() != 2 || Some(b.dims()[1]) != width) {
            return Err(crate::Error::InvalidArgument {
                op: "embedding",
                why: "the table's blocks must be [rows, width] with one width".into(),
            });
        }
        Ok(Self { blocks })
    }

    /// The row blocks, in order (one where the table binds whole).
    pub fn blocks(&self) -> &[Tensor] {
        &self.blocks
    }

    /// ids (u32, any shape) -> ids' shape + [width].
    pub fn forward(&self, ids: &Tensor) -> Result<Tensor> {
        match self.blocks.as_slice() {
            [table] => embedding(table, ids),
            blocks => blocked_embedding(blocks, ids),
        }
    }
}

/// The lookup over row blocks: each block gathers the ids that fall in it, and one more gather
/// puts the rows back in the ids' order (both differentiable, so the blocks train as one table).
fn blocked_embedding(blocks: &[Tensor], ids: &Tensor) -> Result<Tensor> {
    let gpu = ids.gpu();
    let wanted = ids.to_vec_u32()?;
    let count: usize = blocks.iter().map(|b| b.dims()[0]).sum();
    if let Some(&bad) = wanted.iter().find(|&&id| id as usize >= count) {
        return Err(crate::Error::InvalidArgument {
            op: "embedding",
            why: format!("token id {bad} is past the table's {count} rows; check the tokenizer against the model"),
        });
    }
    let (mut gathered, mut order, mut first) = (Vec::new(), vec![0u32; wanted.len()], 0usize);
    let mut placed = 0u32;
    for block in blocks {
        let rows = block.dims()[0];
        let mut local = Vec::new();
        for (position, &id) in wanted.iter().enumerate() {
            if (first..first + rows).contains(&(id as usize)) {
                local.push(id - first as u32);
                order[position] = placed;
                placed += 1;
            }
        }
        if !local.is_empty() {
            let local = Tensor::from_u32(gpu, &local, [local.len()])?;
            gathered.push(crate::ops::index::index_select(block, 0, &local)?);
        }
        first += rows;
    }
    let rows = crate::ops::layout::concat(&gathered.iter().collect::<Vec<_>>(), 0)?;
    let mut dims = ids.dims().to_vec();
    dims.push(blocks[0].dims()[1]);
    embedding(&rows, &Tensor::from_u32(gpu, &order, [order.len()])?)?.reshape(dims)
}
