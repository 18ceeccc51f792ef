//! transformers `CLIPModel`: the text and vision towers with their projections into one
//! embedding space, loaded from a folder as `save_pretrained` writes it (config.json,
//! model.safetensors, preprocessor_config.json, and the tokenizer as vocab.json + merges.txt or
//! tokenizer.json). Scores an image against a prompt as transformers does: both embeddings
//! normalised, their cosine times `exp(logit_scale)`.

use std::path::Path;

use crate::autograd::no_grad;
use crate::diffusion::clip_preprocess::pixel_values;
use crate::diffusion::clip_text::ClipTextModel;
use crate::diffusion::clip_vision::ClipVisionModel;
use crate::diffusion::config::clip::read_clip_folder;
use crate::diffusion::config::{ClipConfig, Preprocess, TextPooling};
use crate::diffusion::image::RgbImage;
use crate::diffusion::tokenizer::{ClipTokenizer, CONTEXT_LENGTH};
use crate::diffusion::DiffusionError;
use crate::nn::{read_tensors, GpuWeights, Linear, WeightStore, Weights};
use crate::ops::layout::{concat, narrow};
use crate::{Gpu, Result, Tensor};

/// The weight file of a `CLIPModel` folder.
const WEIGHTS: &str = "model.safetensors";

/// A loaded `CLIPModel` with its tokenizer and preprocessing.
pub struct ClipModel {
    gpu: Gpu,
    config: ClipConfig,
    preprocess: Preprocess,
    tokenizer: ClipTokenizer,
    text_model: ClipTextModel,
    vision_model: ClipVisionModel,
    text_projection: Linear,
    visual_projection: Linear,
    logit_scale: f32,
}

/// Every image against every prompt.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClipScores {
    /// [images][prompts]: the cosine times exp(logit_scale), as transformers' `logits_per_image`.
    pub logits_per_image: Vec<Vec<f32>>,
    /// [images][prompts]: the cosine similarity of the two embeddings.
    pub cosine: Vec<Vec<f32>>,
}

impl ClipModel {
    /// Loads the folder `dir` onto `gpu`. Keys the model does not use are an error (the config
    /// describes another model than the weights).
    pub fn load(gpu: &Gpu, dir: &Path) -> Result<Self, DiffusionError> {
        let (config, preprocess) = read_clip_folder(dir)?;
        let tokenizer = ClipTokenizer::from_dir(dir)?;
        let path = dir.join(WEIGHTS);
        let mut store = WeightStore::new("CLIP", &path);
        for (name, tensor) in read_tensors(&path, |key| !key.ends_with("position_ids"))?.tensors {
            store.insert(name, tensor)?;
        }
        let mut source = GpuWeights::new(gpu, store);
        let mut w = Weights::new(&mut source);
        let (text_width, vision_width) = (config.text.hidden_size, config.vision.hidden_size);
        let text_model = ClipTextModel::new(&mut w.at("text_model"), &config.text)?;
        let vision_model = ClipVisionModel::new(&mut w.at("vision_model"), &config.vision)?;
        let text_projection = Linear::load(&mut w.at("text_projection"), text_width, config.projection_dim, false)?;
        let visual_projection =
            Linear::load(&mut w.at("visual_projection"), vision_width, config.projection_dim, false)?;
        let logit_scale = w.get("logit_scale", &[])?.to_vec_f32()?[0];
        let unused: Vec<&str> = source.store().keys().collect();
        if !unused.is_empty() {
            return Err(DiffusionError::Request {
                what: "--model",
                message: format!(
                    "{} holds weights the config does not use ({}); the config.json belongs to another model",
                    path.display(),
                    unused.join(", ")
                ),
            });
        }
        Ok(Self {
            gpu: gpu.clone(),
            config,
            preprocess,
            tokenizer,
            text_model,
            vision_model,
            text_projection,
            visual_projection,
            logit_scale,
        })
    }

    /// The GPU the model lives on.
    pub fn gpu(&self) -> &Gpu {
        &self.gpu
    }

    /// The validated config.
    pub fn config(&self) -> &ClipConfig {
        &self.config
    }

