//! The inversion file: one inverted image as a safetensors file any implementation can read
//! (float32 tensors `latent_T` [1, C, h, w], `null_embeddings` [S, 77, D] in sampling order, and
//! `ddim_latents` [S+1, 1, C, h, w] when the method needs them), with the settings and the model
//! it was made with in the metadata, so that it is never used with another model or step count.
//! A file another implementation wrote (the same tensors, `null_embeddings` also as
//! [S, 1, 77, D], no lfvoid metadata) is read too: its steps come from `null_embeddings`, and
//! since nothing says which model made it, the model check is skipped with a warning.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, TensorView};

use crate::diffusion::inversion::{Inversion, InversionMethod};
use crate::diffusion::pipeline::StableDiffusion;
use crate::diffusion::tokenizer::CONTEXT_LENGTH;
use crate::diffusion::{DiffusionError, Result};
use crate::nn::{read_tensors, HostTensors};
use crate::ops::layout::{concat, narrow};
use crate::{Gpu, Tensor};
use lfvoid_envs::output::write_bytes;

/// The `format` metadata value of files this version writes.
pub const INVERSION_FORMAT: &str = "lfvoid-inversion-1";

const LATENT_T: &str = "latent_T";
const NULL_EMBEDDINGS: &str = "null_embeddings";
const DDIM_LATENTS: &str = "ddim_latents";

/// How an inversion was made, stored as the file's metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct InversionMeta {
    /// DDIM steps S.
    pub steps: usize,
    /// How the null embeddings were found (null-text for another implementation's file).
    pub method: InversionMethod,
    /// The prompt, guidance, schedule and model, as lfvoid records them; None for a file that
    /// another implementation wrote.
    pub made: Option<Provenance>,
}

/// What lfvoid records about the making of an inversion, beyond its steps and method.
#[derive(Debug, Clone, PartialEq)]
pub struct Provenance {
    /// The source prompt.
    pub prompt: String,
    /// The guidance scale the null embeddings were fitted for.
    pub guidance: f32,
    /// The sampling timesteps, noisiest first.
    pub timesteps: Vec<usize>,
    /// The model folder's name.
    pub model: String,
    /// The U-Net weights' fingerprint.
    pub unet_fingerprint: String,
}

impl InversionMeta {
    /// The metadata of an inversion of `sd` (folder name `model`) with `prompt`, `steps`,
    /// `guidance` and `method`.
    pub fn new(
        sd: &StableDiffusion,
        model: &str,
        prompt: &str,
        steps: usize,
        guidance: f32,
        method: InversionMethod,
    ) -> Result<Self> {
        let made = Provenance {
            prompt: prompt.to_string(),
            guidance,
            timesteps: sd.scheduler().timesteps(steps)?,
            model: model.to_string(),
            unet_fingerprint: sd.unet_fingerprint().to_string(),
        };
        Ok(Self { steps, method, made: Some(made) })
    }

    /// An error unless this inversion was made with `sd`'s U-Net and the schedule of `steps`
    /// steps; `path` names the file. For another implementation's file only the step count can
    /// be checked: the result is then the one-line warning saying so.
    pub fn check_fits(&self, path: &Path, sd: &StableDiffusion, model: &str, steps: usize) -> Result<Option<String>> {
        let mismatch =
            |message: String| Err(DiffusionError::InversionFile { path: path.to_path_buf(), source: message.into() });
        let wrong_steps = || {
            mismatch(format!(
                "it was made for {} steps, not {steps}; pass --steps {} or invert again with --steps {steps}",
                self.steps, self.steps
            ))
        };
        let Some(made) = &self.made else {
            if self.steps != steps {
                return wrong_steps();
            }
            return Ok(Some(format!(
                "warning: {} has no lfvoid metadata (another implementation's file?): {} steps from `{NULL_EMBEDDINGS}`,                  null-text assumed, and the model check is skipped, so it must come from `{model}`",
                path.display(),
                self.steps
            )));
        };
        if made.unet_fingerprint != sd.unet_fingerprint() {
            return mismatch(format!(
                "it was made with model `{}` (U-Net {}), not with `{model}` (U-Net {}); invert the image again \
                 with this model",
                made.model,
                made.unet_fingerprint,
                sd.unet_fingerprint()
            ));
        }
        if self.steps != steps || made.timesteps != sd.scheduler().timesteps(steps)? {
            return wrong_steps();
        }
        Ok(None)
    }
}

/// An inversion with its metadata, as stored in one file.
#[derive(Debug, Clone)]
pub struct InversionRecord {
    /// The tensors.
    pub inversion: Inversion,
    /// How it was made.
    pub meta: InversionMeta,
}

