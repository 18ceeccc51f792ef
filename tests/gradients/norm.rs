//! Group norm and layer norm (input, gamma, beta), softmax and log-softmax.

use lfvoid::ops::norm::{group_norm, group_norm_activated, layer_norm, Affine};
use lfvoid::ops::softmax::{log_softmax, softmax};
use lfvoid::ops::Activation;

use crate::common::{check, Input, SMOOTH};

#[test]
fn group_norm_input_gamma_beta() {
    let inputs = [Input::new(&[2, 6, 3, 2], 1), Input::new(&[6], 2), Input::new(&[6], 3)];
    check("group_norm affine", &inputs, SMOOTH, |t| {
        group_norm(&t[0], 3, 1e-5, Some(Affine { weight: &t[1], bias: &t[2] }))
    });
    check("group_norm plain", &[Input::new(&[3, 4, 5], 4)], SMOOTH, |t| group_norm(&t[0], 2, 1e-5, None));
}

/// The fused forward (finite differences run untracked, so they take the one-dispatch kernel)
/// against the recorded backward: the activation's gradient, then the group norm's.
#[test]
fn group_norm_with_silu_input_gamma_beta() {
    let inputs = [Input::new(&[2, 6, 3, 3], 10), Input::new(&[6], 11), Input::new(&[6], 12)];
    check("group_norm + silu", &inputs, SMOOTH, |t| {
        group_norm_activated(&t[0], 3, 1e-5, Some(Affine { weight: &t[1], bias: &t[2] }), Activation::Silu)
    });
    // Batch 1, an odd channel count, groups of one channel.
    let inputs = [Input::new(&[1, 5, 3, 7], 13), Input::new(&[5], 14), Input::new(&[5], 15)];
    check("group_norm + silu, 1-channel groups", &inputs, SMOOTH, |t| {
        group_norm_activated(&t[0], 5, 1e-5, Some(Affine { weight: &t[1], bias: &t[2] }), Activation::Silu)
    });
    check("group_norm + silu plain", &[Input::new(&[1, 9, 5], 16)], SMOOTH, |t| {
        group_norm_activated(&t[0], 3, 1e-5, None, Activation::Silu)
    });
}

#[test]
fn layer_norm_input_gamma_beta() {
    let inputs = [Input::new(&[4, 3, 9], 5), Input::new(&[9], 6), Input::new(&[9], 7)];
    check("layer_norm", &inputs, SMOOTH, |t| layer_norm(&t[0], 1e-5, Some(Affine { weight: &t[1], bias: &t[2] })));
}

#[test]
fn softmax_and_log_softmax() {
    check("softmax", &[Input::within(&[3, 2, 11], 8, -3.0, 3.0)], SMOOTH, |t| softmax(&t[0]));
    check("log_softmax", &[Input::within(&[5, 7], 9, -3.0, 3.0)], SMOOTH, |t| log_softmax(&t[0]));
}
