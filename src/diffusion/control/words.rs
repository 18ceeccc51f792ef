//! A prompt's words and the token positions each became, as prompt-to-prompt counts them: words
//! are split on whitespace, and since CLIP's pre-tokeniser never joins across whitespace, the
//! prompt's tokens are the words' tokens one after another, after the start token at position 0.

use std::ops::Range;

use crate::diffusion::tokenizer::{ClipTokenizer, TokenizedPrompt, CONTEXT_LENGTH};
use crate::diffusion::{DiffusionError, Result};

/// One whitespace-separated word of a prompt.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Word {
    /// The word as written.
    pub text: String,
    /// Its token positions among the 77 (empty when the prompt was cut off before it).
    pub positions: Range<usize>,
}

/// A prompt as the text encoder reads it, with its words located among the tokens.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PromptTokens {
    /// The prompt as given.
    pub prompt: String,
    /// Its 77 token ids (start token, tokens, end token, end-token padding).
    pub ids: Vec<u32>,
    /// Its words in order.
    pub words: Vec<Word>,
    /// The position of the first end-of-text token.
    pub eos: usize,
}

impl PromptTokens {
    /// Tokenizes `prompt` and each of its words.
    pub fn new(tokenizer: &ClipTokenizer, prompt: &str) -> Result<Self> {
        let encoded = tokenizer.encode(prompt)?;
        let eos = 1 + token_count(&encoded, tokenizer.eos_id()).min(CONTEXT_LENGTH - 2);
        let mut start = 1;
        let mut words = Vec::new();
        for text in prompt.split_whitespace() {
            let end = start + token_count(&tokenizer.encode(text)?, tokenizer.eos_id());
            words.push(Word { text: text.to_string(), positions: start.min(eos)..end.min(eos) });
            start = end;
        }
        Ok(Self { prompt: prompt.to_string(), ids: encoded.ids, words, eos })
    }

    /// The token positions of every occurrence of `word` in the prompt; `setting` names who asks,
    /// for the error when the word is absent or cut off.
    pub fn positions_of(&self, word: &str, setting: &'static str) -> Result<Vec<usize>> {
        let matches: Vec<&Word> = self.words.iter().filter(|w| w.text == word).collect();
        if matches.is_empty() {
            return Err(DiffusionError::UnknownWord {
                setting,
                word: word.to_string(),
                prompt: self.prompt.clone(),
                words: self.words.iter().map(|w| w.text.clone()).collect(),
            });
        }
        let positions: Vec<usize> = matches.iter().flat_map(|w| w.positions.clone()).collect();
        if positions.is_empty() {
            return Err(DiffusionError::WordTruncated { setting, word: word.to_string(), prompt: self.prompt.clone() });
        }
        Ok(positions)
    }
}

/// Tokens of an encoded text, without the start and end tokens and before any truncation.
fn token_count(encoded: &TokenizedPrompt, eos_id: u32) -> usize {
    match encoded.truncation {
        Some(truncation) => truncation.prompt_tokens,
        None => encoded.ids[1..].iter().position(|&id| id == eos_id).unwrap_or(CONTEXT_LENGTH - 1),
    }
}
