//! Acceleration structure: a binary bounding volume hierarchy over triangles.
//!
//! * **Build** ([`Bvh::build`]): binned SAH, 32 bins per axis on the centroid
//!   bounds, all three axes tried; leaves of up to [`MAX_LEAF`] triangles
//!   chosen by a SAH leaf-cost test; large subtrees are built in parallel
//!   with `rayon::join`, and the result is identical for any thread count.
//! * **Layout**: 32-byte nodes (bounds, offset, count/axis) flattened in
//!   depth-first order (the first child of an interior node directly follows
//!   it); triangle vertices copied into leaf order next to a `u32` map back
//!   to the caller's triangle index.
//! * **Traversal**: iterative with a fixed 64-entry stack (no allocation),
//!   nearer child first by the ray direction's sign on the split axis,
//!   precomputed inverse direction, a slab test made conservative by a few
//!   ulps (pbrt-v4's `1 + 2 gamma(3)` scaling of `t_far`), and the watertight
//!   triangle test of [`crate::geometry::intersect_triangle`]; the per-ray
//!   setup of that test is hoisted out of the loop and its axis permutation
//!   is a compile-time constant.

mod build;
#[cfg(test)]
mod tests;

use std::fmt;

use crate::geometry::intersect::WatertightRay;
use crate::geometry::{Aabb, Ray};
use crate::math::Vec3;

/// Largest number of triangles in a leaf.
pub const MAX_LEAF: usize = 8;

/// Traversal stack size. The builder bounds the tree depth so a path from the
/// root never needs more entries.
const STACK_SIZE: usize = 64;

/// `1 + 2 gamma(3)`: widens the slab interval to absorb rounding (pbrt-v4),
/// with a little extra margin so box tests stay conservative w.r.t. the
/// watertight triangle test at shared edges.
const SLAB_SCALE: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5) + 4.0 * f32::EPSILON;

/// A flattened BVH node: 32 bytes.
///
/// Interior: `count == 0`, the first child is the next node, `offset` is the
/// second child, `axis` the split axis. Leaf: `count` triangles starting at
/// `offset` in the BVH's triangle arrays.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub(crate) struct Node {
    /// Lower corner (padded outward by a few ulps).
    min: [f32; 3],
    /// Second child (interior) or first triangle (leaf).
    offset: u32,
    /// Upper corner (padded outward by a few ulps).
    max: [f32; 3],
    /// `count << 2 | axis`.
    meta: u32,
}

impl Node {
    /// Number of triangles (0 for interior nodes).
    #[inline(always)]
    fn count(&self) -> usize {
        (self.meta >> 2) as usize
    }
    /// Split axis of an interior node.
    #[inline(always)]
    fn axis(&self) -> u32 {
        self.meta & 3
    }
}

/// A closest-hit record.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// Ray parameter of the hit, in `(0, t_max)`.
    pub t: f32,
    /// Barycentric weight of the triangle's second vertex.
    pub b1: f32,
    /// Barycentric weight of the triangle's third vertex.
    pub b2: f32,
    /// Index of the triangle in the slice given to [`Bvh::build`].
    pub prim: u32,
}

/// Bounding volume hierarchy over a triangle soup; immutable after the build
/// and shared read-only across threads (`Send + Sync`).
#[derive(Clone)]
pub struct Bvh {
    /// Nodes in depth-first order; empty when there are no triangles.
    nodes: Vec<Node>,
    /// Triangle vertices in leaf order.
    tris: Vec<[Vec3; 3]>,
    /// For each entry of `tris`, the caller's triangle index.
    prims: Vec<u32>,
    /// Exact bounds of all (valid) triangles.
    bounds: Aabb,
}

/// Per-ray data for the slab test.
struct RayBoxes {
    o: Vec3,
    inv_d: Vec3,
    /// Bit `a` set when the direction is negative along axis `a`.
    neg: u32,
}

impl RayBoxes {
    #[inline(always)]
    fn new(ray: &Ray) -> RayBoxes {
        let inv_d = ray.d.recip();
        let neg = (inv_d.x < 0.0) as u32 | ((inv_d.y < 0.0) as u32) << 1 | ((inv_d.z < 0.0) as u32) << 2;
        RayBoxes { o: ray.o, inv_d, neg }
    }

    /// Does the ray overlap the node's box within `[0, t_max]`?
    ///
    /// Near/far planes are picked by direction sign, so the only NaN source is
    /// `0 * inf` (ray in a slab plane); the comparisons below ignore NaN,
    /// which treats that slab as unbounded: conservative.
    #[inline(always)]
    fn hits(&self, n: &Node, t_max: f32) -> bool {
        let pick = |a: usize, bit: u32| if self.neg & bit != 0 { (n.max[a], n.min[a]) } else { (n.min[a], n.max[a]) };
        let (nx, fx) = pick(0, 1);
        let (ny, fy) = pick(1, 2);
        let (nz, fz) = pick(2, 4);
        let (o, inv) = (self.o, self.inv_d);
        let (tnx, tfx) = ((nx - o.x) * inv.x, (fx - o.x) * inv.x);
        let (tny, tfy) = ((ny - o.y) * inv.y, (fy - o.y) * inv.y);
        let (tnz, tfz) = ((nz - o.z) * inv.z, (fz - o.z) * inv.z);
        let mut t0 = 0.0f32;
        let mut t1 = t_max;
        if tnx > t0 {
            t0 = tnx;
        }
        if tny > t0 {
            t0 = tny;
        }
        if tnz > t0 {
            t0 = tnz;
        }
        if tfx < t1 {
            t1 = tfx;
        }
        if tfy < t1 {
            t1 = tfy;
        }
        if tfz < t1 {
            t1 = tfz;
        }
        t0 <= t1 * SLAB_SCALE
    }
}

