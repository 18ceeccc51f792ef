//! The tiny random Stable Diffusion folder built into the binary, so `lfvoid demo` runs the whole
//! pipeline on a fresh clone without downloading anything. It is `tests/fixtures/sd/tiny-a`, the
//! model the parity tests hold against diffusers: its images are noise by construction.

use std::path::Path;

use crate::diffusion::{DiffusionError, Result};
use lfvoid_envs::output::write_bytes;

/// The name the demo's README and manifests give the built-in model.
pub const EMBEDDED_MODEL_NAME: &str = "tiny-a (random weights, built into lfvoid)";

macro_rules! fixture {
    ($path:literal) => {
        ($path, include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/sd/tiny-a/", $path)).as_slice())
    };
}

/// Every file of the folder, by its path inside it.
const FILES: [(&str, &[u8]); 12] = [
    fixture!("model_index.json"),
    fixture!("scheduler/scheduler_config.json"),
    fixture!("text_encoder/config.json"),
    fixture!("text_encoder/model.safetensors"),
    fixture!("tokenizer/merges.txt"),
    fixture!("tokenizer/special_tokens_map.json"),
    fixture!("tokenizer/tokenizer_config.json"),
    fixture!("tokenizer/vocab.json"),
    fixture!("unet/config.json"),
    fixture!("unet/diffusion_pytorch_model.safetensors"),
    fixture!("vae/config.json"),
    fixture!("vae/diffusion_pytorch_model.safetensors"),
];

/// Writes the built-in model as a diffusers folder at `dir` (files already there are rewritten).
pub fn write_embedded_model(dir: &Path) -> Result<()> {
    for (name, bytes) in FILES {
        let path = dir.join(name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(DiffusionError::write(parent))?;
        }
        write_bytes(&path, bytes)?;
    }
    Ok(())
}
