//! The CLIP text encoder of Stable Diffusion 1.x: token ids [N, 77] to the last hidden states
//! [N, 77, D] the U-Net's cross-attention reads; its transformer layer also makes CLIP's vision
//! tower ([`super::clip_vision`]).

use crate::diffusion::config::TextEncoderConfig;
use crate::diffusion::multi_head::multi_head_attention;
use crate::nn::{Embedding, LayerNorm, Linear, Weights};
use crate::ops::Activation;
use crate::{DType, Error, Result, Tensor};

/// The sizes of a CLIP transformer layer, shared by the text tower (causal) and the vision tower.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LayerShape {
    /// Width.
    pub hidden: usize,
    /// MLP width.
    pub intermediate: usize,
    /// Attention heads.
    pub heads: usize,
    /// LayerNorm epsilon.
    pub eps: f32,
    /// The MLP's activation.
    pub activation: Activation,
    /// Whether each position attends only to itself and earlier ones (the text tower).
    pub causal: bool,
}

impl LayerShape {
    /// The layers of the text tower `cfg` describes.
    pub(crate) fn text(cfg: &TextEncoderConfig) -> Self {
        Self {
            hidden: cfg.hidden_size,
            intermediate: cfg.intermediate_size,
            heads: cfg.num_attention_heads,
            eps: cfg.layer_norm_eps,
            activation: cfg.activation,
            causal: true,
        }
    }
}

/// transformers `CLIPAttention`: multi-head self-attention with biased projections.
struct ClipAttention {
    q_proj: Linear,
    k_proj: Linear,
    v_proj: Linear,
    out_proj: Linear,
    heads: usize,
    causal: bool,
}

impl ClipAttention {
    fn new(w: &mut Weights<'_>, shape: &LayerShape) -> Result<Self> {
        let d = shape.hidden;
        Ok(Self {
            q_proj: Linear::load(&mut w.at("q_proj"), d, d, true)?,
            k_proj: Linear::load(&mut w.at("k_proj"), d, d, true)?,
            v_proj: Linear::load(&mut w.at("v_proj"), d, d, true)?,
            out_proj: Linear::load(&mut w.at("out_proj"), d, d, true)?,
            heads: shape.heads,
            causal: shape.causal,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let (q, k, v) = (self.q_proj.forward(x)?, self.k_proj.forward(x)?, self.v_proj.forward(x)?);
        self.out_proj.forward(&multi_head_attention(&q, &k, &v, self.heads, self.causal)?)
    }
}

/// transformers `CLIPEncoderLayer`: pre-norm attention and an MLP, each residual.
pub(crate) struct ClipEncoderLayer {
    layer_norm1: LayerNorm,
    self_attn: ClipAttention,
    layer_norm2: LayerNorm,
    fc1: Linear,
    fc2: Linear,
    activation: Activation,
}

impl ClipEncoderLayer {
    /// The `count` layers under `encoder.layers.*` of `w`.
    pub(crate) fn stack(w: &mut Weights<'_>, shape: &LayerShape, count: usize) -> Result<Vec<Self>> {
        (0..count).map(|i| Self::new(&mut w.at(format!("encoder.layers.{i}")), shape)).collect()
    }

    fn new(w: &mut Weights<'_>, shape: &LayerShape) -> Result<Self> {
        let (d, eps) = (shape.hidden, shape.eps);
        Ok(Self {
            layer_norm1: LayerNorm::load(&mut w.at("layer_norm1"), d, eps)?,
            self_attn: ClipAttention::new(&mut w.at("self_attn"), shape)?,
            layer_norm2: LayerNorm::load(&mut w.at("layer_norm2"), d, eps)?,
            fc1: Linear::load(&mut w.at("mlp.fc1"), d, shape.intermediate, true)?,
            fc2: Linear::load(&mut w.at("mlp.fc2"), shape.intermediate, d, true)?,
            activation: shape.activation,
        })
    }

    /// x [N, L, D] -> [N, L, D].
    pub(crate) fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let x = x.add(&self.self_attn.forward(&self.layer_norm1.forward(x)?)?)?;
        let mlp = self.fc2.forward(&self.fc1.forward_with(&self.layer_norm2.forward(&x)?, self.activation)?)?;
        x.add(&mlp)
    }
}

/// transformers `CLIPTextModel` (its `text_model`): token and position embeddings, causal
/// transformer layers, final layer norm.
pub struct ClipTextModel {
    token_embedding: Embedding,
    position_embedding: Tensor,
    layers: Vec<ClipEncoderLayer>,
    final_layer_norm: LayerNorm,
    max_positions: usize,
    compute_dtype: DType,
}

impl ClipTextModel {
    /// Loads the weights under `embeddings.*`, `encoder.layers.*` and `final_layer_norm.*`.
    pub fn new(w: &mut Weights<'_>, cfg: &TextEncoderConfig) -> Result<Self> {
        let d = cfg.hidden_size;
        let token_embedding = Embedding::load(&mut w.at("embeddings.token_embedding"), cfg.vocab_size, d)?;
        let position_embedding = w.get("embeddings.position_embedding.weight", &[cfg.max_position_embeddings, d])?;
        let layers = ClipEncoderLayer::stack(w, &LayerShape::text(cfg), cfg.num_hidden_layers)?;
        let final_layer_norm = LayerNorm::load(&mut w.at("final_layer_norm"), d, cfg.layer_norm_eps)?;
        Ok(Self {
            compute_dtype: position_embedding.dtype(),
            token_embedding,
            position_embedding,
            layers,
            final_layer_norm,
            max_positions: cfg.max_position_embeddings,
        })
    }

    /// Sets the float type activations run at (see
    /// [`crate::diffusion::unet::UNet2DConditionModel::set_compute_dtype`]); by default the
    /// weights' own type.
    pub fn set_compute_dtype(&mut self, dtype: DType) {
        self.compute_dtype = dtype;
    }

    /// The float type every activation inside the model has.
    pub fn dtype(&self) -> DType {
        self.compute_dtype
    }

    /// ids (u32) [N, L] with L ≤ the position table's length -> last hidden states [N, L, D] in
    /// f32, whatever the model's own float type.
    pub fn forward(&self, ids: &Tensor) -> Result<Tensor> {
        let len = ids.dims().get(1).copied().unwrap_or(0);
        if ids.rank() != 2 || len > self.max_positions {
            return Err(Error::InvalidArgument {
                op: "CLIP text encoder",
                why: format!("token ids must be [N, L] with L <= {}; got {}", self.max_positions, ids.shape()),
            });
        }
        let positions = crate::ops::layout::narrow(&self.position_embedding, 0, 0, len)?;
        let dtype = self.compute_dtype;
        let mut x = self.token_embedding.forward(ids)?.to_dtype(dtype)?.add(&positions.to_dtype(dtype)?)?;
        for layer in &self.layers {
            x = layer.forward(&x)?;
        }
        self.final_layer_norm.forward(&x)?.to_dtype(DType::F32)
    }
}
