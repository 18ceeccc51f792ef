//! lfvoid-envs: the tabletop tasks (Push, Wipe, LED) that lfvoid's agent learns in, simulated on
//! rapier3d and rendered off-screen with wgpu, vectorised over many environments.

pub mod arm;
mod env;
mod episodes;
mod error;
pub mod gpu;
pub mod layout;
pub mod output;
pub mod policy;
pub mod render;
pub mod scene;
pub mod task;
mod vec_env;
mod world;

pub use env::{
    checked_action, Env, EnvConfig, EnvState, StepInfo, Transition, MAX_STEP_METRES, SUBSTEPS,
};
pub use episodes::{run_episodes, EpisodeMetrics};
pub use error::EnvError;
pub use task::{RewardTerms, TaskKind};
pub use vec_env::{next_episode_seed, VecEnv, VecStep};
