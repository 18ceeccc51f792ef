//! The finite-difference checker: analytic gradients from `backward` against central
//! differences of the same GPU forward, on a few coordinates of every input.

use std::sync::OnceLock;

use lfvoid::autograd::no_grad;
use lfvoid::{Gpu, Result, Tensor};

/// The context every test in this binary shares.
pub fn gpu() -> &'static Gpu {
    static GPU: OnceLock<Gpu> = OnceLock::new();
    GPU.get_or_init(|| Gpu::from_env().expect("a GPU or the software adapter (see README)"))
}

/// Deterministic values in [lo, hi).
pub fn data(n: usize, salt: u64, lo: f32, hi: f32) -> Vec<f32> {
    (0..n).map(|i| lo + (hi - lo) * lfvoid::reference::random::uniform(i as u32, 0x9ad, salt)).collect()
}

/// Uploads `values` as an untracked tensor.
pub fn tensor(values: &[f32], dims: &[usize]) -> Tensor {
    Tensor::from_f32(gpu(), values, dims).expect("upload")
}

/// One input of a checked function.
pub struct Input {
    /// Its dims.
    pub dims: Vec<usize>,
    /// Its values.
    pub values: Vec<f32>,
}

impl Input {
    /// Values uniform in [-1, 1).
    pub fn new(dims: &[usize], salt: u64) -> Self {
        Self::within(dims, salt, -1.0, 1.0)
    }

    /// Values uniform in [lo, hi) (e.g. positive for log and sqrt).
    pub fn within(dims: &[usize], salt: u64, lo: f32, hi: f32) -> Self {
        let n = dims.iter().product();
        Self { dims: dims.to_vec(), values: data(n, salt, lo, hi) }
    }
}

/// Accepted |finite difference - analytic| <= atol + rtol |finite difference|.
#[derive(Clone, Copy)]
pub struct Tolerance {
    pub rtol: f64,
    pub atol: f64,
}

/// The tolerance for smooth ops evaluated in f32 with the step below. The loss sum(out * r) is
/// accumulated in f64 on the host, so its noise is only the f32 rounding of the outputs that the
/// perturbed coordinate moves (about 6e-8 relative each, a few hundred of them at most): divided
/// by the 2h = 0.02 of the central difference that is below 1e-4. The truncation error is
/// h^2 / 6 |f'''| ~ 2e-5 for inputs and derivatives of order one. 2% + 2e-3 leaves a margin for
/// kernels that accumulate a few hundred terms (conv, matmul, norms).
pub const SMOOTH: Tolerance = Tolerance { rtol: 2e-2, atol: 2e-3 };

/// The central-difference step: large enough that f32 rounding of the outputs stays far below
/// the difference, small enough for the h^2 truncation error above. Inputs near kinks (relu, abs,
/// max, clamp ends) are kept more than h away from them by the tests.
pub const STEP: f32 = 1e-2;

/// Coordinates to perturb: the first, the last and a spread in between (at most 8).
fn coordinates(n: usize, salt: u64) -> Vec<usize> {
    let mut picks = vec![0, n - 1];
    picks.extend((0..6).map(|i| (lfvoid::reference::random::uniform(i, 0x51, salt) * n as f32) as usize % n));
    picks.sort();
    picks.dedup();
    picks
}

fn weighted_sum(out: &Tensor, weights: &[f32]) -> f64 {
    out.to_vec_f32().expect("readback").iter().zip(weights).map(|(&a, &b)| a as f64 * b as f64).sum()
}

/// Checks the gradients of sum(f(inputs) * r), with r fixed random weights, with respect to every
/// input.
pub fn check(name: &str, inputs: &[Input], tolerance: Tolerance, f: impl Fn(&[Tensor]) -> Result<Tensor>) {
    let tracked: Vec<Tensor> = inputs.iter().map(|i| tensor(&i.values, &i.dims).requires_grad()).collect();
    let out = f(&tracked).unwrap_or_else(|e| panic!("{name}: forward: {e}"));
    assert!(out.tracks_grad(), "{name}: the output does not track gradients");
    let weights = data(out.numel(), 0x77, -1.0, 1.0);
    let loss = out.mul(&tensor(&weights, out.dims())).unwrap().sum_all().unwrap();
    let grads = loss.backward().unwrap_or_else(|e| panic!("{name}: backward: {e}"));
    for (k, input) in inputs.iter().enumerate() {
        let analytic = match grads.get(&tracked[k]) {
            Some(g) => {
                assert_eq!(g.dims(), input.dims.as_slice(), "{name}: gradient {k} has the wrong shape");
                g.to_vec_f32().unwrap()
            }
            None => vec![0.0; input.values.len()],
        };
        for i in coordinates(input.values.len(), k as u64 + 3) {
            let evaluate = |delta: f32| {
                let shifted: Vec<Tensor> = inputs
                    .iter()
                    .enumerate()
                    .map(|(j, other)| {
                        let mut values = other.values.clone();
                        if j == k {
                            values[i] += delta;
                        }
                        tensor(&values, &other.dims)
                    })
                    .collect();
                no_grad(|| weighted_sum(&f(&shifted).expect("forward"), &weights))
            };
            let numeric = (evaluate(STEP) - evaluate(-STEP)) / (2.0 * STEP as f64);
            let got = analytic[i] as f64;
            assert!(
                (numeric - got).abs() <= tolerance.atol + tolerance.rtol * numeric.abs(),
                "{name}: d/d input{k}[{i}] is {got} but finite differences give {numeric}"
            );
        }
    }
}
