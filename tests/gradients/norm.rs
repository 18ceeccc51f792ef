//! Group norm and layer norm (input, gamma, beta), softmax and log-softmax.

use lfvoid::ops::norm::{group_norm, layer_norm, Affine};
use lfvoid::ops::softmax::{log_softmax, softmax};

use crate::common::{check, Input, SMOOTH};

#[test]
fn group_norm_input_gamma_beta() {
    let inputs = [Input::new(&[2, 6, 3, 2], 1), Input::new(&[6], 2), Input::new(&[6], 3)];
    check("group_norm affine", &inputs, SMOOTH, |t| {
        group_norm(&t[0], 3, 1e-5, Some(Affine { weight: &t[1], bias: &t[2] }))
    });
    check("group_norm plain", &[Input::new(&[3, 4, 5], 4)], SMOOTH, |t| group_norm(&t[0], 2, 1e-5, None));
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
