//! Bottom-level geometry of a [`super::World`]: the shapes of the scene (or
//! of one instanced object) split into three acceleration structures so the
//! common case stays on the fast path:
//!
//! * opaque triangles: the plain triangle [`Bvh`] (no per-hit callback);
//! * non-opaque triangles (`alpha < 1`): a second triangle BVH traversed
//!   with [`Bvh::intersect_filtered`], which asks the alpha test per candidate;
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

/// The triangles of several shapes joined into one indexed mesh.
#[derive(Default)]
struct Mesh {
    positions: Vec<Vec3>,
    indices: Vec<[u32; 3]>,
}

/// Acceleration structures over one set of shapes.
#[derive(Clone, Debug)]
pub(super) struct Blas {
    tris: Bvh,
    tri_map: Vec<(u32, u32)>,
    cut: Bvh,
    cut_map: Vec<(u32, u32)>,
    analytic: BoxBvh,
    quads: Vec<(u32, Quadric, bool)>,
}

impl Blas {
    /// Builds over `shapes` (global shape id, shape), the triangle BVHs'
    /// leaves in `layout`. Shapes with `alpha <= 0` still go in (the alpha
    /// test skips them), as pbrt does.
    pub fn new<'s>(shapes: impl Iterator<Item = (u32, &'s Shape)>, layout: LeafLayout) -> Blas {
        let (mut tris, mut tri_map, mut cut, mut cut_map) = (Mesh::default(), Vec::new(), Mesh::default(), Vec::new());
        let mut quads = Vec::new();
        for (id, shape) in shapes {
            match &shape.surface {
                Surface::Analytic(q) => quads.push((id, **q, shape.is_opaque())),
                Surface::Mesh => {
                    let (t, m) = if shape.is_opaque() { (&mut tris, &mut tri_map) } else { (&mut cut, &mut cut_map) };
                    let base = t.positions.len() as u32;
                    t.positions.extend_from_slice(&shape.mesh.positions);
                    // Indices past the shape's own vertices (malformed input)
                    // stay out of range of the joined mesh too: the BVH skips
                    // them.
                    t.indices.extend(shape.mesh.indices.iter().map(|tri| {
                        tri.map(|i| if (i as usize) < shape.mesh.positions.len() { base + i } else { u32::MAX })
                    }));
                    m.extend((0..shape.mesh.len() as u32).map(|ti| (id, ti)));
                }
            }
        }
        let boxes: Vec<Aabb> = quads.iter().map(|(_, q, _)| q.world_bounds()).collect();
        Blas {
            tris: Bvh::build_indexed(&tris.positions, &tris.indices, layout),
            tri_map,
            cut: Bvh::build_indexed(&cut.positions, &cut.indices, layout),
            cut_map,
            analytic: BoxBvh::build(&boxes),
            quads,
        }
    }

    /// True when the BLAS holds opaque triangles only (no alpha, no analytic
    /// shapes): [`Blas::opaque_triangles`] answers every query.
    pub fn is_triangles_only(&self) -> bool {
        self.cut.is_empty() && self.analytic.is_empty()
    }

    /// The opaque-triangle BVH and, per BVH triangle, `(shape, triangle)`.
    #[inline]
    pub fn opaque_triangles(&self) -> (&Bvh, &[(u32, u32)]) {
        (&self.tris, &self.tri_map)
    }

    /// Bounds of everything inside.
    pub fn bounds(&self) -> Aabb {
        self.tris.bounds().union(&self.cut.bounds()).union(&self.analytic.bounds())
    }

    /// True when there is nothing to hit.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty() && self.cut.is_empty() && self.analytic.is_empty()
    }

    /// Bytes held by the acceleration structures and index maps.
    pub fn memory_bytes(&self) -> usize {
        self.tris.memory_bytes()
            + self.cut.memory_bytes()
            + self.analytic.memory_bytes()
            + (self.tri_map.len() + self.cut_map.len()) * 8
            + self.quads.len() * std::mem::size_of::<(u32, Quadric, bool)>()
    }

    /// Closest accepted hit with `t` in `(0, t_max)`.
    #[inline]
    pub fn closest(&self, ray: &Ray, t_max: f32, alpha: &impl AlphaTest) -> Option<(f32, PrimHit)> {
        let mut best = self.tris.intersect(ray, t_max).map(|h| {
            let (shape, tri) = self.tri_map[h.prim as usize];
            (h.t, PrimHit::Tri { shape, tri, b1: h.b1, b2: h.b2 })
        });
        let mut t = best.map_or(t_max, |b| b.0);
        if !self.cut.is_empty() {
            let map = &self.cut_map;
            let tri_hit = |h: &crate::accel::Hit| {
                let (shape, tri) = map[h.prim as usize];
                PrimHit::Tri { shape, tri, b1: h.b1, b2: h.b2 }
            };
            if let Some(h) = self.cut.intersect_filtered(ray, t, |h| alpha(&tri_hit(h), ray)) {
                t = h.t;
                best = Some((h.t, tri_hit(&h)));
            }
        }
        if !self.analytic.is_empty() {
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
        if self.tris.occluded(ray, t_max) {
            return true;
        }
        if !self.cut.is_empty() {
            let map = &self.cut_map;
            let hit = self.cut.occluded_filtered(ray, t_max, |h| {
                let (shape, tri) = map[h.prim as usize];
                alpha(&PrimHit::Tri { shape, tri, b1: h.b1, b2: h.b2 }, ray)
            });
            if hit {
                return true;
            }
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
