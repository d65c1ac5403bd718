//! Bottom-level geometry of a [`super::World`]: the shapes of the scene (or
//! of one instanced object) in two acceleration structures:
//!
//! * triangles: one triangle [`Bvh`] over every mesh shape, the opaque ones'
//!   triangles first. Without non-opaque (`alpha < 1`) triangles the plain
//!   queries answer (no per-hit callback); with them the filtered queries
//!   ([`Bvh::intersect_filtered`]) ask the alpha test for the candidates past
//!   the opaque ones. One tree, so a ray through foliage over opaque
//!   geometry is traversed once, not once per kind;
//! * analytic shapes (spheres, disks, cylinders): a [`BoxBvh`] over their
//!   world boxes, whose leaves run the quadric test (and the alpha test for
//!   non-opaque ones).

use crate::accel::{BoxBvh, Bvh, LeafLayout};
use crate::geometry::{Aabb, Quadric, QuadricHit, Ray};
use crate::math::Vec3;
use crate::scene::{Shape, Surface};

/// A candidate hit inside one [`Blas`] (coordinates of that BLAS's space).
#[derive(Clone, Copy, Debug)]
pub(super) enum PrimHit {
    /// Triangle `tri` of shape `shape`, with barycentrics of vertices 1 and 2.
    Tri {
        /// Global shape id.
        shape: u32,
        /// Triangle index in the shape's mesh.
        tri: u32,
        /// Barycentric weight of the second vertex.
        b1: f32,
        /// Barycentric weight of the third vertex.
        b2: f32,
    },
    /// Analytic shape `shape`.
    Quad {
        /// Global shape id.
        shape: u32,
        /// The hit.
        hit: QuadricHit,
    },
}

/// The alpha hook: `test(hit, ray)` returns false to let `ray` pass through
/// the candidate `hit` of a non-opaque shape.
pub(super) trait AlphaTest: Fn(&PrimHit, &Ray) -> bool {}
impl<F: Fn(&PrimHit, &Ray) -> bool> AlphaTest for F {}

/// The triangle BVH over mesh `shapes` (global id, shape; none empty), its
/// leaves in `layout`, and its map to the shapes. One shape is built from
/// its own arrays; several are joined into one indexed mesh first (a
/// temporary 12 bytes per vertex and per triangle).
fn triangle_bvh(shapes: &[(u32, &Shape)], layout: LeafLayout) -> (Bvh, PrimMap) {
    let mut spans = Vec::with_capacity(shapes.len());
    let mut first = 0;
    for &(id, shape) in shapes {
        spans.push((id, first, shape.mesh.len() as u32));
        first += shape.mesh.len() as u32;
    }
    let map = PrimMap::new(&spans, first as usize);
    if let [(_, shape)] = shapes {
        return (Bvh::build_indexed(&shape.mesh.positions, &shape.mesh.indices, layout), map);
    }
    let (mut positions, mut indices) = (Vec::<Vec3>::new(), Vec::with_capacity(first as usize));
    for &(_, shape) in shapes {
        let (base, n) = (positions.len() as u32, shape.mesh.positions.len());
        positions.extend_from_slice(&shape.mesh.positions);
        // Indices past the shape's own vertices (malformed input) stay out of
        // range of the joined mesh too: the BVH skips them.
        indices
            .extend(shape.mesh.indices.iter().map(|t| t.map(|i| if (i as usize) < n { base + i } else { u32::MAX })));
    }
    (Bvh::build_indexed(&positions, &indices, layout), map)
}

/// From a triangle BVH's `prim` (an index into the joined mesh) to the shape
/// and its own triangle.
///
/// Large sets search the first joined index of each shape by bisection: 8
/// bytes per shape instead of 8 per triangle, and the few starts stay in
/// cache where a table's entry is a cache miss. Small sets (below
/// [`PrimMap::TABLE_BELOW`] triangles, a table of at most 512 KiB) keep the
/// table, one load per hit (the bisection cost 30 instructions per hit, 2 %
/// of the Cornell box's render, on its eight shapes).
#[derive(Clone, Debug)]
pub(super) enum PrimMap {
    /// `(shape, triangle)` of every joined triangle.
    Table(Vec<(u32, u32)>),
    /// First joined triangle of each shape with triangles (ascending), and
    /// the global shape id of each.
    Starts(Vec<u32>, Vec<u32>),
}

