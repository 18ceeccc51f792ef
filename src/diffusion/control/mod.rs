//! Attention control: every attention layer of the U-Net asks the active controller, before it
//! runs, whether it wants this call's probabilities. Where none does, the fused kernel runs and no
//! map exists; where one does, the probabilities [B, H, Lq, Lk] are materialised, handed to the
//! controller with the call's [`Site`], and what comes back multiplies V. Editing methods
//! (prompt-to-prompt, directed diffusion) are controllers on top of this one hook.
//!
//! An edit is described by an [`EditSpec`] and run by [`EditController`], built from the pieces
//! here: [`words`] (a prompt's words among its tokens), [`replace`] and [`align`] (the Replace and
//! Refine mappers, chosen in [`mapper`]), [`reweight`], [`directed`] (Directed Diffusion's box,
//! Gaussian and tokens), [`local_blend`], and [`steps`] (step windows from fractions). The map
//! edits themselves run as the WGSL kernels of [`crate::ops::attention_edit`].

pub mod align;
mod chain;
pub mod directed;
mod edit;
pub mod effective;
pub mod local_blend;
pub mod mapper;
pub mod replace;
pub mod reweight;
pub mod spec;
pub mod steps;
mod store;
pub mod words;

pub use chain::Chain;
pub use edit::{EditController, MAX_SELF_PIXELS};
pub use effective::EffectiveEdit;
pub use mapper::{MapperKind, TokenMap};
pub use spec::{BoundingBox, DirectedSpec, EditSpec, StructureMode};
pub use store::{AttentionStore, SiteKey, StoreFilter};
pub use words::{PromptTokens, Word};

use crate::diffusion::multi_head::{merge_heads, Projections};
use crate::ops::attention::{attend, attention_probabilities};
use crate::{Result, Tensor};

/// Which part of the U-Net an attention layer sits in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Place {
    /// A down block (`down_blocks.{block}`).
    Down,
    /// The middle block (`mid_block`).
    Mid,
    /// An up block (`up_blocks.{block}`).
    Up,
}

/// Where an attention layer sits in the U-Net: block and transformer index within its place.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Location {
    /// Down, mid or up.
    pub place: Place,
    /// Index of the block within its place (0 for the middle block).
    pub block: usize,
    /// Index of the transformer within the block (`attentions.{layer}`).
    pub layer: usize,
}

/// One attention call as a controller sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Site {
    /// Sampling step, 0 = the first (noisiest).
    pub step: usize,
    /// Steps in the run.
    pub num_steps: usize,
    /// Place, block and transformer of the layer.
    pub at: Location,
    /// Cross-attention to the text (attn2) when true, self-attention (attn1) when false.
    pub cross: bool,
    /// Latent resolution (height, width) of the queries: Lq = h·w.
    pub res: (usize, usize),
    /// Attention heads.
    pub heads: usize,
    /// Batch index where the conditional half of the CFG batch starts (0 without guidance).
    pub cond_start: usize,
}

/// A controller of the U-Net's attention. The batch of the probabilities is the CFG batch
/// [unconditional..., conditional...]; controllers act on the conditional half.
pub trait AttentionControl {
    /// Whether this call's probabilities are needed; false keeps the fused path.
    fn wants(&self, site: &Site) -> bool;
    /// Reads or replaces the probabilities [B, H, Lq, Lk] of a wanted call; what is left in
    /// `probs` multiplies V.
    fn edit(&mut self, site: &Site, probs: &mut Tensor) -> Result<()>;
    /// Called after each sampling step with the new latents [B, 4, h, w] of every branch; a
    /// controller may replace them (LocalBlend writes the blended latents back) or fold this
    /// step's maps into a running store.
    fn end_step(&mut self, step: usize, latents: &mut Tensor) -> Result<()>;
}

/// The controller in force for one U-Net evaluation, with the step it belongs to.
pub struct AttentionHook<'a> {
    control: Option<&'a mut dyn AttentionControl>,
    step: usize,
    num_steps: usize,
    cond_start: usize,
}

impl<'a> AttentionHook<'a> {
    /// No controller: every layer takes the fused path.
    pub fn none() -> Self {
        Self { control: None, step: 0, num_steps: 1, cond_start: 0 }
    }

    /// `control` asked at step `step` of `num_steps`, on a batch whose conditional half starts at
    /// `cond_start`.
    pub fn new(
        control: Option<&'a mut dyn AttentionControl>,
        step: usize,
        num_steps: usize,
        cond_start: usize,
    ) -> Self {
        Self { control, step, num_steps, cond_start }
    }

    /// Whether a controller is attached (it may want probabilities at any layer).
    pub fn has_control(&self) -> bool {
        self.control.is_some()
    }

    /// The site of a call at `at`.
    pub fn site(&self, at: Location, cross: bool, res: (usize, usize), heads: usize) -> Site {
        Site { step: self.step, num_steps: self.num_steps, at, cross, res, heads, cond_start: self.cond_start }
    }

    /// Multi-head attention of projections q [B, Lq, H·D], k and v [B, Lk, H·D] at `site`, giving
    /// [B, Lq, H·D]: fused unless the controller wants the probabilities.
    pub fn attend(&mut self, site: &Site, q: &Tensor, k: &Tensor, v: &Tensor) -> Result<Tensor> {
        match self.control.as_deref_mut() {
            Some(control) if control.wants(site) => {
                let projections = Projections::new(q, k, v, site.heads)?;
                let input = projections.input(false);
                let mut probs = attention_probabilities(&input)?;
                control.edit(site, &mut probs)?;
                merge_heads(&attend(&probs, &input.value, projections.head_dim)?)
            }
            _ => crate::diffusion::multi_head::multi_head_attention(q, k, v, site.heads, false),
        }
    }
}
