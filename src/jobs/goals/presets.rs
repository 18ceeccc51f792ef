//! The paper's goal-generation settings per task, as the authors' released scripts ran them
//! (`scripts/run_*.sh` of gaojl19/LfVoid; shared/PAPER.md §1 and §5): the appearance edits with
//! their LocalBlend words, the push edits with the scripts' prompts, tokens and trailing counts and
//! their weakening of 1. Step counts are fractions of the run's steps, so a shorter run keeps their
//! proportions.

use crate::diffusion::control::{BoundingBox, DirectedSpec, EditSpec, StructureMode};

/// A task's goal-generation preset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Preset {
    /// Wipe (simulation): markings wiped off the table.
    WipeSim,
    /// LED (simulation): the light turned from red to green.
    LedSim,
    /// Push (simulation): the cube moved onto the target at the bottom of the table.
    PushSim,
    /// Wipe (real robot).
    WipeReal,
    /// LED (real robot): the duck light switched off.
    LedReal,
    /// Push (real robot).
    PushReal,
}

/// Push (simulation)'s prompt in the released script, with `sks` the DreamBooth token of the cube.
const PUSH_SIM_PROMPT: &str = "A photo of a red sks cube and a gripper on a white table";
/// "sks" and "cube" in [`PUSH_SIM_PROMPT`], counting the start token as 0.
const PUSH_SIM_TOKENS: &[usize] = &[6, 7];
/// Push (real robot)'s prompt in the released script: "sks" before "red".
const PUSH_REAL_PROMPT: &str = "A photo of a sks red cube and a gripper on a white table";
/// "sks", "red" and "cube" in [`PUSH_REAL_PROMPT`].
const PUSH_REAL_TOKENS: &[usize] = &[5, 6, 7];
/// Directed Diffusion edits the first 10 of 50 steps.
const PUSH_DD_FRACTION: f32 = 0.2;
/// The released scripts' weakening: their mask is a boolean tensor, so the 0.01 written there
/// becomes 1 and nothing is weakened (Directed Diffusion's own code weakens by 0.01).
pub const RELEASED_WEAKEN: f32 = 1.0;

impl Preset {
    /// Every preset, in the order the command line lists them.
    pub const ALL: [Preset; 6] =
        [Self::WipeSim, Self::LedSim, Self::PushSim, Self::WipeReal, Self::LedReal, Self::PushReal];

    /// The name on the command line and in manifests.
    pub fn name(self) -> &'static str {
        match self {
            Self::WipeSim => "wipe-sim",
            Self::LedSim => "led-sim",
            Self::PushSim => "push-sim",
            Self::WipeReal => "wipe-real",
            Self::LedReal => "led-real",
            Self::PushReal => "push-real",
        }
    }

    /// Whether the paper runs this preset on a DreamBooth-tuned model (`lfvoid dreambooth`).
    pub fn wants_dreambooth(self) -> bool {
        !matches!(self, Self::LedSim | Self::LedReal)
    }

    /// Null-text inner steps of the reference scripts: 10 for structure edits, 5 for appearance.
    pub fn inner_steps(self) -> usize {
        if self.is_structure() {
            10
        } else {
            5
        }
    }

    fn is_structure(self) -> bool {
        matches!(self, Self::PushSim | Self::PushReal)
    }

    /// The preset's edit for a run of `steps` steps.
    pub fn spec(self, steps: usize) -> EditSpec {
        let appearance =
            |[source, target]: [&str; 2], self_steps: f32, (word, weight): (&str, f32), blend: [&str; 2]| EditSpec {
                self_steps,
                reweight: vec![(word.to_string(), weight)],
                blend_words: blend.map(str::to_string).to_vec(),
                ..EditSpec::new(source, target, steps)
            };
        let push = |prompt: &str, tokens: &[usize], trailing: usize, bbox: BoundingBox| EditSpec {
            directed: Some(DirectedSpec {
                trailing,
                steps: (PUSH_DD_FRACTION * steps as f32).round() as usize,
                weaken: RELEASED_WEAKEN,
                mode: StructureMode::P2pDd,
                ..DirectedSpec::new(bbox, tokens.to_vec())
            }),
            ..EditSpec::new(prompt, prompt, steps)
        };
        let wipe = || {
            appearance(
                ["A robot white table with markings on it", "A robot white table with nothing on it"],
                0.0,
                ("nothing", 3.0),
                ["markings", "nothing"],
            )
        };
        match self {
            Self::WipeSim | Self::WipeReal => wipe(),
            Self::LedSim => appearance(
                ["A red cylinder on a white table", "A green cylinder on a white table"],
                1.0,
                ("green", 3.0),
                ["red", "green"],
            ),
            Self::LedReal => appearance(
                ["A white table with a yellow duck light", "A white table with a dark duck light"],
                0.1,
                ("dark", 2.0),
                ["yellow", "dark"],
            ),
            Self::PushSim => {
                push(PUSH_SIM_PROMPT, PUSH_SIM_TOKENS, 20, BoundingBox { x0: 0.5, x1: 0.7, y0: 0.7, y1: 0.9 })
            }
            Self::PushReal => {
                push(PUSH_REAL_PROMPT, PUSH_REAL_TOKENS, 30, BoundingBox { x0: 0.1, x1: 0.3, y0: 0.7, y1: 0.9 })
            }
        }
    }
}

