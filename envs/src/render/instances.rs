//! Scenes turned into the renderer's per-instance data, grouped by mesh so that each env's parts
//! of one shape are drawn by one instanced call.

use bytemuck::{Pod, Zeroable};
use rapier3d::glamx::{Mat3, Mat4};

use crate::scene::{Part, Scene, Shape};

/// One drawn part as the vertex shader reads it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct Instance {
    /// Unit mesh to world (pose · scale), column-major.
    pub model: [[f32; 4]; 4],
    /// Transforms normals: rotation · scale⁻¹, columns padded to vec4.
    pub normal: [[f32; 4]; 3],
    /// RGB albedo, alpha unused.
    pub colour: [f32; 4],
}

impl Instance {
    fn of(part: &Part) -> Self {
        let model = part.pose * Mat4::from_scale(part.size);
        let normal = Mat3::from_mat4(part.pose) * Mat3::from_diagonal(part.size.recip());
        let [r, g, b] = part.colour;
        Self {
            model: model.to_cols_array_2d(),
            normal: [normal.x_axis, normal.y_axis, normal.z_axis].map(|c| c.extend(0.0).to_array()),
            colour: [r, g, b, 1.0],
        }
    }
}

/// All scenes' instances, and for every scene and shape the range of its instances.
pub struct Batch {
    /// Instances, scene-major then shape-major.
    pub instances: Vec<Instance>,
    /// `ranges[scene][shape]`: instance index range.
    pub ranges: Vec<[std::ops::Range<u32>; Shape::ALL.len()]>,
}

/// Builds the instance batch for `scenes`.
pub fn batch(scenes: &[Scene]) -> Batch {
    let mut instances = Vec::with_capacity(scenes.iter().map(|s| s.parts.len()).sum());
    let ranges = scenes
        .iter()
        .map(|scene| {
            Shape::ALL.map(|shape| {
                let start = instances.len() as u32;
                instances.extend(scene.parts.iter().filter(|p| p.shape == shape).map(Instance::of));
                start..instances.len() as u32
            })
        })
        .collect();
    Batch { instances, ranges }
}
