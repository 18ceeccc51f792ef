//! The fused attention kernels' parameters and buffer bindings, mirrored by `AttentionParams` and
//! the bindings in attention.wgsl.

use bytemuck::{Pod, Zeroable};

use super::attention::AttentionInput;
use super::params::count;
use crate::Result;

/// Element strides of one [B, H, L, D] operand between batches, heads and rows (D contiguous).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct HeadStrides {
    batch: u32,
    head: u32,
    row: u32,
}

impl HeadStrides {
    fn new([batch, head, row]: [usize; 3]) -> Result<Self> {
        Ok(Self { batch: count(batch)?, head: count(head)?, row: count(row)? })
    }
}

/// The mask's strides broadcast to [B, H, Lq, Lk] (0 on repeated axes).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct MaskStrides {
    batch: u32,
    head: u32,
    query: u32,
    key: u32,
}

/// Every attention.wgsl kernel's parameters: the shapes, the scale, and the strides of Q, K, V,
/// the output O (unused by the backward kernels) and the mask.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct AttentionParams {
    batch: u32,
    heads: u32,
    q_len: u32,
    k_len: u32,
    head_dim: u32,
    scale: f32,
    q: HeadStrides,
    k: HeadStrides,
    v: HeadStrides,
    o: HeadStrides,
    mask: MaskStrides,
}

impl AttentionParams {
    /// The parameters of `input` with the output written through `o` strides and the mask read
    /// through `mask` strides.
    pub(super) fn new(input: &AttentionInput<'_>, o: [usize; 3], mask: [usize; 4]) -> Result<Self> {
        let [batch, head, query, key] = mask;
        Ok(Self {
            batch: count(input.batch)?,
            heads: count(input.heads)?,
            q_len: count(input.query.len)?,
            k_len: count(input.key.len)?,
            head_dim: count(input.head_dim)?,
            scale: input.scale,
            q: HeadStrides::new(input.query.layout.strides)?,
            k: HeadStrides::new(input.key.layout.strides)?,
            v: HeadStrides::new(input.value.layout.strides)?,
            o: HeadStrides::new(o)?,
            mask: MaskStrides { batch: count(batch)?, head: count(head)?, query: count(query)?, key: count(key)? },
        })
    }
}

/// attention.wgsl's buffer bindings; `KEY4` and `VALUE4` are vec4 views of the key and value.
pub(super) mod slot {
    pub(in crate::ops) const DST: u32 = 1;
    pub(in crate::ops) const QUERY: u32 = 2;
    pub(in crate::ops) const KEY: u32 = 3;
    pub(in crate::ops) const VALUE: u32 = 4;
    pub(in crate::ops) const MASK: u32 = 5;
    pub(in crate::ops) const KEY4: u32 = 6;
    pub(in crate::ops) const VALUE4: u32 = 7;
    pub(in crate::ops) const OUT_GRAD: u32 = 8;
    pub(in crate::ops) const ROW_STATS: u32 = 9;
}

#[cfg(test)]
mod tests {
    use super::super::attention::{
        ATTENTION_BACKWARD_KEY, ATTENTION_BACKWARD_KEY_TILED, ATTENTION_BACKWARD_QUERY, ATTENTION_BACKWARD_QUERY_TILED,
        ATTENTION_BACKWARD_VALUE, ATTENTION_BACKWARD_VALUE_TILED, ATTENTION_FUSED, ATTENTION_FUSED_TILED,
        ATTENTION_FUSED_VEC4,
    };
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(
            AttentionParams,
            [
                ATTENTION_FUSED,
                ATTENTION_FUSED_VEC4,
                ATTENTION_FUSED_TILED,
                ATTENTION_BACKWARD_QUERY,
                ATTENTION_BACKWARD_KEY,
                ATTENTION_BACKWARD_VALUE,
                ATTENTION_BACKWARD_QUERY_TILED,
                ATTENTION_BACKWARD_KEY_TILED,
                ATTENTION_BACKWARD_VALUE_TILED
            ],
            [batch, heads, q_len, k_len, head_dim, scale, q, k, v, o, mask]
        );
    }
}
