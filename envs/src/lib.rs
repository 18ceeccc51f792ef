//! lfvoid-envs: the tabletop tasks (Push, Wipe, LED) that lfvoid's agent learns in, simulated on
//! rapier3d and rendered off-screen with wgpu, vectorised over many environments.
//!
//! ```no_run
//! use lfvoid_envs::render::{Renderer, RL_SIZE};
//! use lfvoid_envs::{EnvConfig, TaskKind, VecEnv};
//!
//! let (device, queue) = lfvoid_envs::gpu::headless_device()?;
//! let renderer = Renderer::new(&device, &queue, RL_SIZE)?;
//! let mut envs = VecEnv::new(EnvConfig::new(TaskKind::Wipe), 16, Some(renderer))?;
//! let obs = envs.reset(&(0..16).collect::<Vec<u64>>())?; // u8 [16, 3, 84, 84]
//! let step = envs.step(&vec![[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]; 16])?; // obs, reward, terminated, truncated, info
//! # Ok::<(), lfvoid_envs::EnvError>(())
//! ```
//!
//! Each env is a rapier world with the table, a Panda-like arm (kinematic links posed by IK
//! towards an end-effector pose moved by robosuite's OSC_POSE-like delta actions, or by delta
//! positions with [`ActionMode::Position`], stopped compliantly by what the tool meets) and one
//! task's objects, seen through the paper's camera for the task ([`CameraView`]).
//! [`Env::scene`] with `goal = true` draws the same state with the task solved, the "real goal".

pub mod action;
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

pub use action::{checked_action, ActionMode, MAX_STEP_METRES, MAX_TURN_RADIANS};
pub use env::{Env, EnvConfig, EnvState, EpisodeEnd, StepInfo, Transition, SUBSTEPS};
pub use episodes::{run_episodes, EpisodeMetrics};
pub use error::{Cause, EnvError};
pub use render::CameraView;
pub use task::{RewardTerms, TaskKind};
pub use vec_env::{next_episode_seed, VecEnv, VecStep};
