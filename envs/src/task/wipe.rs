//! Wipe: 100 brown markers (robosuite's dirt) on the table, scored as robosuite 1.5.2's Wipe scores them. At the end
//! of each control step a marker is wiped when it lies under the pad while the pad presses on the
//! table with more than robosuite's contact threshold (1 N); hovering, however close, wipes
//! nothing. An arm–table contact (any link but the pad) or a joint at its limit pays −10 instead
//! of every other term and ends the episode. The reward is robosuite's, normalised as robosuite
//! normalises it (`reward_scale` 1); the unscaled terms travel in the step's info.

use rand::Rng;
use rapier3d::glamx::{DMat4, DVec2, DVec3, Mat4, Vec3};
use rapier3d::prelude::*;
use serde::Serialize;

use super::markers::{self, MARKER_COUNT, MARKER_RADIUS};
use crate::arm::{tool::PAD_HALF_SIDE, Arm, Reach};
use crate::layout::TABLE_HALF;
use crate::scene::{Part, Scene, Shape};

/// Reward on an arm–table contact or a joint limit, replacing every other term (robosuite's
/// `arm_limit_collision_penalty`).
const ARM_LIMIT_COLLISION_PENALTY: f32 = -10.0;
/// Reward per newly wiped marker (`unit_wiped_reward`).
const UNIT_WIPED_REWARD: f64 = 50.0;
/// Reaching term `DISTANCE_MULTIPLIER · (1 − tanh(DISTANCE_TH_MULTIPLIER · d))` (robosuite's
/// `distance_multiplier` and `distance_th_multiplier`).
const DISTANCE_MULTIPLIER: f64 = 5.0;
const DISTANCE_TH_MULTIPLIER: f64 = 5.0;
/// Reward while the pad presses with more than [`CONTACT_THRESHOLD`] (`wipe_contact_reward`).
const WIPE_CONTACT_REWARD: f64 = 0.01;
/// Smallest pressing force that counts as contact and wipes, newtons (`contact_threshold`).
pub const CONTACT_THRESHOLD: f64 = 1.0;
/// Pressing with a force in (`PRESSURE_THRESHOLD`, `PRESSURE_THRESHOLD_MAX`] newtons pays
/// `WIPE_CONTACT_REWARD + PRESSURE_REWARD_PER_NEWTON · force` (`pressure_threshold`,
/// `pressure_threshold_max` and robosuite's literal 0.01).
const PRESSURE_THRESHOLD: f64 = 0.5;
/// The force above which pressing is penalised, newtons.
pub const PRESSURE_THRESHOLD_MAX: f64 = 60.0;
const PRESSURE_REWARD_PER_NEWTON: f64 = 0.01;
/// Pressing in the rewarded range with more than this many contact points pays
/// [`MANY_CONTACTS_BONUS`] on top (robosuite's `ncon > 50`).
pub const MANY_CONTACTS: u32 = 50;
/// robosuite's `10.0 * wipe_contact_reward`.
const MANY_CONTACTS_BONUS: f64 = 10.0 * WIPE_CONTACT_REWARD;
/// The pressure reward needs more than this many contact points (robosuite's `ncon > 1`).
const PRESSURE_MIN_CONTACTS: u32 = 1;
/// robosuite's wiping pad is a grid of small boxes (7 along its length, 3 across), each touching
/// a flat table at the 4 corners of its face: 84 contact points when the whole face lies on the
/// table, fewer where it overhangs the edge. Ours counts the same grid over its face.
const PAD_CELLS: [usize; 2] = [7, 3];
const POINTS_PER_CELL: u32 = 4;
/// Penalty per newton above [`PRESSURE_THRESHOLD_MAX`] (`excess_force_penalty_mul`).
const EXCESS_FORCE_PENALTY_MUL: f64 = 0.05;
/// The reaching term's value at zero distance over 2: robosuite's 0.5 in its completion reward.
const COMPLETION_REACH_SHARE: f64 = 0.5;
/// Bonus once every marker is wiped: `UNIT_WIPED_REWARD · (WIPE_CONTACT_REWARD + 0.5)` = 25.5
/// (`task_complete_reward`).
const TASK_COMPLETE_REWARD: f64 = UNIT_WIPED_REWARD * (WIPE_CONTACT_REWARD + COMPLETION_REACH_SHARE);
/// robosuite's `reward_scale` default.
const REWARD_SCALE: f64 = 1.0;
/// Dirt brown of the markers, as the paper's Wipe images show them.
pub const MARKER_COLOUR: [f32; 3] = [0.36, 0.22, 0.09];

/// robosuite's reward normalisation for an episode of `horizon` steps: the best episode return
/// (every marker wiped, contact and completion on every step) maps to `REWARD_SCALE · horizon`.
pub fn reward_normalisation(horizon: u32) -> f64 {
    let h = f64::from(horizon);
    REWARD_SCALE * h / (MARKER_COUNT as f64 * UNIT_WIPED_REWARD + h * (WIPE_CONTACT_REWARD + TASK_COMPLETE_REWARD))
}

/// Wipe's per-episode state.
#[derive(Clone, Debug)]
pub struct Wipe {
    /// Marker centres on the table top.
    pub markers: Vec<DVec2>,
    /// Which markers are gone.
    pub wiped: Vec<bool>,
    table: ColliderHandle,
    scale: f32,
}

