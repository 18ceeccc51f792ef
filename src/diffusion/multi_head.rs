//! Multi-head attention on [B, L, H·D] projections: the one place where the heads are read in
//! place, shared by the text encoder, the VAE and the U-Net's attention hook.

use crate::ops::attention::{
    attend, attention_fused_merged, attention_probabilities, AttentionInput, HeadLayout, Heads, MAP_BLOCK_BYTES,
    MAX_HEAD_DIM,
};
use crate::ops::layout::{concat, narrow, permute};
use crate::{Result, Tensor};

/// Multi-head attention without a controller (text encoder, VAE): q [B, Lq, H·D], k and v
/// [B, Lk, H·D] to [B, Lq, H·D]; fused where the head width allows, materialised otherwise.
pub fn multi_head_attention(q: &Tensor, k: &Tensor, v: &Tensor, heads: usize, causal: bool) -> Result<Tensor> {
    multi_head_attention_in_blocks(q, k, v, heads, causal, MAP_BLOCK_BYTES)
}

/// [`multi_head_attention`] whose materialised path (heads wider than the fused kernel takes,
/// such as the VAE's single 512-wide head) runs by blocks of queries whose [B, H, rows, Lk]
/// map takes at most `block_bytes`: four 512 px images' VAE maps take 256 MiB whole, above the
/// software adapter's 128 MiB binding limit. Causal calls run whole (their query positions
/// matter).
pub fn multi_head_attention_in_blocks(
    q: &Tensor,
    k: &Tensor,
    v: &Tensor,
    heads: usize,
    causal: bool,
    block_bytes: usize,
) -> Result<Tensor> {
    let projections = Projections::new(q, k, v, heads)?;
    if projections.head_dim <= MAX_HEAD_DIM {
        return attention_fused_merged(&projections.input(causal));
    }
    let row_bytes = projections.batch * heads * projections.lk * std::mem::size_of::<f32>();
    let rows = if causal { projections.lq } else { (block_bytes / row_bytes.max(1)).clamp(1, projections.lq.max(1)) };
    let materialised = |projections: &Projections<'_>| -> Result<Tensor> {
        let input = projections.input(causal);
        merge_heads(&attend(&attention_probabilities(&input)?, &input.value, projections.head_dim)?)
    };
    if rows >= projections.lq {
        return materialised(&projections);
    }
    let blocks = (0..projections.lq)
        .step_by(rows)
        .map(|start| {
            let block = narrow(q, 1, start, rows.min(projections.lq - start))?;
            materialised(&Projections::new(&block, k, v, heads)?)
        })
        .collect::<Result<Vec<Tensor>>>()?;
    concat(&blocks.iter().collect::<Vec<_>>(), 1)
}

/// Three [B, L, H·D] projections read as heads in place.
pub(crate) struct Projections<'a> {
    q: &'a Tensor,
    k: &'a Tensor,
    v: &'a Tensor,
    batch: usize,
    heads: usize,
    pub(crate) head_dim: usize,
    lq: usize,
    lk: usize,
}

impl<'a> Projections<'a> {
    pub(crate) fn new(q: &'a Tensor, k: &'a Tensor, v: &'a Tensor, heads: usize) -> Result<Self> {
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

    pub(crate) fn input(&self, causal: bool) -> AttentionInput<'a> {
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
pub(crate) fn merge_heads(out: &Tensor) -> Result<Tensor> {
    let [b, h, l, d] = [out.dims()[0], out.dims()[1], out.dims()[2], out.dims()[3]];
    permute(out, &[0, 2, 1, 3])?.reshape([b, l, h * d])
}
