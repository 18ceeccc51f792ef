//! Push: a red 5 cm cube to a green dot. The dot is fixed where the paper's edit box for Push
//! goals, [0.5, 0.7] × [0.7, 0.9] of the image, sees the table through the env's camera, so that
//! edited goal images show the true target; the cube starts near the middle of the table under
//! the gripper, as in the paper's images, a few centimetres off at random and at least 15 cm from
//! the dot. Reward: decrease of the gripper–cube distance plus decrease of the cube–dot distance
//! (metres per step), and +10 once on success.

use rand::Rng;
use rapier3d::glamx::{DVec2, DVec3, Mat4, Quat, Vec3};
use rapier3d::prelude::*;
use serde::Serialize;

use crate::layout::WIDE_TABLE_HALF;
use crate::render::CameraView;
use crate::scene::{Part, Scene, Shape};

/// The paper's edit box for Push goals, (x0, x1, y0, y1) as fractions of the image (x right, y
/// down); the dot sits where the box's centre sees the table.
pub const EDIT_BOX: [f32; 4] = [0.5, 0.7, 0.7, 0.9];
/// Least distance between the cube's start and the dot, metres (three cube sides: the gripper
/// must push, not nudge).
const CUBE_CLEARANCE: f64 = 0.15;
/// Where the cube starts on average (under the gripper's start, near the middle of `agentview`'s
/// image) and how far off it may start along x and y, metres.
const CUBE_START: DVec2 = DVec2::new(-0.06, 0.0);
const CUBE_JITTER: [f64; 2] = [0.03, 0.04];
/// The dot stays this far inside the table's edges, whatever the camera, metres.
const DOT_EDGE_MARGIN: f64 = 0.05;

/// Half the cube's side, metres.
pub const CUBE_HALF: f32 = 0.025;
/// Success: the cube's centre lies within this distance of the dot's centre (in the table plane), metres.
pub const SUCCESS_RADIUS: f64 = 0.03;
/// Radius of the drawn goal dot, metres.
pub const DOT_RADIUS: f32 = 0.025;
/// Bonus paid once when the cube reaches the dot.
const SUCCESS_BONUS: f32 = 10.0;
/// Mass of the cube, kilograms.
const CUBE_MASS: f32 = 0.2;
/// Friction coefficient of the cube (rapier averages it with the table's).
const CUBE_FRICTION: f32 = 1.0;
/// Red of the cube and green of the dot.
pub const RED: [f32; 3] = [0.85, 0.08, 0.08];
/// Green of the dot.
const GREEN: [f32; 3] = [0.1, 0.75, 0.15];

/// Push's per-episode state.
#[derive(Clone, Debug)]
pub struct Push {
    cube: RigidBodyHandle,
    /// Centre of the goal dot on the table top.
    pub goal: DVec2,
    previous: Option<(f64, f64)>,
    succeeded: bool,
}

/// The reward terms of one Push step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PushReward {
    /// Decrease of the gripper–cube distance this step, metres.
    pub gripper_to_cube: f32,
    /// Decrease of the cube–dot distance this step, metres.
    pub cube_to_goal: f32,
    /// +10 on the step the cube first reaches the dot.
    pub success_bonus: f32,
}

/// Push's privileged state, as written next to collected images.
#[derive(Clone, Debug, Serialize)]
pub struct PushView {
    /// Cube centre, metres.
    pub cube: [f64; 3],
    /// Cube orientation quaternion (x, y, z, w).
    pub cube_rotation: [f32; 4],
    /// Dot centre on the table top, metres.
    pub goal: [f64; 2],
}

