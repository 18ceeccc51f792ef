//! Counter-based random numbers: bit-identical integers (so uniform draws match the reference
//! exactly), normals within transcendental precision, and sane statistics.

use lfvoid::ops::random::{random, Distribution, RandomKey};
use lfvoid::reference::random as reference;

use crate::common::{assert_close, gpu};

#[test]
fn philox_matches_the_published_test_vectors() {
    // Random123's kat_vectors for philox4x32-10.
    assert_eq!(reference::philox([0, 0, 0, 0], [0, 0]), [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]);
    assert_eq!(
        reference::philox([0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344], [0xa4093822, 0x299f31d0]),
        [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
    );
}

#[test]
fn uniform_draws_are_bit_identical_to_the_reference() {
    let key = RandomKey { seed: 0x1234_5678_9abc, stream: 3 };
    let got = random(gpu(), [1001], Distribution::Uniform, key).unwrap().to_vec_f32().unwrap();
    let want: Vec<f32> = (0..1001).map(|i| reference::uniform(i, key.seed, key.stream)).collect();
    assert_eq!(got, want);
    let other =
        random(gpu(), [1001], Distribution::Uniform, RandomKey { stream: 4, ..key }).unwrap().to_vec_f32().unwrap();
    assert_ne!(got, other, "streams differ");
}

#[test]
fn normal_draws_match_and_look_normal() {
    let key = RandomKey { seed: 42, stream: 0 };
    let n = 200_000;
    let got = random(gpu(), [n], Distribution::Normal, key).unwrap().to_vec_f32().unwrap();
    let want: Vec<f32> = (0..n as u32).map(|i| reference::normal(i, key.seed, key.stream)).collect();
    // log, sqrt and cos in f32 on the adapter: a few ulp of values up to ~5.
    assert_close("normal", &got, &want, 1e-5, 1e-5);
    let mean = got.iter().map(|&v| v as f64).sum::<f64>() / n as f64;
    let var = got.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n as f64;
    // Standard errors: mean 1/sqrt(n) = 0.0022, variance sqrt(2/n) = 0.0032; five of each.
    assert!(mean.abs() < 0.012 && (var - 1.0).abs() < 0.016, "mean {mean}, variance {var}");
}
