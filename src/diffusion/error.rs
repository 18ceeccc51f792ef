//! The one error type of the diffusion layer: the models and their loaders (folders,
//! checkpoints, configs, tokenizer, schedules), the edits' settings, and the jobs that run them
//! on files (generate, invert, edit, goal sets, DreamBooth). Every variant says what was wrong
//! and how to fix it; the engine's error comes in through `#[from]`.

use std::path::PathBuf;

use crate::diffusion::component::Component;

/// The cause carried by a file's error: the error of the library that read or wrote it, or our
/// own account of what the file holds instead (the envs crate's, so both crates share one).
pub use lfvoid_envs::Cause;

/// Everything that can go wrong between a model folder and a written image: reading a Stable
/// Diffusion folder, checkpoint, config, tokenizer or scheduler setting; an edit's settings; a
/// request; the files a job reads and writes.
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
        "{source_name} is not a valid {class} config: {source}; re-save it with \
         `{class}.save_pretrained` or fix the value"
    )]
    ConfigSyntax {
        /// The file (or a label for in-memory text) that was parsed.
        source_name: String,
        /// The diffusers/transformers class whose config it should be.
        class: &'static str,
        /// The parser's error, with line and column, or what the file holds instead.
        source: Cause,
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
    #[error("cannot tokenize the prompt {prompt:?}: {source}; remove unusual characters from it")]
    Encode {
        /// The prompt.
        prompt: String,
        /// The tokenizer's error.
        source: Cause,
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

    /// The engine failed: a weight file could not be read or did not fit a store (the engine's
    /// weight stack says which file and key), the GPU failed, or shapes did not fit.
    #[error(transparent)]
    Engine(#[from] crate::Error),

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

    /// The initial-latents file is unreadable or holds the wrong tensor.
    #[error(
        "init latents {path}: {source}; give a safetensors file with one float32 tensor named \
         `latents` of shape [1 or batch, 4, height/8, width/8]"
    )]
    InitLatents {
        /// The file.
        path: PathBuf,
        /// What was wrong: the reader's error, or what the file holds instead.
        source: Cause,
    },

    /// An inversion file is unreadable, malformed, or made for another model or step count.
    #[error("inversion {path}: {source}")]
    InversionFile {
        /// The file.
        path: PathBuf,
        /// What was wrong and what to do: the reader's error, or what the file holds instead.
        source: Cause,
    },

    /// Given latents do not have the shape the run needs.
    #[error("latents of shape {found} do not fit; expected {expected}")]
    LatentsShape {
        /// The shape given.
        found: crate::Shape,
        /// The shapes that fit.
        expected: String,
    },

    /// A prompt has more tokens than the text encoder reads.
    #[error(
        "prompt {prompt:?} is {} tokens long but CLIP reads at most {}; shorten it \
         (`lfvoid tokenize --model DIR --prompt P` shows its tokens)",
        truncation.prompt_tokens,
        truncation.prompt_tokens - truncation.dropped_tokens
    )]
    PromptTooLong {
        /// The prompt.
        prompt: String,
        /// Its length and how much would not fit.
        truncation: crate::diffusion::tokenizer::Truncation,
    },

    /// A request value or setting is out of range.
    #[error("{what}: {message}")]
    Request {
        /// The setting, e.g. `--width` or `--steps`.
        what: &'static str,
        /// What is wrong and what is accepted.
        message: String,
    },

    /// An output could not be written.
    #[error("cannot write {path}: {source}; check that the folder exists and is writable")]
    Write {
        /// The output file.
        path: PathBuf,
        /// The encoder's or the file system's error.
        source: Cause,
    },

    /// An edit needs at least one target prompt.
    #[error("the edit has no target prompt; give one (it may equal the source prompt)")]
    NoTargets,

    /// Word-to-word replacement needs prompts with the same number of words.
    #[error(
        "word replacement needs prompts with the same number of words, but {source_prompt:?} has {source_words} \
         and {target_prompt:?} has {target_words}; reword one of them, or let the edit align tokens (Refine)"
    )]
    WordCount {
        /// The source prompt.
        source_prompt: String,
        /// The target prompt.
        target_prompt: String,
        /// Words of the source prompt.
        source_words: usize,
        /// Words of the target prompt.
        target_words: usize,
    },

    /// A word named by a setting does not occur in the prompt it applies to.
    #[error(
        "{setting}: the word {word:?} is not in the prompt {prompt:?}, whose words are {words:?}; use one of them"
    )]
    UnknownWord {
        /// Which setting named it (`reweight`, `blend`).
        setting: &'static str,
        /// The word asked for.
        word: String,
        /// The prompt searched.
        prompt: String,
        /// The prompt's words, split on whitespace.
        words: Vec<String>,
    },

    /// A word of the prompt lies past the 75 tokens the text encoder reads.
    #[error("{setting}: the word {word:?} of {prompt:?} lies past the 75 tokens CLIP reads; shorten the prompt")]
    WordTruncated {
        /// Which setting named it.
        setting: &'static str,
        /// The word asked for.
        word: String,
        /// The prompt.
        prompt: String,
    },

    /// A number of the spec is NaN or infinite.
    #[error("{name} is {value}; give a finite number")]
    NotFinite {
        /// The setting.
        name: String,
        /// Its value.
        value: f32,
    },

    /// A fraction of the run's steps is outside [0, 1].
    #[error("{name} = {value} is not a fraction of the run's steps; give a value in [0, 1]")]
    StepFraction {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f32,
    },

    /// A bounding-box edge is outside the image.
    #[error("box edge {edge} = {value} is outside the image; box coordinates are fractions in [0, 1]")]
    BoxOutside {
        /// `x0`, `x1`, `y0` or `y1`.
        edge: &'static str,
        /// Its value.
        value: f32,
    },

    /// A bounding box whose edges are not in order.
    #[error("box {axis} edges {lo} and {hi} are not increasing; give {axis}0 < {axis}1 (the box is x0,x1,y0,y1)")]
    BoxOrder {
        /// `x` or `y`.
        axis: &'static str,
        /// The first edge.
        lo: f32,
        /// The second edge.
        hi: f32,
    },

    /// A token index past the text encoder's 77 positions.
    #[error("token index {index} is past the last of the text encoder's 77 positions; give indices 0..=76")]
    TokenIndex {
        /// The index asked for.
        index: usize,
    },

    /// Appearance settings given with a structure edit, which would ignore them.
    #[error(
        "{setting} has no effect in a structure edit (a box was given): Directed Diffusion alone controls the \
         attention there; drop {setting} or the box"
    )]
    NotInStructureEdit {
        /// The setting that would be ignored.
        setting: &'static str,
    },

    /// The instance folder holds no image.
    #[error("--instance-images {dir}: no image found; put the object's PNG photos (any size) in it")]
    NoInstanceImages {
        /// The folder.
        dir: PathBuf,
    },

    /// A file of an image folder is not a readable PNG.
    #[error("{source}; image folders may hold only PNG files, so convert it to PNG or move it out")]
    NotAnImage {
        /// The file.
        path: PathBuf,
        /// Why it could not be read (it names the file).
        source: lfvoid_envs::EnvError,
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

    /// A file or folder of a job could not be read, written or removed.
    #[error("{path}: cannot {doing}: {source}")]
    File {
        /// The path.
        path: PathBuf,
        /// The step, e.g. "read the loss log".
        doing: &'static str,
        /// The operating system's reason.
        source: std::io::Error,
    },

    /// What is on disk stops a job's step (an output that exists, a partial run).
    #[error("{path}: cannot {doing}: {why}")]
    Blocked {
        /// The path.
        path: PathBuf,
        /// The step, e.g. "write the output".
        doing: &'static str,
        /// What is in the way and what to do.
        why: String,
    },

    /// An output folder could not be started or swapped into place, or a figure drawn.
    #[error(transparent)]
    Output(#[from] lfvoid_envs::EnvError),

    /// A step run once for a whole batch failed, so every item of the batch fails with it.
    #[error("{what}: {source}")]
    Batch {
        /// The step, e.g. "inversion".
        what: &'static str,
        /// The batch's one error, shared by its items.
        source: std::sync::Arc<DiffusionError>,
    },

    /// A source image could not be read.
    #[error("{flag}: {source}; give an 8-bit PNG")]
    SourceImage {
        /// The flag that named it, e.g. `--image`.
        flag: &'static str,
        /// Why (it names the file).
        source: lfvoid_envs::EnvError,
    },
}

/// Result with [`DiffusionError`].
pub type Result<T, E = DiffusionError> = std::result::Result<T, E>;

impl DiffusionError {
    /// An [`DiffusionError::Io`] for `path`.
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), source }
    }

    /// A [`DiffusionError::File`]: `doing` at `path` failed, as a `map_err` argument.
    pub(crate) fn file<'a>(path: &'a std::path::Path, doing: &'static str) -> impl Fn(std::io::Error) -> Self + 'a {
        move |source| Self::File { path: path.to_path_buf(), doing, source }
    }

    /// A [`DiffusionError::Write`] of `path`, as a `map_err` argument.
    pub(crate) fn write<E: Into<Cause>>(path: &std::path::Path) -> impl Fn(E) -> Self + '_ {
        move |source| Self::Write { path: path.to_path_buf(), source: source.into() }
    }
}
