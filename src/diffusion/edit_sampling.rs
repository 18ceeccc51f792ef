//! Editing an inverted image: guided DDIM from the inversion's starting noise with its per-step
//! null embeddings, the source prompt in the first branch and each target prompt in one more,
//! all in one batch so that attention controllers can carry the source's maps into the targets.

use indicatif::ProgressBar;

use crate::autograd::no_grad;
use crate::diffusion::control::{AttentionControl, Chain, Site};
use crate::diffusion::inversion::Inversion;
use crate::diffusion::pipeline::{DenoiseRequest, NullContext, StableDiffusion};
use crate::diffusion::DiffusionError;
use crate::ops::layout::{broadcast_to, concat, narrow};
use crate::{Result, Tensor};

/// What to edit an inversion into.
#[derive(Debug, Clone, PartialEq)]
pub struct EditRequest {
    /// The source prompt first, then the target prompts.
    pub prompts: Vec<String>,
    /// DDIM steps; must be the inversion's (default [`crate::diffusion::DEFAULT_STEPS`]).
    pub steps: usize,
    /// Guidance scale (default [`crate::diffusion::DEFAULT_GUIDANCE`]).
    pub guidance: f32,
}

impl StableDiffusion {
    /// Samples every branch of `request` from `inversion` with `control` asked at each attention
    /// layer; returns the final latents [1 + T, C, h, w], the source branch first. When the
    /// inversion kept its trajectory (direct inversion), the source branch is put back on it
    /// after every step.
    pub fn edit(
        &self,
        inversion: &Inversion,
        request: &EditRequest,
        control: Option<&mut dyn AttentionControl>,
        progress: &ProgressBar,
    ) -> Result<Tensor, DiffusionError> {
        let branches = request.prompts.len();
        if branches == 0 {
            return Err(DiffusionError::Request { what: "prompts", message: "no source prompt given".into() });
        }
        let steps = request.steps;
        if inversion.null_embeddings.len() != steps {
            return Err(DiffusionError::Request {
                what: "--steps",
                message: format!(
                    "{steps} steps for an inversion of {} steps; use --steps {}",
                    inversion.null_embeddings.len(),
                    inversion.null_embeddings.len()
                ),
            });
        }
        no_grad(|| {
            let cond = self.encode_prompts(&request.prompts)?.hidden_states;
            let widen = |t: &Tensor| -> Result<Tensor> {
                let mut dims = t.dims().to_vec();
                dims[0] = branches;
                broadcast_to(t, dims)
            };
            let nulls: Vec<Tensor> = inversion.null_embeddings.iter().map(widen).collect::<Result<_>>()?;
            let run = DenoiseRequest {
                latents: widen(&inversion.latent_t)?,
                cond: &cond,
                uncond: Some(NullContext::PerStep(&nulls)),
                steps,
                guidance: request.guidance,
                eta: 0.0,
                seed: 0,
                image: None,
            };
            match &inversion.ddim_latents {
                Some(trajectory) => {
                    let mut lock = TrajectoryLock { trajectory };
                    let mut chain = match control {
                        Some(control) => Chain::new().then(control),
                        None => Chain::new(),
                    }
                    .then(&mut lock);
                    self.denoise(run, Some(&mut chain), progress)
                }
                None => self.denoise(run, control, progress),
            }
        })
    }
}

/// Puts the source branch (batch row 0) back on the inversion trajectory after every step, as
/// direct inversion asks: after sampling step i the source holds x'_{S−i−1}.
struct TrajectoryLock<'a> {
    trajectory: &'a [Tensor],
}

impl AttentionControl for TrajectoryLock<'_> {
    fn wants(&self, _site: &Site) -> bool {
        false
    }

    fn edit(&mut self, _site: &Site, _probs: &mut Tensor) -> Result<()> {
        Ok(())
    }

    fn end_step(&mut self, step: usize, latents: &mut Tensor) -> Result<()> {
        let source = &self.trajectory[self.trajectory.len() - step - 2];
        let rest = latents.dims()[0] - 1;
        *latents = if rest == 0 { source.clone() } else { concat(&[source, &narrow(latents, 0, 1, rest)?], 0)? };
        Ok(())
    }
}
