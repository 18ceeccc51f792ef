//! The CLIP-score reward, the paper's baseline (its Table 2): an observation's reward is the
//! cosine similarity of its newest frame and the task prompt under a CLIP model, with nothing
//! trained. Used by `lfvoid train --reward clip` and `lfvoid reward-curve --clip-model`.

use std::path::Path;
use std::sync::Arc;

use super::error::{RlError, RlResult};
use super::reward::ObservationReward;
use crate::diffusion::clip::ClipModel;
use crate::diffusion::clip_score::ClipScorer;
use crate::ops::layout::unpack_u8;
use crate::Gpu;

/// Frames scored per forward pass of the vision tower.
const SCORE_ROWS: usize = 32;

/// A loaded CLIP model and prompt, scoring u8 frames.
pub struct ClipReward {
    scorer: ClipScorer,
    gpu: Gpu,
    /// Frames per observation of the stacks it rewards.
    frame_stack: usize,
}

impl ClipReward {
    /// Loads the transformers `CLIPModel` folder `dir` and embeds `prompt` once; it rewards
    /// observations of `frame_stack` frames.
    pub fn load(gpu: &Gpu, dir: &Path, prompt: &str, frame_stack: usize) -> RlResult<Self> {
        let clip_error = |source| RlError::Clip { path: dir.to_owned(), source: Box::new(source) };
        if prompt.trim().is_empty() {
            return Err(RlError::Run {
                path: dir.to_owned(),
                why: "the CLIP reward needs the task's prompt: pass --prompt \"...\"".into(),
            });
        }
        let model = ClipModel::load(gpu, dir).map_err(clip_error)?;
        let scorer = ClipScorer::new(Arc::new(model), prompt).map_err(clip_error)?;
        Ok(Self { scorer, gpu: gpu.clone(), frame_stack: frame_stack.max(1) })
    }

    /// The cosine of each frame of `frames` ([count, 3, H, W] bytes of `frame`) with the prompt.
    pub fn frame_scores(&self, frames: &[u8], frame: [usize; 3]) -> RlResult<Vec<f32>> {
        let frame_len: usize = frame.iter().product();
        let mut scores = Vec::with_capacity(frames.len() / frame_len.max(1));
        for chunk in frames.chunks(SCORE_ROWS * frame_len) {
            let pixels = unpack_u8(&self.gpu, chunk, [chunk.len() / frame_len, frame[0], frame[1], frame[2]])?;
            scores.extend(self.scorer.cosines(&pixels)?.to_vec_f32()?);
        }
        Ok(scores)
    }
}

impl ObservationReward for ClipReward {
    /// The score of each observation's newest frame.
    fn rewards(&self, stacks: &[u8], dims: [usize; 4]) -> RlResult<Vec<f32>> {
        let [n, c, h, w] = dims;
        let frame = [c / self.frame_stack, h, w];
        let (stack_len, frame_len) = (c * h * w, frame.iter().product::<usize>());
        let newest: Vec<u8> =
            stacks.chunks(stack_len).take(n).flat_map(|s| &s[stack_len - frame_len..]).copied().collect();
        self.frame_scores(&newest, frame)
    }
}