impl PrimMap {
    /// Sets of at least this many triangles use [`PrimMap::Starts`].
    pub const TABLE_BELOW: usize = 1 << 16;

    /// The map for shapes `(global id, first joined triangle, triangles)`
    /// in joined order, `n` triangles in all.
    fn new(shapes: &[(u32, u32, u32)], n: usize) -> PrimMap {
        if n < Self::TABLE_BELOW {
            Self::table(shapes)
        } else {
            Self::starts(shapes)
        }
    }

    /// [`PrimMap::Table`] for `shapes` (as in [`PrimMap::new`]).
    fn table(shapes: &[(u32, u32, u32)]) -> PrimMap {
        PrimMap::Table(shapes.iter().flat_map(|&(id, _, len)| (0..len).map(move |t| (id, t))).collect())
    }

    /// [`PrimMap::Starts`] for `shapes` (as in [`PrimMap::new`]).
    fn starts(shapes: &[(u32, u32, u32)]) -> PrimMap {
        PrimMap::Starts(shapes.iter().map(|s| s.1).collect(), shapes.iter().map(|s| s.0).collect())
    }

    /// `(shape, triangle)` of joined triangle `prim`.
    #[inline(always)]
    pub fn get(&self, prim: u32) -> (u32, u32) {
        match self {
            PrimMap::Table(t) => t[prim as usize],
            PrimMap::Starts(s, ids) => {
                // Branch-free bisection for the last start `<= prim` (the
                // first start is 0, so there is one).
                let (mut base, mut len) = (0, s.len());
                while len > 1 {
                    let half = len / 2;
                    base = if s[base + half] <= prim { base + half } else { base };
                    len -= half;
                }
                (ids[base], prim - s[base])
            }
        }
    }

    /// Bytes held.
    fn memory_bytes(&self) -> usize {
        match self {
            PrimMap::Table(t) => t.len() * 8,
            PrimMap::Starts(s, ids) => (s.len() + ids.len()) * 4,
        }
    }
}

/// Acceleration structures over one set of shapes.
#[derive(Clone, Debug)]
pub(super) struct Blas {
    /// Every mesh shape's triangles, the opaque shapes' first.
    tris: Bvh,
    tri_map: PrimMap,
    /// Triangles of `tris` from this index on are non-opaque (alpha-tested);
    /// `u32::MAX` when none is.
    first_cut: u32,
    analytic: BoxBvh,
    quads: Vec<(u32, Quadric, bool)>,
}

