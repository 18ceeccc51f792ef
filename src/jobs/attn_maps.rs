//! `lfvoid attn-maps`: an edit of an inversion run with a recorder behind its controller, drawn as
//! the target prompt's per-word cross-attention maps at one resolution over the steps.

use std::path::PathBuf;

use indicatif::ProgressBar;

use crate::diffusion::control::{AttentionControl, Chain, EditController, EditSpec, PromptTokens, Site};
use crate::diffusion::edit_sampling::EditRequest;
use crate::diffusion::DiffusionError;
use crate::jobs::edit::check_blend_fits;
use crate::jobs::inversion_file::{model_name, InversionRecord};
use crate::jobs::precision::{load_model, ModelDType};
use crate::ops::layout::narrow;
use crate::report::attention_maps::{write, AttentionGrid};
use crate::{Gpu, Result, Tensor};

/// Most steps shown as rows; longer runs show this many, evenly spaced.
pub const MAX_ROWS: usize = 10;

/// Everything `lfvoid attn-maps` is asked to do.
#[derive(Debug, Clone)]
pub struct AttnMapsOptions {
    /// The diffusers SD 1.x folder the inversion was made with.
    pub model: PathBuf,
    /// Weights and activations in f16 or f32 (None: f16 where the adapter has SHADER_F16).
    pub dtype: Option<ModelDType>,
    /// The inversion file.
    pub inversion: PathBuf,
    /// The edit whose target branch is drawn.
    pub spec: EditSpec,
    /// Guidance scale.
    pub guidance: f32,
    /// Side of the square maps drawn (16 in the paper's figures at 512 px).
    pub res: usize,
    /// The PNG to write.
    pub out: PathBuf,
}

/// Keeps, per step, the first target's cross-attention maps at one resolution, averaged over the
/// layers and heads there: [h·w, 77] per step, on the host.
struct StepMaps {
    side: usize,
    sum: Option<Tensor>,
    calls: usize,
    res: (usize, usize),
    steps: Vec<Vec<f32>>,
}

impl AttentionControl for StepMaps {
    fn wants(&self, site: &Site) -> bool {
        site.cross && site.res.0 == self.side
    }

    fn edit(&mut self, site: &Site, probs: &mut Tensor) -> Result<()> {
        // The first target's conditional row, averaged over heads: [1, Lq, 77].
        let maps = narrow(probs, 0, site.cond_start + 1, 1)?.mean(1, false)?;
        self.sum = Some(match self.sum.take() {
            Some(sum) => sum.add(&maps)?,
            None => maps,
        });
        self.calls += 1;
        self.res = site.res;
        Ok(())
    }

    fn end_step(&mut self, _step: usize, _latents: &mut Tensor) -> Result<()> {
        let sum = self.sum.take();
        let values = match sum {
            Some(sum) => sum.scale(1.0 / self.calls as f32)?.to_vec_f32()?,
            None => Vec::new(),
        };
        self.steps.push(values);
        self.calls = 0;
        Ok(())
    }
}

/// The steps drawn for a run of `steps`: all, or [`MAX_ROWS`] evenly spaced from first to last.
pub fn shown_steps(steps: usize) -> Vec<usize> {
    if steps <= MAX_ROWS {
        return (0..steps).collect();
    }
    (0..MAX_ROWS).map(|i| (i * (steps - 1) + (MAX_ROWS - 1) / 2) / (MAX_ROWS - 1)).collect()
}

/// Runs the edit with the recorder and writes the figure; `progress` counts steps. Gives the
/// warning to print when the inversion has no lfvoid metadata.
pub fn attn_maps(
    gpu: &Gpu,
    options: &AttnMapsOptions,
    load_progress: &ProgressBar,
    progress: &ProgressBar,
) -> Result<Option<String>, DiffusionError> {
    let record = InversionRecord::read(gpu, &options.inversion)?;
    let sd = load_model(gpu, &options.model, options.dtype, load_progress)?;
    let spec = &options.spec;
    let warning = record.meta.check_fits(&options.inversion, &sd, &model_name(&options.model), spec.num_steps)?;
    check_blend_fits(&sd, spec, record.inversion.latent_size())?;
    let mut controller = EditController::new(spec, sd.tokenizer(), sd.gpu())?;
    let mut recorder = StepMaps { side: options.res, sum: None, calls: 0, res: (0, 0), steps: Vec::new() };
    let prompts: Vec<String> = std::iter::once(&spec.source_prompt).chain(&spec.target_prompts).cloned().collect();
    let request = EditRequest { prompts, steps: spec.num_steps, guidance: options.guidance };
    {
        let mut chain = Chain::new().then(&mut controller).then(&mut recorder);
        sd.edit(&record.inversion, &request, Some(&mut chain), progress)?;
    }
    if recorder.steps.iter().all(Vec::is_empty) {
        return Err(DiffusionError::Request {
            what: "--res",
            message: format!(
                "the U-Net has no cross-attention at {0}x{0}; give a side it has (the latent side divided by 1, 2, 4 or 8)",
                options.res
            ),
        });
    }
    let target = PromptTokens::new(sd.tokenizer(), &spec.target_prompts[0])?;
    let mut words: Vec<(String, Vec<usize>)> =
        target.words.iter().map(|w| (w.text.clone(), w.positions.clone().collect())).collect();
    words.push(("<end>".into(), vec![target.eos]));
    let (h, w) = recorder.res;
    let steps = shown_steps(spec.num_steps);
    let maps = steps
        .iter()
        .map(|&s| {
            let step = &recorder.steps[s];
            words
                .iter()
                .map(|(_, tokens)| {
                    (0..h * w)
                        .map(|q| tokens.iter().map(|&t| step.get(q * 77 + t).copied().unwrap_or(0.0)).sum())
                        .collect()
                })
                .collect()
        })
        .collect();
    let grid = AttentionGrid { words: words.into_iter().map(|(w, _)| w).collect(), steps, res: (h, w), maps };
    write(&grid, &options.out)?;
    Ok(warning)
}
