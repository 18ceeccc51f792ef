//! The action forms an env takes, as robosuite's benchmark drives its arm: OSC_POSE's 6-D pose
//! deltas (the default) or today's 3-D position deltas, and the check every action passes.

use std::fmt;
use std::str::FromStr;

use rapier3d::glamx::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::EnvError;

/// How far from the tool an action component of ±1 sets the step's goal, metres (robosuite's
/// OSC_POSE `output_max` 0.05); the servo covers about 1.5 cm of it per step at full action.
pub const MAX_STEP_METRES: f64 = 0.05;
/// How far from the hand's orientation a rotation component of ±1 turns the step's goal, radians
/// (robosuite's OSC_POSE `output_max` 0.5 for its rotation part).
pub const MAX_TURN_RADIANS: f64 = 0.5;

/// Which action form an env takes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionMode {
    /// robosuite's OSC_POSE, the benchmark's controller: `[dx, dy, dz, rx, ry, rz]`, a position
    /// delta of up to 5 cm and an axis-angle turn of the hand of up to 0.5 rad (world frame).
    #[default]
    Pose,
    /// `[dx, dy, dz]`: a position delta only; the hand keeps pointing straight down.
    Position,
}

impl ActionMode {
    /// Both forms.
    pub const ALL: [ActionMode; 2] = [ActionMode::Pose, ActionMode::Position];

    /// The lower-case name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            ActionMode::Pose => "pose",
            ActionMode::Position => "position",
        }
    }

    /// Components of one action, each in [-1, 1]: 6 for pose, 3 for position.
    pub fn dim(self) -> usize {
        match self {
            ActionMode::Pose => 6,
            ActionMode::Position => 3,
        }
    }
}

impl fmt::Display for ActionMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ActionMode {
    type Err = EnvError;

    fn from_str(s: &str) -> Result<Self, EnvError> {
        ActionMode::ALL.into_iter().find(|m| m.name() == s).ok_or_else(|| EnvError::UnknownActionMode(s.to_owned()))
    }
}

/// A checked action in physical units: where the step's goal lies from the tool and how the
/// hand's goal orientation turns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Position delta, metres.
    pub translation: DVec3,
    /// Rotation vector (axis times angle, world frame), radians; zero in position mode.
    pub rotation: DVec3,
}

/// Checks one env's action against `mode`: it must have `mode.dim()` components, all finite
/// (those outside [-1, 1] are clipped); `env` only labels the error.
pub fn checked_action(env: usize, mode: ActionMode, action: &[f32]) -> Result<Command, EnvError> {
    if action.len() != mode.dim() {
        return Err(EnvError::ActionLength { env, got: action.len(), mode });
    }
    if !action.iter().all(|a| a.is_finite()) {
        return Err(EnvError::NonFiniteAction { env, action: action.to_vec() });
    }
    let c = |i: usize| f64::from(action.get(i).map_or(0.0, |a| a.clamp(-1.0, 1.0)));
    Ok(Command {
        translation: DVec3::new(c(0), c(1), c(2)) * MAX_STEP_METRES,
        rotation: DVec3::new(c(3), c(4), c(5)) * MAX_TURN_RADIANS,
    })
}

/// The action in `mode` that asks for `translation` (metres) and `rotation` (radians), each
/// component clipped to `limit` (at most 1): how the scripted policies and tests speak to an env.
pub fn action_for(mode: ActionMode, translation: DVec3, rotation: DVec3, limit: f64) -> Vec<f32> {
    let t = translation / MAX_STEP_METRES;
    let r = rotation / MAX_TURN_RADIANS;
    [t.x, t.y, t.z, r.x, r.y, r.z].iter().take(mode.dim()).map(|v| v.clamp(-limit, limit) as f32).collect()
}
