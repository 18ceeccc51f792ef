//! The settings an edit runs with once its [`super::EditSpec`] is resolved against the tokenizer
//! and the step count: the step windows, mappers, token positions and constants the controllers
//! use. A goal set's manifest records them, so it says how each goal was made even where a
//! setting of the spec is not in force (cross replacement in a structure edit) or depends on the
//! prompt (the trailing tokens start at its end-of-text token).

use serde::Serialize;

use super::{MapperKind, StructureMode};

/// What an [`super::EditController`] does over a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum EffectiveEdit {
    /// A prompt-to-prompt appearance edit.
    Appearance(EffectiveAppearance),
    /// A Directed Diffusion structure edit (no other control runs).
    Structure(EffectiveStructure),
}

/// An appearance edit as it runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EffectiveAppearance {
    /// Replace or Refine per target prompt.
    pub mappers: Vec<MapperKind>,
    /// Cross-attention maps are replaced at steps 0 ≤ i < this.
    pub cross_replace_until: usize,
    /// Self-attention maps are injected at steps start ≤ i < end.
    pub self_inject: [usize; 2],
    /// Self-attention maps with more queries than this are never injected.
    pub max_self_pixels: usize,
    /// Per target prompt, the (token position, factor) pairs of the reweighting.
    pub reweight: Vec<Vec<(usize, f32)>>,
    /// LocalBlend, when blend words were given.
    pub blend: Option<EffectiveBlend>,
}

/// LocalBlend as it runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EffectiveBlend {
    /// The blend words.
    pub words: Vec<String>,
    /// Per prompt (source first), the token positions whose maps make the mask.
    pub positions: Vec<Vec<usize>>,
    /// The first step after which latents are blended.
    pub start_step: usize,
    /// The threshold on the mask divided by its maximum.
    pub threshold: f32,
}

/// A structure edit as it runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EffectiveStructure {
    /// P2P-DD or DD.
    pub mode: StructureMode,
    /// Replace or Refine per target prompt (the mapping of the source's maps under P2P-DD).
    pub mappers: Vec<MapperKind>,
    /// Directed Diffusion edits the steps 0 ≤ i < this.
    pub steps: usize,
    /// Per target prompt, the token positions strengthened: the chosen ones and the trailing
    /// end-of-text tokens.
    pub strengthened: Vec<Vec<usize>>,
    /// The factor on the strengthened maps inside the box at each edited step (0.5 · τ_i).
    pub strength: Vec<f32>,
    /// The factor on every other map entry.
    pub weaken: f32,
}
