//! Fused and materialised attention against the reference, in both head layouts, with masks and
//! causal masking, in both kernel forms (the tiled form's fused kernel shares K/V tiles through
//! workgroup memory); the fused kernel also with its heads merged on output.

use lfvoid::ops::attention::{
    attention_fused, attention_fused_merged, attention_materialised, causal_mask, AttentionInput, HeadLayout, Heads,
};
use lfvoid::reference;
use lfvoid::reference::attention::HeadDims;
use lfvoid::{Gpu, Tensor};
use proptest::prelude::*;

use crate::common::{assert_close, data, forms, gpu, tensor_on};

/// Softmax weights sum to 1 and values lie in [-1, 1]; the logits' f32 dot products carry
/// ~2e-6 sqrt(D) error into exp, so 5e-6 absolute on outputs and probabilities.
const ATOL: f32 = 5e-6;

/// Reference data [B*H, L, D] rearranged to [B, L, H, D].
fn to_blhd(x: &[f32], b: usize, h: usize, l: usize, d: usize) -> Vec<f32> {
    reference::layout::permute(x, &[b, h, l, d], &[0, 2, 1, 3])
}

/// Reference heads [B·H, L, D] uploaded to `on` as [B, H, L, D] or, with `blhd`, as [B, L, H·D].
fn upload_heads(on: &Gpu, x: &[f32], [b, h, l, d]: [usize; 4], blhd: bool) -> (Tensor, HeadLayout) {
    if blhd {
        (tensor_on(on, &to_blhd(x, b, h, l, d), &[b, l, h * d]), HeadLayout::blhd(h, l, d))
    } else {
        (tensor_on(on, x, &[b, h, l, d]), HeadLayout::bhld(h, l, d))
    }
}

fn check(on: &Gpu, [b, h, lq, lk, d]: [usize; 5], masked: bool, blhd: bool) {
    let (q, k, v) = (data(b * h * lq * d, 1), data(b * h * lk * d, 2), data(b * h * lk * d, 3));
    // Large negative entries mask keys; key 0 stays visible so no row is fully masked (a fully
    // masked row's logits all round to -1e9 in f32, which the f64 reference would not see).
    let mask: Vec<f32> =
        data(lq * lk, 4).iter().enumerate().map(|(i, m)| if *m > 0.6 && i % lk != 0 { -1e9 } else { *m }).collect();
    let full_mask: Vec<f32> = (0..b * h).flat_map(|_| mask.clone()).collect();
    let scale = 1.0 / (d as f32).sqrt();
    let (want, want_probs) = reference::attention::attention(
        &q,
        &k,
        &v,
        HeadDims { bh: b * h, lq, lk, d },
        scale,
        masked.then_some(&full_mask[..]),
    );
    let upload = |x: &[f32], l: usize| upload_heads(on, x, [b, h, l, d], blhd);
    let ((qt, ql), (kt, kl), (vt, vl)) = (upload(&q, lq), upload(&k, lk), upload(&v, lk));
    let mask_tensor = tensor_on(on, &mask, &[lq, lk]);
    let input = AttentionInput {
        batch: b,
        heads: h,
        head_dim: d,
        query: Heads { tensor: &qt, layout: ql, len: lq },
        key: Heads { tensor: &kt, layout: kl, len: lk },
        value: Heads { tensor: &vt, layout: vl, len: lk },
        scale,
        mask: masked.then_some(&mask_tensor),
        causal: false,
    };
    let what = format!("b{b} h{h} lq{lq} lk{lk} d{d} mask={masked} blhd={blhd}");
    let fused = attention_fused(&input).unwrap();
    assert_eq!(fused.dims(), &[b, h, lq, d]);
    assert_close(&format!("fused {what}"), &fused.to_vec_f32().unwrap(), &want, 0.0, ATOL);
    let merged = attention_fused_merged(&input).unwrap();
    assert_eq!(merged.dims(), &[b, lq, h * d]);
    let want_merged = to_blhd(&want, b, h, lq, d);
    assert_close(&format!("fused, heads merged, {what}"), &merged.to_vec_f32().unwrap(), &want_merged, 0.0, ATOL);
    let (out, probs) = attention_materialised(&input).unwrap();
    assert_eq!(probs.dims(), &[b, h, lq, lk]);
    assert_close(&format!("materialised {what}"), &out.to_vec_f32().unwrap(), &want, 0.0, ATOL);
    assert_close(&format!("probabilities {what}"), &probs.to_vec_f32().unwrap(), &want_probs, 0.0, ATOL);
}

#[test]
fn awkward_shapes_and_layouts() {
    for blhd in [false, true] {
        for on in forms() {
            check(&on, [1, 1, 1, 1, 1], false, blhd);
            check(&on, [2, 8, 17, 77, 40], true, blhd);
            check(&on, [1, 3, 77, 77, 64], false, blhd);
            check(&on, [7, 2, 5, 3, 3], true, blhd);
            check(&on, [1, 1, 300, 1000, 8], false, blhd);
            check(&on, [1, 2, 130, 9, 160], false, blhd);
        }
    }
}

