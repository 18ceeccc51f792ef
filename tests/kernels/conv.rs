//! conv2d in both kernel forms (stride, padding, dilation, groups, bias + activation, the fused
//! sample bias, residual and channels-last output) and conv_transpose2d.

use lfvoid::gpu::KernelForm;
use lfvoid::ops::conv::{conv2d, conv_transpose2d, Conv2dOptions, Epilogue};
use lfvoid::ops::Activation;
use lfvoid::reference::conv::{self as reference, ConvDims};
use lfvoid::reference::elementwise::activate;
use lfvoid::reference::layout::permute;
use lfvoid::Gpu;
use proptest::prelude::*;

use crate::common::{assert_close, data, forms, gpu, tensor, tensor_on};
// Same accumulation argument as matmul: K = Cin/g * KH * KW terms in [-1, 1].
use crate::matmul::tolerance;

fn check(gpu: &Gpu, input: [usize; 4], cout: usize, kernel: (usize, usize), options: Conv2dOptions, with_bias: bool) {
    let tensor = |values: &[f32], dims: &[usize]| tensor_on(gpu, values, dims);
    let [_, cin, h, _] = input;
    let g = options.groups;
    let weight = [cout, cin / g, kernel.0, kernel.1];
    let x = data(input.iter().product(), (cin * 7 + h) as u64);
    let wt = data(weight.iter().product(), (cout * 3 + kernel.0) as u64);
    let bias = data(cout, 99);
    let bias_tensor = tensor(&bias, &[cout]);
    let epilogue =
        Epilogue { bias: with_bias.then_some(&bias_tensor), activation: Activation::Silu, ..Epilogue::default() };
    let got = conv2d(&tensor(&x, &input), &tensor(&wt, &weight), &options, &epilogue).unwrap();
    let (want, dims) = reference::conv2d(&x, &wt, with_bias.then_some(&bias[..]), ConvDims { input, weight }, &options);
    let want: Vec<f32> = want.iter().map(|&v| activate(Activation::Silu, v)).collect();
    assert_eq!(got.dims(), dims.as_slice());
    let what = format!("{:?}: conv2d {input:?} -> {cout}, k {kernel:?}, {options:?}", gpu.kernel_form());
    assert_close(&what, &got.to_vec_f32().unwrap(), &want, 1e-6, tolerance(weight[1] * kernel.0 * kernel.1));
}

/// Odd sizes, stride 2, padding, dilation, groups, batch 1 to 7; in the tiled form also more
/// than one 64-wide tile of channels and pixels (70 channels; 99 and 221 pixels), K = Cin * 9 of
/// 2880 (180 16-deep steps), and weight rows both a multiple of 4 taps (vec4 loads) and not.
#[test]
fn awkward_shapes() {
    let o = Conv2dOptions::default();
    for gpu in forms() {
        let check = |input, cout, kernel, options, with_bias| check(&gpu, input, cout, kernel, options, with_bias);
        check([1, 1, 1, 1], 1, (1, 1), o, false);
        check([7, 3, 17, 13], 5, (3, 3), Conv2dOptions::same(1), true);
        check([2, 4, 9, 11], 6, (3, 3), Conv2dOptions { stride: (2, 2), padding: (1, 1), ..o }, true);
        check([1, 6, 12, 10], 9, (3, 5), Conv2dOptions { dilation: (2, 1), padding: (2, 2), groups: 3, ..o }, true);
        check([1, 77, 5, 5], 3, (1, 1), o, false);
        check([1, 320, 6, 6], 4, (3, 3), Conv2dOptions::same(1), true);
        check([3, 9, 21, 21], 32, (3, 3), Conv2dOptions { stride: (2, 2), ..o }, true);
        check([2, 8, 9, 11], 70, (3, 3), Conv2dOptions::same(1), true);
        check([2, 16, 15, 13], 12, (3, 3), Conv2dOptions { stride: (2, 2), padding: (1, 1), groups: 2, ..o }, false);
    }
}

