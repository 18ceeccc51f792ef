//! Softmax and log-softmax along the last axis, including huge logits.

use lfvoid::ops::softmax::{log_softmax, softmax};
use lfvoid::reference::reduce::softmax as reference;

use crate::common::{assert_close, data, tensor};

/// exp's relative error (a few ulp) on probabilities <= 1: 1e-6 absolute; log-softmax values
/// are O(log L), 1e-5.
#[test]
fn rows_of_awkward_lengths() {
    for (rows, len) in [(1, 1), (3, 17), (7, 77), (2, 1000), (1, 4096), (77, 4096)] {
        let x: Vec<f32> = data(rows * len, len as u64).iter().map(|v| v * 8.0).collect();
        let t = tensor(&x, &[rows, len]);
        assert_close(
            &format!("softmax {rows}x{len}"),
            &softmax(&t).unwrap().to_vec_f32().unwrap(),
            &reference(&x, len, false),
            0.0,
            1e-6,
        );
        assert_close(
            &format!("log_softmax {rows}x{len}"),
            &log_softmax(&t).unwrap().to_vec_f32().unwrap(),
            &reference(&x, len, true),
            0.0,
            1e-5,
        );
    }
}

#[test]
fn large_logits_do_not_overflow() {
    let x = [1e30f32, 1e30, -1e30, 0.0, 88.0, 89.0, 1000.0, -1000.0];
    let got = softmax(&tensor(&x, &[2, 4])).unwrap().to_vec_f32().unwrap();
    assert!(got.iter().all(|v| v.is_finite()), "{got:?}");
    assert_close("huge logits", &got, &reference(&x, 4, false), 0.0, 1e-6);
}
