use crate::math::{Vec2, Vec3};

/// An indexed triangle mesh in world space.
///
/// Normals and uvs are per vertex and optional; when absent the geometric
/// normal is used for shading.
#[derive(Clone, Debug, Default)]
pub struct TriangleMesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals (same length as `positions`) or empty.
    pub normals: Vec<Vec3>,
    /// Per-vertex texture coordinates (same length as `positions`) or empty.
    pub uvs: Vec<Vec2>,
    /// Triangles as vertex index triples.
    pub indices: Vec<[u32; 3]>,
}

impl TriangleMesh {
    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.indices.len()
    }
    /// True when the mesh has no triangles.
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }
    /// The three corners of triangle `i`.
    #[inline]
    pub fn triangle(&self, i: usize) -> [Vec3; 3] {
        let [a, b, c] = self.indices[i];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }
    /// Area of triangle `i`.
    pub fn triangle_area(&self, i: usize) -> f32 {
        let [a, b, c] = self.triangle(i);
        0.5 * (b - a).cross(c - a).length()
    }
    /// Unit front normal and area of triangle `i`, by the scene convention:
    /// the geometric normal `(b − a) × (c − a)`, flipped to the side of the
    /// shading normals when the mesh has them. Zero normal for degenerate triangles.
    pub fn front_normal(&self, i: usize) -> (Vec3, f32) {
        let [a, b, c] = self.triangle(i);
        let cr = (b - a).cross(c - a);
        let len = cr.length();
        let mut n = if len > 0.0 { cr / len } else { Vec3::ZERO };
        if !self.normals.is_empty() {
            let [ia, ib, ic] = self.indices[i];
            let ns = self.normals[ia as usize] + self.normals[ib as usize] + self.normals[ic as usize];
            if ns.dot(n) < 0.0 {
                n = -n;
            }
        }
        (n, 0.5 * len)
    }

    /// Total surface area.
    pub fn area(&self) -> f32 {
        (0..self.len()).map(|i| self.triangle_area(i)).sum()
    }
}
