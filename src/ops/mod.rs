//! The kernels' typed fronts, one file per op family; each shader lives in `shaders/` and its
//! plain-Rust twin in [`crate::reference`].

pub mod activation;
pub mod attention;
pub mod attention_edit;
mod attention_params;
pub mod augment;
pub mod cast;
pub mod conv;
pub mod edit_args;
pub mod elementwise;
pub mod gated;
pub mod index;
pub mod layout;
pub mod matmul;
pub mod norm;
pub mod optim;
mod params;
pub mod random;
pub mod reduce;
pub mod resample;
#[cfg(test)]
mod shader_layout;
pub mod softmax;

pub use activation::Activation;
pub use params::MAX_RANK;
