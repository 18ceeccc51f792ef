//! The unit meshes (box, cylinder, disc) as position + normal triangle lists, counter-clockwise
//! seen from outside.

use bytemuck::{Pod, Zeroable};
use rapier3d::glamx::Vec3;

use crate::scene::Shape;

/// Segments around a cylinder: few, since the software rasteriser's cost grows with triangles,
/// and smooth normals hide the facets.
const ROUND_SEGMENTS: usize = 12;
/// Segments around a disc (markers and dots, a few pixels wide in RL frames).
const DISC_SEGMENTS: usize = 8;

/// One mesh vertex.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct Vertex {
    /// Position in the unit shape.
    pub position: [f32; 3],
    /// Outward unit normal.
    pub normal: [f32; 3],
}

/// Vertices and triangle indices of one mesh.
pub struct MeshData {
    /// Vertices.
    pub vertices: Vec<Vertex>,
    /// Three indices per triangle.
    pub indices: Vec<u32>,
}

impl MeshData {
    fn quad(&mut self, corners: [Vec3; 4], normal: Vec3) {
        let base = self.vertices.len() as u32;
        for c in corners {
            self.vertices.push(Vertex { position: c.to_array(), normal: normal.to_array() });
        }
        self.indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }
}

/// The unit mesh of `shape`.
pub fn unit_mesh(shape: Shape) -> MeshData {
    match shape {
        Shape::Box => unit_box(),
        Shape::Cylinder => unit_cylinder(),
        Shape::Disc => unit_disc(),
    }
}

fn unit_box() -> MeshData {
    let mut mesh = MeshData { vertices: Vec::new(), indices: Vec::new() };
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            let mut u = Vec3::ZERO;
            u[(axis + 1) % 3] = 0.5;
            let mut v = Vec3::ZERO;
            v[(axis + 2) % 3] = 0.5;
            let (u, v) = if sign > 0.0 { (u, v) } else { (v, u) };
            let c = n * 0.5;
            mesh.quad([c - u - v, c + u - v, c + u + v, c - u + v], n);
        }
    }
    mesh
}

fn unit_cylinder() -> MeshData {
    let mut mesh = MeshData { vertices: Vec::new(), indices: Vec::new() };
    let ring = |i: usize| {
        let a = i as f32 / ROUND_SEGMENTS as f32 * std::f32::consts::TAU;
        Vec3::new(0.5 * a.cos(), 0.5 * a.sin(), 0.0)
    };
    for i in 0..ROUND_SEGMENTS {
        let (a, b) = (ring(i), ring(i + 1));
        let base = mesh.vertices.len() as u32;
        for (p, z) in [(a, -0.5), (b, -0.5), (b, 0.5), (a, 0.5)] {
            mesh.vertices.push(Vertex { position: [p.x, p.y, z], normal: (p * 2.0).to_array() });
        }
        mesh.indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
        for (z, n) in [(0.5f32, Vec3::Z), (-0.5, -Vec3::Z)] {
            let base = mesh.vertices.len() as u32;
            let (p, q) = if z > 0.0 { (a, b) } else { (b, a) };
            for c in [Vec3::ZERO, p, q] {
                mesh.vertices.push(Vertex { position: [c.x, c.y, z], normal: n.to_array() });
            }
            mesh.indices.extend([base, base + 1, base + 2]);
        }
    }
    mesh
}

fn unit_disc() -> MeshData {
    let mut vertices = vec![Vertex { position: [0.0; 3], normal: [0.0, 0.0, 1.0] }];
    for i in 0..DISC_SEGMENTS {
        let a = i as f32 / DISC_SEGMENTS as f32 * std::f32::consts::TAU;
        vertices.push(Vertex { position: [0.5 * a.cos(), 0.5 * a.sin(), 0.0], normal: [0.0, 0.0, 1.0] });
    }
    let n = DISC_SEGMENTS as u32;
    let indices = (0..n).flat_map(|i| [0, 1 + i, 1 + (i + 1) % n]).collect();
    MeshData { vertices, indices }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every triangle winds counter-clockwise seen from outside: its geometric normal points the
    /// way of the vertex normals (a wrong winding would be culled and leave holes).
    #[test]
    fn triangles_face_outwards() {
        for shape in Shape::ALL {
            let mesh = unit_mesh(shape);
            for tri in mesh.indices.chunks(3) {
                let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(mesh.vertices[tri[k] as usize].position));
                let n: Vec3 = [0, 1, 2].map(|k| Vec3::from(mesh.vertices[tri[k] as usize].normal)).iter().sum();
                let face = (b - a).cross(c - a);
                if face.length() > 1e-9 {
                    assert!(face.dot(n) > 0.0, "{shape:?} triangle {tri:?} faces inwards");
                }
            }
        }
    }
}
