//! Neural-network building blocks on the engine: layers whose parameters are named like
//! checkpoint keys, the one weight stack they load from (mapped safetensors files, a host
//! [`WeightStore`] uploaded through [`GpuWeights`], or a trainable [`ParamStore`]), init
//! schemes, safetensors checkpoints and optimisers.

mod checkpoint;
pub mod init;
mod layers;
mod loss_scale;
mod mlp;
mod optim;
mod row_blocks;
mod store;
pub(crate) mod weights;

pub use checkpoint::{load_checkpoint, save_checkpoint, save_tensors, FileDType, OPTIMIZER_PREFIX};
pub use init::Init;
pub use layers::{params_for, Conv2d, Conv2dShape, Embedding, GroupNorm, LayerNorm, Linear};
pub use loss_scale::LossScaler;
pub use mlp::Mlp;
pub use optim::{clip_grad_norm, scale_grads, Adam, AdamConfig, LrSchedule, Optimizer, Sgd, SgdConfig};
pub use row_blocks::{map_row_blocks, rows_per_binding};
pub use store::{InitPolicy, ParamStore};
pub use weights::{
    join_key, nearest_keys, read_tensors, GpuWeights, HostTensor, HostTensors, Route, Routed, SafetensorsFile,
    WeightSource, WeightStore, Weights,
};
