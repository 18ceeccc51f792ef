//! What the renderer draws: a flat list of coloured, posed and scaled unit shapes per env and the
//! camera they are seen through. Tasks and the arm fill it; the renderer never sees physics.

use rapier3d::glamx::{Mat4, Vec3};

use crate::render::CameraView;

/// The unit meshes the renderer knows, each centred on the origin with extent 1 along each of
/// its axes (the disc is flat).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Shape {
    /// A cube from −0.5 to 0.5.
    Box,
    /// A cylinder along z, radius 0.5, from z = −0.5 to 0.5.
    Cylinder,
    /// A flat disc of radius 0.5 in the z = 0 plane, facing +z (markers, dots).
    Disc,
}

impl Shape {
    /// Every shape, in the order the renderer stores their meshes.
    pub const ALL: [Shape; 3] = [Shape::Box, Shape::Cylinder, Shape::Disc];
}

/// One drawn object: a unit shape scaled to `size`, then placed by the rigid `pose`.
#[derive(Clone, Copy, Debug)]
pub struct Part {
    /// Which unit mesh.
    pub shape: Shape,
    /// Rigid placement (rotation and translation only).
    pub pose: Mat4,
    /// Full extents along the shape's local axes, metres.
    pub size: Vec3,
    /// Linear RGB albedo in [0, 1].
    pub colour: [f32; 3],
}

impl Part {
    /// A part from its fields.
    pub fn new(shape: Shape, pose: Mat4, size: Vec3, colour: [f32; 3]) -> Self {
        Self { shape, pose, size, colour }
    }
}

/// Everything one env shows in one frame.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The parts, in no particular order.
    pub parts: Vec<Part>,
    /// The camera the scene is seen through (its env's [`crate::EnvConfig::camera`]).
    pub camera: CameraView,
}

impl Scene {
    /// An empty scene seen through `camera`.
    pub fn new(camera: CameraView) -> Self {
        Self { parts: Vec::new(), camera }
    }

    /// Adds a part.
    pub fn push(&mut self, part: Part) {
        self.parts.push(part);
    }
}
