//! The robot arm: a Panda-like 7-DOF chain mounted behind the table, steered by IK towards an
//! end-effector target, with its links as kinematic rapier bodies so objects react to them.

pub mod compliance;
mod ik;
mod linalg;
pub mod panda;
pub mod servo;
pub mod tool;

pub use compliance::{Reach, PRESS_STIFFNESS};
pub use servo::Servo;
pub use tool::ToolKind;

use std::sync::LazyLock;

use rapier3d::glamx::{DMat3, DMat4, DQuat, DVec3, Mat4, Quat, Vec3};
use rapier3d::prelude::*;

use crate::layout;
use crate::scene::{Part, Scene, Shape};
use crate::world::penetration;
use ik::ToolTarget;
use panda::JOINTS;

/// IK iterations per physics sub-step while tracking a moving target.
const TRACK_ITERATIONS: usize = 2;
/// IK iterations used once to settle the arm on its start pose.
const SETTLE_ITERATIONS: usize = 300;
/// Radius of the white link capsules, metres.
const LINK_RADIUS: f32 = 0.045;
/// Radius and length of the dark housings of the joints whose axis crosses the arm (2, 4 and 6,
/// horizontal in the home posture): wider than the links and as long as Franka's, so the front
/// camera sees each as a dark bar between two white links.
const CROSS_HOUSING_RADIUS: f32 = 0.06;
const CROSS_HOUSING_LENGTH: f32 = 0.14;
/// Radius and length of the dark rings of the joints that turn about their link's own axis (1, 3,
/// 5 and 7): a band a little wider than the link.
const RING_RADIUS: f32 = 0.052;
const RING_LENGTH: f32 = 0.05;

/// The pedestal the arm stands on, from the floor to the table top (robosuite mounts its Panda
/// on one): side and height in metres, and its dark grey.
const PEDESTAL_SIDE: f32 = 0.24;
const PEDESTAL_HEIGHT: f32 = 0.8;
const PEDESTAL: [f32; 3] = [0.25, 0.25, 0.27];

/// Franka's white, of the links.
pub const WHITE: [f32; 3] = [0.93, 0.93, 0.93];
/// Franka's grey.
pub const GREY: [f32; 3] = [0.38, 0.38, 0.42];
/// Near-black of the joint housings.
pub const JOINT_DARK: [f32; 3] = [0.12, 0.12, 0.13];

/// The arm's state: joint angles, the end-effector target and its bodies in the env's world.
#[derive(Clone, Debug)]
pub struct Arm {
    /// Joint angles, radians.
    pub q: [f64; JOINTS],
    /// The goal of the last control step (inside the workspace; it may lie inside the table or an
    /// object, where the compliance turns the difference into a pressing force).
    pub target: DVec3,
    /// The tool-centre point's servo state (position driven through, velocity).
    pub servo: Servo,
    tool: ToolKind,
    base: DMat4,
    frames: [DMat4; JOINTS + 1],
    /// One kinematic body per chain frame that carries geometry, with that frame's index.
    bodies: Vec<(usize, RigidBodyHandle)>,
    /// The tool's colliders (hand, fingers or pad), the ones whose contacts the tasks read.
    pub tool_colliders: Vec<ColliderHandle>,
    /// The link capsules' colliders: the arm proper, which must not touch the table.
    link_colliders: Vec<ColliderHandle>,
}

