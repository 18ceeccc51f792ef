//! The physics world every task starts from: z-up gravity, the fixed table, and the contact
//! query the tasks use to tell touching from merely being close.

use rapier3d::glamx::{Mat4, Vec3};
use rapier3d::parry::query;
use rapier3d::prelude::*;

use crate::layout::{TABLE_FRICTION, TABLE_HALF, TABLE_THICKNESS};
use crate::scene::{Part, Scene, Shape};

/// Physics sub-step length, seconds (10 sub-steps per 20 Hz control step).
pub const SUBSTEP_SECONDS: f32 = 0.005;
/// The table's colour: white.
const TABLE_WHITE: [f32; 3] = [0.9, 0.9, 0.9];

/// A fresh world holding the table; returns it with the table top's collider.
pub fn with_table() -> (PhysicsWorld, ColliderHandle) {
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
    let collider = ColliderBuilder::cuboid(TABLE_HALF[0] as f32, TABLE_HALF[1] as f32, TABLE_THICKNESS as f32 / 2.0)
        .friction(TABLE_FRICTION)
        .build();
    let table = world.colliders.insert_with_parent(collider, body, &mut world.bodies);
    (world, table)
}

/// Draws the table top (the floor is the renderer's background).
pub fn draw_table(scene: &mut Scene) {
    let size = Vec3::new(2.0 * TABLE_HALF[0] as f32, 2.0 * TABLE_HALF[1] as f32, TABLE_THICKNESS as f32);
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
