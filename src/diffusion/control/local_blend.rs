//! LocalBlend: the target changes only where the blend words attend. Their cross-attention maps at
//! the smallest resolution outside the middle block (at SD 1.x's 64×64 latents, 16×16: down block
//! 2's two layers and up block 1's three) are summed over the words' tokens, the heads, the
//! layers and the steps so far; from step int(0.2 · S) on, each target's latents are pulled back
//! to the source's outside the union of both masks after every step. The sums read the maps of
//! the current run as the U-Net used them, i.e. after this controller's own edit (as in the
//! reference code, whose store holds the tensor it then edits in place). Dividing by the maximum
//! makes a sum and a mean equivalent, so no layer or head count is kept.

use std::collections::BTreeMap;

use super::steps::fraction_of;
use super::words::PromptTokens;
use super::{Place, Site};
use crate::diffusion::config::UNetConfig;
use crate::diffusion::tokenizer::CONTEXT_LENGTH;
use crate::diffusion::DiffusionError;
use crate::ops::attention_edit::{blend_accumulate, local_blend};
use crate::{Error, Gpu, Result, Tensor};

/// Mask threshold on the map divided by its maximum.
pub const THRESHOLD: f32 = 0.3;
/// The blend starts at int(START · S).
pub const START: f32 = 0.2;
/// Queries of the largest map summed (the reference store keeps maps of at most 32×32).
const MAX_PIXELS: usize = 32 * 32;

/// Why a run cannot blend: the U-Net has no map LocalBlend reads at this size.
const NO_MAPS: &str = "the U-Net gives no cross-attention maps outside its middle block of at most 32x32 queries \
                       at this size; drop the blend words for this model, or edit smaller images";

/// Whether a U-Net of `config` gives LocalBlend's maps on latents of `latent` (height, width):
/// cross-attention outside the middle block at a level of at most 32×32 queries. Down block i
/// and up block `levels - 1 - i` run at the latents halved i times.
pub fn finds_maps(config: &UNetConfig, latent: (usize, usize)) -> bool {
    let levels = config.down_block_types.len();
    let down = config.down_block_types.iter().enumerate().filter(|(_, kind)| kind.has_attention()).map(|(i, _)| i);
    let up =
        config.up_block_types.iter().enumerate().filter(|(_, kind)| kind.has_attention()).map(|(i, _)| levels - 1 - i);
    down.chain(up).any(|level| (latent.0 >> level) * (latent.1 >> level) <= MAX_PIXELS)
}

/// [`finds_maps`] as a check before a run: the error a blend would otherwise meet at its start
/// step, after the inversion and the first steps.
pub fn check_maps(config: &UNetConfig, latent: (usize, usize)) -> Result<()> {
    if finds_maps(config, latent) {
        Ok(())
    } else {
        Err(Error::InvalidArgument { op: "LocalBlend", why: format!("{NO_MAPS} ({}x{} latents)", latent.0, latent.1) })
    }
}

/// LocalBlend's state over one run.
pub struct LocalBlend {
    /// [P, 77]: 1 at the blend words' tokens of each prompt (source first).
    weights: Tensor,
    /// Per prompt (source first), the blend words' token positions.
    positions: Vec<Vec<usize>>,
    /// Running sums [P, h·w] per map resolution (h, w).
    sums: BTreeMap<(usize, usize), Tensor>,
    /// First step that blends.
    start: usize,
}

impl LocalBlend {
    /// Blending by `words` over `prompts` (source first) in a run of `num_steps`. Each word must
    /// occur in at least one prompt; a prompt with none of them adds nothing to the mask.
    pub fn new(
        gpu: &Gpu,
        words: &[String],
        prompts: &[PromptTokens],
        num_steps: usize,
    ) -> Result<Self, DiffusionError> {
        let mut positions = vec![Vec::new(); prompts.len()];
        for word in words {
            let found: Vec<Vec<usize>> =
                prompts.iter().map(|p| p.positions_of(word, "blend").unwrap_or_default()).collect();
            if found.iter().all(Vec::is_empty) {
                return Err(DiffusionError::UnknownWord {
                    setting: "blend",
                    word: word.clone(),
                    prompt: prompts.iter().map(|p| p.prompt.as_str()).collect::<Vec<_>>().join(" | "),
                    words: prompts.iter().flat_map(|p| p.words.iter().map(|w| w.text.clone())).collect(),
                });
            }
            for (prompt, found) in positions.iter_mut().zip(found) {
                prompt.extend(found);
            }
        }
        for prompt in &mut positions {
            prompt.sort_unstable();
            prompt.dedup();
        }
        let mut weights = vec![0.0f32; prompts.len() * CONTEXT_LENGTH];
        for (p, prompt) in positions.iter().enumerate() {
            prompt.iter().for_each(|&position| weights[p * CONTEXT_LENGTH + position] = 1.0);
        }
        let weights = Tensor::from_f32(gpu, &weights, [prompts.len(), CONTEXT_LENGTH])?;
        Ok(Self { weights, positions, sums: BTreeMap::new(), start: fraction_of(START, num_steps) })
    }