impl Blas {
    /// Builds over `shapes` (global shape id, shape), the triangle BVH's
    /// leaves in `layout`. Shapes with `alpha <= 0` still go in (the alpha
    /// test skips them), as pbrt does.
    pub fn new<'s>(shapes: impl Iterator<Item = (u32, &'s Shape)>, layout: LeafLayout) -> Blas {
        let (mut meshes, mut cut) = (Vec::new(), Vec::new());
        let mut quads = Vec::new();
        for (id, shape) in shapes {
            match &shape.surface {
                Surface::Analytic(q) => quads.push((id, **q, shape.is_opaque())),
                Surface::Mesh if shape.mesh.is_empty() => {}
                Surface::Mesh => (if shape.is_opaque() { &mut meshes } else { &mut cut }).push((id, shape)),
            }
        }
        let first_cut = if cut.is_empty() { u32::MAX } else { meshes.iter().map(|(_, s)| s.mesh.len() as u32).sum() };
        meshes.extend(cut);
        let (tris, tri_map) = triangle_bvh(&meshes, layout);
        let boxes: Vec<Aabb> = quads.iter().map(|(_, q, _)| q.world_bounds()).collect();
        Blas { tris, tri_map, first_cut, analytic: BoxBvh::build(&boxes), quads }
    }

    /// True when some triangle is non-opaque.
    #[inline]
    fn has_cut(&self) -> bool {
        self.first_cut != u32::MAX
    }

    /// True when the BLAS holds opaque triangles only (no alpha, no analytic
    /// shapes): [`Blas::opaque_triangles`] answers every query.
    pub fn is_triangles_only(&self) -> bool {
        !self.has_cut() && self.analytic.is_empty()
    }

    /// The triangle BVH and the map from its triangles to `(shape,
    /// triangle)`: all the geometry when [`Blas::is_triangles_only`].
    #[inline]
    pub fn opaque_triangles(&self) -> (&Bvh, &PrimMap) {
        (&self.tris, &self.tri_map)
    }

    /// Bounds of everything inside.
    pub fn bounds(&self) -> Aabb {
        self.tris.bounds().union(&self.analytic.bounds())
    }

    /// True when there is nothing to hit.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty() && self.analytic.is_empty()
    }

    /// Bytes held by the acceleration structures and the maps to shapes.
    pub fn memory_bytes(&self) -> usize {
        self.tris.memory_bytes()
            + self.analytic.memory_bytes()
            + self.tri_map.memory_bytes()
            + self.quads.len() * std::mem::size_of::<(u32, Quadric, bool)>()
    }

    /// The triangle hit of a BVH hit.
    #[inline(always)]
    fn tri_hit(&self, h: &crate::accel::Hit) -> PrimHit {
        let (shape, tri) = self.tri_map.get(h.prim);
        PrimHit::Tri { shape, tri, b1: h.b1, b2: h.b2 }
    }

    /// Closest accepted hit with `t` in `(0, t_max)`.
    #[inline]
    pub fn closest(&self, ray: &Ray, t_max: f32, alpha: &impl AlphaTest) -> Option<(f32, PrimHit)> {
        let h = if self.has_cut() {
            let first_cut = self.first_cut;
            self.tris.intersect_filtered(ray, t_max, |h| h.prim < first_cut || alpha(&self.tri_hit(h), ray))
        } else {
            self.tris.intersect(ray, t_max)
        };
        let mut best = h.map(|h| (h.t, self.tri_hit(&h)));
        if !self.analytic.is_empty() {
            let t = best.map_or(t_max, |b| b.0);
            self.analytic.closest(ray, t, |k, tm| {
                let (shape, q, opaque) = &self.quads[k as usize];
                let shape = *shape;
                let hit = if *opaque {
                    q.intersect(ray, tm)?
                } else {
                    q.intersect_where(ray, tm, |h| alpha(&PrimHit::Quad { shape, hit: *h }, ray))?
                };
                best = Some((hit.t, PrimHit::Quad { shape, hit }));
                Some(hit.t)
            });
        }
        best
    }

    /// True when an accepted hit exists with `t` in `(0, t_max)`.
    #[inline]
    pub fn any(&self, ray: &Ray, t_max: f32, alpha: &impl AlphaTest) -> bool {
        let blocked = if self.has_cut() {
            let first_cut = self.first_cut;
            self.tris.occluded_filtered(ray, t_max, |h| h.prim < first_cut || alpha(&self.tri_hit(h), ray))
        } else {
            self.tris.occluded(ray, t_max)
        };
        if blocked {
            return true;
        }
        !self.analytic.is_empty()
            && self.analytic.any(ray, t_max, |k| {
                let (shape, q, opaque) = &self.quads[k as usize];
                if *opaque {
                    q.intersect(ray, t_max).is_some()
                } else {
                    q.intersect_where(ray, t_max, |h| alpha(&PrimHit::Quad { shape: *shape, hit: *h }, ray)).is_some()
                }
            })
    }
}

#[cfg(test)]
mod tests {
    use super::PrimMap;

    #[test]
    fn prim_map_bisection_matches_the_table() {
        // Shapes (global id, first joined triangle, triangles): ids need not
        // be consecutive (analytic and empty shapes are skipped), sizes 1 up.
        let mut shapes = Vec::new();
        let mut first = 0;
        for (k, len) in [1u32, 7, 1, 1, 300, 2, 65, 1, 1000, 3, 1].into_iter().enumerate() {
            shapes.push((3 * k as u32 + 1, first, len));
            first += len;
        }
        for n in 1..=shapes.len() {
            let (table, starts) = (PrimMap::table(&shapes[..n]), PrimMap::starts(&shapes[..n]));
            let total: u32 = shapes[..n].iter().map(|s| s.2).sum();
            for prim in 0..total {
                assert_eq!(starts.get(prim), table.get(prim), "{n} shapes, prim {prim}");
            }
            assert!(starts.memory_bytes() == 8 * n && table.memory_bytes() == 8 * total as usize);
        }
        // The table maps every triangle to its own shape and index.
        assert_eq!(PrimMap::table(&shapes).get(9), (10, 0));
        assert!(matches!(PrimMap::new(&shapes, 5), PrimMap::Table(_)));
        assert!(matches!(PrimMap::new(&shapes, PrimMap::TABLE_BELOW), PrimMap::Starts(..)));
    }
}
