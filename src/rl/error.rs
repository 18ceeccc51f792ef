//! What can go wrong in a training run, each saying what to do about it.

use std::path::PathBuf;

/// Errors of the RL side.
#[derive(Debug, thiserror::Error)]
pub enum RlError {
    /// The engine failed (GPU, shapes, checkpoint files).
    #[error(transparent)]
    Engine(#[from] crate::Error),
    /// An env failed.
    #[error(transparent)]
    Env(#[from] lfvoid_envs::EnvError),
    /// The replay buffer's frames file could not be created, mapped or flushed.
    #[error("{path}: {source}; check that the run folder is writable and the disk has room")]
    ReplayIo {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A checkpoint's replay file is not one this version wrote whole.
    #[error("{path}: {why}; the checkpoint is damaged or from another version, so start a fresh run")]
    ReplayDamaged {
        /// The file.
        path: PathBuf,
        /// What does not add up.
        why: &'static str,
    },
    /// An episode is longer than the whole replay buffer.
    #[error("an episode of {slots} frames does not fit a replay capacity of {capacity}; raise --replay-capacity")]
    EpisodeTooLong {
        /// Frames in the episode.
        slots: usize,
        /// The buffer's capacity in frames.
        capacity: usize,
    },
    /// Data of the wrong size for the replay buffer's shapes.
    #[error("replay: {what} has {got} values but the buffer's shapes need {expected}")]
    ReplayShape {
        /// Which argument.
        what: &'static str,
        /// What the shapes imply.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// A replay push for an env without an open episode, or sampling from an empty buffer.
    #[error("replay: {0}")]
    ReplayUsage(&'static str),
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
        source: Box<crate::diffusion::DiffusionError>,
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