    /// The folder's preprocessing.
    pub fn preprocess(&self) -> &Preprocess {
        &self.preprocess
    }

    /// exp(logit_scale): the factor from cosines to logits.
    pub fn logit_factor(&self) -> f32 {
        self.logit_scale.exp()
    }

    /// The 77 token ids of each prompt, padded with the end token.
    pub fn token_ids(&self, prompts: &[String]) -> Result<Vec<Vec<u32>>, DiffusionError> {
        prompts.iter().map(|p| Ok(self.tokenizer.encode(p)?.ids)).collect()
    }

    /// The pixel values [N, 3, S, S] the folder's preprocessing makes of `images`.
    pub fn pixel_values(&self, images: &[RgbImage]) -> Result<Tensor, DiffusionError> {
        let size = self.config.vision.image_size;
        let mut values = Vec::with_capacity(images.len() * 3 * size * size);
        for image in images {
            values.extend(pixel_values(image, &self.preprocess)?);
        }
        if values.len() != images.len() * 3 * size * size {
            return Err(DiffusionError::Request {
                what: "preprocessor_config.json",
                message: format!("its crop is not the vision tower's {size}×{size} input; give the folder's own"),
            });
        }
        Ok(Tensor::from_f32(&self.gpu, &values, [images.len(), 3, size, size])?)
    }

    /// The projected text embeddings [P, projection_dim] of token ids (77 per prompt), from the
    /// end token's state as transformers pools it.
    pub fn text_embeds(&self, ids: &[Vec<u32>]) -> Result<Tensor> {
        no_grad(|| {
            let flat: Vec<u32> = ids.iter().flatten().copied().collect();
            let hidden = self.text_model.forward(&Tensor::from_u32(&self.gpu, &flat, [ids.len(), CONTEXT_LENGTH])?)?;
            let rows = ids
                .iter()
                .enumerate()
                .map(|(p, row)| narrow(&narrow(&hidden, 0, p, 1)?, 1, pooled_position(row, self.config.pooling), 1))
                .collect::<Result<Vec<_>>>()?;
            let pooled =
                concat(&rows.iter().collect::<Vec<_>>(), 0)?.reshape([ids.len(), self.config.text.hidden_size])?;
            self.text_projection.forward(&pooled)
        })
    }

    /// The projected image embeddings [N, projection_dim] of pixel values [N, 3, S, S].
    pub fn image_embeds(&self, pixels: &Tensor) -> Result<Tensor> {
        no_grad(|| self.visual_projection.forward(&self.vision_model.forward(pixels)?))
    }

    /// Every image against every prompt.
    pub fn score(&self, images: &[RgbImage], prompts: &[String]) -> Result<ClipScores, DiffusionError> {
        let image = unit_rows(&self.image_embeds(&self.pixel_values(images)?)?)?;
        let text = unit_rows(&self.text_embeds(&self.token_ids(prompts)?)?)?;
        let cosine: Vec<Vec<f32>> =
            image.iter().map(|i| text.iter().map(|t| i.iter().zip(t).map(|(a, b)| a * b).sum()).collect()).collect();
        let factor = self.logit_factor();
        let logits_per_image = cosine.iter().map(|row| row.iter().map(|c| c * factor).collect()).collect();
        Ok(ClipScores { logits_per_image, cosine })
    }
}

/// The token position whose state is the pooled text output.
pub fn pooled_position(ids: &[u32], pooling: TextPooling) -> usize {
    match pooling {
        TextPooling::LargestId => {
            let largest = ids.iter().copied().max().unwrap_or(0);
            ids.iter().position(|&id| id == largest).unwrap_or(0)
        }
        TextPooling::FirstId(eos) => ids.iter().position(|&id| id == eos).unwrap_or(ids.len().saturating_sub(1)),
    }
}

/// The rows of `x` [N, D] each divided by its norm, on the CPU.
fn unit_rows(x: &Tensor) -> Result<Vec<Vec<f32>>> {
    let width = x.dims()[1];
    Ok(x.to_vec_f32()?
        .chunks(width)
        .map(|row| {
            let norm = row.iter().map(|v| v * v).sum::<f32>().sqrt();
            row.iter().map(|v| v / norm).collect()
        })
        .collect())
}
