//! LED: a red cylinder light at the table's front right (`agentview`'s bottom right) and a button,
//! a wooden box with a black push button on top, at its front left, where the paper's images show
//! them. Pressing the button turns the light from red to green and ends the episode: as on a real
//! push button, the gripper has to rest on the button's top, its fingertips' centre over the cap,
//! and push it down its full travel ([`BUTTON_TRAVEL`]: the step's goal that far below the top);
//! grazing its side or rim, resting on it or touching the box or the light does nothing. Reward:
//! decrease of the gripper–button distance (metres per step), +10 on completion.

use rand::Rng;
use rapier3d::glamx::{DVec3, Mat4, Vec3};
use rapier3d::prelude::*;
use serde::Serialize;

use crate::arm::{Reach, PRESS_STIFFNESS};
use crate::scene::{Part, Scene, Shape};

/// Half extents of the button's wooden box, metres.
const BOX_HALF: [f32; 3] = [0.045, 0.045, 0.02];
/// Radius and height of the black push button on the box, metres.
const BUTTON_RADIUS: f32 = 0.02;
const BUTTON_HEIGHT: f32 = 0.01;
/// How far the push button travels before it switches the light, metres: the gripper resting on
/// its top must be commanded this far below it, which the compliance reads as a pressing force of
/// [`PRESS_STIFFNESS`] · 5 mm = 7.5 N.
pub const BUTTON_TRAVEL: f64 = 0.005;
/// Radius and height of the light, metres.
const LIGHT_RADIUS: f32 = 0.035;
const LIGHT_HEIGHT: f32 = 0.1;
/// Nominal centres (table plane) of the button and the light: the table points `agentview` sees
/// at (0.21, 0.76) and (0.8, 0.76) of its image, where the paper's images show them; each
/// episode moves them by up to ±`JITTER` along x and y.
const BUTTON_XY: [f64; 2] = [0.144, -0.154];
const LIGHT_XY: [f64; 2] = [0.144, 0.159];
const JITTER: f64 = 0.02;
/// Bonus on completion.
const SUCCESS_BONUS: f32 = 10.0;
/// Colours.
pub const LIGHT_OFF: [f32; 3] = [0.85, 0.08, 0.08];
/// The light's colour once on.
pub const LIGHT_ON: [f32; 3] = [0.1, 0.8, 0.15];
/// Light wood of the box and near-black of its button.
const WOOD: [f32; 3] = [0.62, 0.45, 0.27];
const BUTTON_BLACK: [f32; 3] = [0.06, 0.06, 0.06];

/// LED's per-episode state.
#[derive(Clone, Debug)]
pub struct Led {
    /// Centre of the button's top face.
    pub button: DVec3,
    /// Centre of the light's base.
    pub light: DVec3,
    /// The push button's cap, the collider the gripper presses down.
    button_collider: ColliderHandle,
    /// Whether the light has been switched on.
    pub on: bool,
    previous: Option<f64>,
    rewarded: bool,
}

/// The reward terms of one LED step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LedReward {
    /// Decrease of the gripper–button distance this step, metres.
    pub gripper_to_button: f32,
    /// +10 on the step the light turns on.
    pub success_bonus: f32,
}

/// LED's privileged state, as written next to collected images.
#[derive(Clone, Debug, Serialize)]
pub struct LedView {
    /// Centre of the button's top face, metres.
    pub button: [f64; 3],
    /// Centre of the light's base, metres.
    pub light: [f64; 3],
    /// Whether the light is on.
    pub on: bool,
}

/// A fixed upright cylinder whose base stands at `z` on the table.
fn fixed_cylinder(world: &mut PhysicsWorld, xy: [f64; 2], z: f32, radius: f32, height: f32) -> ColliderHandle {
    let body = world.bodies.insert(
        RigidBodyBuilder::fixed()
            .translation(Vector::new(xy[0] as f32, xy[1] as f32, z + height / 2.0))
            .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0)),
    );
    let collider = ColliderBuilder::cylinder(height / 2.0, radius);
    world.colliders.insert_with_parent(collider, body, &mut world.bodies)
}