#[test]
fn causal_masking_matches_an_explicit_mask() {
    let (h, l, d) = (3, 19, 16);
    let (q, k, v) = (data(h * l * d, 5), data(h * l * d, 6), data(h * l * d, 7));
    let layout = HeadLayout::bhld(h, l, d);
    for on in forms() {
        let upload = |x: &[f32]| tensor_on(&on, x, &[1, h, l, d]);
        let (qt, kt, vt) = (upload(&q), upload(&k), upload(&v));
        let mask = causal_mask(&on, l, l).unwrap();
        let heads = |t| Heads { tensor: t, layout, len: l };
        let mut input = AttentionInput {
            batch: 1,
            heads: h,
            head_dim: d,
            query: heads(&qt),
            key: heads(&kt),
            value: heads(&vt),
            scale: 0.25,
            mask: None,
            causal: true,
        };
        let causal_fused = attention_fused(&input).unwrap().to_vec_f32().unwrap();
        let (causal_materialised, _) = attention_materialised(&input).unwrap();
        input.causal = false;
        input.mask = Some(&mask);
        let full_mask: Vec<f32> = (0..h).flat_map(|_| mask.to_vec_f32().unwrap()).collect();
        let (want, _) =
            reference::attention::attention(&q, &k, &v, HeadDims { bh: h, lq: l, lk: l, d }, 0.25, Some(&full_mask));
        let form = on.kernel_form().name();
        assert_close(&format!("{form} causal fused"), &causal_fused, &want, 0.0, ATOL);
        let materialised = causal_materialised.to_vec_f32().unwrap();
        assert_close(&format!("{form} causal materialised"), &materialised, &want, 0.0, ATOL);
        let explicit = attention_fused(&input).unwrap().to_vec_f32().unwrap();
        assert_close(&format!("{form} explicit mask"), &explicit, &want, 0.0, ATOL);
    }
    let tiled = gpu().dispatches_by_kernel().iter().any(|(kernel, _)| kernel.entry == "attention_fused_tiled");
    assert!(tiled, "the tiled form ran its own fused kernel");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    #[test]
    fn random_shapes(b in 1usize..3, h in 1usize..5, lq in 1usize..90, lk in 1usize..90, d in 1usize..70, masked: bool, blhd: bool) {
        check(gpu(), [b, h, lq, lk, d], masked, blhd);
    }
}

/// The fused backward's gradients differ from the f64 reference by the logits' f32 rounding
/// carried through sums over up to 300 keys or queries: measured at most 4.8e-7 (the causal
/// case's dv, whose entries reach 1.7); 5e-6 absolute leaves a tenfold margin.
const GRAD_ATOL: f32 = 5e-6;

/// One fused call's dq, dk and dv ([B, H, Lq, Lk, D]) for an output gradient against the
/// reference, in either head layout, with a mask or causality (checked against the same mask made
/// explicit), in both kernel forms (the tiled one shares rows through workgroup memory).
fn check_backward([b, h, lq, lk, d]: [usize; 5], masked: bool, blhd: bool, causal: bool) {
    let (q, k, v, g) =
        (data(b * h * lq * d, 11), data(b * h * lk * d, 12), data(b * h * lk * d, 13), data(b * h * lq * d, 14));
    let mask: Vec<f32> = if causal {
        (0..lq * lk).map(|i| if i % lk <= i / lk { 0.0 } else { -1e9 }).collect()
    } else {
        data(lq * lk, 15).iter().enumerate().map(|(i, m)| if *m > 0.6 && i % lk != 0 { -1e9 } else { *m }).collect()
    };
    let full_mask: Vec<f32> = (0..b * h).flat_map(|_| mask.clone()).collect();
    let scale = 1.0 / (d as f32).sqrt();
    let dims = HeadDims { bh: b * h, lq, lk, d };
    let explicit = (masked || causal).then_some(&full_mask[..]);
    let (dq, dk, dv) = reference::attention::attention_backward((&q, &k, &v), &g, dims, scale, explicit);
    for gpu in forms() {
        let form = gpu.kernel_form().name();
        let upload = |x: &[f32], l: usize| {
            let (t, layout) = upload_heads(&gpu, x, [b, h, l, d], blhd);
            (t.requires_grad(), layout)
        };
        let ((qt, ql), (kt, kl), (vt, vl)) = (upload(&q, lq), upload(&k, lk), upload(&v, lk));
        let mask_tensor = tensor_on(&gpu, &mask, &[lq, lk]);
        let input = AttentionInput {
            batch: b,
            heads: h,
            head_dim: d,
            query: Heads { tensor: &qt, layout: ql, len: lq },
            key: Heads { tensor: &kt, layout: kl, len: lk },
            value: Heads { tensor: &vt, layout: vl, len: lk },
            scale,
            mask: (masked && !causal).then_some(&mask_tensor),
            causal,
        };
        let grads = attention_fused(&input).unwrap().backward_with(&tensor_on(&gpu, &g, &[b, h, lq, d])).unwrap();
        let what = format!("b{b} h{h} lq{lq} lk{lk} d{d} mask={masked} blhd={blhd} causal={causal} ({form})");
        for (name, t, want, l) in [("dq", &qt, &dq, lq), ("dk", &kt, &dk, lk), ("dv", &vt, &dv, lk)] {
            let want = if blhd { to_blhd(want, b, h, l, d) } else { want.clone() };
            let got = grads.get(t).expect("a gradient").to_vec_f32().unwrap();
            assert_close(&format!("fused backward {name} {what}"), &got, &want, 0.0, GRAD_ATOL);
        }
    }
}

#[test]
fn fused_backward_matches_reference() {
    for blhd in [false, true] {
        check_backward([1, 1, 1, 1, 1], false, blhd, false);
        check_backward([2, 3, 17, 77, 40], true, blhd, false);
        check_backward([1, 2, 65, 33, 64], false, blhd, false);
        check_backward([7, 2, 5, 3, 3], true, blhd, false);
        check_backward([1, 1, 300, 100, 8], false, blhd, false);
        check_backward([1, 2, 9, 7, 256], false, blhd, false);
        check_backward([2, 3, 19, 19, 16], false, blhd, true);
        check_backward([1, 1, 130, 70, 40], false, blhd, true);
    }
    let ran = gpu().dispatches_by_kernel().iter().any(|(kernel, _)| kernel.entry == "attention_backward_key_tiled");
    assert!(ran, "the tiled backward ran");
}
