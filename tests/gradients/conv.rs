//! conv2d and conv_transpose2d: input, weight and bias, with stride, padding, dilation, groups.

use lfvoid::ops::conv::{conv2d, conv_transpose2d, Conv2dOptions, Epilogue};
use lfvoid::ops::Activation;

use crate::common::{check, Input, SMOOTH};

#[test]
fn conv2d_input_weight_bias() {
    let o = Conv2dOptions::default();
    let cases = [
        ([2, 3, 7, 6], [4, 3, 3, 3], Conv2dOptions::same(1)),
        ([1, 4, 9, 8], [6, 2, 3, 2], Conv2dOptions { stride: (2, 3), padding: (1, 0), groups: 2, ..o }),
        ([2, 2, 8, 8], [3, 2, 3, 3], Conv2dOptions { dilation: (2, 1), stride: (2, 2), ..o }),
        ([1, 1, 1, 1], [2, 1, 1, 1], o),
    ];
    for (x, w, options) in cases {
        let inputs = [Input::new(&x, 1), Input::new(&w, 2), Input::new(&[w[0]], 3)];
        check(&format!("conv2d {x:?} {w:?} {options:?}"), &inputs, SMOOTH, |t| {
            conv2d(
                &t[0],
                &t[1],
                &options,
                &Epilogue { bias: Some(&t[2]), activation: Activation::Sigmoid, ..Epilogue::default() },
            )
        });
    }
}

#[test]
fn conv_transpose2d_input_weight_bias() {
    let o = Conv2dOptions::default();
    let cases = [
        ([2, 3, 4, 5], [3, 2, 3, 3], Conv2dOptions { stride: (2, 2), padding: (1, 1), output_padding: (1, 0), ..o }),
        ([1, 4, 3, 3], [4, 1, 4, 4], Conv2dOptions { stride: (2, 2), padding: (1, 1), groups: 2, ..o }),
    ];
    for (x, w, options) in cases {
        let inputs = [Input::new(&x, 4), Input::new(&w, 5), Input::new(&[w[1] * options.groups], 6)];
        check(&format!("conv_transpose2d {x:?} {w:?}"), &inputs, SMOOTH, |t| {
            conv_transpose2d(
                &t[0],
                &t[1],
                &options,
                &Epilogue { bias: Some(&t[2]), activation: Activation::Identity, ..Epilogue::default() },
            )
        });
    }
}

#[test]
fn conv2d_fused_extras() {
    // act(conv + bias + sample bias) + residual, NCHW and channels last.
    for channels_last in [false, true] {
        let residual: &[usize] = if channels_last { &[2, 12, 4] } else { &[2, 4, 4, 3] };
        let inputs = [
            Input::new(&[2, 3, 4, 3], 21),
            Input::new(&[4, 3, 3, 3], 22),
            Input::new(&[4], 23),
            Input::new(&[2, 4], 24),
            Input::new(residual, 25),
        ];
        check(&format!("conv2d extras channels_last={channels_last}"), &inputs, SMOOTH, |t| {
            let epilogue = Epilogue {
                bias: Some(&t[2]),
                sample_bias: Some(&t[3]),
                activation: Activation::Tanh,
                residual: Some(&t[4]),
                channels_last,
            };
            conv2d(&t[0], &t[1], &Conv2dOptions::same(1), &epilogue)
        });
    }
}