/// The button's fixed wooden box standing on the table.
fn fixed_box(world: &mut PhysicsWorld, xy: [f64; 2]) {
    let [hx, hy, hz] = BOX_HALF;
    let body = world.bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(xy[0] as f32, xy[1] as f32, hz)));
    world.colliders.insert_with_parent(ColliderBuilder::cuboid(hx, hy, hz), body, &mut world.bodies);
}

impl Led {
    /// Places the button and the light near their nominal spots.
    pub fn spawn(world: &mut PhysicsWorld, rng: &mut impl Rng) -> Self {
        let mut jitter =
            |xy: [f64; 2]| [xy[0] + rng.random_range(-JITTER..JITTER), xy[1] + rng.random_range(-JITTER..JITTER)];
        let button_xy = jitter(BUTTON_XY);
        let light_xy = jitter(LIGHT_XY);
        let box_top = 2.0 * BOX_HALF[2];
        fixed_box(world, button_xy);
        let button_collider = fixed_cylinder(world, button_xy, box_top, BUTTON_RADIUS, BUTTON_HEIGHT);
        fixed_cylinder(world, light_xy, 0.0, LIGHT_RADIUS, LIGHT_HEIGHT);
        Self {
            button: DVec3::new(button_xy[0], button_xy[1], f64::from(box_top + BUTTON_HEIGHT)),
            light: DVec3::new(light_xy[0], light_xy[1], 0.0),
            button_collider,
            on: false,
            previous: None,
            rewarded: false,
        }
    }

    /// After a physics sub-step: switches the light on if the gripper rests on the button's top
    /// with its tool-centre point over the cap and pushes it down its full travel (a pressing force
    /// of at least [`PRESS_STIFFNESS`] · [`BUTTON_TRAVEL`]; the force is 0 unless the tool rests
    /// on what `reach.touched` names).
    pub fn after_substep(&mut self, reach: &Reach) {
        let on_cap = reach.tcp.truncate().distance(self.button.truncate()) <= f64::from(BUTTON_RADIUS);
        let pressed =
            on_cap && reach.touched == Some(self.button_collider) && reach.force >= PRESS_STIFFNESS * BUTTON_TRAVEL;
        self.on |= pressed;
    }

    /// Starts the distance bookkeeping for a new episode.
    pub fn begin(&mut self, tcp: DVec3) {
        self.previous = Some(tcp.distance(self.button));
    }

    /// This step's reward terms and whether the light is on.
    pub fn evaluate(&mut self, tcp: DVec3) -> (LedReward, bool) {
        let now = tcp.distance(self.button);
        let before = self.previous.unwrap_or(now);
        self.previous = Some(now);
        let bonus = if self.on && !self.rewarded { SUCCESS_BONUS } else { 0.0 };
        self.rewarded |= self.on;
        (LedReward { gripper_to_button: (before - now) as f32, success_bonus: bonus }, self.on)
    }

    /// Privileged state.
    pub fn view(&self) -> LedView {
        LedView { button: self.button.to_array(), light: self.light.to_array(), on: self.on }
    }

    /// Draws the button's box and push button and the light; with `goal`, the light is on.
    pub fn draw(&self, goal: bool, scene: &mut Scene) {
        let at = |p: DVec3, h: f32| Mat4::from_translation(Vec3::new(p.x as f32, p.y as f32, h / 2.0));
        let box_size = Vec3::from(BOX_HALF) * 2.0;
        scene.push(Part::new(Shape::Box, at(self.button, box_size.z), box_size, WOOD));
        let button_size = Vec3::new(2.0 * BUTTON_RADIUS, 2.0 * BUTTON_RADIUS, BUTTON_HEIGHT);
        let button = Mat4::from_translation(Vec3::new(0.0, 0.0, box_size.z)) * at(self.button, BUTTON_HEIGHT);
        scene.push(Part::new(Shape::Cylinder, button, button_size, BUTTON_BLACK));
        let colour = if self.on || goal { LIGHT_ON } else { LIGHT_OFF };
        let light_size = Vec3::new(2.0 * LIGHT_RADIUS, 2.0 * LIGHT_RADIUS, LIGHT_HEIGHT);
        scene.push(Part::new(Shape::Cylinder, at(self.light, LIGHT_HEIGHT), light_size, colour));
    }
}
