//! The one error type of the diffusion loaders: every variant says what was wrong and how to fix it.

use std::path::PathBuf;

use crate::diffusion::component::Component;

/// Everything that can go wrong while reading a Stable Diffusion folder, checkpoint, config,
/// tokenizer or scheduler setting.
#[derive(Debug, thiserror::Error)]
pub enum DiffusionError {
    /// A file or folder could not be read.
    #[error("cannot read {path}: {source}; check that the path exists and is readable")]
    Io {
        /// The path that failed.
        path: PathBuf,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },

    /// A config file is not the JSON its class writes (syntax error or a value of the wrong type).
    #[error(
        "{source_name} is not a valid {class} config: {message}; re-save it with \
         `{class}.save_pretrained` or fix the value"
    )]
    ConfigSyntax {
        /// The file (or a label for in-memory text) that was parsed.
        source_name: String,
        /// The diffusers/transformers class whose config it should be.
        class: &'static str,
        /// The parser's message, with line and column.
        message: String,
    },

    /// A config holds keys that the class never writes: the file belongs to another class or was
    /// edited by hand.
    #[error(
        "{source_name}: unknown key(s) {keys:?}: {class} never writes them, so the file is for \
         another model or was edited; remove them or use the component's own config"
    )]
    UnknownConfigKeys {
        /// The file (or label) that was parsed.
        source_name: String,
        /// The class the file was read as.
        class: &'static str,
        /// Every key that is not known, sorted.
        keys: Vec<String>,
    },

    /// A config value is valid for diffusers/transformers but not supported by this implementation
    /// (or not consistent with the rest of the config).
    #[error("{source_name}: `{key}` = {value} is not supported; supported: {supported}")]
    UnsupportedConfig {
        /// The file (or label) that was parsed.
        source_name: String,
        /// The offending key.
        key: String,
        /// The value found, as JSON.
        value: String,
        /// What would be accepted instead.
        supported: String,
    },

    /// The tokenizer files are missing or malformed.
    #[error(
        "tokenizer {path}: {message}; a Stable Diffusion 1.x tokenizer folder holds vocab.json and \
         merges.txt of OpenAI's CLIP BPE (49,408 entries)"
    )]
    Tokenizer {
        /// The tokenizer file or folder.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },

    /// A prompt could not be tokenized.
    #[error("cannot tokenize the prompt {prompt:?}: {message}; remove unusual characters from it")]
    Encode {
        /// The prompt.
        prompt: String,
        /// The tokenizer's message.
        message: String,
    },

    /// A single-file checkpoint lacks one of the three models.
    #[error(
        "{path} holds no {component} weights (no key starts with `{prefix}`); use a complete SD 1.x \
         checkpoint, such as v1-5-pruned-emaonly.safetensors"
    )]
    IncompleteCheckpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// The component without weights.
        component: Component,
        /// The key prefix CompVis uses for it.
        prefix: &'static str,
    },

    /// A component's weight file is not where a diffusers folder keeps it.
    #[error(
        "no {component} weights in {dir}: expected {expected}; download the component's \
         `.safetensors` file into that folder"
    )]
    MissingWeightFile {
        /// The component whose weights are missing.
        component: Component,
        /// The folder searched.
        dir: PathBuf,
        /// The file names looked for.
        expected: String,
    },

    /// Only a pickled PyTorch file exists; it is refused because unpickling runs arbitrary code.
    #[error(
        "{path} is a pickled PyTorch file, which is never loaded (unpickling can run arbitrary code); \
         convert it once with Python: `python -c \"import torch, safetensors.torch as st; \
         sd = torch.load('{path}', map_location='cpu', weights_only=True); \
         sd = sd.get('state_dict', sd); \
         st.save_file({{k: v.contiguous() for k, v in sd.items()}}, '{suggested}')\"`"
    )]
    PickledWeights {
        /// The pickled file.
        path: PathBuf,
        /// Where the converted file would go.
        suggested: PathBuf,
    },

    /// A checkpoint key has no place in the component the name map assigns it to.
    #[error(
        "{path}: {count} key(s) have no Stable Diffusion 1.x meaning (first ones: {keys:?}); \
         this checkpoint is for another architecture (for example SD 2.x or SDXL) or was merged \
         with extra modules"
    )]
    UnknownCheckpointKeys {
        /// The checkpoint file.
        path: PathBuf,
        /// How many keys are unknown.
        count: usize,
        /// The first unknown keys, sorted.
        keys: Vec<String>,
    },

    /// A weight file could not be read, or its tensors did not fit a store (the engine's
    /// weight stack says which file and key).
    #[error(transparent)]
    Weights(#[from] crate::Error),

    /// A scheduler setting cannot produce a valid schedule.
    #[error("DDIM scheduler: {message}")]
    Schedule {
        /// What was wrong and the valid range.
        message: String,
    },

    /// Slices handed to the reference DDIM step differ in length.
    #[error(
        "DDIM step: `{name}` has {found} values but the sample has {expected}; pass tensors of the \
         same shape"
    )]
    StepLength {
        /// The mismatched argument.
        name: &'static str,
        /// The sample's length.
        expected: usize,
        /// The argument's length.
        found: usize,
    },
}

/// Result with [`DiffusionError`].
pub type Result<T, E = DiffusionError> = std::result::Result<T, E>;

impl DiffusionError {
    /// An [`DiffusionError::Io`] for `path`.
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), source }
    }
}