/// The unscaled reward terms of one Wipe step, as robosuite adds them, and the normalisation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct WipeReward {
    /// −10 on an arm–table contact or a joint limit (every other term is then 0).
    pub arm_limit_collision: f32,
    /// +50 per marker wiped this step.
    pub wiped: f32,
    /// 5·(1 − tanh(5·d)), d the pad's distance to the remaining markers' centroid (0 when none remain).
    pub reaching: f32,
    /// +0.01 while the pad presses with more than 1 N.
    pub contact: f32,
    /// +0.01 + 0.01·F for a pressing force F in (0.5, 60] N with more than one contact point.
    pub pressure: f32,
    /// +0.1 on top of `pressure` while more than 50 contact points touch the table.
    pub many_contacts: f32,
    /// −0.05·F for a pressing force F above 60 N.
    pub force_penalty: f32,
    /// +25.5 once every marker is gone.
    pub completion: f32,
    /// The factor the sum is multiplied by (robosuite's reward normalisation for this horizon).
    pub scale: f32,
}

impl WipeReward {
    /// The step's reward: the sum of the terms times the normalisation.
    pub fn total(&self) -> f32 {
        let sum = self.arm_limit_collision
            + self.wiped
            + self.reaching
            + self.contact
            + self.pressure
            + self.many_contacts
            + self.force_penalty
            + self.completion;
        sum * self.scale
    }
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
    /// Lays out the markers; `table` is the collider the pad presses on, `horizon` the episode
    /// length the reward is normalised for.
    pub fn spawn(table: ColliderHandle, horizon: u32, rng: &mut impl Rng) -> Self {
        let markers = markers::random_walk(rng);
        let wiped = vec![false; markers.len()];
        Self { markers, wiped, table, scale: reward_normalisation(horizon) as f32 }
    }

    /// Markers wiped so far.
    pub fn wiped_count(&self) -> u32 {
        self.wiped.iter().filter(|w| **w).count() as u32
    }

    /// The force with which the pad presses on the table at the end of a step, newtons.
    pub fn pad_force(&self, reach: &Reach) -> f64 {
        if reach.touched == Some(self.table) {
            reach.force
        } else {
            0.0
        }
    }

    /// The pad's contact points on the table: [`POINTS_PER_CELL`] for every cell of its
    /// [`PAD_CELLS`] grid whose centre lies over the table top, while the pad presses on it.
    pub fn contact_points(&self, arm: &Arm, force: f64) -> u32 {
        if force <= 0.0 {
            return 0;
        }
        let pad = arm.tool_pose();
        let half = f64::from(PAD_HALF_SIDE);
        let [along, across] = PAD_CELLS;
        let centre = |i: usize, n: usize| half * ((2 * i + 1) as f64 / n as f64 - 1.0);
        let over_table = (0..along)
            .flat_map(|i| (0..across).map(move |j| DVec3::new(centre(i, along), centre(j, across), 0.0)))
            .map(|cell| pad.transform_point3(cell))
            .filter(|p| p.x.abs() <= TABLE_HALF[0] && p.y.abs() <= TABLE_HALF[1])
            .count() as u32;
        over_table * POINTS_PER_CELL
    }

    /// Wipes the markers under the pad when it presses past the contact threshold; returns how
    /// many went.
    fn wipe_under_pad(&mut self, arm: &Arm, force: f64) -> u32 {
        if force <= CONTACT_THRESHOLD {
            return 0;
        }
        let to_pad: DMat4 = arm.tool_pose().inverse();
        let half = f64::from(PAD_HALF_SIDE);
        let mut newly = 0;
        for (marker, wiped) in self.markers.iter().zip(self.wiped.iter_mut()) {
            let local = to_pad.transform_point3(DVec3::new(marker.x, marker.y, 0.0));
            if !*wiped && local.x.abs() <= half && local.y.abs() <= half {
                *wiped = true;
                newly += 1;
            }
        }
        newly
    }

    /// Scores the step that just ended, given the last sub-step's reach and whether a link
    /// touches the table or a joint is at its limit; returns the terms and whether every marker
    /// is gone.
    pub fn evaluate(&mut self, arm: &Arm, reach: &Reach, arm_fault: bool) -> (WipeReward, bool) {
        let mut reward = WipeReward { scale: self.scale, ..Default::default() };
        if arm_fault {
            reward.arm_limit_collision = ARM_LIMIT_COLLISION_PENALTY;
            return (reward, false);
        }
        let force = self.pad_force(reach);
        let newly = self.wipe_under_pad(arm, force);
        reward.wiped = (UNIT_WIPED_REWARD * f64::from(newly)) as f32;
        let remaining: Vec<DVec2> =
            self.markers.iter().zip(&self.wiped).filter(|(_, w)| !**w).map(|(m, _)| *m).collect();
        if !remaining.is_empty() {
            let centroid = remaining.iter().copied().sum::<DVec2>() / remaining.len() as f64;
            let d = arm.tcp().distance(centroid.extend(0.0));
            reward.reaching = (DISTANCE_MULTIPLIER * (1.0 - (DISTANCE_TH_MULTIPLIER * d).tanh())) as f32;
        }
        if force > CONTACT_THRESHOLD {
            reward.contact = WIPE_CONTACT_REWARD as f32;
        }
        if force > PRESSURE_THRESHOLD_MAX {
            reward.force_penalty = (-EXCESS_FORCE_PENALTY_MUL * force) as f32;
        } else if force > PRESSURE_THRESHOLD {
            let points = self.contact_points(arm, force);
            if points > PRESSURE_MIN_CONTACTS {
                reward.pressure = (WIPE_CONTACT_REWARD + PRESSURE_REWARD_PER_NEWTON * force) as f32;
            }
            if points > MANY_CONTACTS {
                reward.many_contacts = MANY_CONTACTS_BONUS as f32;
            }
        }
        let complete = remaining.is_empty();
        if complete {
            reward.completion = TASK_COMPLETE_REWARD as f32;
        }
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
