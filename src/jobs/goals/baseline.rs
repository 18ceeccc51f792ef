//! Goals by InstructPix2Pix, the paper's goal-generation baseline: each source is edited by an
//! instruction with no inversion, into the same goal-set layout and manifest as the paper's
//! method, so `lfvoid train --goals` reads either.

use indicatif::ProgressBar;
use serde::{Deserialize, Serialize};

use crate::diffusion::image::{from_decoded, RgbImage};
use crate::diffusion::instruct::InstructRequest;
use crate::diffusion::pipeline::StableDiffusion;
use crate::diffusion::{DiffusionError, Result};

/// How `lfvoid goals --method ip2p` edits a source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InstructGoals {
    /// What to change, e.g. "move the cube to the bottom of the table".
    pub instruction: String,
    /// Image guidance scale (default [`crate::diffusion::DEFAULT_IMAGE_GUIDANCE`]).
    pub image_guidance: f32,
    /// Seed of every source's initial latents: the same for all, so a goal does not depend on
    /// which other sources share its folder or shard.
    pub seed: u64,
}

/// The model must be an InstructPix2Pix folder (its U-Net reads the source's latents).
pub fn check_instruct_model(sd: &StableDiffusion) -> Result<()> {
    if sd.config().image_channels() > 0 {
        return Ok(());
    }
    Err(DiffusionError::Request {
        what: "--model",
        message: format!(
            "--method ip2p needs an InstructPix2Pix folder (unet in_channels twice the latent channels); this U-Net \
             has in_channels {}",
            sd.config().unet.in_channels
        ),
    })
}

/// The goal image of `source`: InstructPix2Pix with `settings`, `steps` DDIM steps and text
/// guidance `guidance`, decoded at the source's size.
pub fn instruct_goal(
    sd: &StableDiffusion,
    source: RgbImage,
    settings: &InstructGoals,
    steps: usize,
    guidance: f32,
) -> Result<RgbImage> {
    let request = InstructRequest {
        image: source,
        instruction: settings.instruction.clone(),
        steps,
        guidance,
        image_guidance: settings.image_guidance,
        seed: settings.seed,
        init_latents: None,
    };
    let sample = sd.instruct(&request, &ProgressBar::hidden())?;
    let mut decoded = from_decoded(&sd.decode(&sample.latents)?)?;
    Ok(decoded.remove(0))
}
