#![warn(missing_docs)]
//! Stable Diffusion 1.x: configs, tokenizer, weight loading and the DDIM schedule on the CPU
//! side; the text encoder, U-Net and VAE on the engine; the attention-control hook; the sampling
//! loops built on them (text to image, inversion, editing an inversion, InstructPix2Pix); beside
//! them a whole CLIP model (both towers) for the CLIP-score reward. The commands that run these
//! on files live in [`crate::jobs`].

pub mod clip;
pub mod clip_preprocess;
pub mod clip_score;
pub mod clip_text;
pub mod clip_vision;
pub mod component;
pub mod config;
pub mod control;
pub mod ddim;
pub mod ddim_step;
pub mod edit_sampling;
pub mod error;
pub mod image;
pub mod instruct;
pub mod inversion;
pub mod multi_head;
pub mod pipeline;
pub mod tokenizer;
pub mod unet;
pub mod vae;
pub mod weights;

pub use error::{Cause, DiffusionError, Result};
pub use instruct::DEFAULT_IMAGE_GUIDANCE;
pub use pipeline::{DEFAULT_GUIDANCE, DEFAULT_STEPS};
