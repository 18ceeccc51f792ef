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
use crate::ops::layout::{concat, narrow};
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
    /// Whether `edit` at `site` treats every head alike, so that a map larger than one storage
    /// binding may come in groups of heads: one `edit` call per group, the site's `heads` the
    /// group's. A controller that keeps per-head maps leaves this false (the default).
    fn edits_heads_alike(&self, _site: &Site) -> bool {
        false
    }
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
    /// [B, Lq, H·D]: fused unless the controller wants the probabilities, which are then
    /// materialised in as few groups of heads as the storage binding limit allows where the
    /// controller edits heads alike (whole otherwise).
    pub fn attend(&mut self, site: &Site, q: &Tensor, k: &Tensor, v: &Tensor) -> Result<Tensor> {
        match self.control.as_deref_mut() {
            Some(control) if control.wants(site) => {
                let group = if control.edits_heads_alike(site) {
                    let per_head = (q.dims()[0] * q.dims()[1] * k.dims()[1] * q.dtype().size()) as u64;
                    heads_per_binding(q.gpu().limits().max_storage_buffer_binding_size, per_head, site.heads)
                } else {
                    site.heads
                };
                controlled_attention(control, site, [q, k, v], group)
            }
            _ => crate::diffusion::multi_head::multi_head_attention(q, k, v, site.heads, false),
        }
    }
}

/// The most of `heads` heads whose maps of `per_head` bytes each fit one binding of `limit`
/// bytes; at least one (a single head over the limit then fails where its map is made, naming
/// the limit).
fn heads_per_binding(limit: u64, per_head: u64, heads: usize) -> usize {
    (limit / per_head.max(1)).clamp(1, heads.max(1) as u64) as usize
}

/// Attention of projections `[q, k, v]` ([B, L, H·D]) whose probabilities `control` edits,
/// `group` heads at a time: each group's map [B, group, Lq, Lk] is materialised, edited with the
/// site's `heads` set to the group's, and multiplied into its values; [B, Lq, H·D] as one map
/// of every head gives it.
pub fn controlled_attention(
    control: &mut dyn AttentionControl,
    site: &Site,
    [q, k, v]: [&Tensor; 3],
    group: usize,
) -> Result<Tensor> {
    let heads = site.heads;
    if group == 0 || group >= heads {
        return edited_attention(control, site, [q, k, v]);
    }
    let width = q.dims()[2] / heads.max(1);
    let parts = (0..heads)
        .step_by(group)
        .map(|first| {
            let count = group.min(heads - first);
            let columns = |t: &Tensor| narrow(t, 2, first * width, count * width);
            let part = Site { heads: count, ..*site };
            edited_attention(control, &part, [&columns(q)?, &columns(k)?, &columns(v)?])
        })
        .collect::<Result<Vec<Tensor>>>()?;
    concat(&parts.iter().collect::<Vec<_>>(), 2)
}

/// One materialised map of `site.heads` heads, edited by `control`, times V.
fn edited_attention(control: &mut dyn AttentionControl, site: &Site, [q, k, v]: [&Tensor; 3]) -> Result<Tensor> {
    let projections = Projections::new(q, k, v, site.heads)?;
    let input = projections.input(false);
    let mut probs = attention_probabilities(&input)?;
    control.edit(site, &mut probs)?;
    merge_heads(&attend(&probs, &input.value, projections.head_dim)?)
}

#[cfg(test)]
mod tests {
    use super::heads_per_binding;

    #[test]
    fn heads_split_only_where_their_maps_outgrow_one_binding() {
        let limit = 128 << 20;
        // SD-1.5's 32 x 32 self-attention maps at f32: 32 MiB per head for 8 rows.
        let per_head = 8 * 1024 * 1024 * 4;
        assert_eq!(heads_per_binding(limit, per_head, 8), 4);
        assert_eq!(heads_per_binding(limit, per_head / 2, 8), 8, "8 heads of 16 MiB bind whole");
        assert_eq!(heads_per_binding(limit, 3 * per_head, 8), 1, "96 MiB heads one at a time");
        assert_eq!(heads_per_binding(limit, 5 * per_head, 8), 1, "a head over the limit stays whole");
    }
}
