//! Stable Diffusion 1.x weights into host-side stores ([`WeightStore`]), one per component,
//! keyed by diffusers' parameter names: from a diffusers folder as downloaded (one
//! `.safetensors` per component) or from an original CompVis single-file checkpoint through a
//! name map. Pickled `.bin`/`.ckpt` files are refused; every tensor becomes float32. Files are
//! read through the engine's one weight stack ([`crate::nn::SafetensorsFile`]).

mod compvis;

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;

pub use crate::diffusion::component::Component;
use crate::diffusion::config::{UNetConfig, VaeConfig};
use crate::diffusion::error::{DiffusionError, Result};
use crate::nn::weights::LISTED_KEYS;
use crate::nn::{Route, Routed, SafetensorsFile, WeightStore};
use compvis::CheckpointLayout;

/// The text encoder's position-id buffer (an `arange`, stored by older transformers): not a weight.
const POSITION_IDS: &str = "embeddings.position_ids";

/// The prefix transformers before version 5 wrote in front of every `CLIPTextModel` key (the
/// published SD 1.x folders have it); transformers 5 writes none.
const TEXT_MODEL_PREFIX: &str = "text_model.";

/// The weights of the three models of a pipeline.
#[derive(Debug, Clone)]
pub struct StableDiffusionWeights {
    /// U-Net weights, e.g. `down_blocks.0.resnets.0.conv1.weight`.
    pub unet: WeightStore,
    /// VAE weights, e.g. `encoder.mid_block.attentions.0.to_q.weight`.
    pub vae: WeightStore,
    /// Text-encoder weights without the `text_model.` prefix, e.g. `encoder.layers.0.mlp.fc1.weight`.
    pub text_encoder: WeightStore,
}

impl StableDiffusionWeights {
    /// Reads unet/, vae/ and text_encoder/ of a diffusers folder; `progress` counts bytes read
    /// (pass `ProgressBar::hidden()` for none: the library never draws one itself).
    pub fn from_dir(dir: &Path, progress: &ProgressBar) -> Result<Self> {
        Ok(Self {
            unet: load_component(dir, Component::Unet, progress)?,
            vae: load_component(dir, Component::Vae, progress)?,
            text_encoder: load_component(dir, Component::TextEncoder, progress)?,
        })
    }

    /// Reads an original CompVis single-file `.safetensors` checkpoint (model.diffusion_model.*,
    /// first_stage_model.*, cond_stage_model.transformer.*), renaming every key to diffusers'
    /// names; the configs give the layer numbering (use the `sd_v1_5()` presets for the published
    /// checkpoints). Keys with no SD 1.x meaning are an error listing them. `progress` counts
    /// bytes read.
    pub fn from_single_file(path: &Path, unet: &UNetConfig, vae: &VaeConfig, progress: &ProgressBar) -> Result<Self> {
        if is_pickle(path) {
            return Err(DiffusionError::PickledWeights {
                path: path.to_path_buf(),
                suggested: path.with_extension("safetensors"),
            });
        }
        let layout =
            CheckpointLayout { unet_layers_per_block: unet.layers_per_block, vae_levels: vae.block_out_channels.len() };
        let Routed { kept, unknown } =
            SafetensorsFile::open(path)?.read(progress, |key, shape| compvis::route(key, shape, layout))?;
        if !unknown.is_empty() {
            return Err(DiffusionError::UnknownCheckpointKeys {
                path: path.to_path_buf(),
                count: unknown.len(),
                keys: unknown.into_iter().take(LISTED_KEYS).collect(),
            });
        }
        let store = |component: Component| WeightStore::new(component.to_string(), path);
        let mut weights = Self {
            unet: store(Component::Unet),
            vae: store(Component::Vae),
            text_encoder: store(Component::TextEncoder),
        };
        for ((component, name), tensor) in kept {
            weights.store_mut(component).insert(name, tensor)?;
        }
        for (component, prefix) in compvis::COMPONENT_PREFIXES {
            if weights.store_mut(component).is_empty() {
                return Err(DiffusionError::IncompleteCheckpoint { path: path.to_path_buf(), component, prefix });
            }
        }
        Ok(weights)
    }

