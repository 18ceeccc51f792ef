//! Composite checks: gradients through a small attention block and a small conv net, every
//! parameter at once.

use lfvoid::ops::attention::{attention_fused, AttentionInput, HeadLayout, Heads};
use lfvoid::ops::conv::{conv2d, Conv2dOptions, Epilogue};
use lfvoid::ops::matmul::linear;
use lfvoid::ops::norm::{group_norm, layer_norm, Affine};
use lfvoid::ops::resample::{pool2d, Pool2dOptions, PoolKind};
use lfvoid::ops::softmax::log_softmax;
use lfvoid::ops::Activation;

use crate::common::{check, Input, SMOOTH};

#[test]
fn attention_block() {
    let (b, l, heads, dim) = (2, 5, 2, 4);
    let width = heads * dim;
    let inputs = [
        Input::new(&[b, l, width], 1),
        Input::within(&[width, width], 2, -0.5, 0.5),
        Input::within(&[width, width], 3, -0.5, 0.5),
        Input::within(&[width, width], 4, -0.5, 0.5),
        Input::within(&[width, width], 5, -0.5, 0.5),
        Input::within(&[width], 6, 0.5, 1.5),
        Input::new(&[width], 7),
    ];
    check("attention block", &inputs, SMOOTH, |t| {
        let x = layer_norm(&t[0], 1e-5, Some(Affine { weight: &t[5], bias: &t[6] }))?;
        let (q, k, v) = (
            linear(&x, &t[1], None, Activation::Identity)?,
            linear(&x, &t[2], None, Activation::Identity)?,
            linear(&x, &t[3], None, Activation::Identity)?,
        );
        let heads_of = |t| Heads { tensor: t, layout: HeadLayout::blhd(heads, l, dim), len: l };
        let attended = attention_fused(&AttentionInput {
            batch: b,
            heads,
            head_dim: dim,
            query: heads_of(&q),
            key: heads_of(&k),
            value: heads_of(&v),
            scale: 1.0 / (dim as f32).sqrt(),
            mask: None,
            causal: false,
        })?;
        let merged = lfvoid::ops::layout::permute(&attended, &[0, 2, 1, 3])?.reshape([b, l, width])?;
        linear(&merged, &t[4], None, Activation::Identity)?.add(&t[0])
    });
}

#[test]
fn conv_net() {
    let inputs = [
        Input::new(&[2, 3, 9, 9], 1),
        Input::within(&[4, 3, 3, 3], 2, -0.4, 0.4),
        Input::new(&[4], 3),
        Input::within(&[4], 4, 0.5, 1.5),
        Input::new(&[4], 5),
        Input::within(&[4, 4, 3, 3], 6, -0.3, 0.3),
        Input::within(&[3, 16], 7, -0.5, 0.5),
    ];
    check("conv net", &inputs, SMOOTH, |t| {
        let o = Conv2dOptions { stride: (2, 2), ..Default::default() };
        let h = conv2d(
            &t[0],
            &t[1],
            &o,
            &Epilogue { bias: Some(&t[2]), activation: Activation::Silu, ..Epilogue::default() },
        )?;
        let h = group_norm(&h, 2, 1e-5, Some(Affine { weight: &t[3], bias: &t[4] }))?;
        let h = conv2d(
            &h,
            &t[5],
            &Conv2dOptions::same(1),
            &Epilogue { bias: None, activation: Activation::Tanh, ..Epilogue::default() },
        )?;
        let h = pool2d(&h, PoolKind::Average, &Pool2dOptions { kernel: (2, 2), stride: (2, 2), padding: (0, 0) })?;
        log_softmax(&linear(&h.reshape([2, 16])?, &t[6], None, Activation::Identity)?)
    });
}

#[test]
fn embedding_over_row_blocks() {
    use lfvoid::nn::Embedding;
    use lfvoid::ops::layout::narrow;
    // A 10-row table held as blocks of 4, 4 and 2 rows; ids from every block, one twice, out of
    // order: the same rows as one table, and gradients reaching each block's rows.
    let ids = [9u32, 0, 4, 7, 9, 3];
    let ids = lfvoid::Tensor::from_u32(crate::common::gpu(), &ids, [2, 3]).unwrap();
    check("embedding in blocks", &[Input::new(&[10, 3], 31)], SMOOTH, |t| {
        let blocks = [(0, 4), (4, 4), (8, 2)].map(|(start, rows)| narrow(&t[0], 0, start, rows));
        let table = Embedding::from_blocks(blocks.into_iter().collect::<lfvoid::Result<Vec<_>>>()?)?;
        let blocked = table.forward(&ids)?;
        let whole = Embedding::from_blocks(vec![t[0].clone()])?.forward(&ids)?;
        assert_eq!(blocked.to_vec_f32()?, whole.to_vec_f32()?, "the same rows");
        blocked.square()
    });
    let table = crate::common::tensor(&[0.0; 6], &[2, 3]);
    let error = Embedding::from_blocks(vec![table.clone(), table]).unwrap().forward(&ids).unwrap_err();
    assert!(error.to_string().contains("token id 9 is past the table's 4 rows"), "{error}");
}
