//! `lfvoid edit` as a library function: an inversion file and an edit in, the goal image out
//! (and, when asked, the target's latents and the decoded source branch).

use std::path::PathBuf;

use indicatif::ProgressBar;

use crate::diffusion::control::local_blend::check_maps;
use crate::diffusion::control::{EditController, EditSpec, MapperKind};
use crate::diffusion::edit_sampling::EditRequest;
use crate::diffusion::image::{from_decoded, RgbImage};
use crate::diffusion::pipeline::StableDiffusion;
use crate::diffusion::Result;
use crate::jobs::generate::write_latents;
use crate::jobs::inversion_file::{model_name, InversionRecord};
use crate::jobs::precision::{load_model, ModelDType};
use crate::ops::layout::narrow;
use crate::{Gpu, Tensor};

/// Everything `lfvoid edit` is asked to do.
#[derive(Debug, Clone)]
pub struct EditOptions {
    /// The diffusers SD 1.x folder the inversion was made with.
    pub model: PathBuf,
    /// Weights and activations in f16 or f32 (None: f16 where the adapter has SHADER_F16).
    pub dtype: Option<ModelDType>,
    /// The inversion file.
    pub inversion: PathBuf,
    /// Prompts, steps and controllers.
    pub spec: EditSpec,
    /// Guidance scale (default [`crate::diffusion::DEFAULT_GUIDANCE`]).
    pub guidance: f32,
    /// Where to write the target's final latents [1, 4, h, w] as tensor `latents`.
    pub save_latents: Option<PathBuf>,
    /// Where to write the decoded source branch as PNG.
    pub save_source: Option<PathBuf>,
    /// The goal PNG.
    pub out: PathBuf,
}

/// An edit's two branches, decoded.
#[derive(Debug, Clone)]
pub struct EditedImages {
    /// The final latents of the first target branch [1, C, h, w].
    pub target_latents: Tensor,
    /// The first target branch as an image: the goal.
    pub target: RgbImage,
    /// The source branch as an image: the reconstruction.
    pub source: RgbImage,
    /// Replace or Refine, per target prompt.
    pub mappers: Vec<MapperKind>,
    /// Kernel dispatches of the edit's sampling (both branches, all steps).
    pub dispatches: u64,
}

/// Refuses, before any inversion or sampling, an edit of latents of `latent` (height, width)
/// whose LocalBlend would find no maps on this model; the error would otherwise come at the
/// blend's first step.
pub fn check_blend_fits(sd: &StableDiffusion, spec: &EditSpec, latent: (usize, usize)) -> Result<()> {
    if spec.blend_words.is_empty() {
        return Ok(());
    }
    Ok(check_maps(&sd.config().unet, latent)?)
}

/// Runs `spec` on an inversion with `sd` and decodes both branches; `progress` counts steps.
pub fn edit_inversion(
    sd: &StableDiffusion,
    record: &InversionRecord,
    spec: &EditSpec,
    guidance: f32,
    progress: &ProgressBar,
) -> Result<EditedImages> {
    check_blend_fits(sd, spec, record.inversion.latent_size())?;
    let mut controller = EditController::new(spec, sd.tokenizer(), sd.gpu())?;
    let mappers = controller.mappers().to_vec();
    let prompts: Vec<String> = std::iter::once(&spec.source_prompt).chain(&spec.target_prompts).cloned().collect();
    let request = EditRequest { prompts, steps: spec.num_steps, guidance };
    let dispatched = sd.gpu().dispatch_count();
    let latents = sd.edit(&record.inversion, &request, Some(&mut controller), progress)?;
    let dispatches = sd.gpu().dispatch_count() - dispatched;
    let decoded = from_decoded(&sd.decode(&narrow(&latents, 0, 0, 2)?)?)?;
    let [source, target]: [RgbImage; 2] = decoded.try_into().expect("two branches decoded");
    Ok(EditedImages { target_latents: narrow(&latents, 0, 1, 1)?, target, source, mappers, dispatches })
}

/// Loads the model and the inversion (checked to fit), edits, and writes the outputs. Also
/// gives the notes to print: the warning for an inversion without lfvoid metadata and the note
/// on a scheduler config run as DDIM.
pub fn edit(
    gpu: &Gpu,
    options: &EditOptions,
    load_progress: &ProgressBar,
    progress: &ProgressBar,
) -> Result<(EditedImages, Vec<String>)> {
    let record = InversionRecord::read(gpu, &options.inversion)?;
    let sd = load_model(gpu, &options.model, options.dtype, load_progress)?;
    let warning =
        record.meta.check_fits(&options.inversion, &sd, &model_name(&options.model), options.spec.num_steps)?;
    let edited = edit_inversion(&sd, &record, &options.spec, options.guidance, progress)?;
    if let Some(path) = &options.save_latents {
        write_latents(path, &edited.target_latents)?;
    }
    if let Some(path) = &options.save_source {
        edited.source.write_png(path)?;
    }
    edited.target.write_png(&options.out)?;
    Ok((edited, warning.into_iter().chain(sd.config().scheduler_origin.note()).collect()))
}