    fn store_mut(&mut self, component: Component) -> &mut WeightStore {
        match component {
            Component::Unet => &mut self.unet,
            Component::Vae => &mut self.vae,
            Component::TextEncoder => &mut self.text_encoder,
        }
    }
}

/// Reads one component of the diffusers folder `dir` (e.g. `dir/unet/diffusion_pytorch_model.safetensors`).
/// Text-encoder keys lose their `text_model.` prefix where they have one (the store notes it);
/// VAE attention keys
/// saved by diffusers before 0.14 (`query`, `key`, `value`, `proj_attn`) get today's names.
/// `progress` counts bytes read.
pub fn load_component(dir: &Path, component: Component, progress: &ProgressBar) -> Result<WeightStore> {
    let path = weight_file(&dir.join(component.dir_name()), component)?;
    let mut prefixed = false;
    let routed = SafetensorsFile::open(&path)?.read(progress, |key, shape| {
        let name = match component {
            Component::TextEncoder => {
                let stripped = key.strip_prefix(TEXT_MODEL_PREFIX);
                prefixed |= stripped.is_some();
                let name = stripped.unwrap_or(key);
                if name == POSITION_IDS {
                    return Route::Skip;
                }
                name.to_string()
            }
            Component::Vae => modern_vae_attention_name(key),
            Component::Unet => key.to_string(),
        };
        Route::Keep { to: name, shape: shape.to_vec() }
    })?;
    let mut store = WeightStore::new(component.to_string(), &path).with_stripped_prefix(if prefixed {
        TEXT_MODEL_PREFIX
    } else {
        ""
    });
    for (name, tensor) in routed.kept {
        store.insert(name, tensor)?;
    }
    Ok(store)
}

/// Finds a component's `.safetensors` file (full precision first, then the fp16 variant);
/// a folder holding only pickled weights is refused with the conversion command.
pub fn weight_file(component_dir: &Path, component: Component) -> Result<PathBuf> {
    let stem = component.file_stem();
    let candidates = [format!("{stem}.safetensors"), format!("{stem}.fp16.safetensors")];
    if let Some(found) = candidates.iter().map(|name| component_dir.join(name)).find(|p| p.is_file()) {
        return Ok(found);
    }
    let pickled = [format!("{stem}.bin"), format!("{stem}.fp16.bin")];
    if let Some(path) = pickled.iter().map(|name| component_dir.join(name)).find(|p| p.is_file()) {
        return Err(DiffusionError::PickledWeights { path, suggested: component_dir.join(&candidates[0]) });
    }
    Err(DiffusionError::MissingWeightFile {
        component,
        dir: component_dir.to_path_buf(),
        expected: candidates.join(" or "),
    })
}

/// Whether `path` names a pickled PyTorch file, which is never unpickled.
fn is_pickle(path: &Path) -> bool {
    matches!(path.extension().and_then(|e| e.to_str()), Some("bin" | "ckpt" | "pt" | "pth"))
}

/// diffusers < 0.14 saved the VAE's mid-block attention as `query`/`key`/`value`/`proj_attn`;
/// today's names are `to_q`/`to_k`/`to_v`/`to_out.0` (the tensors are the same).
fn modern_vae_attention_name(key: &str) -> String {
    const RENAMES: [(&str, &str); 4] =
        [(".query.", ".to_q."), (".key.", ".to_k."), (".value.", ".to_v."), (".proj_attn.", ".to_out.0.")];
    if key.contains(".mid_block.attentions.") {
        for (old, new) in RENAMES {
            if key.contains(old) {
                return key.replacen(old, new, 1);
            }
        }
    }
    key.to_string()
}