    /// Per prompt (source first), the token positions whose maps make the mask.
    pub fn positions(&self) -> &[Vec<usize>] {
        &self.positions
    }

    /// The first step after which latents are blended.
    pub fn start_step(&self) -> usize {
        self.start
    }

    /// Cross-attention maps outside the middle block, of at most 32×32 queries.
    pub fn wants(&self, site: &Site) -> bool {
        site.cross && site.at.place != Place::Mid && site.res.0 * site.res.1 <= MAX_PIXELS
    }

    /// Adds this call's conditional maps to the running sum of its resolution.
    pub fn accumulate(&mut self, site: &Site, probs: &Tensor) -> Result<()> {
        let prompts = self.weights.dims()[0];
        let sums = match self.sums.remove(&site.res) {
            Some(sums) => sums,
            None => Tensor::zeros(probs.gpu(), [prompts, site.res.0 * site.res.1], crate::DType::F32)?,
        };
        let sums = blend_accumulate(&sums, probs, site.cond_start, &self.weights)?;
        self.sums.insert(site.res, sums);
        Ok(())
    }

    /// After step `step`: blends the latents [P, C, H, W] from the start step on, with the maps of
    /// the smallest resolution summed (a quarter of the latents' in SD 1.x).
    pub fn end_step(&mut self, step: usize, latents: &mut Tensor) -> Result<()> {
        if step < self.start {
            return Ok(());
        }
        if latents.rank() != 4 {
            return Err(Error::InvalidArgument {
                op: "LocalBlend",
                why: format!("latents must be [P, C, H, W], got {}", latents.shape()),
            });
        }
        let (map, sums) = self
            .sums
            .iter()
            .min_by_key(|((h, w), _)| h * w)
            .ok_or_else(|| Error::InvalidArgument { op: "LocalBlend", why: NO_MAPS.into() })?;
        *latents = local_blend(latents, sums, *map, THRESHOLD)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diffusion::config::{DownBlockType, UpBlockType};

    /// SD 1.x's U-Net cut to two levels with cross-attention only at the first, as the tiny test
    /// models have it.
    fn first_level_only() -> UNetConfig {
        UNetConfig {
            down_block_types: vec![DownBlockType::CrossAttnDownBlock2D, DownBlockType::DownBlock2D],
            up_block_types: vec![UpBlockType::UpBlock2D, UpBlockType::CrossAttnUpBlock2D],
            block_out_channels: vec![32, 64],
            attention_heads: vec![2, 2],
            ..UNetConfig::sd_v1_5()
        }
    }

    #[test]
    fn maps_are_found_where_a_cross_attention_level_has_at_most_32x32_queries() {
        let sd = UNetConfig::sd_v1_5();
        assert!(finds_maps(&sd, (64, 64)), "512 px: down block 2 at 16x16");
        assert!(finds_maps(&sd, (128, 128)), "1024 px: down block 2 at 32x32");
        assert!(!finds_maps(&sd, (256, 256)), "2048 px: down block 2 at 64x64, the smallest level with attention");
        let tiny = first_level_only();
        assert!(finds_maps(&tiny, (32, 32)) && finds_maps(&tiny, (16, 48)));
        assert!(!finds_maps(&tiny, (64, 64)) && !finds_maps(&tiny, (32, 40)));
        let message = check_maps(&tiny, (64, 64)).unwrap_err().to_string();
        assert!(message.contains("drop the blend words") && message.contains("64x64 latents"), "{message}");
    }
}
