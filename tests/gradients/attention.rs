//! Attention on both paths: fused (backward recomputes) and materialised, with [B, L, H*D]
//! layouts, masks, causal masking and one tensor used as Q, K and V.

use lfvoid::ops::attention::{
    attention_fused, attention_fused_merged, attention_materialised, AttentionInput, HeadLayout, Heads,
};
use lfvoid::Tensor;

use crate::common::{check, tensor, Input, SMOOTH};

fn input<'a>(
    q: &'a Tensor,
    k: &'a Tensor,
    v: &'a Tensor,
    mask: Option<&'a Tensor>,
    causal: bool,
) -> AttentionInput<'a> {
    let (heads, dim) = (2, 3);
    let layout = |t: &Tensor| HeadLayout::blhd(heads, t.dims()[1], dim);
    AttentionInput {
        batch: 2,
        heads,
        head_dim: dim,
        query: Heads { tensor: q, layout: layout(q), len: q.dims()[1] },
        key: Heads { tensor: k, layout: layout(k), len: k.dims()[1] },
        value: Heads { tensor: v, layout: layout(v), len: v.dims()[1] },
        scale: 0.6,
        mask,
        causal,
    }
}

#[test]
fn fused_and_materialised_paths() {
    let mask = tensor(&crate::common::data(4 * 5, 9, -1.0, 0.0), &[1, 1, 4, 5]);
    for causal in [false, true] {
        for masked in [false, true] {
            let inputs = [Input::new(&[2, 4, 6], 1), Input::new(&[2, 5, 6], 2), Input::new(&[2, 5, 6], 3)];
            let mask = masked.then_some(&mask);
            check(&format!("fused causal={causal} mask={masked}"), &inputs, SMOOTH, |t| {
                attention_fused(&input(&t[0], &t[1], &t[2], mask, causal))
            });
            check(&format!("fused, heads merged, causal={causal} mask={masked}"), &inputs, SMOOTH, |t| {
                attention_fused_merged(&input(&t[0], &t[1], &t[2], mask, causal))
            });
            let inputs = [Input::new(&[2, 4, 6], 4), Input::new(&[2, 5, 6], 5), Input::new(&[2, 5, 6], 6)];
            check(&format!("materialised causal={causal} mask={masked}"), &inputs, SMOOTH, |t| {
                let (out, probabilities) = attention_materialised(&input(&t[0], &t[1], &t[2], mask, causal))?;
                out.add(&probabilities.sum(-1, false)?.reshape([2, 2, 4, 1])?)
            });
        }
    }
}

#[test]
fn self_attention_on_one_tensor() {
    check("q = k = v", &[Input::new(&[2, 5, 6], 7)], SMOOTH, |t| {
        attention_fused(&input(&t[0], &t[0], &t[0], None, false))
    });
}

#[test]
fn wide_heads_by_query_blocks() {
    use lfvoid::diffusion::multi_head::{multi_head_attention, multi_head_attention_in_blocks};
    // A 260-wide head takes the materialised path; one query's map is 4 keys x 4 bytes, so
    // 32-byte blocks hold 2 of the 5 queries.
    let inputs = [Input::new(&[1, 5, 260], 21), Input::new(&[1, 4, 260], 22), Input::new(&[1, 4, 260], 23)];
    check("materialised wide head in blocks", &inputs, SMOOTH, |t| {
        multi_head_attention_in_blocks(&t[0], &t[1], &t[2], 1, false, 32)
    });
    let [q, k, v] = inputs.map(|i| tensor(&i.values, &i.dims));
    let whole = multi_head_attention(&q, &k, &v, 1, false).unwrap().to_vec_f32().unwrap();
    let blocked = multi_head_attention_in_blocks(&q, &k, &v, 1, false, 32).unwrap().to_vec_f32().unwrap();
    // The same dot products and softmax per query row: blocking changes no arithmetic.
    assert_eq!(whole, blocked);
}
