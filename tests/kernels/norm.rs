//! Group norm and layer norm, with and without affine; group norm with a fused activation. Each
//! check runs in both kernel forms (the tiled one reduces with subgroup operations where the
//! adapter has them).

use lfvoid::ops::norm::{group_norm, group_norm_activated, layer_norm, Affine};
use lfvoid::ops::Activation;
use lfvoid::reference::elementwise::activate;
use lfvoid::reference::norm::normalize_groups;
use lfvoid::{Gpu, Tensor};
use proptest::prelude::*;

use crate::common::{assert_close, data, forms, tensor_on};

/// Normalised outputs are O(1)-O(10); two-pass f32 statistics over up to ~10^5 elements stay
/// within 2e-5 relative of the f64 reference.
const RTOL: f32 = 2e-5;
const ATOL: f32 = 2e-5;

fn check_group(dims: &[usize], groups: usize, affine: bool) {
    let c = dims[1];
    let spatial: usize = dims[2..].iter().product();
    let x: Vec<f32> = data(dims.iter().product(), c as u64).iter().map(|v| v * 3.0 + 0.5).collect();
    let (gamma, beta) = (data(c, 1), data(c, 2));
    let want = normalize_groups(&x, c / groups, spatial, groups, 1e-5, affine.then_some((&gamma[..], &beta[..])));
    for gpu in forms() {
        let (g, b) = (tensor_on(&gpu, &gamma, &[c]), tensor_on(&gpu, &beta, &[c]));
        let affinity = affine.then_some(Affine { weight: &g, bias: &b });
        let got = group_norm(&tensor_on(&gpu, &x, dims), groups, 1e-5, affinity).unwrap();
        assert_close(
            &format!("group_norm {dims:?} g{groups} affine={affine} ({})", gpu.kernel_form().name()),
            &got.to_vec_f32().unwrap(),
            &want,
            RTOL,
            ATOL,
        );
    }
}

/// A fused activation moves the norm's error by at most its slope (below 1.2 for every
/// activation: SiLU's peaks at 1.1, the GELUs' at 1.13) plus its own f32 evaluation error
/// (~1e-7, the erf approximation's 1.5e-7): 1.2 times the norm's tolerance covers both.
const ACTIVATED: f32 = 1.2;

fn check_group_activated(dims: &[usize], groups: usize, affine: bool, activation: Activation) {
    let c = dims[1];
    let spatial: usize = dims[2..].iter().product();
    let x: Vec<f32> = data(dims.iter().product(), c as u64 + 5).iter().map(|v| v * 2.0 - 0.4).collect();
    let (gamma, beta) = (data(c, 6), data(c, 7));
    let want: Vec<f32> =
        normalize_groups(&x, c / groups, spatial, groups, 1e-5, affine.then_some((&gamma[..], &beta[..])))
            .into_iter()
            .map(|v| activate(activation, v))
            .collect();
    for gpu in forms() {
        let (g, b) = (tensor_on(&gpu, &gamma, &[c]), tensor_on(&gpu, &beta, &[c]));
        let affinity = affine.then_some(Affine { weight: &g, bias: &b });
        let got = group_norm_activated(&tensor_on(&gpu, &x, dims), groups, 1e-5, affinity, activation).unwrap();
        let what =
            format!("group_norm + {activation:?} {dims:?} g{groups} affine={affine} ({})", gpu.kernel_form().name());
        assert_close(&what, &got.to_vec_f32().unwrap(), &want, ACTIVATED * RTOL, ACTIVATED * ATOL);
    }
}

fn check_layer(dims: &[usize], affine: bool) {
    let width = *dims.last().unwrap();
    let x: Vec<f32> = data(dims.iter().product(), width as u64).iter().map(|v| v * 2.0 - 0.3).collect();
    let (gamma, beta) = (data(width, 3), data(width, 4));
    let want = normalize_groups(&x, width, 1, 1, 1e-5, affine.then_some((&gamma[..], &beta[..])));
    for gpu in forms() {
        let (g, b) = (tensor_on(&gpu, &gamma, &[width]), tensor_on(&gpu, &beta, &[width]));
        let got =
            layer_norm(&tensor_on(&gpu, &x, dims), 1e-5, affine.then_some(Affine { weight: &g, bias: &b })).unwrap();
        let what = format!("layer_norm {dims:?} affine={affine} ({})", gpu.kernel_form().name());
        assert_close(&what, &got.to_vec_f32().unwrap(), &want, RTOL, ATOL);
    }
}

#[test]
fn group_norm_awkward_shapes() {
    for affine in [false, true] {
        check_group(&[1, 1, 1, 1], 1, affine);
        check_group(&[7, 6, 5, 3], 3, affine);
        check_group(&[2, 32, 17, 17], 32, affine);
        check_group(&[1, 64, 32, 32], 8, affine);
        check_group(&[3, 12, 77], 4, affine);
    }
}

#[test]
fn group_norm_with_fused_activations() {
    for activation in Activation::ALL {
        check_group_activated(&[1, 1, 1, 1], 1, true, activation);
        check_group_activated(&[3, 6, 5, 7], 3, true, activation);
    }
}

/// SiLU (the U-Net's pairing) over awkward shapes: odd channel counts, groups of one channel,
/// batch 1, groups shorter than, not a multiple of, and many times the 256-wide workgroup.
#[test]
fn group_norm_with_silu_awkward_shapes() {
    for affine in [false, true] {
        check_group_activated(&[1, 7, 3, 5], 7, affine, Activation::Silu);
        check_group_activated(&[2, 15, 7, 7], 5, affine, Activation::Silu);
        check_group_activated(&[1, 9, 19, 23], 3, affine, Activation::Silu);
        check_group_activated(&[3, 5, 11], 1, affine, Activation::Silu);
        check_group_activated(&[2, 64, 17, 9], 32, affine, Activation::Silu);
        check_group_activated(&[1, 320, 8, 8], 32, affine, Activation::Silu);
        check_group_activated(&[1, 32, 65, 63], 32, affine, Activation::Silu);
    }
}

#[test]
fn group_norm_and_silu_take_one_dispatch() {
    // A private context, so other tests' dispatches do not move its counter.
    let gpu = Gpu::from_env().unwrap();
    let x = Tensor::from_f32(&gpu, &data(2 * 8 * 5 * 5, 11), [2, 8, 5, 5]).unwrap();
    let before = gpu.dispatch_count();
    group_norm_activated(&x, 4, 1e-5, None, Activation::Silu).unwrap();
    assert_eq!(gpu.dispatch_count() - before, 1);
}

#[test]
fn layer_norm_awkward_shapes() {
    for affine in [false, true] {
        check_layer(&[1], affine);
        check_layer(&[7, 3], affine);
        check_layer(&[2, 77, 17], affine);
        check_layer(&[5, 1000], affine);
        check_layer(&[3, 1280], affine);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    #[test]
    fn random_group_norms(n in 1usize..4, groups in 1usize..5, per_group in 1usize..6, h in 1usize..12, w in 1usize..12, affine: bool) {
        check_group(&[n, groups * per_group, h, w], groups, affine);
    }

    #[test]
    fn random_group_norms_with_silu(n in 1usize..4, groups in 1usize..5, per_group in 1usize..6, h in 1usize..20, w in 1usize..20, affine: bool) {
        check_group_activated(&[n, groups * per_group, h, w], groups, affine, Activation::Silu);
    }

    #[test]
    fn random_layer_norms(rows in 1usize..20, width in 1usize..600, affine: bool) {
        check_layer(&[rows, width], affine);
    }
}
