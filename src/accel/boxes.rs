//! A BVH over arbitrary primitives given by their bounding boxes: analytic
//! shapes, and the top level over object instances.
//!
//! Same binned-SAH builder and 64-byte pair-node layout as the triangle
//! [`super::Bvh`]; the leaf test is a caller closure, so the primitive type
//! (quadric, instance) stays outside this module and nothing is allocated
//! per ray.

use super::{build, pair, RayBoxes, SLAB_SCALE, STACK_SIZE};
use crate::geometry::{Aabb, Ray};

/// BVH over boxes; `prim` indices passed to the leaf closures are indices
/// into the slice given to [`BoxBvh::build`].
#[derive(Clone, Debug, Default)]
pub struct BoxBvh {
    pairs: Vec<pair::PairNode>,
    root_leaf: Option<pair::ChildRef>,
    /// Caller's primitive index of each leaf slot.
    prims: Vec<u32>,
    bounds: Aabb,
}

impl BoxBvh {
    /// Binned-SAH build over `boxes` (empty or non-finite boxes are skipped).
    ///
    /// # Panics
    /// With 2^30 boxes or more.
    pub fn build(boxes: &[Aabb]) -> BoxBvh {
        assert!(boxes.len() < super::MAX_TRIANGLES, "BoxBvh::build supports fewer than 2^30 boxes");
        let (nodes, prims, bounds) = build::build_boxes(boxes);
        let (pairs, root_leaf) = pair::convert(&nodes);
        BoxBvh { pairs, root_leaf, prims, bounds }
    }

    /// Number of primitives stored.
    pub fn len(&self) -> usize {
        self.prims.len()
    }

    /// True when no primitive is stored.
    pub fn is_empty(&self) -> bool {
        self.prims.is_empty()
    }

    /// Bounds of all primitives.
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Bytes held (nodes and the index map).
    pub fn memory_bytes(&self) -> usize {
        self.pairs.len() * std::mem::size_of::<pair::PairNode>() + self.prims.len() * std::mem::size_of::<u32>()
    }

    /// Closest-hit traversal: `hit(prim, t_max)` tests one primitive and
    /// returns its hit distance when it is hit in `(0, t_max)` (the caller
    /// keeps the hit record). Returns the final `t_max` (the closest `t`
    /// found, or the input `t_max`).
    #[inline]
    pub fn closest(&self, ray: &Ray, t_max: f32, mut hit: impl FnMut(u32, f32) -> Option<f32>) -> f32 {
        let mut best_t = t_max;
        let mut leaf = |c: pair::ChildRef, best_t: &mut f32| {
            let first = c.index as usize;
            for &p in &self.prims[first..first + c.count as usize] {
                if let Some(t) = hit(p, *best_t) {
                    if t < *best_t {
                        *best_t = t;
                    }
                }
            }
        };
        if self.prims.is_empty() {
            return best_t;
        }
        if let Some(root) = self.root_leaf {
            leaf(root, &mut best_t);
            return best_t;
        }
        let rb = RayBoxes::new(ray);
        let mut stack = [(0u32, 0.0f32); STACK_SIZE];
        let mut sp = 0usize;
        let mut idx = 0usize;
        loop {
            let node = &self.pairs[idx];
            let (h0, h1, n0, n1) = node.hits(&rb, best_t, SLAB_SCALE);
            let swap = rb.neg >> node.axis() & 1 != 0;
            let (first, second, hf, hs, nf, ns) = if swap {
                (node.child[1], node.child[0], h1, h0, n1, n0)
            } else {
                (node.child[0], node.child[1], h0, h1, n0, n1)
            };
            let mut next: Option<u32> = None;
            for (c, h, n) in [(first, hf, nf), (second, hs, ns)] {
                if !h {
                    continue;
                }
                if c.count > 0 {
                    leaf(c, &mut best_t);
                } else if next.is_none() {
                    next = Some(c.index);
                } else {
                    stack[sp] = (c.index, n);
                    sp += 1;
                }
            }
            if let Some(n) = next {
                idx = n as usize;
                continue;
            }
            loop {
                if sp == 0 {
                    return best_t;
                }
                sp -= 1;
                let (n, t_near) = stack[sp];
                if t_near <= best_t * SLAB_SCALE {
                    idx = n as usize;
                    break;
                }
            }
        }
    }

    /// Any-hit traversal: true as soon as `hit(prim)` returns true for a
    /// primitive whose box the ray crosses within `(0, t_max)`.
    #[inline]
    pub fn any(&self, ray: &Ray, t_max: f32, mut hit: impl FnMut(u32) -> bool) -> bool {
        let mut leaf = |c: pair::ChildRef| {
            let first = c.index as usize;
            self.prims[first..first + c.count as usize].iter().any(|&p| hit(p))
        };
        if self.prims.is_empty() {
            return false;
        }
        if let Some(root) = self.root_leaf {
            return leaf(root);
        }
        let rb = RayBoxes::new(ray);
        let mut stack = [0u32; STACK_SIZE];
        let mut sp = 0usize;
        let mut idx = 0usize;
        loop {
            let node = &self.pairs[idx];
            let (h0, h1, _, _) = node.hits(&rb, t_max, SLAB_SCALE);
            let mut next: Option<u32> = None;
            for (c, h) in [(node.child[0], h0), (node.child[1], h1)] {
                if !h {
                    continue;
                }
                if c.count > 0 {
                    if leaf(c) {
                        return true;
                    }
                } else if next.is_none() {
                    next = Some(c.index);
                } else {
                    stack[sp] = c.index;
                    sp += 1;
                }
            }
            if let Some(n) = next {
                idx = n as usize;
                continue;
            }
            if sp == 0 {
                return false;
            }
            sp -= 1;
            idx = stack[sp] as usize;
        }
    }
}
