//! The library's error type: every failure says what was wrong and how to fix it.

use std::path::PathBuf;

pub use lfvoid_envs::Cause;

use crate::tensor_meta::{DType, Shape};

/// Everything that can go wrong in lfvoid's engine.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// No adapter matched the request; lists what was found.
    #[error(
        "no GPU adapter matched {wanted}; found: [{}]. Install a GPU driver, or on a machine \
         without a GPU Mesa's software Vulkan (Debian/Ubuntu: `apt-get install mesa-vulkan-drivers`), \
         or set LFVOID_ADAPTER to `software` or to part of one of the names above",
        found.join("; ")
    )]
    NoAdapter {
        /// What was asked for (the value of LFVOID_ADAPTER or "any adapter").
        wanted: String,
        /// The adapters that were found, as "name (backend, type)".
        found: Vec<String>,
    },

    /// The adapter refused to create a device.
    #[error("the adapter {adapter} could not open a device: {source}")]
    DeviceRequest {
        /// The adapter's name.
        adapter: String,
        /// wgpu's reason.
        source: wgpu::RequestDeviceError,
    },

    /// An environment variable that selects a behaviour holds a value it does not accept.
    #[error("{variable}={value:?} is not understood; set it to {accepted}, or unset it for the default")]
    Environment {
        /// The variable's name.
        variable: &'static str,
        /// What it holds.
        value: String,
        /// The values it accepts.
        accepted: &'static str,
    },

    /// An environment variable asks for something this adapter or build cannot provide.
    #[error("{variable}={value}: {why}")]
    Unavailable {
        /// The variable's name.
        variable: &'static str,
        /// What it holds.
        value: String,
        /// Why it cannot be provided and what to set instead.
        why: &'static str,
    },

    /// The device reported an error (validation, out of memory, lost device).
    #[error("GPU error during {during}: {source}")]
    Gpu {
        /// What the engine was doing.
        during: &'static str,
        /// wgpu's error, or the message its error callback gave.
        source: Cause,
    },

    /// Two shapes that must agree do not.
    #[error("{op}: shapes {lhs} and {rhs} do not fit: {why}")]
    ShapeMismatch {
        /// The operation that was asked for.
        op: &'static str,
        /// The first operand's shape.
        lhs: Shape,
        /// The second operand's shape.
        rhs: Shape,
        /// What rule the shapes break.
        why: String,
    },

    /// An argument is outside the range the operation accepts.
    #[error("{op}: {why}")]
    InvalidArgument {
        /// The operation that was asked for.
        op: &'static str,
        /// What is wrong and what would be accepted.
        why: String,
    },

    /// A tensor holds a different element type than the operation needs.
    #[error("{op}: expected a {expected:?} tensor, got {got:?} (tensors meet at one precision: convert one with `to_dtype`)")]
    DType {
        /// The operation that was asked for.
        op: &'static str,
        /// The element type it needs.
        expected: DType,
        /// The element type it was given.
        got: DType,
    },

    /// A tensor is larger than the device can bind or allocate.
    #[error(
        "{what} needs {bytes} bytes but this adapter allows at most {limit} in one buffer; \
         use smaller batches or a GPU with larger limits"
    )]
    TooLarge {
        /// What was being allocated.
        what: String,
        /// Bytes needed.
        bytes: u64,
        /// The adapter's limit.
        limit: u64,
    },

    /// A layer asked for a parameter the source does not have.
    #[error("no weight named `{name}` ({hint}); check that the config matches the checkpoint")]
    MissingWeight {
        /// The full key.
        name: String,
        /// Keys that are present and look alike.
        hint: String,
    },

    /// A stored parameter has a different shape than the layer expects.
    #[error(
        "weight `{name}` has shape {found} but the model expects {expected}; check the config against the checkpoint"
    )]
    WeightShape {
        /// The full key.
        name: String,
        /// The shape the layer needs.
        expected: Shape,
        /// The shape stored.
        found: Shape,
    },

    /// Differentiation reached an op that has no backward rule.
    #[error("{op} has no backward: {why}")]
    NoBackward {
        /// The op.
        op: &'static str,
        /// What to do instead.
        why: String,
    },

    /// A backward pass was asked for something the graph cannot give.
    #[error("autograd: {why}")]
    Autograd {
        /// What went wrong and how to fix it.
        why: String,
    },

    /// A checkpoint's keys do not match the model's parameters.
    #[error("{}: checkpoint keys do not match the model: missing [{}], unknown [{}]", path.display(), missing.join(", "), unknown.join(", "))]
    CheckpointKeys {
        /// The file.
        path: PathBuf,
        /// Parameters the model has but the file lacks.
        missing: Vec<String>,
        /// Tensors the file has but the model does not.
        unknown: Vec<String>,
    },

    /// A checkpoint file could not be read or written.
    #[error("{}: {why}", path.display())]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What failed and how to fix it.
        why: String,
    },

    /// A weight file could not be opened or mapped into memory.
    #[error("cannot read {path}: {source}; check that the path exists and is readable")]
    ReadWeights {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },

    /// A `.safetensors` file could not be parsed.
    #[error("{path} is not a valid safetensors file ({source}); download or save it again")]
    CorruptWeights {
        /// The file.
        path: PathBuf,
        /// The parser's error (with the tensor's name where one tensor is bad).
        source: Cause,
    },

    /// A tensor is stored in a dtype that is not a float.
    #[error(
        "{path}: tensor `{key}` has dtype {dtype}; only F32, F16 and BF16 weights are read; \
         re-save the checkpoint with float weights"
    )]
    UnsupportedDtype {
        /// The file.
        path: PathBuf,
        /// The tensor's key.
        key: String,
        /// The stored dtype.
        dtype: String,
    },

    /// Two keys of one file map to the same weight name.
    #[error(
        "{path}: the {what} weight `{key}` appears twice (once under a prefix, once without); \
         keep one of them"
    )]
    DuplicateWeight {
        /// The file.
        path: PathBuf,
        /// The model the weights belong to (e.g. "text encoder").
        what: String,
        /// The weight name after mapping.
        key: String,
    },

    /// A model was built but its weights hold tensors it never used.
    #[error(
        "the {what} weights ({path}) hold {count} tensor(s) the model did not use (first ones: \
         {keys:?}); the config describes a smaller model than the checkpoint"
    )]
    UnusedWeights {
        /// The model the weights belong to (e.g. "U-Net").
        what: String,
        /// The file the weights came from.
        path: PathBuf,
        /// How many keys were left over.
        count: usize,
        /// The first leftover keys, sorted.
        keys: Vec<String>,
    },
}

/// Result with lfvoid's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
