//! The crate's error type: every variant says what was wrong and how to fix it.

use std::path::PathBuf;

/// The cause carried by an error whose source may be one of several libraries' errors (an
/// encoder's, wgpu's), or our own account where no library error exists.
pub type Cause = Box<dyn std::error::Error + Send + Sync>;

/// Errors from building, stepping, rendering and writing environments.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// A task name that is not push, wipe or led.
    #[error("unknown task `{0}`: use push, wipe or led")]
    UnknownTask(String),
    /// A policy name that is not scripted or random.
    #[error("unknown policy `{0}`: use scripted or random")]
    UnknownPolicy(String),
    /// An action mode that is not pose or position.
    #[error("unknown action mode `{0}`: use pose (robosuite's OSC_POSE, 6 components) or position (3)")]
    UnknownActionMode(String),
    /// One render call given scenes seen through different cameras.
    #[error("one render call holds scenes seen through {first} and through {other}: render each camera's scenes in a call of their own")]
    MixedCameras {
        /// The first scene's camera.
        first: crate::render::CameraView,
        /// Another scene's camera.
        other: crate::render::CameraView,
    },
    /// A camera name that is not one of the named views.
    #[error("unknown camera `{0}`: use agentview, sideview or front")]
    UnknownCamera(String),
    /// An action with a NaN or infinite component; nothing was stepped.
    #[error("action for env {env} is {action:?}: every component must be a finite number (values outside [-1, 1] are clipped); no env was stepped")]
    NonFiniteAction {
        /// Index of the env in the batch.
        env: usize,
        /// The offending action.
        action: Vec<f32>,
    },
    /// An action with the wrong number of components for the env's action mode.
    #[error("action for env {env} has {got} components, but {mode} actions take {}: pass {} per env (or build the env with the other action mode); no env was stepped", mode.dim(), mode.dim())]
    ActionLength {
        /// Index of the env in the batch.
        env: usize,
        /// Components given.
        got: usize,
        /// The env's action mode.
        mode: crate::action::ActionMode,
    },
    /// A batch call with the wrong number of entries.
    #[error("{what}: got {got} entries for {expected} envs; pass one per env")]
    BatchSize {
        /// Which argument.
        what: &'static str,
        /// Number of envs.
        expected: usize,
        /// Number given.
        got: usize,
    },
    /// A vectorised env of zero envs.
    #[error("a vectorised env needs at least one env; pass num_envs >= 1")]
    NoEnvs,
    /// `step` before `reset`.
    #[error("step called before reset: call reset(seeds) first")]
    NotReset,
    /// An image size the renderer cannot produce.
    #[error("image size {size} is not supported: use 1..={max} pixels (this adapter's cap)")]
    ImageSize {
        /// The requested side, pixels.
        size: u32,
        /// Largest side this device renders.
        max: u32,
    },
    /// No GPU adapter, not even a software one.
    #[error("no wgpu adapter found, not even a software one: install Mesa's lavapipe (.ci/install-vulkan)")]
    NoAdapter,
    /// The adapter refused a device.
    #[error("could not open a wgpu device: {0}")]
    RequestDevice(#[source] wgpu::RequestDeviceError),
    /// Reading a rendered frame back failed (polling, mapping or the map callback).
    #[error("reading rendered frames back from the GPU failed: {0}")]
    Readback(#[source] Cause),
    /// A file or folder could not be read or written (the I/O error is the source).
    #[error("could not write {path}")]
    Io {
        /// The path involved.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// A folder being swapped into place could not be created, moved or removed (the I/O error
    /// is the source).
    #[error("could not {doing} the folder {path}; check that its parent folder is writable")]
    Folder {
        /// The step: create, move aside, move into place, remove.
        doing: &'static str,
        /// The folder.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// A file to read could not be opened.
    #[error("{path}: cannot open: {source}")]
    Open {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// A file that should hold a PNG image could not be decoded as one.
    #[error("{path}: not a readable PNG ({source})")]
    NotPng {
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        source: image::ImageError,
    },
    /// Encoding an image or a JSON file failed.
    #[error("encoding {path}: {source}")]
    Encode {
        /// The file being written.
        path: PathBuf,
        /// The encoder's error, or what the encoder cannot take.
        source: Cause,
    },
    /// Drawing a figure (curves, a grid of maps, a sheet) failed.
    #[error("drawing {path}: {source}")]
    Draw {
        /// The PNG the figure was for.
        path: PathBuf,
        /// The plotting library's error.
        source: Cause,
    },
    /// No font to label figures with.
    #[error(
        "no font found at {}; install one (Debian: apt-get install fonts-dejavu-core)",
        paths.join(", ")
    )]
    NoFont {
        /// Where one was looked for.
        paths: &'static [&'static str],
    },
    /// An output path that names an existing folder.
    #[error("{0} is a folder: name the file to write, e.g. {0}/image.png")]
    OutputIsFolder(PathBuf),
    /// Seeds `first_seed + i` that would pass the largest seed.
    #[error(
        "--first-seed {first_seed} with {count} episodes or images runs past the largest seed {max}: \
         use a first seed of at most {}",
        max - (count - 1)
    )]
    SeedOverflow {
        /// The first seed asked for.
        first_seed: u64,
        /// How many consecutive seeds are needed.
        count: u64,
        /// The largest seed (u64::MAX).
        max: u64,
    },
    /// A count of zero where at least one is needed.
    #[error("{what} must be at least 1")]
    ZeroCount {
        /// Which count.
        what: &'static str,
    },
}