/// The epilogue's extras: act(conv + bias + sample_bias) + residual, NCHW or channels last, on
/// a grouped strided convolution whose output (2 samples x 2 groups of 5 channels x 6 x 5
/// pixels) fills no tile.
#[test]
fn fused_epilogue_extras() {
    let (input, weight, options) = (
        [2, 4, 11, 9],
        [10, 2, 3, 3],
        Conv2dOptions { stride: (2, 2), padding: (1, 1), groups: 2, ..Default::default() },
    );
    let (x, wt, bias, sample_bias) = (data(2 * 4 * 11 * 9, 1), data(10 * 2 * 9, 2), data(10, 3), data(2 * 10, 4));
    let (conv, dims) = reference::conv2d(&x, &wt, Some(&bias), ConvDims { input, weight }, &options);
    let [n, c, h, w] = [dims[0], dims[1], dims[2], dims[3]];
    let pre: Vec<f32> = conv.iter().enumerate().map(|(i, v)| v + sample_bias[i / (h * w)]).collect();
    let activated: Vec<f32> = pre.iter().map(|&v| activate(Activation::Silu, v)).collect();
    for gpu in forms() {
        let tensor = |values: &[f32], dims: &[usize]| tensor_on(&gpu, values, dims);
        let (xt, wt_t, bias_t, sample_t) =
            (tensor(&x, &input), tensor(&wt, &weight), tensor(&bias, &[c]), tensor(&sample_bias, &[n, c]));
        for channels_last in [false, true] {
            let laid_out =
                if channels_last { permute(&activated, &[n, c, h, w], &[0, 2, 3, 1]) } else { activated.clone() };
            let residual = data(laid_out.len(), 5);
            let residual_t = tensor(&residual, &[laid_out.len()]);
            let want: Vec<f32> = laid_out.iter().zip(&residual).map(|(v, r)| v + r).collect();
            let epilogue = Epilogue {
                bias: Some(&bias_t),
                sample_bias: Some(&sample_t),
                activation: Activation::Silu,
                residual: Some(&residual_t),
                channels_last,
            };
            let got = conv2d(&xt, &wt_t, &options, &epilogue).unwrap();
            let shape: Vec<usize> = if channels_last { vec![n, h * w, c] } else { vec![n, c, h, w] };
            assert_eq!(got.dims(), shape.as_slice());
            let what = format!("{:?}: fused extras, channels_last {channels_last}", gpu.kernel_form());
            assert_close(&what, &got.to_vec_f32().unwrap(), &want, 1e-6, tolerance(2 * 9));
        }
    }
}

fn check_transpose(input: [usize; 4], cout_g: usize, kernel: (usize, usize), options: Conv2dOptions) {
    let [_, cin, h, _] = input;
    let weight = [cin, cout_g, kernel.0, kernel.1];
    let x = data(input.iter().product(), (cin + h) as u64);
    let wt = data(weight.iter().product(), (cout_g + kernel.1) as u64);
    let bias = data(cout_g * options.groups, 7);
    let bias_tensor = tensor(&bias, &[bias.len()]);
    let epilogue = Epilogue { bias: Some(&bias_tensor), activation: Activation::Identity, ..Epilogue::default() };
    let got = conv_transpose2d(&tensor(&x, &input), &tensor(&wt, &weight), &options, &epilogue).unwrap();
    let (want, dims) = reference::conv_transpose2d(&x, &wt, Some(&bias), ConvDims { input, weight }, &options);
    assert_eq!(got.dims(), dims.as_slice());
    assert_close(
        &format!("conv_transpose2d {input:?} {options:?}"),
        &got.to_vec_f32().unwrap(),
        &want,
        1e-6,
        tolerance(cin / options.groups * kernel.0 * kernel.1),
    );
}

#[test]
fn transposed_awkward_shapes() {
    let o = Conv2dOptions::default();
    check_transpose([1, 1, 1, 1], 1, (1, 1), o);
    check_transpose(
        [2, 3, 5, 7],
        4,
        (3, 3),
        Conv2dOptions { stride: (2, 2), padding: (1, 1), output_padding: (1, 0), ..o },
    );
    check_transpose([1, 6, 4, 4], 2, (4, 4), Conv2dOptions { stride: (2, 2), padding: (1, 1), groups: 3, ..o });
    check_transpose([7, 2, 3, 3], 3, (3, 3), Conv2dOptions { dilation: (2, 2), ..o });
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    #[test]
    fn random_geometry(n in 1usize..3, groups in 1usize..3, cin_g in 1usize..5, cout_g in 1usize..7,
                       h in 3usize..14, w in 3usize..14, k in 1usize..4, stride in 1usize..3, dilation in 1usize..3, bias: bool,
                       tiled: bool) {
        let padding = (k * dilation) / 2;
        let options = Conv2dOptions { stride: (stride, stride), padding: (padding, padding), dilation: (dilation, dilation), groups, ..Default::default() };
        prop_assume!(h + 2 * padding > dilation * (k - 1) && w + 2 * padding > dilation * (k - 1));
        let form = if tiled { KernelForm::Tiled } else { KernelForm::Portable };
        check(&gpu().with_kernel_form(form), [n, cin_g * groups, h, w], cout_g * groups, (k, k), options, bias);
    }
}
