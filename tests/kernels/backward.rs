//! The backward kernels against their references: unary derivatives, conv2d's weight gradient,
//! pooling's input gradient, scatter-add, and the fused optimiser updates.

use lfvoid::ops::conv::{conv2d_weight_grad, Conv2dOptions};
use lfvoid::ops::elementwise::{unary_backward, UnaryOp};
use lfvoid::ops::index::index_add;
use lfvoid::ops::optim::{adam_update, sgd_update, AdamStep, SgdStep};
use lfvoid::ops::resample::{pool2d_backward, Pool2dOptions, PoolKind};
use lfvoid::ops::Activation;
use lfvoid::reference;
use lfvoid::reference::conv::ConvDims;
use lfvoid::Tensor;
use proptest::prelude::*;

use crate::common::{assert_close, data, gpu, tensor};
// Same accumulation argument as matmul, with K the number of summed (sample, pixel) terms.
use crate::matmul::tolerance;

#[test]
fn unary_derivatives() {
    let x: Vec<f32> = data(1000, 1).iter().map(|v| v * 3.0 + 3.05).collect();
    let signed: Vec<f32> = data(1000, 2).iter().map(|v| v * 3.0).collect();
    let g = data(1000, 3);
    let mut ops: Vec<UnaryOp> = Activation::ALL.iter().map(|&a| UnaryOp::Activation(a)).collect();
    ops.extend([
        UnaryOp::Neg,
        UnaryOp::Exp,
        UnaryOp::Abs,
        UnaryOp::Clamp { min: -0.5, max: 1.0 },
        UnaryOp::LeakyRelu(0.2),
    ]);
    ops.extend([UnaryOp::Affine { mul: 3.0, add: 1.0 }, UnaryOp::Square, UnaryOp::Sin, UnaryOp::Cos]);
    let positive_only = [UnaryOp::Log, UnaryOp::Sqrt, UnaryOp::Rsqrt, UnaryOp::Pow(1.7), UnaryOp::Recip];
    for (op, input) in ops.iter().map(|&op| (op, &signed)).chain(positive_only.iter().map(|&op| (op, &x))) {
        let got = unary_backward(&tensor(input, &[10, 100]), &tensor(&g, &[10, 100]), op).unwrap();
        let want: Vec<f32> =
            input.iter().zip(&g).map(|(&v, &gi)| gi * reference::elementwise::unary_derivative(op, v)).collect();
        // f32 transcendental functions (and the kernel's erf, 1.5e-7 off) against f64.
        assert_close(&format!("{op:?}'"), &got.to_vec_f32().unwrap(), &want, 2e-5, 1e-6);
    }
}

fn check_weight_grad(input: [usize; 4], cout: usize, kernel: (usize, usize), options: Conv2dOptions) {
    let [n, cin, h, w] = input;
    let weight = [cout, cin / options.groups, kernel.0, kernel.1];
    let span = |size: usize, k: usize, s: usize, p: usize, d: usize| (size + 2 * p - d * (k - 1) - 1) / s + 1;
    let ho = span(h, kernel.0, options.stride.0, options.padding.0, options.dilation.0);
    let wo = span(w, kernel.1, options.stride.1, options.padding.1, options.dilation.1);
    let x = data(input.iter().product(), (cin + h) as u64);
    let g = data(n * cout * ho * wo, (cout + w) as u64);
    let got = conv2d_weight_grad(&tensor(&x, &input), &tensor(&g, &[n, cout, ho, wo]), kernel, &options).unwrap();
    assert_eq!(got.dims(), weight.as_slice());
    let want = reference::conv::conv2d_weight_grad(&x, &g, ConvDims { input, weight }, &options);
    assert_close(
        &format!("weight grad {input:?} -> {cout} {kernel:?} {options:?}"),
        &got.to_vec_f32().unwrap(),
        &want,
        1e-6,
        tolerance(n * ho * wo),
    );
}

#[test]
fn conv_weight_gradient_awkward_shapes() {
    let o = Conv2dOptions::default();
    check_weight_grad([1, 1, 1, 1], 1, (1, 1), o);
    check_weight_grad([7, 3, 17, 13], 5, (3, 3), Conv2dOptions::same(1));
    check_weight_grad([2, 6, 12, 10], 9, (3, 5), Conv2dOptions { dilation: (2, 1), padding: (2, 2), groups: 3, ..o });
    check_weight_grad([4, 9, 41, 41], 32, (3, 3), Conv2dOptions { stride: (2, 2), ..o });
    check_weight_grad([1, 77, 5, 5], 3, (1, 1), o);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]
    #[test]
    fn conv_weight_gradient_random(n in 1usize..3, groups in 1usize..3, cin_g in 1usize..5, cout_g in 1usize..7,
                                    h in 3usize..12, w in 3usize..12, k in 1usize..4, stride in 1usize..3) {
        let padding = k / 2;
        let options = Conv2dOptions { stride: (stride, stride), padding: (padding, padding), groups, ..Default::default() };
        check_weight_grad([n, cin_g * groups, h, w], cout_g * groups, (k, k), options);
    }
}

