//! Prompt-to-prompt's Reweight: the target's maps of chosen words' tokens multiplied by a weight,
//! on top of the replacement, while cross-attention replacement is active.

use super::words::PromptTokens;
use crate::diffusion::tokenizer::CONTEXT_LENGTH;
use crate::diffusion::{DiffusionError, Result};

/// The factor on each of the target's 77 token maps: `weight` at every token of every occurrence
/// of each word, 1 elsewhere. An absent word is an error naming the prompt's words.
pub fn token_weights(target: &PromptTokens, reweight: &[(String, f32)]) -> Result<Vec<f32>> {
    let mut weights = vec![1.0; CONTEXT_LENGTH];
    for (word, weight) in reweight {
        if !weight.is_finite() {
            return Err(DiffusionError::NotFinite { name: format!("the reweight of {word:?}"), value: *weight });
        }
        for position in target.positions_of(word, "reweight")? {
            weights[position] = *weight;
        }
    }
    Ok(weights)
}
