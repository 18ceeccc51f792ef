//! Example-based visual RL: DrQ-v2 learning from a discriminator-ensemble reward whose positives
//! are goal images (the paper's second half), or from the CLIP-score baseline.
//!
//! - [`config`]: every setting of a run, with its one default; [`run`]: `lfvoid train` as a
//!   library call; [`error`]: what can go wrong in a run.
//! - [`env`]: the pixel envs a run drives, action repeat and frame stacks.
//! - [`trainer`]: the training loop; [`checkpoint`] and [`open_episodes`]: exact checkpoints,
//!   running episodes kept by re-simulation.
//! - [`replay`]: u8 frames stored once, stacks and n-step returns assembled at sample time;
//!   [`batch`]: a sampled batch on the GPU.
//! - [`schedule`]: the exploration noise's standard deviation by agent steps.
//! - [`networks`]: DrQ-v2's encoder, actor and critic; [`agent`]: acting, the critic and actor
//!   updates, the target critic.
//! - [`reward`]: where rewards come from; [`discriminator`] and [`chunks`]: the classifier
//!   ensemble and how its first layer fits the binding limit; [`goals`]: its positives;
//!   [`clip_reward`]: the CLIP-score baseline reward of an observation and the task prompt.
//! - [`eval`]: whole evaluation episodes from a fixed seed list.
//! - [`reward_curve`]: the paper's check that a learned reward rises along solved episodes.
//! - [`learning_curves`]: the curves of run folders (`lfvoid plot`).

pub mod agent;
pub mod batch;
pub mod checkpoint;
pub mod chunks;
pub mod clip_reward;
pub mod config;
pub mod discriminator;
pub mod env;
pub mod error;
pub mod eval;
pub mod goals;
pub mod learning_curves;
pub mod networks;
pub mod open_episodes;
pub mod replay;
pub mod reward;
pub mod reward_curve;
pub mod run;
pub mod schedule;
pub mod trainer;