#[test]
fn pooling_gradient() {
    let cases =
        [((1, 1), (1, 1), (0, 0)), ((2, 2), (2, 2), (0, 0)), ((3, 3), (2, 2), (1, 1)), ((3, 2), (1, 2), (1, 0))];
    for (kernel, stride, padding) in cases {
        let (planes, h, w) = (7 * 3, 9, 17);
        let options = Pool2dOptions { kernel, stride, padding };
        let ho = (h + 2 * padding.0 - kernel.0) / stride.0 + 1;
        let wo = (w + 2 * padding.1 - kernel.1) / stride.1 + 1;
        // Quantised values: max windows have ties, which both sides break on the first maximum.
        let x: Vec<f32> = data(planes * h * w, 4).iter().map(|v| (v * 4.0).round()).collect();
        let g = data(planes * ho * wo, 5);
        for kind in [PoolKind::Average, PoolKind::Max] {
            let got =
                pool2d_backward(&tensor(&x, &[7, 3, h, w]), &tensor(&g, &[7, 3, ho, wo]), kind, &options).unwrap();
            let want = reference::resample::pool2d_backward(&x, &g, planes, h, w, kind, &options);
            assert_close(&format!("{kind:?} {options:?}"), &got.to_vec_f32().unwrap(), &want, 1e-6, 1e-6);
        }
    }
}

#[test]
fn scatter_add_sums_repeated_ids() {
    let ids = [3u32, 0, 3, 3, 76, 1, 0];
    for (outer, axis_len, inner) in [(1, 77, 1), (3, 77, 5), (2, 4000, 3)] {
        let values = data(outer * ids.len() * inner, inner as u64);
        let got = index_add(
            &tensor(&values, &[outer, ids.len(), inner]),
            1,
            &Tensor::from_u32(gpu(), &ids, [ids.len()]).unwrap(),
            axis_len,
        )
        .unwrap();
        let want = reference::index::index_add(&values, outer, axis_len, inner, &ids);
        assert_close(&format!("index_add {outer}x{axis_len}x{inner}"), &got.to_vec_f32().unwrap(), &want, 1e-6, 1e-6);
    }
}

#[test]
fn optimiser_updates() {
    let n = 1003;
    let (p, g) = (data(n, 6), data(n, 7));
    for decoupled in [false, true] {
        let step = AdamStep { lr: 1e-3, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.05, decoupled, step: 3 };
        let (mut want_p, mut want_m, mut want_v) =
            (p.clone(), data(n, 8), data(n, 9).iter().map(|v| v.abs()).collect::<Vec<_>>());
        let (param, m, v) = (tensor(&want_p, &[n]), tensor(&want_m, &[n]), tensor(&want_v, &[n]));
        adam_update(&param, &tensor(&g, &[n]), &m, &v, &step).unwrap();
        reference::optim::adam_step(&mut want_p, &g, &mut want_m, &mut want_v, &step);
        // Same f32 formula; sqrt and division may round differently by an ulp.
        assert_close("adam param", &param.to_vec_f32().unwrap(), &want_p, 1e-6, 1e-7);
        assert_close("adam m", &m.to_vec_f32().unwrap(), &want_m, 1e-6, 1e-7);
        assert_close("adam v", &v.to_vec_f32().unwrap(), &want_v, 1e-6, 1e-7);
    }
    for first in [true, false] {
        let step = SgdStep { lr: 0.1, momentum: 0.9, dampening: 0.1, weight_decay: 0.01, first };
        let (mut want_p, mut want_b) = (p.clone(), data(n, 10));
        let (param, buffer) = (tensor(&want_p, &[n]), tensor(&want_b, &[n]));
        sgd_update(&param, &tensor(&g, &[n]), &buffer, &step).unwrap();
        reference::optim::sgd_step(&mut want_p, &g, &mut want_b, &step);
        assert_close("sgd param", &param.to_vec_f32().unwrap(), &want_p, 1e-6, 1e-7);
        assert_close("sgd buffer", &buffer.to_vec_f32().unwrap(), &want_b, 1e-6, 1e-7);
    }
}