impl InversionRecord {
    /// Writes the record to `path` whole or not at all.
    pub fn write(&self, path: &Path) -> Result<()> {
        let inv = &self.inversion;
        let mut tensors: Vec<(&str, Tensor)> = vec![
            (LATENT_T, inv.latent_t.clone()),
            (NULL_EMBEDDINGS, concat(&inv.null_embeddings.iter().collect::<Vec<_>>(), 0)?),
        ];
        if let Some(latents) = &inv.ddim_latents {
            let stacked = concat(&latents.iter().collect::<Vec<_>>(), 0)?;
            let mut dims = vec![latents.len()];
            dims.extend_from_slice(latents[0].dims());
            tensors.push((DDIM_LATENTS, stacked.reshape(dims)?));
        }
        let data: Vec<(&str, Vec<usize>, Vec<f32>)> =
            tensors.iter().map(|(name, t)| Ok((*name, t.dims().to_vec(), t.to_vec_f32()?))).collect::<Result<_>>()?;
        let views = data
            .iter()
            .map(|(name, dims, values)| {
                TensorView::new(Dtype::F32, dims.clone(), bytemuck::cast_slice(values))
                    .map(|view| (*name, view))
                    .map_err(DiffusionError::write(path))
            })
            .collect::<Result<Vec<_>>>()?;
        let metadata = self.meta.made.as_ref().map(|made| -> HashMap<String, String> {
            [
                ("format", INVERSION_FORMAT.to_string()),
                ("prompt", made.prompt.clone()),
                ("steps", self.meta.steps.to_string()),
                ("guidance", made.guidance.to_string()),
                ("method", self.meta.method.name().to_string()),
                ("timesteps", serde_json::to_string(&made.timesteps).expect("integers serialise")),
                ("model", made.model.clone()),
                ("unet_fingerprint", made.unet_fingerprint.clone()),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect()
        });
        let bytes = safetensors::tensor::serialize(views, metadata).map_err(DiffusionError::write(path))?;
        Ok(write_bytes(path, &bytes)?)
    }

    /// Reads a record written by [`InversionRecord::write`], or the tensors alone as another
    /// implementation writes them (see the module's doc), onto `gpu`.
    pub fn read(gpu: &Gpu, path: &Path) -> Result<Self> {
        let bad = |message: String| DiffusionError::InversionFile { path: path.to_path_buf(), source: message.into() };
        let HostTensors { tensors, metadata } = read_tensors(path, |_| true)
            .map_err(|e| DiffusionError::InversionFile { path: path.to_path_buf(), source: e.into() })?;
        let take = |name: &str| {
            tensors
                .get(name)
                .ok_or_else(|| bad(format!("no tensor `{name}` (found {:?})", tensors.keys().collect::<Vec<_>>())))
        };
        let latent = take(LATENT_T)?;
        let nulls = take(NULL_EMBEDDINGS)?;
        let null_dims = match nulls.shape[..] {
            [s, CONTEXT_LENGTH, d] | [s, 1, CONTEXT_LENGTH, d] => [s, CONTEXT_LENGTH, d],
            _ => {
                return Err(bad(format!(
                    "`{NULL_EMBEDDINGS}` has shape {:?}; expected [S, 77, D] or [S, 1, 77, D]",
                    nulls.shape
                )))
            }
        };
        let meta = if metadata.contains_key("format") {
            read_meta(&metadata, &bad)?
        } else {
            InversionMeta { steps: null_dims[0], method: InversionMethod::NullText, made: None }
        };
        let (s, method) = (meta.steps, meta.method);
        if latent.shape.len() != 4 || latent.shape[0] != 1 {
            return Err(bad(format!("`{LATENT_T}` has shape {:?}; expected [1, C, h, w]", latent.shape)));
        }
        if null_dims[0] != s {
            return Err(bad(format!("`{NULL_EMBEDDINGS}` has shape {:?}; expected [{s}, 77, D]", nulls.shape)));
        }
        let null_all = Tensor::from_f32(gpu, &nulls.data, null_dims)?;
        let null_embeddings = (0..s).map(|i| narrow(&null_all, 0, i, 1)).collect::<crate::Result<_>>()?;
        let ddim_latents = match tensors.get(DDIM_LATENTS) {
            None if method.keeps_trajectory() => {
                return Err(bad(format!("method {method} needs `{DDIM_LATENTS}`, which the file lacks")))
            }
            None => None,
            Some(all) => {
                let mut want = vec![s + 1];
                want.extend_from_slice(&latent.shape);
                if all.shape != want {
                    return Err(bad(format!("`{DDIM_LATENTS}` has shape {:?}; expected {want:?}", all.shape)));
                }
                let stacked =
                    Tensor::from_f32(gpu, &all.data, [s + 1, latent.shape[1], latent.shape[2], latent.shape[3]])?;
                Some((0..=s).map(|i| narrow(&stacked, 0, i, 1)).collect::<crate::Result<_>>()?)
            }
        };
        Ok(Self {
            inversion: Inversion {
                latent_t: Tensor::from_f32(gpu, &latent.data, latent.shape.clone())?,
                null_embeddings,
                ddim_latents,
                losses: Vec::new(),
            },
            meta,
        })
    }
}

/// The metadata of a file lfvoid wrote; `bad` makes the error naming the file.
fn read_meta(metadata: &HashMap<String, String>, bad: &dyn Fn(String) -> DiffusionError) -> Result<InversionMeta> {
    let field = |key: &str| {
        metadata.get(key).cloned().ok_or_else(|| bad(format!("no `{key}` in the metadata; is it an inversion file?")))
    };
    let number =
        |key: &str| -> Result<f64> { field(key)?.parse::<f64>().map_err(|e| bad(format!("metadata `{key}`: {e}"))) };
    let method_name = field("method")?;
    let method = InversionMethod::from_name(&method_name).ok_or_else(|| {
        bad(format!("unknown method `{method_name}` in the metadata; known: null-text, negative-prompt, direct"))
    })?;
    let made = Provenance {
        prompt: field("prompt")?,
        guidance: number("guidance")? as f32,
        timesteps: serde_json::from_str(&field("timesteps")?).map_err(|e| bad(format!("metadata `timesteps`: {e}")))?,
        model: field("model")?,
        unet_fingerprint: field("unet_fingerprint")?,
    };
    Ok(InversionMeta { steps: number("steps")? as usize, method, made: Some(made) })
}

/// The name of a model folder as inversion files record it: its last path component.
pub fn model_name(dir: &Path) -> String {
    dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| dir.display().to_string())
}

/// The inversion file for source image `image` inside folder `dir`: `<stem>.safetensors`.
pub fn inversion_path(dir: &Path, image: &Path) -> PathBuf {
    let stem = image.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "image".into());
    dir.join(format!("{stem}.safetensors"))
}
