//! What can go wrong in a DreamBooth job, each naming the file or setting and the fix.

use std::path::PathBuf;

use crate::diffusion::RunError;

/// The error of [`super::job::train`].
#[derive(Debug, thiserror::Error)]
pub enum DreamBoothError {
    /// The model, the engine or an output failed.
    #[error(transparent)]
    Run(#[from] RunError),

    /// The output folder could not be started or swapped into place.
    #[error(transparent)]
    Output(#[from] lfvoid_envs::EnvError),

    /// The instance folder holds no image.
    #[error("--instance-images {dir}: no image found; put the object's PNG photos (any size) in it")]
    NoInstanceImages {
        /// The folder.
        dir: PathBuf,
    },

    /// A file of an image folder is not a readable PNG.
    #[error("{path}: {reason}; image folders may hold only PNG files, so convert it to PNG or move it out")]
    NotAnImage {
        /// The file.
        path: PathBuf,
        /// Why it could not be read.
        reason: String,
    },

    /// A cached class image has another size than the training resolution.
    #[error(
        "--class-dir: {path} is {width}×{height} pixels but --resolution is {resolution}; \
         use a class folder made at this resolution or empty it to regenerate"
    )]
    ClassImageSize {
        /// The file.
        path: PathBuf,
        /// Its width.
        width: usize,
        /// Its height.
        height: usize,
        /// The resolution asked for.
        resolution: usize,
    },

    /// The resolution cannot go through the VAE and U-Net.
    #[error("--resolution {resolution}: the model takes multiples of {multiple} pixels; use e.g. {suggested}")]
    Resolution {
        /// The resolution asked for.
        resolution: usize,
        /// The multiple the model needs.
        multiple: usize,
        /// The nearest accepted resolution.
        suggested: usize,
    },

    /// A setting is out of range.
    #[error("{flag}: {message}")]
    Setting {
        /// The flag, e.g. `--steps`.
        flag: &'static str,
        /// What is wrong and what is accepted.
        message: String,
    },

    /// A file or folder could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The path.
        path: PathBuf,
        /// What failed and what to check.
        message: String,
    },
}

impl From<crate::Error> for DreamBoothError {
    fn from(error: crate::Error) -> Self {
        Self::Run(RunError::Engine(error))
    }
}

impl From<crate::diffusion::DiffusionError> for DreamBoothError {
    fn from(error: crate::diffusion::DiffusionError) -> Self {
        Self::Run(RunError::Load(error))
    }
}

/// Result with [`DreamBoothError`].
pub type DreamBoothResult<T> = std::result::Result<T, DreamBoothError>;

/// An I/O failure at `path` as a [`DreamBoothError::Io`], with what was being done.
pub(crate) fn io_error(path: &std::path::Path, doing: &str, error: impl std::fmt::Display) -> DreamBoothError {
    DreamBoothError::Io { path: path.to_path_buf(), message: format!("cannot {doing}: {error}") }
}