impl std::str::FromStr for Preset {
    type Err = String;

    fn from_str(name: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|p| p.name() == name).ok_or_else(|| {
            let known: Vec<&str> = Self::ALL.iter().map(|p| p.name()).collect();
            format!("unknown preset `{name}`; use one of {}", known.join(", "))
        })
    }
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_follow_the_released_scripts_and_scale_with_the_steps() {
        let led = Preset::LedSim.spec(50);
        assert_eq!(led.cross_steps, 0.8);
        assert_eq!(led.self_steps, 1.0);
        assert_eq!(led.reweight, vec![("green".to_string(), 3.0)]);
        assert_eq!(led.blend_words, ["red", "green"]);
        let led_real = Preset::LedReal.spec(50);
        assert_eq!((led_real.self_steps, led_real.blend_words.clone()), (0.1, vec!["yellow".into(), "dark".into()]));
        for wipe in [Preset::WipeSim, Preset::WipeReal] {
            assert_eq!(wipe.spec(50).blend_words, ["markings", "nothing"], "{wipe}");
        }
        let sim = Preset::PushSim.spec(50);
        assert_eq!(sim.source_prompt, "A photo of a red sks cube and a gripper on a white table");
        let push = sim.directed.unwrap();
        assert_eq!((push.steps, push.trailing, push.tokens.clone(), push.weaken), (10, 20, vec![6, 7], 1.0));
        assert_eq!(Preset::PushSim.spec(10).directed.unwrap().steps, 2, "DD steps are a fraction of the run");
        let real = Preset::PushReal.spec(50);
        assert_eq!(real.source_prompt, "A photo of a sks red cube and a gripper on a white table");
        assert_eq!(real.target_prompts, std::slice::from_ref(&real.source_prompt));
        let push = real.directed.unwrap();
        assert_eq!((push.trailing, push.tokens.clone(), push.weaken, push.bbox.x0), (30, vec![5, 6, 7], 1.0, 0.1));
        assert!(Preset::WipeSim.wants_dreambooth() && !Preset::LedSim.wants_dreambooth());
        assert_eq!((Preset::PushSim.inner_steps(), Preset::WipeSim.inner_steps()), (10, 5));
        for preset in Preset::ALL {
            assert_eq!(preset.name().parse::<Preset>().unwrap(), preset);
        }
        assert!("push".parse::<Preset>().unwrap_err().contains("push-sim"));
    }
}
