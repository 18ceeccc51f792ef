//! CLIP's vision tower (transformers `CLIPVisionTransformer`): pixel values [N, C, S, S] to the
//! pooled output [N, D], the class token's state after the last layer and `post_layernorm`.

use crate::diffusion::clip_text::{ClipEncoderLayer, LayerShape};
use crate::diffusion::config::VisionConfig;
use crate::nn::{Conv2d, Conv2dShape, LayerNorm, Weights};
use crate::ops::conv::Conv2dOptions;
use crate::ops::layout::{broadcast_to, concat, transpose};
use crate::{Error, Result, Tensor};

/// transformers `CLIPVisionTransformer` (a `CLIPModel`'s `vision_model`): patch embedding (a
/// convolution without bias, stride = patch), a class token before the patches, learned position
/// embeddings, `pre_layrnorm`, the layers, and `post_layernorm` on the class token.
pub struct ClipVisionModel {
    patch_embedding: Conv2d,
    class_embedding: Tensor,
    position_embedding: Tensor,
    pre_layrnorm: LayerNorm,
    layers: Vec<ClipEncoderLayer>,
    post_layernorm: LayerNorm,
    cfg: VisionConfig,
}

impl ClipVisionModel {
    /// Loads the weights under `embeddings.*`, `pre_layrnorm.*`, `encoder.layers.*` and
    /// `post_layernorm.*` (spelled as transformers spells them).
    pub fn new(w: &mut Weights<'_>, cfg: &VisionConfig) -> Result<Self> {
        let (d, p, eps) = (cfg.hidden_size, cfg.patch_size, cfg.layer_norm_eps);
        let patch_embedding = Conv2d::load(
            &mut w.at("embeddings.patch_embedding"),
            Conv2dShape { in_channels: cfg.num_channels, out_channels: d, kernel: (p, p) },
            Conv2dOptions { stride: (p, p), ..Conv2dOptions::default() },
            false,
        )?;
        let shape = LayerShape {
            hidden: d,
            intermediate: cfg.intermediate_size,
            heads: cfg.num_attention_heads,
            eps,
            activation: cfg.activation,
            causal: false,
        };
        Ok(Self {
            patch_embedding,
            class_embedding: w.get("embeddings.class_embedding", &[d])?,
            position_embedding: w.get("embeddings.position_embedding.weight", &[cfg.patches() + 1, d])?,
            pre_layrnorm: LayerNorm::load(&mut w.at("pre_layrnorm"), d, eps)?,
            layers: ClipEncoderLayer::stack(w, &shape, cfg.num_hidden_layers)?,
            post_layernorm: LayerNorm::load(&mut w.at("post_layernorm"), d, eps)?,
            cfg: cfg.clone(),
        })
    }

    /// pixel values [N, C, S, S] with S the config's image size -> pooled output [N, D].
    pub fn forward(&self, pixels: &Tensor) -> Result<Tensor> {
        let (c, s) = (self.cfg.num_channels, self.cfg.image_size);
        let d = pixels.dims();
        if d.len() != 4 || d[1..] != [c, s, s] {
            return Err(Error::InvalidArgument {
                op: "CLIP vision tower",
                why: format!("pixel values must be [N, {c}, {s}, {s}]; got {}", pixels.shape()),
            });
        }
        let (n, width) = (d[0], self.cfg.hidden_size);
        let patches = self.patch_embedding.forward(pixels)?.reshape([n, width, self.cfg.patches()])?;
        let patches = transpose(&patches, 1, 2)?;
        let class = broadcast_to(&self.class_embedding.reshape([1, 1, width])?, [n, 1, width])?;
        let mut x = concat(&[&class, &patches], 1)?.add(&self.position_embedding)?;
        x = self.pre_layrnorm.forward(&x)?;
        for layer in &self.layers {
            x = layer.forward(&x)?;
        }
        let pooled = crate::ops::layout::narrow(&x, 1, 0, 1)?.reshape([n, width])?;
        self.post_layernorm.forward(&pooled)
    }
}
