//! The SD 1.x denoiser, one file per diffusers module: embeddings, resnet, attention, blocks and
//! the U-Net that assembles them.

pub mod attention;
pub mod blocks;
pub mod embeddings;
pub mod resnet;
#[allow(clippy::module_inception)]
mod unet;

pub use unet::UNet2DConditionModel;

/// Whether `dims` is [B, `channels`, H, W] with H and W multiples of `multiple`.
pub(crate) fn is_feature_map(dims: &[usize], channels: usize, multiple: usize) -> bool {
    dims.len() == 4 && dims[1] == channels && dims[2].is_multiple_of(multiple) && dims[3].is_multiple_of(multiple)
}
