//! Prompt-to-prompt's Replace mapper: the prompts have the same number of words, and word k of
//! the target reads word k of the source. Words of equal token length map token to token; a word
//! whose token count changed gives each of its target tokens the sum of the source word's maps
//! weighted 1/len (len = the target word's token count). The start token maps to itself, and the
//! end-of-text padding after the words maps in order, shifted by the difference in length (the
//! last source position serves where the source runs out).

use super::mapper::{MapperKind, TokenMap};
use super::words::PromptTokens;
use crate::diffusion::tokenizer::CONTEXT_LENGTH;
use crate::diffusion::{DiffusionError, Result};

/// The Replace mapping of `target` onto `source`; errors when their word counts differ.
pub fn replace_map(source: &PromptTokens, target: &PromptTokens) -> Result<TokenMap> {
    if source.words.len() != target.words.len() {
        return Err(DiffusionError::WordCount {
            source_prompt: source.prompt.clone(),
            target_prompt: target.prompt.clone(),
            source_words: source.words.len(),
            target_words: target.words.len(),
        });
    }
    let mut map = TokenMap::empty(MapperKind::Replace);
    map.link(0, 0, 1.0);
    for (from, to) in source.words.iter().zip(&target.words) {
        let (from, to) = (from.positions.clone(), to.positions.clone());
        if from.len() == to.len() {
            from.zip(to).for_each(|(s, t)| map.link(s, t, 1.0));
        } else {
            let weight = 1.0 / to.len() as f32;
            for t in to {
                from.clone().for_each(|s| map.link(s, t, weight));
            }
        }
    }
    for t in target.eos..CONTEXT_LENGTH {
        map.link((source.eos + t - target.eos).min(CONTEXT_LENGTH - 1), t, 1.0);
    }
    Ok(map)
}