impl Arm {
    /// Builds the arm in `world` with its tool-centre point settled at `start` (clamped into the
    /// workspace) and the tool frame at `orientation` ([`DOWN`] or [`home_orientation`]).
    pub fn spawn(world: &mut PhysicsWorld, tool: ToolKind, start: DVec3, orientation: DQuat) -> Self {
        let base = DMat4::from_translation(layout::ROBOT_BASE);
        let target = layout::clamp_to_workspace(start);
        let mut q = panda::HOME;
        let frames =
            ik::solve(&mut q, base, tool.flange_to_tcp(), &tool_target(target, orientation), SETTLE_ITERATIONS);
        let mut bodies = Vec::new();
        let mut tool_colliders = Vec::new();
        let mut link_colliders = Vec::new();
        for (frame, capsules) in LINK_CAPSULES.iter().enumerate() {
            let is_flange = frame == JOINTS;
            if capsules.is_empty() && !is_flange {
                continue;
            }
            let body = world.bodies.insert(RigidBodyBuilder::kinematic_position_based().pose(to_pose(frames[frame])));
            for &(a, b) in capsules {
                let collider = ColliderBuilder::capsule_from_endpoints(a, b, LINK_RADIUS).build();
                link_colliders.push(world.colliders.insert_with_parent(collider, body, &mut world.bodies));
            }
            if is_flange {
                for collider in tool.colliders() {
                    tool_colliders.push(world.colliders.insert_with_parent(collider, body, &mut world.bodies));
                }
            }
            bodies.push((frame, body));
        }
        let servo = Servo::at_rest((frames[JOINTS] * tool.flange_to_tcp()).w_axis.truncate(), orientation);
        Self { q, target, servo, tool, base, frames, bodies, tool_colliders, link_colliders }
    }

    /// Whether `collider` is part of this arm (a link or the tool).
    pub fn owns(&self, collider: &Collider) -> bool {
        collider.parent().is_some_and(|parent| self.bodies.iter().any(|&(_, body)| body == parent))
    }

    /// Whether any link other than the tool touches `table` (robosuite ends Wipe on this).
    pub fn links_touch(&self, world: &PhysicsWorld, table: ColliderHandle) -> bool {
        self.link_colliders.iter().any(|&link| penetration(world, link, table).is_some())
    }

    /// Whether a joint is within [`panda::LIMIT_MARGIN`] of its limit (robosuite ends Wipe on this).
    pub fn at_joint_limit(&self) -> bool {
        panda::near_limits(&self.q)
    }

    /// Moves the joints one IK step towards tool-centre point `goal` with the tool frame at
    /// `orientation`, and poses the link bodies for the coming physics step.
    pub fn track(&mut self, goal: DVec3, orientation: DQuat, world: &mut PhysicsWorld) {
        let target = tool_target(goal, orientation);
        self.frames = ik::solve(&mut self.q, self.base, self.tool.flange_to_tcp(), &target, TRACK_ITERATIONS);
        for &(frame, body) in &self.bodies {
            world.bodies[body].set_next_kinematic_position(to_pose(self.frames[frame]));
        }
    }

    /// Where the tool-centre point is now (fingertips for the gripper, pad face for the pad).
    pub fn tcp(&self) -> DVec3 {
        (self.frames[JOINTS] * self.tool.flange_to_tcp()).w_axis.truncate()
    }

    /// The tool this arm carries.
    pub fn tool(&self) -> ToolKind {
        self.tool
    }

    /// The pose of the tool frame (z pointing into the table).
    pub fn tool_pose(&self) -> DMat4 {
        self.frames[JOINTS] * self.tool.flange_to_hand()
    }

    /// Adds the arm's links, joint housings and tool to `scene`.
    pub fn draw(&self, scene: &mut Scene) {
        let base = self.base.as_mat4();
        scene.push(Part::new(
            Shape::Box,
            base * Mat4::from_translation(Vec3::new(0.0, 0.0, -PEDESTAL_HEIGHT / 2.0)),
            Vec3::new(PEDESTAL_SIDE, PEDESTAL_SIDE, PEDESTAL_HEIGHT),
            PEDESTAL,
        ));
        scene.push(Part::new(
            Shape::Cylinder,
            base * Mat4::from_translation(Vec3::new(0.0, 0.0, 0.06)),
            Vec3::new(0.2, 0.2, 0.12),
            WHITE,
        ));
        scene.push(capsule_part(base, Vec3::ZERO, Vec3::new(0.0, 0.0, 0.333)));
        for (frame, capsules) in LINK_CAPSULES.iter().enumerate() {
            let pose = self.frames[frame].as_mat4();
            if frame < JOINTS {
                let (radius, length) = if frame % 2 == 1 {
                    (CROSS_HOUSING_RADIUS, CROSS_HOUSING_LENGTH)
                } else {
                    (RING_RADIUS, RING_LENGTH)
                };
                scene.push(Part::new(Shape::Cylinder, pose, Vec3::new(2.0 * radius, 2.0 * radius, length), JOINT_DARK));
            }
            for &(a, b) in capsules {
                scene.push(capsule_part(pose, a, b));
            }
        }
        self.tool.draw(self.frames[JOINTS].as_mat4(), scene);
    }
}

