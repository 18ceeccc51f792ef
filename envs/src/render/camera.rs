//! The fixed front camera, in front of the table looking back at the robot (as robosuite's
//! agentview): it sees the table, the objects and the end-effector.

use rapier3d::glamx::glam::camera::rh::{proj::directx::perspective, view::look_at_mat4};
use rapier3d::glamx::{Mat4, Vec3};

/// A pinhole camera with a square image.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    /// Eye position, metres.
    pub eye: Vec3,
    /// Point looked at, metres.
    pub target: Vec3,
    /// Vertical field of view, degrees.
    pub fovy_degrees: f32,
}

/// The front camera every task is seen through.
pub const FRONT: Camera =
    Camera { eye: Vec3::new(0.9, 0.0, 0.95), target: Vec3::new(-0.12, 0.0, 0.08), fovy_degrees: 45.0 };

impl Camera {
    /// World to clip space (wgpu's depth range 0..1).
    pub fn view_projection(&self) -> Mat4 {
        let projection = perspective(self.fovy_degrees.to_radians(), 1.0, 0.05, 10.0);
        projection * look_at_mat4(self.eye, self.target, Vec3::Z)
    }

    /// The pixel (column, row) a world point lands on in a `size`×`size` image, if inside it.
    pub fn project(&self, p: Vec3, size: u32) -> Option<(u32, u32)> {
        let clip = self.view_projection() * p.extend(1.0);
        if clip.w <= 0.0 {
            return None;
        }
        let ndc = clip.truncate() / clip.w;
        let col = (ndc.x + 1.0) / 2.0 * size as f32;
        let row = (1.0 - ndc.y) / 2.0 * size as f32;
        let inside = (0.0..size as f32).contains(&col) && (0.0..size as f32).contains(&row);
        inside.then_some((col as u32, row as u32))
    }
}
