//! Dynamic loss scaling for backward passes through half-precision activations: the loss is
//! multiplied by a large factor so that small gradients stay representable in f16, the factor
//! is taken out of the gradients before the update, and it adapts to the gradients' range as
//! torch.amp's `GradScaler` does.

/// The scale and its rule: start at 2^16; after an overflow (a non-finite gradient) skip the
/// step and halve the scale; after `growth_interval` finite steps in a row, double it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossScaler {
    scale: f32,
    growth_interval: u32,
    finite_steps: u32,
}

/// GradScaler's defaults: initial scale 2^16, growth every 2000 finite steps.
impl Default for LossScaler {
    fn default() -> Self {
        Self { scale: 65536.0, growth_interval: 2000, finite_steps: 0 }
    }
}

/// The checkpoint note holding the scale, and the one holding the finite steps since it last
/// changed.
const SCALE_NOTE: &str = "loss_scale.scale";
const FINITE_NOTE: &str = "loss_scale.finite_steps";

impl LossScaler {
    /// The state as checkpoint notes ([`crate::nn::save_checkpoint`]).
    pub fn notes(&self) -> [(String, String); 2] {
        [(SCALE_NOTE.into(), self.scale.to_string()), (FINITE_NOTE.into(), self.finite_steps.to_string())]
    }

    /// The state saved by [`Self::notes`]; None when the notes hold none (a checkpoint of a
    /// full-precision run) or hold something else.
    pub fn from_notes(notes: &std::collections::HashMap<String, String>) -> Option<Self> {
        let scale = notes.get(SCALE_NOTE)?.parse().ok()?;
        let finite_steps = notes.get(FINITE_NOTE)?.parse().ok()?;
        Some(Self { scale, finite_steps, ..Self::default() })
    }

    /// The factor the loss is multiplied by before the backward.
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// Records whether the last step's gradients were all finite and returns whether its
    /// update may be applied (false: skip it, the scale was halved).
    pub fn update(&mut self, finite: bool) -> bool {
        if !finite {
            self.scale *= 0.5;
            self.finite_steps = 0;
            return false;
        }
        self.finite_steps += 1;
        if self.finite_steps == self.growth_interval {
            self.scale *= 2.0;
            self.finite_steps = 0;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overflow_halves_and_skips_and_a_finite_run_doubles() {
        let mut scaler = LossScaler { growth_interval: 3, ..LossScaler::default() };
        assert!(!scaler.update(false), "an overflow skips its step");
        assert_eq!(scaler.scale(), 32768.0);
        assert!(scaler.update(true) && scaler.update(true));
        assert_eq!(scaler.scale(), 32768.0, "two finite steps are not yet the interval");
        assert!(!scaler.update(false));
        assert_eq!(scaler.scale(), 16384.0, "an overflow restarts the count");
        for _ in 0..3 {
            assert!(scaler.update(true));
        }
        assert_eq!(scaler.scale(), 32768.0, "three finite steps in a row double it");
    }

    #[test]
    fn notes_round_trip_and_absent_notes_give_none() {
        let mut scaler = LossScaler::default();
        scaler.update(false);
        scaler.update(true);
        let notes = scaler.notes().into_iter().collect();
        assert_eq!(LossScaler::from_notes(&notes), Some(scaler));
        assert_eq!(LossScaler::from_notes(&Default::default()), None);
    }
}
