//! The SD 1.x denoiser, one file per diffusers module: embeddings, resnet, attention, blocks and
//! the U-Net that assembles them.

pub mod attention;
pub mod blocks;
pub mod embeddings;
pub mod resnet;
#[allow(clippy::module_inception)]
mod unet;

pub use unet::UNet2DConditionModel;
