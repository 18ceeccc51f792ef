//! Seeded random tensors from a counter-based generator (Philox4x32-10): element i of stream s
//! under seed k is a pure function of (k, s, i), so the same seed gives the same numbers on every
//! adapter and in any order of generation.

use super::params::Params;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{DType, Gpu, Result, Shape, Tensor};

const RANDOM_FILL: Kernel = Kernel::new(Shader::Random, "random_fill");

/// Which distribution to draw from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Distribution {
    /// Uniform on [0, 1).
    Uniform,
    /// Standard normal.
    Normal,
}

/// Where draws come from: a seed and a stream, so one seed can feed many independent draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RandomKey {
    /// The seed named in a run's configuration.
    pub seed: u64,
    /// Which stream of that seed (e.g. the diffusion step).
    pub stream: u64,
}

/// A tensor of draws from `distribution`.
pub fn random(gpu: &Gpu, shape: impl Into<Shape>, distribution: Distribution, key: RandomKey) -> Result<Tensor> {
    let out = Tensor::empty(gpu, shape, DType::F32)?;
    let params = Params::new()
        .count(out.numel())?
        .word(key.seed as u32)
        .word((key.seed >> 32) as u32)
        .word(key.stream as u32)
        .word((key.stream >> 32) as u32);
    gpu.dispatch(
        RANDOM_FILL,
        &[("NORMAL", if distribution == Distribution::Normal { 1.0 } else { 0.0 })],
        params.words(),
        &[(1, out.buffer())],
        Grid::covering(out.numel() as u64, 256),
    )?;
    Ok(out)
}
