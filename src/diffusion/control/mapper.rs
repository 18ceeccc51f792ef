//! How a target prompt's tokens read the source prompt's cross-attention maps: a weight per
//! (source token, target token) pair and, per target token, whether it takes the mapped maps at
//! all (alpha 1) or keeps its own (alpha 0).

use crate::diffusion::tokenizer::CONTEXT_LENGTH;

/// Which mapper an edit uses for a target prompt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MapperKind {
    /// Word-to-word replacement (the prompts have the same number of words).
    Replace,
    /// Token alignment (the word counts differ: words were added or removed).
    Refine,
}

/// The mapping of one target prompt: the replaced map of target token n is
/// `Σ_w source_map[w] · weights[w · 77 + n]`, blended with its own as
/// `alpha[n] · replaced + (1 − alpha[n]) · own`.
#[derive(Debug, Clone, PartialEq)]
pub struct TokenMap {
    /// Which mapper built it.
    pub kind: MapperKind,
    /// [77 source, 77 target], row-major.
    pub weights: Vec<f32>,
    /// 77 values: 1 where the target token takes the mapped maps, 0 where it keeps its own.
    pub alpha: Vec<f32>,
}

impl TokenMap {
    /// Nothing mapped yet: every weight and alpha 0.
    pub(super) fn empty(kind: MapperKind) -> Self {
        Self { kind, weights: vec![0.0; CONTEXT_LENGTH * CONTEXT_LENGTH], alpha: vec![0.0; CONTEXT_LENGTH] }
    }

    /// Target token `target` reads source token `source` with `weight`.
    pub(super) fn link(&mut self, source: usize, target: usize, weight: f32) {
        self.weights[source * CONTEXT_LENGTH + target] = weight;
        self.alpha[target] = 1.0;
    }
}
