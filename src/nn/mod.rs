//! Neural-network building blocks on the engine: layers whose parameters are named like
//! checkpoint keys, and the sources they load them from.

mod layers;
mod weights;

pub use layers::{Conv2d, Conv2dShape, Embedding, GroupNorm, LayerNorm, Linear};
pub use weights::{nearest_keys, HostWeights, WeightSource, Weights};
