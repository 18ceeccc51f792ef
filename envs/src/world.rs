//! The physics world every task starts from: z-up gravity, the fixed table, and the contact
//! query the tasks use to tell touching from merely being close.

use rapier3d::glamx::{Mat4, Vec3};
use rapier3d::parry::query;
use rapier3d::prelude::*;

use crate::layout::{TABLE_FRICTION, TABLE_THICKNESS};
use crate::scene::{Part, Scene, Shape};

/// Physics sub-step length, seconds (10 sub-steps per 20 Hz control step).
pub const SUBSTEP_SECONDS: f32 = 0.005;
/// The table's colour: white.
const TABLE_WHITE: [f32; 3] = [0.9, 0.9, 0.9];
/// Height of the table top above the floor, metres (robosuite's tables stand 0.8 m tall).
const TABLE_HEIGHT: f32 = 0.8;
/// Radius of the table's legs and their inset from the top's corners, metres.
const LEG_RADIUS: f32 = 0.025;
const LEG_INSET: f32 = 0.05;
/// Side of the drawn floor square, metres, and its colour (warm grey).
const FLOOR_SIDE: f32 = 6.0;
const FLOOR_COLOUR: [f32; 3] = [0.55, 0.5, 0.45];
/// The legs' grey.
const LEG_COLOUR: [f32; 3] = [0.45, 0.45, 0.47];

/// A fresh world holding a table of half extents `half` (x, y); returns it with the table top's
/// collider.
pub fn with_table(half: [f64; 2]) -> (PhysicsWorld, ColliderHandle) {
    let mut world = PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, -9.81),
        integration_parameters: IntegrationParameters {
            dt: SUBSTEP_SECONDS,
            // Recycled contacts stay frozen while a pair's relative pose barely changes; a
            // gripper moving away from a cube it touched then keeps dragging it by that frozen
            // contact. Scenes here are small: always recompute contacts.
            normalized_contact_recycle_distance: 0.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let body = world.bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(
        0.0,
        0.0,
        -(TABLE_THICKNESS as f32) / 2.0,
    )));
    let collider = ColliderBuilder::cuboid(half[0] as f32, half[1] as f32, TABLE_THICKNESS as f32 / 2.0)
        .friction(TABLE_FRICTION)
        .build();
    let table = world.colliders.insert_with_parent(collider, body, &mut world.bodies);
    (world, table)
}

/// Draws the floor, the legs and the top of a table of half extents `half` (only the top is a
/// collider: nothing reaches the floor but a fallen cube, which ends Push).
pub fn draw_table(half: [f64; 2], scene: &mut Scene) {
    let floor = Vec3::new(FLOOR_SIDE, FLOOR_SIDE, 0.02);
    scene.push(Part::new(
        Shape::Box,
        Mat4::from_translation(Vec3::new(0.0, 0.0, -TABLE_HEIGHT - 0.01)),
        floor,
        FLOOR_COLOUR,
    ));
    let leg_length = TABLE_HEIGHT - TABLE_THICKNESS as f32;
    for (sx, sy) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
        let x = sx * (half[0] as f32 - LEG_INSET);
        let y = sy * (half[1] as f32 - LEG_INSET);
        let pose = Mat4::from_translation(Vec3::new(x, y, -TABLE_HEIGHT + leg_length / 2.0));
        scene.push(Part::new(
            Shape::Cylinder,
            pose,
            Vec3::new(2.0 * LEG_RADIUS, 2.0 * LEG_RADIUS, leg_length),
            LEG_COLOUR,
        ));
    }
    let size = Vec3::new(2.0 * half[0] as f32, 2.0 * half[1] as f32, TABLE_THICKNESS as f32);
    scene.push(Part::new(Shape::Box, Mat4::from_translation(Vec3::new(0.0, 0.0, -size.z / 2.0)), size, TABLE_WHITE));
}

/// How deep colliders `a` and `b` interpenetrate at their current poses, in metres, when their
/// shapes touch (a contact at zero or negative separation); `None` when they are apart, however
/// close. Queried shape against shape, since rapier keeps no solver contacts between the
/// kinematic arm and fixed bodies.
pub fn penetration(world: &PhysicsWorld, a: ColliderHandle, b: ColliderHandle) -> Option<f32> {
    let (a, b) = (&world.colliders[a], &world.colliders[b]);
    let contact = query::contact(a.position(), a.shape(), b.position(), b.shape(), 0.0).ok()??;
    (contact.dist <= 0.0).then_some(-contact.dist)
}
