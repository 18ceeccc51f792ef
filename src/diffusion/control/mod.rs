//! Attention control: every attention layer of the U-Net asks the active controller, before it
//! runs, whether it wants this call's probabilities. Where none does, the fused kernel runs and no
//! map exists; where one does, the probabilities [B, H, Lq, Lk] are materialised, handed to the
//! controller with the call's [`Site`], and what comes back multiplies V. Editing methods
//! (prompt-to-prompt, directed diffusion) are controllers on top of this one hook.

mod chain;
mod store;

pub use chain::Chain;
pub use store::{AttentionStore, SiteKey, StoreFilter};

use crate::ops::attention::{
    attend, attention_fused, attention_probabilities, AttentionInput, HeadLayout, Heads, MAX_HEAD_DIM,
};
use crate::ops::layout::permute;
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
    /// Down, mid or up.
    pub place: Place,
    /// Block index within its place.
    pub block: usize,
    /// Transformer index within the block.
    pub layer: usize,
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
    /// Called after each sampling step with the new latents (e.g. to blend them or to fold this
    /// step's maps into a running store).
    fn end_step(&mut self, step: usize, latents: &Tensor) -> Result<()>;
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

    /// The site of a call at `at`.
    pub fn site(&self, at: Location, cross: bool, res: (usize, usize), heads: usize) -> Site {
        Site {
            step: self.step,
            num_steps: self.num_steps,
            place: at.place,
            block: at.block,
            layer: at.layer,
            cross,
            res,
            heads,
            cond_start: self.cond_start,
        }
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
            _ => multi_head_attention(q, k, v, site.heads, false),
        }
    }
}

/// Multi-head attention without a controller (text encoder, VAE): q [B, Lq, H·D], k and v
/// [B, Lk, H·D] to [B, Lq, H·D]; fused where the head width allows, materialised otherwise.
pub fn multi_head_attention(q: &Tensor, k: &Tensor, v: &Tensor, heads: usize, causal: bool) -> Result<Tensor> {
    let projections = Projections::new(q, k, v, heads)?;
    let input = projections.input(causal);
    let out = if projections.head_dim <= MAX_HEAD_DIM {
        attention_fused(&input)?
    } else {
        attend(&attention_probabilities(&input)?, &input.value, projections.head_dim)?
    };
    merge_heads(&out)
}

/// Three [B, L, H·D] projections read as heads in place.
struct Projections<'a> {
    q: &'a Tensor,
    k: &'a Tensor,
    v: &'a Tensor,
    batch: usize,
    heads: usize,
    head_dim: usize,
    lq: usize,
    lk: usize,
}

impl<'a> Projections<'a> {
    fn new(q: &'a Tensor, k: &'a Tensor, v: &'a Tensor, heads: usize) -> Result<Self> {
        let (qd, kd) = (q.dims(), k.dims());
        if qd.len() != 3
            || kd.len() != 3
            || heads == 0
            || qd[2] % heads != 0
            || kd[2] != qd[2]
            || v.dims() != kd
            || kd[0] != qd[0]
        {
            return Err(crate::Error::ShapeMismatch {
                op: "multi-head attention",
                lhs: q.shape().clone(),
                rhs: k.shape().clone(),
                why: format!("q must be [B, Lq, H·D] and k, v [B, Lk, H·D] with H = {heads} dividing the width"),
            });
        }
        Ok(Self { q, k, v, batch: qd[0], heads, head_dim: qd[2] / heads, lq: qd[1], lk: kd[1] })
    }

    fn input(&self, causal: bool) -> AttentionInput<'a> {
        let heads = |tensor: &'a Tensor, len: usize| Heads {
            tensor,
            layout: HeadLayout::blhd(self.heads, len, self.head_dim),
            len,
        };
        AttentionInput {
            batch: self.batch,
            heads: self.heads,
            head_dim: self.head_dim,
            query: heads(self.q, self.lq),
            key: heads(self.k, self.lk),
            value: heads(self.v, self.lk),
            scale: 1.0 / (self.head_dim as f32).sqrt(),
            mask: None,
            causal,
        }
    }
}

/// [B, H, L, D] to [B, L, H·D].
fn merge_heads(out: &Tensor) -> Result<Tensor> {
    let [b, h, l, d] = [out.dims()[0], out.dims()[1], out.dims()[2], out.dims()[3]];
    permute(out, &[0, 2, 1, 3])?.reshape([b, l, h * d])
}
