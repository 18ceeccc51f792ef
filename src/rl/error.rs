//! What can go wrong in a training run, each saying what to do about it.

use std::path::PathBuf;

use super::replay::ReplayError;

/// Errors of the RL side.
#[derive(Debug, thiserror::Error)]
pub enum RlError {
    /// The engine failed (GPU, shapes, checkpoint files).
    #[error(transparent)]
    Engine(#[from] crate::Error),
    /// An env failed.
    #[error(transparent)]
    Env(#[from] lfvoid_envs::EnvError),
    /// The replay buffer failed.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// A loss became NaN or infinite.
    #[error(
        "the {what} is {value} at agent step {step}; the run stopped. Resume from {checkpoint} \
         (perhaps with a lower learning rate)"
    )]
    NonFinite {
        /// Which loss.
        what: &'static str,
        /// Its value.
        value: f32,
        /// The agent step it happened at.
        step: u64,
        /// The last checkpoint written, or a note that there is none.
        checkpoint: String,
    },
    /// The goal images could not be used.
    #[error("goal images {path}: {why}")]
    Goals {
        /// The folder or file.
        path: PathBuf,
        /// What is wrong and how to fix it.
        why: String,
    },
    /// The CLIP model of a CLIP-score reward could not be loaded or run.
    #[error("CLIP model {path}: {source}")]
    Clip {
        /// The model folder.
        path: PathBuf,
        /// What went wrong (boxed: the diffusion jobs' error is large, and every RL result
        /// would carry its size).
        source: Box<crate::diffusion::run_error::RunError>,
    },
    /// A run folder's files could not be read or written.
    #[error("{path}: {why}")]
    Run {
        /// The file.
        path: PathBuf,
        /// What failed and how to fix it.
        why: String,
    },
    /// A checkpoint's running episode could not be played again as it was saved.
    #[error(
        "the checkpoint's running episode of env {env} {why} (at its agent step {step}); it cannot be resumed \
         exactly on this build or machine, so start a fresh run"
    )]
    Resimulation {
        /// The env.
        env: usize,
        /// The agent step of the episode where it went wrong.
        step: usize,
        /// What went wrong.
        why: String,
    },
    /// A run stopped by Ctrl-C or SIGTERM, after writing its checkpoint.
    #[error("{path}: interrupted at {frames} frames; the checkpoint there holds the run, continue it with --resume")]
    Interrupted {
        /// The run folder.
        path: PathBuf,
        /// Frames when it stopped.
        frames: u64,
    },
    /// `--resume` on a folder whose run had other settings.
    #[error(
        "{path} holds a run with other settings ({differences}); resume with the same flags or pick another --out"
    )]
    ConfigMismatch {
        /// The run's config.json.
        path: PathBuf,
        /// The settings that differ, as `name: saved -> given`.
        differences: String,
    },
}

/// Result with [`RlError`].
pub type RlResult<T> = std::result::Result<T, RlError>;
