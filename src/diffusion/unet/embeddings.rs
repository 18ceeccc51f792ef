//! The U-Net's timestep embedding: diffusers `Timesteps` (the sinusoidal table, computed on the
//! CPU in float32 as torch does) followed by `TimestepEmbedding` (two linear layers with SiLU).

use crate::nn::{Linear, Weights};
use crate::ops::Activation;
use crate::{Gpu, Result, Tensor};

/// diffusers `get_timestep_embedding` with scale 1 and max period 10,000: for each timestep t,
/// [sin(t·f_i), cos(t·f_i)] (or [cos, sin] with `flip_sin_to_cos`) over `dim / 2` frequencies
/// f_i = exp(−ln(10000)·i / (dim/2 − freq_shift)); `dim` values per timestep, row-major.
pub fn sinusoidal_table(timesteps: &[f32], dim: usize, flip_sin_to_cos: bool, freq_shift: f32) -> Vec<f32> {
    let half = dim / 2;
    let frequencies: Vec<f32> =
        (0..half).map(|i| ((-(10000f64.ln()) as f32) * i as f32 / (half as f32 - freq_shift)).exp()).collect();
    let mut table = Vec::with_capacity(timesteps.len() * dim);
    for &t in timesteps {
        let args = frequencies.iter().map(|&f| t * f);
        let (sin, cos): (Vec<f32>, Vec<f32>) = args.map(|a| (a.sin(), a.cos())).unzip();
        let (first, second) = if flip_sin_to_cos { (cos, sin) } else { (sin, cos) };
        table.extend(first);
        table.extend(second);
        table.resize(table.len() + dim % 2, 0.0);
    }
    table
}

/// diffusers `TimestepEmbedding`: linear_1, SiLU, linear_2.
pub struct TimestepEmbedding {
    linear_1: Linear,
    linear_2: Linear,
}

impl TimestepEmbedding {
    /// Loads `linear_1` (`in_dim` → `dim`) and `linear_2` (`dim` → `dim`).
    pub fn new(w: &mut Weights<'_>, in_dim: usize, dim: usize) -> Result<Self> {
        Ok(Self {
            linear_1: Linear::load(&mut w.at("linear_1"), in_dim, dim, true)?,
            linear_2: Linear::load(&mut w.at("linear_2"), dim, dim, true)?,
        })
    }

    /// SiLU of the embedding of the sinusoidal table [B, in_dim] -> [B, dim]: the ResNets read
    /// the embedding only through SiLU, which runs in linear_2's kernel.
    pub fn forward_activated(&self, table: &Tensor) -> Result<Tensor> {
        self.linear_2.forward_with(&self.linear_1.forward_with(table, Activation::Silu)?, Activation::Silu)
    }
}

/// Uploads the sinusoidal table of `timesteps` as [B, dim].
pub fn timestep_table(
    gpu: &Gpu,
    timesteps: &[f32],
    dim: usize,
    flip_sin_to_cos: bool,
    freq_shift: f32,
) -> Result<Tensor> {
    Tensor::from_f32(gpu, &sinusoidal_table(timesteps, dim, flip_sin_to_cos, freq_shift), [timesteps.len(), dim])
}
