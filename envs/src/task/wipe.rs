//! Wipe: 100 dark markers on the table. A marker is wiped when the pad touches the table (a
//! rapier contact, not proximity) while the marker's centre lies under the pad; wiped markers
//! vanish. Reward terms as robosuite's Wipe: +50 per newly wiped marker, reaching
//! 5·(1 − tanh(5·d)) to the remaining markers' centroid, a contact bonus, a penalty on excess
//! force and +50 on completion.

use rand::Rng;
use rapier3d::glamx::{DMat4, DVec2, DVec3, Mat4, Vec3};
use rapier3d::prelude::*;
use serde::Serialize;

use super::markers::{self, MARKER_RADIUS};
use crate::arm::{tool::PAD_HALF_SIDE, Arm};
use crate::scene::{Part, Scene, Shape};
use crate::world::penetration;

/// Stiffness that turns the pad's depth into the table into a pressing force, newtons per metre.
/// (The pad is kinematic, so the solver applies no force to it; 1 mm of depth reads as 10 N.)
pub const PAD_STIFFNESS: f64 = 10_000.0;
/// Reward per newly wiped marker.
const WIPED_REWARD: f32 = 50.0;
/// Reaching term: `REACH_SCALE · (1 − tanh(REACH_SHARPNESS · d))`.
const REACH_SCALE: f64 = 5.0;
const REACH_SHARPNESS: f64 = 5.0;
/// Contact bonus while pressing with a force in (`PRESSURE_MIN`, `PRESSURE_MAX`] newtons:
/// `CONTACT_REWARD + CONTACT_FORCE_REWARD · force`.
const CONTACT_REWARD: f64 = 0.01;
const CONTACT_FORCE_REWARD: f64 = 0.01;
const PRESSURE_MIN: f64 = 0.5;
const PRESSURE_MAX: f64 = 60.0;
/// Penalty per newton above `PRESSURE_MAX`.
const EXCESS_FORCE_PENALTY: f64 = 0.05;
/// Bonus on the step the last marker is wiped.
const COMPLETION_REWARD: f32 = 50.0;
/// Near-black of the markers.
const MARKER_COLOUR: [f32; 3] = [0.12, 0.1, 0.1];

/// Wipe's per-episode state.
#[derive(Clone, Debug)]
pub struct Wipe {
    /// Marker centres on the table top.
    pub markers: Vec<DVec2>,
    /// Which markers are gone.
    pub wiped: Vec<bool>,
    table: ColliderHandle,
    newly_wiped: u32,
    step_force: Option<f64>,
    completed: bool,
}

/// The reward terms of one Wipe step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct WipeReward {
    /// +50 per marker wiped this step.
    pub wiped: f32,
    /// 5·(1 − tanh(5·d)), d the pad's distance to the remaining markers' centroid (0 when none remain).
    pub reaching: f32,
    /// Bonus for pressing on the table with a force in the allowed band.
    pub contact: f32,
    /// Penalty (≤ 0) for pressing harder than 60 N.
    pub force_penalty: f32,
    /// +50 on the step the last marker goes.
    pub completion: f32,
}

/// Wipe's privileged state, as written next to collected images.
#[derive(Clone, Debug, Serialize)]
pub struct WipeView {
    /// Marker centres, metres.
    pub markers: Vec<[f64; 2]>,
    /// Which markers are gone.
    pub wiped: Vec<bool>,
}

impl Wipe {
    /// Lays out the markers; `table` is the collider the pad must touch.
    pub fn spawn(table: ColliderHandle, rng: &mut impl Rng) -> Self {
        let markers = markers::random_walk(rng);
        let wiped = vec![false; markers.len()];
        Self { markers, wiped, table, newly_wiped: 0, step_force: None, completed: false }
    }

    /// Markers wiped so far.
    pub fn wiped_count(&self) -> u32 {
        self.wiped.iter().filter(|w| **w).count() as u32
    }

    /// The pad's depth into the table when it touches it.
    pub fn pad_penetration(&self, world: &PhysicsWorld, arm: &Arm) -> Option<f64> {
        let pad = *arm.tool_colliders.last()?;
        penetration(world, pad, self.table).map(f64::from)
    }

    /// After a physics sub-step: wipes the markers under the pad if the pad touches the table.
    pub fn after_substep(&mut self, world: &PhysicsWorld, arm: &Arm) {
        let Some(depth) = self.pad_penetration(world, arm) else {
            return;
        };
        let force = PAD_STIFFNESS * depth;
        self.step_force = Some(self.step_force.map_or(force, |f| f.max(force)));
        let to_pad: DMat4 = arm.tool_pose().inverse();
        let half = f64::from(PAD_HALF_SIDE);
        for (marker, wiped) in self.markers.iter().zip(self.wiped.iter_mut()) {
            let local = to_pad.transform_point3(DVec3::new(marker.x, marker.y, 0.0));
            if !*wiped && local.x.abs() <= half && local.y.abs() <= half {
                *wiped = true;
                self.newly_wiped += 1;
            }
        }
    }

    /// This step's reward terms and whether every marker is gone; resets the per-step tallies.
    pub fn evaluate(&mut self, tcp: DVec3) -> (WipeReward, bool) {
        let remaining: Vec<DVec2> =
            self.markers.iter().zip(&self.wiped).filter(|(_, w)| !**w).map(|(m, _)| *m).collect();
        let reaching = if remaining.is_empty() {
            0.0
        } else {
            let centroid = remaining.iter().copied().sum::<DVec2>() / remaining.len() as f64;
            let d = tcp.distance(centroid.extend(0.0));
            REACH_SCALE * (1.0 - (REACH_SHARPNESS * d).tanh())
        };
        let force = self.step_force.unwrap_or(0.0);
        let contact = if force > PRESSURE_MIN && force <= PRESSURE_MAX {
            CONTACT_REWARD + CONTACT_FORCE_REWARD * force
        } else {
            0.0
        };
        let force_penalty = if force > PRESSURE_MAX { -EXCESS_FORCE_PENALTY * force } else { 0.0 };
        let complete = remaining.is_empty();
        let completion = if complete && !self.completed { COMPLETION_REWARD } else { 0.0 };
        self.completed |= complete;
        let reward = WipeReward {
            wiped: WIPED_REWARD * self.newly_wiped as f32,
            reaching: reaching as f32,
            contact: contact as f32,
            force_penalty: force_penalty as f32,
            completion,
        };
        self.newly_wiped = 0;
        self.step_force = None;
        (reward, complete)
    }

    /// Privileged state.
    pub fn view(&self) -> WipeView {
        WipeView { markers: self.markers.iter().map(|m| m.to_array()).collect(), wiped: self.wiped.clone() }
    }

    /// Draws the remaining markers; with `goal`, none.
    pub fn draw(&self, goal: bool, scene: &mut Scene) {
        if goal {
            return;
        }
        let size = Vec3::new(2.0 * MARKER_RADIUS as f32, 2.0 * MARKER_RADIUS as f32, 0.001);
        for (marker, _) in self.markers.iter().zip(&self.wiped).filter(|(_, w)| !**w) {
            let pose = Mat4::from_translation(Vec3::new(marker.x as f32, marker.y as f32, 0.001));
            scene.push(Part::new(Shape::Disc, pose, size, MARKER_COLOUR));
        }
    }
}
