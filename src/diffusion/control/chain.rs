//! Controllers run one after another on the same call: e.g. an edit followed by a store that
//! records the edited maps, or prompt-to-prompt's replacement followed by directed diffusion.

use super::{AttentionControl, Site};
use crate::{Result, Tensor};

/// Controllers applied in order: a call is materialised when any of them wants it, and each that
/// wants it edits what the previous ones left. Borrowed, so the caller reads them afterwards.
#[derive(Default)]
pub struct Chain<'a> {
    controls: Vec<&'a mut dyn AttentionControl>,
}

impl<'a> Chain<'a> {
    /// An empty chain (wants nothing).
    pub fn new() -> Self {
        Self { controls: Vec::new() }
    }

    /// `control` after the ones already in the chain.
    pub fn then(mut self, control: &'a mut dyn AttentionControl) -> Self {
        self.controls.push(control);
        self
    }
}

impl AttentionControl for Chain<'_> {
    fn wants(&self, site: &Site) -> bool {
        self.controls.iter().any(|c| c.wants(site))
    }

    fn edit(&mut self, site: &Site, probs: &mut Tensor) -> Result<()> {
        for control in self.controls.iter_mut().filter(|c| c.wants(site)) {
            control.edit(site, probs)?;
        }
        Ok(())
    }

    fn end_step(&mut self, step: usize, latents: &mut Tensor) -> Result<()> {
        for control in &mut self.controls {
            control.end_step(step, latents)?;
        }
        Ok(())
    }

    fn edits_heads_alike(&self, site: &Site) -> bool {
        self.controls.iter().filter(|c| c.wants(site)).all(|c| c.edits_heads_alike(site))
    }
}
