//! Policies that act in an env: scripted ones that solve each task from privileged state (for
//! tests and demos) and a uniformly random one.

mod scripted;

pub use scripted::scripted_action;

use std::fmt;
use std::str::FromStr;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::Env;
use crate::error::EnvError;

/// Which policy drives a rollout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyKind {
    /// [`scripted_action`]: solves the task from privileged state.
    Scripted,
    /// Uniform actions in [-1, 1]ⁿ (n the env's action dimension) from a seeded generator.
    Random,
}

impl FromStr for PolicyKind {
    type Err = EnvError;

    fn from_str(s: &str) -> Result<Self, EnvError> {
        match s {
            "scripted" => Ok(PolicyKind::Scripted),
            "random" => Ok(PolicyKind::Random),
            _ => Err(EnvError::UnknownPolicy(s.to_owned())),
        }
    }
}

impl fmt::Display for PolicyKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            PolicyKind::Scripted => "scripted",
            PolicyKind::Random => "random",
        })
    }
}

/// A policy instance: scripted policies are stateless, the random one owns its generator.
pub enum Policy {
    /// Scripted.
    Scripted,
    /// Random, with its generator.
    Random(Box<ChaCha8Rng>),
}

impl Policy {
    /// A policy of `kind`; `seed` seeds the random one.
    pub fn new(kind: PolicyKind, seed: u64) -> Self {
        match kind {
            PolicyKind::Scripted => Policy::Scripted,
            PolicyKind::Random => Policy::Random(Box::new(ChaCha8Rng::seed_from_u64(seed))),
        }
    }

    /// The action for `env`'s current state, in `env`'s action form.
    pub fn act(&mut self, env: &Env) -> Vec<f32> {
        match self {
            Policy::Scripted => scripted_action(env),
            Policy::Random(rng) => (0..env.config().action_dim()).map(|_| rng.random_range(-1.0..=1.0)).collect(),
        }
    }
}
