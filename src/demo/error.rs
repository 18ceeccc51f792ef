//! The error type of `lfvoid demo`: the stage that failed, with the cause of the library it called.

use std::path::{Path, PathBuf};

use lfvoid_envs::{Cause, EnvError};

use crate::diffusion::DiffusionError;
use crate::rl::error::RlError;

/// Everything that can stop a demo, by stage.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// Rendering the task failed.
    #[error("rendering the task: {0}")]
    Env(#[from] EnvError),

    /// Loading the model, inverting or editing failed.
    #[error(transparent)]
    Goals(#[from] DiffusionError),

    /// Training or scoring the reward classifier failed.
    #[error("the reward curve: {0}")]
    Reward(#[from] RlError),

    /// One source's goal could not be made.
    #[error("the goal of {image}: {message}")]
    Goal {
        /// The source image.
        image: String,
        /// Why.
        message: String,
    },

    /// A setting is out of range.
    #[error("{what}: {message}")]
    Request {
        /// The flag.
        what: &'static str,
        /// What is wrong and what is accepted.
        message: String,
    },

    /// A file the demo wrote earlier cannot be read back.
    #[error("reading {0}")]
    Read(#[source] EnvError),

    /// An output cannot be written.
    #[error("cannot write {path}: {source}; check that the folder is writable")]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// The file system's or the figure's error.
        source: Cause,
    },
}

impl DemoError {
    /// A failed write of `path`, as a `map_err` argument.
    pub fn write<E: Into<Cause>>(path: &Path) -> impl Fn(E) -> Self + '_ {
        move |source| Self::Write { path: path.to_path_buf(), source: source.into() }
    }
}

/// A demo stage's result.
pub type DemoResult<T> = std::result::Result<T, DemoError>;
