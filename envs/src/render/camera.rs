//! The fixed cameras the tasks are seen through. Push and LED are seen as the paper shows them,
//! through robosuite's `agentview` (in front of the table, 0.55 m above it, looking 45° down at
//! it, so the table fills the frame and the gripper hangs large at the top centre); Wipe through
//! robosuite's `sideview` (the arm on the left, the table on the right). Both come from
//! robosuite's table arena (`models/assets/arenas/table_arena.xml`) with MuJoCo's default 45°
//! field of view, moved into this crate's frame (table top at z = 0 and the arm's base 0.56 m
//! behind the table's centre, as robosuite mounts it). `front` is the earlier distant front view.

use std::fmt;
use std::str::FromStr;

use rapier3d::glamx::glam::camera::rh::{proj::directx::perspective, view::look_at_mat4};
use rapier3d::glamx::{Mat4, Vec3};
use serde::{Deserialize, Serialize};

use crate::error::EnvError;

/// A pinhole camera with a square image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position, metres.
    pub eye: Vec3,
    /// Point looked at, metres.
    pub target: Vec3,
    /// Vertical field of view, degrees.
    pub fovy_degrees: f32,
}

/// robosuite's `agentview`: `pos="0.5 0 1.35"`, `quat="0.653 0.271 0.271 0.653"` over a table
/// top at 0.8 m, i.e. 0.55 m above the table's centre line at its front, looking along
/// (−0.708, 0, −0.706).
pub const AGENTVIEW: Camera =
    Camera { eye: Vec3::new(0.5, 0.0, 0.55), target: Vec3::new(-0.2081, 0.0, -0.1561), fovy_degrees: 45.0 };

/// robosuite's `sideview` (`pos="-0.0565 1.2761 1.4880"`, looking along (−0.023, −0.953,
/// −0.301)) over Wipe's table (centre at x = 0.15, top at 0.9 m), seen from the table's other side
/// (y mirrored): robosuite's raw view shows the arm on the right, the paper's images show it on
/// the left, the mirror image of that symmetric scene.
pub const SIDEVIEW: Camera =
    Camera { eye: Vec3::new(-0.2065, -1.2761, 0.588), target: Vec3::new(-0.2293, -0.3227, 0.2872), fovy_degrees: 45.0 };

/// The earlier front view, framed like robosuite's `frontview` (on the centre line, 15° down)
/// but closer, with the whole arm in view.
pub const FRONT: Camera =
    Camera { eye: Vec3::new(0.9, 0.0, 0.5), target: Vec3::new(-0.2, 0.0, 0.2), fovy_degrees: 54.0 };

/// A named camera, as `--camera` takes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraView {
    /// [`AGENTVIEW`], Push's and LED's view in the paper.
    Agentview,
    /// [`SIDEVIEW`], Wipe's view in the paper.
    Sideview,
    /// [`FRONT`], the earlier front view.
    Front,
}

impl CameraView {
    /// Every named camera.
    pub const ALL: [CameraView; 3] = [CameraView::Agentview, CameraView::Sideview, CameraView::Front];

    /// The lower-case name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            CameraView::Agentview => "agentview",
            CameraView::Sideview => "sideview",
            CameraView::Front => "front",
        }
    }

    /// The camera's pose and lens.
    pub fn camera(self) -> Camera {
        match self {
            CameraView::Agentview => AGENTVIEW,
            CameraView::Sideview => SIDEVIEW,
            CameraView::Front => FRONT,
        }
    }
}

impl fmt::Display for CameraView {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for CameraView {
    type Err = EnvError;

    fn from_str(s: &str) -> Result<Self, EnvError> {
        CameraView::ALL.into_iter().find(|c| c.name() == s).ok_or_else(|| EnvError::UnknownCamera(s.to_owned()))
    }
}

impl Camera {
    /// World to clip space (wgpu's depth range 0..1).
    pub fn view_projection(&self) -> Mat4 {
        let projection = perspective(self.fovy_degrees.to_radians(), 1.0, 0.05, 10.0);
        projection * look_at_mat4(self.eye, self.target, Vec3::Z)
    }

    /// The point of the table plane (z = 0) seen at image coordinates `(u, v)`, each a fraction
    /// of the image side (u to the right, v down); `None` when that ray misses the plane.
    pub fn table_point(&self, u: f32, v: f32) -> Option<Vec3> {
        let inverse = self.view_projection().inverse();
        let ndc = |depth: f32| inverse.project_point3(Vec3::new(2.0 * u - 1.0, 1.0 - 2.0 * v, depth));
        let (near, far) = (ndc(0.0), ndc(1.0));
        let t = near.z / (near.z - far.z);
        (far.z < near.z && t > 0.0).then(|| near + (far - near) * t)
    }

    /// Where a world point lands in the image, as fractions of the side (u right, v down), if in
    /// front of the camera.
    pub fn image_point(&self, p: Vec3) -> Option<(f32, f32)> {
        let clip = self.view_projection() * p.extend(1.0);
        if clip.w <= 0.0 {
            return None;
        }
        let ndc = clip.truncate() / clip.w;
        Some(((ndc.x + 1.0) / 2.0, (1.0 - ndc.y) / 2.0))
    }

    /// The pixel (column, row) a world point lands on in a `size`×`size` image, if inside it.
    pub fn project(&self, p: Vec3, size: u32) -> Option<(u32, u32)> {
        let (u, v) = self.image_point(p)?;
        let (col, row) = (u * size as f32, v * size as f32);
        let inside = (0.0..size as f32).contains(&col) && (0.0..size as f32).contains(&row);
        inside.then_some((col as u32, row as u32))
    }
}
