//! Neural-network building blocks on the engine: layers whose parameters are named like
//! checkpoint keys, the sources they load them from (a checkpoint, or a trainable
//! [`ParamStore`]), init schemes, safetensors checkpoints and optimisers.

mod checkpoint;
pub mod init;
mod layers;
mod mlp;
mod optim;
mod store;
mod weights;

pub use checkpoint::{
    load_checkpoint, read_tensors, save_checkpoint, save_tensors, FileDType, HostTensors, OPTIMIZER_PREFIX,
};
pub use init::Init;
pub use layers::{Conv2d, Conv2dShape, Embedding, GroupNorm, LayerNorm, Linear};
pub use mlp::Mlp;
pub use optim::{clip_grad_norm, Adam, AdamConfig, LrSchedule, Optimizer, Sgd, SgdConfig};
pub use store::{InitPolicy, ParamStore};
pub use weights::{nearest_keys, HostWeights, WeightSource, Weights};
