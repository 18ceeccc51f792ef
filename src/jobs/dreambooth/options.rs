//! What `lfvoid dreambooth` is asked to do, shared by the job and the class-image cache it fills.

use std::path::PathBuf;

/// Everything `lfvoid dreambooth` is asked to do.
#[derive(Debug, Clone)]
pub struct DreamBoothOptions {
    /// The base diffusers SD 1.x folder.
    pub model: PathBuf,
    /// The folder of PNG photos of the object (any size: resized and centre-cropped).
    pub instance_images: PathBuf,
    /// The prompt naming the object with the rare token, e.g. "a photo of sks cube".
    pub instance_prompt: String,
    /// The prompt of its class, e.g. "a photo of a cube".
    pub class_prompt: String,
    /// Class images for prior preservation (default 200; 0 turns prior preservation off).
    pub class_images: usize,
    /// Where class images are cached (default: OUT.class-images beside the output).
    pub class_dir: Option<PathBuf>,
    /// Training steps (default 800).
    pub steps: usize,
    /// Constant learning rate (default 5e-6).
    pub lr: f32,
    /// Instance examples per step, and as many class examples (default 1).
    pub batch: usize,
    /// Training resolution in pixels, square (default 512).
    pub resolution: usize,
    /// Weight of the class loss (default 1.0).
    pub prior_weight: f32,
    /// Fine-tune the text encoder too, with the U-Net under one AdamW (default false: frozen,
    /// copied unchanged).
    pub train_text_encoder: bool,
    /// Seed of every draw: class images, VAE samples, noise, timesteps (default 0).
    pub seed: u64,
    /// Save weights and optimiser state every this many steps (None: never).
    pub checkpoint_every: Option<usize>,
    /// Continue from the last checkpoint of an interrupted run with the same output.
    pub resume: bool,
    /// The diffusers folder to write.
    pub out: PathBuf,
}
