#![warn(missing_docs)]
//! Stable Diffusion 1.x on the CPU side: configs, tokenizer, weight loading and the DDIM
//! scheduler's arithmetic, everything the GPU model code is built from.

pub mod config;
pub mod ddim;
pub mod error;
pub mod tokenizer;
pub mod weights;

pub use error::{DiffusionError, Result};
