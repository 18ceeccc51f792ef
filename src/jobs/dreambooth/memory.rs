//! What a DreamBooth run holds on the device, by kind: the weights of every loaded model, the
//! trained parameters' gradients and AdamW moments, and the activations the forward pass keeps
//! for the backward. The job logs it after its first step, so a long run's needs are known early.

use std::fmt;

/// Bytes of one float32 value: weights, gradients and moments are all float32.
const FLOAT_BYTES: u64 = 4;

/// AdamW keeps two moments per parameter.
const ADAM_MOMENTS: u64 = 2;

/// Device memory of a run by kind, in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MemoryBreakdown {
    /// Weights of every model on the device while training: the trainable copies (the
    /// pipeline's frozen models are freed once the class images, latents and prompts are made).
    pub weights: u64,
    /// One gradient per trained parameter.
    pub gradients: u64,
    /// AdamW's moments of every trained parameter.
    pub optimizer: u64,
    /// What the forward pass keeps for the backward, as a step measured it.
    pub activations: u64,
}

impl MemoryBreakdown {
    /// The breakdown of a run holding `weights` bytes of models, training `trained_params`
    /// scalars, whose forward pass kept `activations` bytes.
    pub fn new(weights: u64, trained_params: usize, activations: u64) -> Self {
        let gradients = trained_params as u64 * FLOAT_BYTES;
        Self { weights, gradients, optimizer: ADAM_MOMENTS * gradients, activations }
    }

    /// Everything together: a lower bound of the peak (the backward's transient tensors and the
    /// buffer pool's reuse come on top).
    pub fn total(&self) -> u64 {
        self.weights + self.gradients + self.optimizer + self.activations
    }
}

/// Bytes as GiB from 1 GiB on, else as MiB, with two decimals.
struct Bytes(u64);

impl fmt::Display for Bytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let bytes = self.0 as f64;
        if self.0 >= 1 << 30 {
            write!(f, "{:.2} GiB", bytes / f64::from(1u32 << 30))
        } else {
            write!(f, "{:.2} MiB", bytes / f64::from(1u32 << 20))
        }
    }
}

impl fmt::Display for MemoryBreakdown {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "weights {} + gradients {} + AdamW state {} + activations {} = {}",
            Bytes(self.weights),
            Bytes(self.gradients),
            Bytes(self.optimizer),
            Bytes(self.activations),
            Bytes(self.total())
        )
    }
}