impl Bvh {
    /// Binned-SAH build over `triangles`; `prim` in hits is the index into
    /// `triangles`.
    ///
    /// Triangles with a non-finite vertex are skipped (never hit); zero-area
    /// triangles are kept (they are never hit either). Never panics on
    /// degenerate input; 0 triangles gives an empty BVH.
    pub fn build(triangles: &[[Vec3; 3]]) -> Bvh {
        let (nodes, prims, bounds) = build::build(triangles);
        let tris = prims.iter().map(|&i| triangles[i as usize]).collect();
        Bvh { nodes, tris, prims, bounds }
    }

    /// Closest hit with `t` in `(0, t_max)`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        if self.nodes.is_empty() {
            return None;
        }
        let wr = WatertightRay::new(ray);
        match wr.kz {
            0 => self.closest::<0>(&wr, ray, t_max),
            1 => self.closest::<1>(&wr, ray, t_max),
            _ => self.closest::<2>(&wr, ray, t_max),
        }
    }

    /// True when any triangle is hit with `t` in `(0, t_max)`; returns at the
    /// first hit found.
    #[inline]
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        if self.nodes.is_empty() {
            return false;
        }
        let wr = WatertightRay::new(ray);
        match wr.kz {
            0 => self.any::<0>(&wr, ray, t_max),
            1 => self.any::<1>(&wr, ray, t_max),
            _ => self.any::<2>(&wr, ray, t_max),
        }
    }

    /// Bounds of all (valid) triangles; [`Aabb::EMPTY`] when empty.
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Number of nodes (interior and leaves).
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Bytes held by the BVH: nodes, triangle vertices and the index map.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<Node>()
            + self.tris.len() * std::mem::size_of::<[Vec3; 3]>()
            + self.prims.len() * std::mem::size_of::<u32>()
    }

    /// Number of triangles stored (input triangles minus skipped non-finite ones).
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// True when the BVH holds no triangle.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// Closest-hit traversal; `K` is the ray's dominant axis.
    #[inline(always)]
    fn closest<const K: usize>(&self, wr: &WatertightRay, ray: &Ray, t_max: f32) -> Option<Hit> {
        let rb = RayBoxes::new(ray);
        let mut best_t = t_max;
        let mut best: Option<(usize, f32, f32)> = None;
        let mut stack = [0u32; STACK_SIZE];
        let mut sp = 0usize;
        let mut idx = 0usize;
        loop {
            let node = &self.nodes[idx];
            if rb.hits(node, best_t) {
                let count = node.count();
                let first = node.offset as usize;
                if count == 0 {
                    // Nearer child first: the second child holds the upper
                    // side of the split, so go there first for negative d.
                    let (near, far) = if rb.neg >> node.axis() & 1 != 0 { (first, idx + 1) } else { (idx + 1, first) };
                    stack[sp] = far as u32;
                    sp += 1;
                    idx = near;
                    continue;
                }
                for (j, tri) in self.tris[first..first + count].iter().enumerate() {
                    if let Some((t, b1, b2)) = wr.hit::<K>(best_t, tri[0], tri[1], tri[2]) {
                        best_t = t;
                        best = Some((first + j, b1, b2));
                    }
                }
            }
            if sp == 0 {
                break;
            }
            sp -= 1;
            idx = stack[sp] as usize;
        }
        best.map(|(i, b1, b2)| Hit { t: best_t, b1, b2, prim: self.prims[i] })
    }

    /// Any-hit traversal; `K` is the ray's dominant axis.
    #[inline(always)]
    fn any<const K: usize>(&self, wr: &WatertightRay, ray: &Ray, t_max: f32) -> bool {
        let rb = RayBoxes::new(ray);
        let mut stack = [0u32; STACK_SIZE];
        let mut sp = 0usize;
        let mut idx = 0usize;
        loop {
            let node = &self.nodes[idx];
            if rb.hits(node, t_max) {
                let count = node.count();
                let first = node.offset as usize;
                if count == 0 {
                    let (near, far) = if rb.neg >> node.axis() & 1 != 0 { (first, idx + 1) } else { (idx + 1, first) };
                    stack[sp] = far as u32;
                    sp += 1;
                    idx = near;
                    continue;
                }
                for tri in &self.tris[first..first + count] {
                    if wr.hit::<K>(t_max, tri[0], tri[1], tri[2]).is_some() {
                        return true;
                    }
                }
            }
            if sp == 0 {
                return false;
            }
            sp -= 1;
            idx = stack[sp] as usize;
        }
    }
}

impl fmt::Debug for Bvh {
    /// A summary (the node and triangle arrays are far too large to print).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Bvh")
            .field("triangles", &self.len())
            .field("nodes", &self.node_count())
            .field("memory_bytes", &self.memory_bytes())
            .field("bounds", &self.bounds)
            .finish()
    }
}