/// The tool frame's orientation every episode starts in: its z axis straight down, its x along
/// world x (position actions keep it).
pub const DOWN: DQuat = DQuat::from_xyzw(1.0, 0.0, 0.0, 0.0);

/// The tool frame's orientation in robosuite's home posture ([`panda::HOME`]), where robosuite
/// resets its Panda: 0.13 rad from [`DOWN`], about the world's y axis.
pub fn home_orientation(tool: ToolKind) -> DQuat {
    let base = DMat4::from_translation(layout::ROBOT_BASE);
    DQuat::from_mat4(&(panda::forward(base, &panda::HOME)[JOINTS] * tool.flange_to_tcp())).normalize()
}

/// The tool target for a tool-centre point and a tool-frame orientation.
fn tool_target(position: DVec3, orientation: DQuat) -> ToolTarget {
    ToolTarget { position, rotation: DMat3::from_quat(orientation) }
}

/// The capsule segments each chain frame carries, in that frame's coordinates: from its origin
/// along the next link's `a` offset, then along its `d` offset.
static LINK_CAPSULES: LazyLock<Vec<Vec<(Vec3, Vec3)>>> = LazyLock::new(|| {
    (0..=JOINTS)
        .map(|frame| {
            let Some(next) = panda::CHAIN.get(frame + 1) else {
                return Vec::new();
            };
            let elbow = Vec3::new(next.a as f32, 0.0, 0.0);
            let end = elbow + Vec3::new(0.0, -(next.alpha.sin() * next.d) as f32, (next.alpha.cos() * next.d) as f32);
            [(Vec3::ZERO, elbow), (elbow, end)].into_iter().filter(|(a, b)| a.distance(*b) > 1e-6).collect()
        })
        .collect()
});

/// A white link segment from `a` to `b` (in `frame`'s coordinates), drawn as a cylinder.
fn capsule_part(frame: Mat4, a: Vec3, b: Vec3) -> Part {
    let length = a.distance(b);
    let rotation = Quat::from_rotation_arc(Vec3::Z, (b - a) / length);
    let pose = frame * Mat4::from_rotation_translation(rotation, (a + b) * 0.5);
    Part::new(Shape::Cylinder, pose, Vec3::new(2.0 * LINK_RADIUS, 2.0 * LINK_RADIUS, length), WHITE)
}

/// A rigid f64 transform as rapier's f32 pose.
fn to_pose(m: DMat4) -> Pose {
    let (_, rotation, translation) = m.to_scale_rotation_translation();
    Pose::from_parts(translation.as_vec3(), rotation.as_quat().normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every point of a grid over the reach box (table top, 8 cm and ceiling) is reached to within
    /// 5 mm (the damped, posture-biased solve leaves ~1–4 mm), with every joint clear of its limits.
    #[test]
    fn ik_reaches_the_reach_box_clear_of_its_limits() {
        for tool in [ToolKind::Gripper, ToolKind::Pad] {
            let (lo, hi) = layout::REACH_BOX;
            for i in 0..=4 {
                for j in 0..=4 {
                    for z in [lo.z, 0.08, hi.z] {
                        let t =
                            DVec3::new(lo.x + (hi.x - lo.x) * i as f64 / 4.0, lo.y + (hi.y - lo.y) * j as f64 / 4.0, z);
                        let mut world = PhysicsWorld::default();
                        let arm = Arm::spawn(&mut world, tool, t, DOWN);
                        let error = arm.tcp().distance(t);
                        assert!(error < 0.005, "{tool:?} misses {t:?} by {error} m");
                        assert!(!arm.at_joint_limit(), "{tool:?} at {t:?}: a joint at its limit: {:?}", arm.q);
                    }
                }
            }
        }
    }
}
