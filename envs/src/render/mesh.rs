//! The unit meshes (box, cylinder, disc) as position + normal triangle lists, counter-clockwise
//! seen from outside.

use bytemuck::{Pod, Zeroable};
use rapier3d::glamx::Vec3;

use crate::scene::Shape;

/// How finely round shapes are cut: few segments for RL frames, where the software rasteriser's
/// cost grows with triangles and a disc is a few pixels wide, many for source images, where a
/// 512 px silhouette would show the facets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Detail {
    /// 12 segments around a cylinder (smooth normals hide the facets), 8 around a disc.
    Coarse,
    /// 48 around either.
    Fine,
}

impl Detail {
    /// Segments around a cylinder and around a disc.
    fn segments(self) -> (usize, usize) {
        match self {
            Detail::Coarse => (12, 8),
            Detail::Fine => (48, 48),
        }
    }
}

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

/// The unit mesh of `shape`, round shapes cut at `detail`.
pub fn unit_mesh(shape: Shape, detail: Detail) -> MeshData {
    let (round, disc) = detail.segments();
    match shape {
        Shape::Box => unit_box(),
        Shape::Cylinder => unit_cylinder(round),
        Shape::Disc => unit_disc(disc),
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

fn unit_cylinder(segments: usize) -> MeshData {
    let mut mesh = MeshData { vertices: Vec::new(), indices: Vec::new() };
    let ring = |i: usize| {
        let a = i as f32 / segments as f32 * std::f32::consts::TAU;
        Vec3::new(0.5 * a.cos(), 0.5 * a.sin(), 0.0)
    };
    for i in 0..segments {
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

fn unit_disc(segments: usize) -> MeshData {
    let mut vertices = vec![Vertex { position: [0.0; 3], normal: [0.0, 0.0, 1.0] }];
    for i in 0..segments {
        let a = i as f32 / segments as f32 * std::f32::consts::TAU;
        vertices.push(Vertex { position: [0.5 * a.cos(), 0.5 * a.sin(), 0.0], normal: [0.0, 0.0, 1.0] });
    }
    let n = segments as u32;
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
        for (shape, detail) in Shape::ALL.into_iter().flat_map(|s| [(s, Detail::Coarse), (s, Detail::Fine)]) {
            let mesh = unit_mesh(shape, detail);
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
