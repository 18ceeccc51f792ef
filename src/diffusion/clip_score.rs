//! The CLIP-score reward (the paper's baseline): the cosine similarity of each observation and the
//! task prompt, for a batch of frames already on the GPU. The frames go through the folder's
//! preprocessing as GPU matrix products: the resize and centre crop as one [S, H] matrix on the
//! rows and one [W, S] on the columns, holding PIL's bicubic weights (without PIL's rounding to
//! u8 after each pass, so values differ from [`ClipModel::pixel_values`] by up to about one grey
//! level), then the rescale and normalisation as one affine map per channel.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::sync::Arc;

use crate::autograd::no_grad;
use crate::diffusion::clip::ClipModel;
use crate::diffusion::clip_preprocess::{resample_matrix, shortest_edge_size};
use crate::diffusion::DiffusionError;
use crate::ops::matmul::matmul;
use crate::{Error, Result, Tensor};

/// Scores frames against one prompt with a [`ClipModel`] (shared, so that one loaded model can
/// score several prompts).
pub struct ClipScorer {
    model: Arc<ClipModel>,
    /// The prompt's unit text embedding [projection_dim, 1].
    text: Tensor,
    /// Per channel, the factor and offset of the rescale and normalisation, [1, 3, 1, 1] each.
    affine: (Tensor, Tensor),
    /// The (rows, columns) matrices per frame size (height, width), made on first use.
    resize: RefCell<BTreeMap<(usize, usize), (Tensor, Tensor)>>,
}

impl ClipScorer {
    /// A scorer of `prompt` with `model`.
    pub fn new(model: Arc<ClipModel>, prompt: &str) -> Result<Self, DiffusionError> {
        let gpu = model.gpu();
        let embeds = model.text_embeds(&model.token_ids(&[prompt.to_string()])?)?.to_vec_f32()?;
        let norm = embeds.iter().map(|v| v * v).sum::<f32>().sqrt();
        let unit: Vec<f32> = embeds.iter().map(|v| v / norm).collect();
        let text = Tensor::from_f32(gpu, &unit, [unit.len(), 1])?;
        let p = model.preprocess();
        let scale: Vec<f32> = (0..3).map(|c| p.rescale as f32 / p.std[c]).collect();
        let shift: Vec<f32> = (0..3).map(|c| -p.mean[c] / p.std[c]).collect();
        let affine = (Tensor::from_f32(gpu, &scale, [1, 3, 1, 1])?, Tensor::from_f32(gpu, &shift, [1, 3, 1, 1])?);
        Ok(Self { model, text, affine, resize: RefCell::new(BTreeMap::new()) })
    }

    /// The cosine similarity [N] of each frame of `frames` [N, 3, H, W] (values 0 to 255, as
    /// [`crate::ops::layout::unpack_u8`] gives them) with the prompt.
    pub fn cosines(&self, frames: &Tensor) -> Result<Tensor> {
        let d = frames.dims();
        if d.len() != 4 || d[1] != 3 {
            return Err(Error::InvalidArgument {
                op: "CLIP score",
                why: format!("frames must be [N, 3, H, W] RGB; got {}", frames.shape()),
            });
        }
        let (n, h, w) = (d[0], d[2], d[3]);
        let (rows, columns) = self.matrices(h, w)?;
        no_grad(|| {
            let resized = matmul(&rows, &matmul(frames, &columns)?)?;
            let pixels = resized.mul(&self.affine.0)?.add(&self.affine.1)?;
            let embeds = self.model.image_embeds(&pixels)?;
            let norms = embeds.square()?.sum(-1, true)?.sqrt()?;
            matmul(&embeds.div(&norms)?, &self.text)?.reshape([n])
        })
    }

    /// The rows [S, H] and columns [W, S] matrices for frames of `h` × `w`, made once per size.
    fn matrices(&self, h: usize, w: usize) -> Result<(Tensor, Tensor)> {
        if let Some(found) = self.resize.borrow().get(&(h, w)) {
            return Ok(found.clone());
        }
        let p = self.model.preprocess();
        let (rw, rh) = p.shortest_edge.map_or((w, h), |edge| shortest_edge_size(w, h, edge));
        let (ch, cw) = p.crop.unwrap_or((rh, rw));
        if ch > rh || cw > rw {
            return Err(Error::InvalidArgument {
                op: "CLIP score",
                why: format!("the crop {ch}×{cw} is larger than the frames resized to {rh}×{rw}"),
            });
        }
        let (top, left) = ((rh - ch) / 2, (rw - cw) / 2);
        let gpu = self.model.gpu();
        let rows = resample_matrix(h, rh)[top * h..(top + ch) * h].to_vec();
        let across = resample_matrix(w, rw);
        let mut columns = vec![0.0f32; w * cw];
        for j in 0..cw {
            for x in 0..w {
                columns[x * cw + j] = across[(left + j) * w + x];
            }
        }
        let matrices = (Tensor::from_f32(gpu, &rows, [ch, h])?, Tensor::from_f32(gpu, &columns, [w, cw])?);
        self.resize.borrow_mut().insert((h, w), matrices.clone());
        Ok(matrices)
    }
}
