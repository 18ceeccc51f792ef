#![warn(missing_docs)]
//! The commands as library functions on files: each reads its inputs, runs the models of
//! [`crate::diffusion`] and writes its outputs whole or not at all. Generate, invert and edit one
//! image, draw its attention maps, edit by instruction, fine-tune by DreamBooth, and make a task's
//! goal set.

pub mod attn_maps;
pub mod dreambooth;
pub mod edit;
pub mod generate;
pub mod goals;
pub mod inversion_file;
pub mod invert;
pub mod ip2p;
pub mod precision;