impl Push {
    /// Where the dot lies: the table point the centre of [`EDIT_BOX`] sees through `camera`, kept
    /// 5 cm inside the table's edges (the named cameras see it well inside them).
    pub fn dot(camera: CameraView) -> DVec2 {
        let [x0, x1, y0, y1] = EDIT_BOX;
        let seen = camera.camera().table_point((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let point = seen.map_or(DVec2::ZERO, |p| p.truncate().as_dvec2());
        let half = DVec2::new(WIDE_TABLE_HALF[0], WIDE_TABLE_HALF[1]) - DOT_EDGE_MARGIN;
        point.clamp(-half, half)
    }

    /// Places the dot where `camera` sees the edit box and, at random, the cube near
    /// [`CUBE_START`]; a cube drawn within 15 cm of the dot is moved straight away from it to 15 cm.
    pub fn spawn(world: &mut PhysicsWorld, camera: CameraView, rng: &mut impl Rng) -> Self {
        let goal = Self::dot(camera);
        let [jx, jy] = CUBE_JITTER;
        let drawn = CUBE_START + DVec2::new(rng.random_range(-jx..jx), rng.random_range(-jy..jy));
        let away = (drawn - goal).try_normalize().unwrap_or(DVec2::NEG_X);
        let cube_xy = if drawn.distance(goal) < CUBE_CLEARANCE { goal + away * CUBE_CLEARANCE } else { drawn };
        let yaw = rng.random_range(-0.5..0.5f32);
        let body = RigidBodyBuilder::dynamic()
            .translation(Vector::new(cube_xy.x as f32, cube_xy.y as f32, CUBE_HALF))
            .rotation(Vector::new(0.0, 0.0, yaw))
            .build();
        let cube = world.bodies.insert(body);
        let collider = ColliderBuilder::cuboid(CUBE_HALF, CUBE_HALF, CUBE_HALF).mass(CUBE_MASS).friction(CUBE_FRICTION);
        world.colliders.insert_with_parent(collider, cube, &mut world.bodies);
        Self { cube, goal, previous: None, succeeded: false }
    }

    /// The cube's centre.
    pub fn cube_position(&self, world: &PhysicsWorld) -> DVec3 {
        world.bodies[self.cube].translation().as_dvec3()
    }

    fn distances(&self, world: &PhysicsWorld, tcp: DVec3) -> (f64, f64) {
        let cube = self.cube_position(world);
        (tcp.distance(cube), cube.truncate().distance(self.goal))
    }

    /// Starts the distance bookkeeping for a new episode.
    pub fn begin(&mut self, world: &PhysicsWorld, tcp: DVec3) {
        self.previous = Some(self.distances(world, tcp));
    }

    /// Whether the cube has fallen off the table (its centre below the table top), which ends
    /// the episode as a failure.
    pub fn fell_off(&self, world: &PhysicsWorld) -> bool {
        self.cube_position(world).z < 0.0
    }

    /// Whether the cube is on the dot now.
    pub fn on_goal(&self, world: &PhysicsWorld) -> bool {
        self.cube_position(world).truncate().distance(self.goal) < SUCCESS_RADIUS
    }

    /// This step's reward terms and whether the cube is on the dot.
    pub fn evaluate(&mut self, world: &PhysicsWorld, tcp: DVec3) -> (PushReward, bool) {
        let now = self.distances(world, tcp);
        let before = self.previous.unwrap_or(now);
        self.previous = Some(now);
        let success = self.on_goal(world);
        let bonus = if success && !self.succeeded { SUCCESS_BONUS } else { 0.0 };
        self.succeeded |= success;
        let reward = PushReward {
            gripper_to_cube: (before.0 - now.0) as f32,
            cube_to_goal: (before.1 - now.1) as f32,
            success_bonus: bonus,
        };
        (reward, success)
    }

    /// Privileged state.
    pub fn view(&self, world: &PhysicsWorld) -> PushView {
        let r = world.bodies[self.cube].rotation();
        PushView {
            cube: self.cube_position(world).to_array(),
            cube_rotation: [r.x, r.y, r.z, r.w],
            goal: self.goal.to_array(),
        }
    }

    /// Draws the dot and the cube; with `goal`, the cube sits on the dot instead.
    pub fn draw(&self, world: &PhysicsWorld, goal: bool, scene: &mut Scene) {
        let dot = Mat4::from_translation(Vec3::new(self.goal.x as f32, self.goal.y as f32, 0.001));
        scene.push(Part::new(Shape::Disc, dot, Vec3::new(2.0 * DOT_RADIUS, 2.0 * DOT_RADIUS, 1.0), GREEN));
        let body = &world.bodies[self.cube];
        let (rotation, position) = if goal {
            (Quat::IDENTITY, Vec3::new(self.goal.x as f32, self.goal.y as f32, CUBE_HALF))
        } else {
            (*body.rotation(), body.translation())
        };
        let pose = Mat4::from_rotation_translation(rotation, position);
        scene.push(Part::new(Shape::Box, pose, Vec3::splat(2.0 * CUBE_HALF), RED));
    }
}
