//! Seeded random tensors from a counter-based generator (Philox4x32-10): element i of stream s
//! under seed k is a pure function of (k, s, i), so the same seed gives the same numbers on every
//! adapter and in any order of generation.

use bytemuck::{Pod, Zeroable};

use super::params::count;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{DType, Gpu, Result, Shape, Tensor};

const RANDOM_FILL: Kernel = Kernel::new(Shader::Random, "random_fill");

/// `random_fill`'s parameters, mirrored by `RandomParams` in random.wgsl: the seed and stream as
/// their low and high 32 bits.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct RandomParams {
    count: u32,
    seed_lo: u32,
    seed_hi: u32,
    stream_lo: u32,
    stream_hi: u32,
}

/// random.wgsl's buffer binding.
const DST: u32 = 1;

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
    let params = RandomParams {
        count: count(out.numel())?,
        seed_lo: key.seed as u32,
        seed_hi: (key.seed >> 32) as u32,
        stream_lo: key.stream as u32,
        stream_hi: (key.stream >> 32) as u32,
    };
    gpu.dispatch(
        RANDOM_FILL,
        &[("NORMAL", if distribution == Distribution::Normal { 1.0 } else { 0.0 })],
        &params,
        &[(DST, out.buffer())],
        Grid::covering(out.numel() as u64, 256),
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(RandomParams, [RANDOM_FILL], [count, seed_lo, seed_hi, stream_lo, stream_hi]);
    }
}
