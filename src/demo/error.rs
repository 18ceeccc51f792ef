//! The error type of `lfvoid demo`: the stage that failed, with the cause of the library it called.

use std::path::{Path, PathBuf};

use crate::diffusion::run_error::RunError;
use crate::rl::error::RlError;

/// Everything that can stop a demo, by stage.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// Rendering the task failed.
    #[error("rendering the task: {0}")]
    Env(#[from] lfvoid_envs::EnvError),

    /// Loading the model, inverting or editing failed.
    #[error(transparent)]
    Goals(#[from] RunError),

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
    #[error("reading {path}: {message}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },

    /// An output cannot be written.
    #[error("cannot write {path}: {message}; check that the folder is writable")]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

impl DemoError {
    /// A failed write of `path`.
    pub fn write(path: &Path, error: impl std::fmt::Display) -> Self {
        Self::Write { path: path.to_path_buf(), message: error.to_string() }
    }
}

/// A demo stage's result.
pub type DemoResult<T> = std::result::Result<T, DemoError>;
