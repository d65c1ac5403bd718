//! Ray traversal of the 8-wide [`Bvh`]: the closest-hit and any-hit loops,
//! their leaf tests in either [`super::LeafLayout`], the per-ray slab-test
//! set-up and the fixed traversal stack.

use super::{wide, Bvh, Hit, LeafRef, STACK_SIZE};
use crate::geometry::intersect::{Sheared4, WatertightRay};
use crate::geometry::Ray;
use crate::math::Vec4;

/// Capacity of the wide traversal stack. The entries on the stack are
/// children pushed by the wide nodes on the path from the root to the
/// current node, at most `WIDTH - 1` per node, and the wide tree is no
/// deeper than the binary tree (a wide node's children lie at least one
/// binary level below it), whose depth the builder keeps below
/// [`STACK_SIZE`]; so no tree the builder makes overflows it (an overflow
/// would panic at the bounds check of `push`, not corrupt memory).
pub(super) const WIDE_STACK: usize = (wide::WIDTH - 1) * STACK_SIZE;

/// Traversal stack of [`WIDE_STACK`] entries.
///
/// The entries are left uninitialised, so the stack costs nothing to create
/// whatever its size (zeroing 32 entries cost about 15 instructions per
/// closest-hit ray, 11 per shadow ray, and a spill `Vec` for deeper stacks
/// another 7 to create and drop); only the entries below `len`, which `push`
/// wrote, are ever read. `len` comes first: placed after the array, LLVM
/// merged its `len = 0` store with the uninitialised bytes into a `memset`
/// of the whole array.
#[repr(C)]
pub(super) struct TraversalStack<T: Copy> {
    len: usize,
    entries: [std::mem::MaybeUninit<T>; WIDE_STACK],
}

impl<T: Copy> TraversalStack<T> {
    #[inline(always)]
    pub(super) fn new() -> Self {
        TraversalStack { len: 0, entries: [std::mem::MaybeUninit::uninit(); WIDE_STACK] }
    }

    #[inline(always)]
    pub(super) fn push(&mut self, v: T) {
        self.entries[self.len] = std::mem::MaybeUninit::new(v);
        self.len += 1;
    }

    #[inline(always)]
    #[allow(unsafe_code)]
    pub(super) fn pop(&mut self) -> Option<T> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        // SAFETY: entry `len` was written by the `push` that raised `len`
        // above it, and `len` only changes in `push` and `pop`, so every
        // entry below `len` is initialised.
        Some(unsafe { self.entries[self.len].assume_init() })
    }
}

/// `1 + 2 gamma(3)`: widens the slab interval to absorb rounding (pbrt-v4),
/// with a little extra margin so box tests stay conservative w.r.t. the
/// watertight triangle test at shared edges.
pub(super) const SLAB_SCALE: f32 =
    1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5) + 4.0 * f32::EPSILON;

/// The set bits of a lane `mask` (the eight child slots of a wide node, the
/// four lanes of a triangle block), ascending. The `& 7` lets the compiler
/// drop the bounds checks of the lane arrays these index.
#[inline(always)]
pub(super) fn lanes(mut mask: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (mask != 0).then(|| {
            let k = mask.trailing_zeros() as usize & 7;
            mask &= mask - 1;
            k
        })
    })
}

/// A wide node's slab test: the 256-bit one in the x86-64-v3 traversal
/// copies (`AVX`), else the portable one (the same answers bit for bit).
#[inline(always)]
#[allow(unsafe_code)]
pub(super) fn node_hits<const AVX: bool>(
    node: &wide::WideNode,
    rb: &RayBoxes,
    t_max: f32,
) -> (u32, [f32; wide::WIDTH]) {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        // SAFETY: `AVX = true` is instantiated only inside the `*_v3*`
        // traversal copies, which run after `render::v3_enabled`.
        return unsafe { node.hits_avx(rb, t_max, SLAB_SCALE) };
    }
    node.hits(rb, t_max, SLAB_SCALE)
}

/// Prefetches every cache line of `*r` into all cache levels (a hint: it
/// never faults and changes no value).
#[inline(always)]
#[allow(unsafe_code)]
pub(super) fn prefetch_lines<T>(r: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let p = (r as *const T).cast::<i8>();
        let n = std::mem::size_of::<T>();
        let mut off = 0;
        while off < n {
            // SAFETY: `_mm_prefetch` (SSE, part of the x86-64 baseline) only
            // hints the cache; it reads nothing into the program and cannot
            // fault, and `p + off` stays inside `*r`.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(off)) };
            off += 64;
        }
        // The last line of an object that may not start on a line boundary
        // (a compile-time test: wide nodes are whole, aligned lines).
        if !std::mem::align_of::<T>().is_multiple_of(64) || !n.is_multiple_of(64) {
            // SAFETY: as above.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(n - 1)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = r;
}

/// Per-ray data for the slab test.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RayBoxes {
    /// Origin, `w = 0`.
    pub(crate) o: Vec4,
    /// Inverse direction, `w = 0`. Infinite components (zero direction) are
    /// clamped to `±f32::MAX` with the direction's sign, so no
    /// `0 * inf = NaN` can arise.
    pub(crate) inv_d: Vec4,
    /// Bit `a` set when the direction is negative along axis `a`.
    pub(crate) neg: u32,
}

/// A ray made ready for [`Bvh::intersect_prepared`] and
/// [`Bvh::occluded_prepared`]: the triangle test's permutation and shear and
/// the slab test's inverse direction. [`PreparedRay::new`] makes it for one
/// ray; the path tracer's lanes make eight at once, with the same values.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PreparedRay {
    /// The watertight triangle test's set-up.
    pub(crate) wr: WatertightRay,
    /// The slab test's set-up.
    pub(crate) rb: RayBoxes,
}

impl PreparedRay {
    /// Both set-ups of `ray`.
    #[inline(always)]
    pub(crate) fn new(ray: &Ray) -> PreparedRay {
        PreparedRay { wr: WatertightRay::new(ray), rb: RayBoxes::new(ray) }
    }
}

impl RayBoxes {
    #[inline(always)]
    pub(super) fn new(ray: &Ray) -> RayBoxes {
        // One vector division; zero components give infinities, replaced by
        // ±f32::MAX with the direction's sign (so `0 * inf` cannot arise).
        let d = ray.d.extend(1.0);
        let inv = Vec4::ONE / d;
        let inv = Vec4::select(inv.is_finite_mask(), inv, Vec4::splat(f32::MAX).copysign(d));
        let neg = (d.x < 0.0) as u32 | ((d.y < 0.0) as u32) << 1 | ((d.z < 0.0) as u32) << 2;
        RayBoxes { o: ray.o.extend(0.0), inv_d: inv.truncate().extend(0.0), neg }
    }
}

impl Bvh {
    /// Closest-hit traversal (any dominant axis: `wr` holds it); `PF`: prefetch
    /// the children the slab test keeps (large trees, see `PREFETCH_BYTES`;
    /// a compile-time choice, so small trees pay nothing for it).
    #[inline(always)]
    /// `accept(t, b1, b2, prim)` filters candidate hits; a constant `true`
    /// compiles away.
    pub(super) fn closest<F: FnMut(f32, f32, f32, u32) -> bool, const AVX: bool, const IDX: bool, const PF: bool>(
        &self,
        wr: &WatertightRay,
        rb: &RayBoxes,
        t_max: f32,
        mut accept: F,
    ) -> Option<Hit> {
        let mut best_t = t_max;
        let mut best: Option<(u32, f32, f32)> = None;
        let mut leaf = |c: LeafRef, best_t: &mut f32, best: &mut Option<(u32, f32, f32)>| {
            self.leaf_closest::<F, IDX>(wr, c, best_t, best, &mut accept)
        };
        if let Some(root) = self.root_leaf {
            leaf(root, &mut best_t, &mut best);
            return best.map(|(prim, b1, b2)| Hit { t: best_t, b1, b2, prim });
        }
        let mut stack = TraversalStack::<(u32, f32)>::new();
        let mut idx = 0usize;
        loop {
            let node = &self.wide[idx];
            let (mask, near) = node_hits::<AVX>(node, rb, best_t);
            // Leaf lanes are collected for the nearest-first pass below; the
            // nearest interior child is entered, the others pushed with
            // their entry distance.
            let mut next = u32::MAX;
            let mut next_t = f32::INFINITY;
            if PF {
                for k in lanes(mask) {
                    self.prefetch_child::<IDX>(node.index[k], node.count[k]);
                }
            }
            let mut leaves = 0u32;
            for k in lanes(mask) {
                let (index, count) = (node.index[k], node.count[k]);
                if count > 0 {
                    leaves |= 1 << k;
                } else if next == u32::MAX {
                    (next, next_t) = (index, near[k]);
                } else if near[k] < next_t {
                    stack.push((next, next_t));
                    (next, next_t) = (index, near[k]);
                } else {
                    stack.push((index, near[k]));
                }
            }
            // Leaves nearest first, each only while it starts before the
            // closest hit so far.
            while leaves != 0 {
                let mut k = leaves.trailing_zeros() as usize & 7;
                for j in lanes(leaves & (leaves - 1)) {
                    if near[j] < near[k] {
                        k = j;
                    }
                }
                leaves &= !(1 << k);
                if near[k] > best_t * SLAB_SCALE {
                    break;
                }
                leaf(LeafRef { block: node.index[k], mask: node.count[k] as u32 }, &mut best_t, &mut best);
            }
            if next != u32::MAX && next_t <= best_t * SLAB_SCALE {
                idx = next as usize;
                continue;
            }
            // Pop, skipping nodes that start beyond the closest hit so far.
            loop {
                let Some((n, t_near)) = stack.pop() else {
                    return best.map(|(prim, b1, b2)| Hit { t: best_t, b1, b2, prim });
                };
                if t_near <= best_t * SLAB_SCALE {
                    idx = n as usize;
                    break;
                }
            }
        }
    }

    /// Asks the caches for the child `(index, count)` of a wide node (a
    /// triangle block when `count > 0`, of the layout `IDX` names, else a
    /// wide node): all of its cache
    /// lines, so a ray's waits for the several children its slab test kept
    /// overlap instead of following one another (see `PREFETCH_BYTES`).
    #[inline(always)]
    fn prefetch_child<const IDX: bool>(&self, index: u32, count: u8) {
        if count > 0 {
            if IDX {
                if let Some(b) = self.leaves.iblocks.get(index as usize) {
                    prefetch_lines(b);
                }
            } else if let Some(b) = self.leaves.blocks.get(index as usize) {
                prefetch_lines(b);
            }
        } else if let Some(n) = self.wide.get(index as usize) {
            prefetch_lines(n);
        }
    }

    /// Closest-hit test of leaf `c`: narrows `best_t` / `best` to the
    /// nearest accepted hit (always inlined into the traversal loop).
    #[inline(always)]
    fn leaf_closest<F: FnMut(f32, f32, f32, u32) -> bool, const IDX: bool>(
        &self,
        wr: &WatertightRay,
        c: LeafRef,
        best_t: &mut f32,
        best: &mut Option<(u32, f32, f32)>,
        accept: &mut F,
    ) {
        let (candidates, sheared, prims) = self.leaf_candidates::<IDX>(wr, c);
        // Ascending lanes: the scalar test sees the triangles in slot order.
        for j in lanes(candidates) {
            if let Some((t, b1, b2)) = wr.hit_lane(*best_t, &sheared, j) {
                let prim = prims[j];
                if accept(t, b1, b2, prim) {
                    *best_t = t;
                    *best = Some((prim, b1, b2));
                }
            }
        }
    }

    /// The lanes of leaf `c` that `wr` may hit, their sheared vertices and
    /// the caller's triangle index of each lane; `IDX`: the leaves are
    /// [`LeafLayout::Indexed`] (vertices gathered first).
    #[inline(always)]
    fn leaf_candidates<const IDX: bool>(&self, wr: &WatertightRay, c: LeafRef) -> (u32, Sheared4, &[u32; 4]) {
        if IDX {
            let block = &self.leaves.iblocks[c.block as usize];
            let (m, sheared) = wr.candidates4(&block.vertices(&self.leaves.positions));
            (m & c.mask, sheared, &block.prim)
        } else {
            let block = &self.leaves.blocks[c.block as usize];
            let (m, sheared) = block.candidates(wr, c.mask);
            (m, sheared, &block.prim)
        }
    }

    /// Any-hit test of leaf `c` within `(0, t_max)` (always inlined).
    #[inline(always)]
    fn leaf_any<F: FnMut(f32, f32, f32, u32) -> bool, const IDX: bool>(
        &self,
        wr: &WatertightRay,
        c: LeafRef,
        t_max: f32,
        accept: &mut F,
    ) -> bool {
        let (candidates, sheared, prims) = self.leaf_candidates::<IDX>(wr, c);
        for j in lanes(candidates) {
            if wr.hit_lane(t_max, &sheared, j).is_some_and(|(t, b1, b2)| accept(t, b1, b2, prims[j])) {
                return true;
            }
        }
        false
    }

    /// Any-hit traversal (any dominant axis: `wr` holds it).
    #[inline(always)]
    pub(super) fn any<F: FnMut(f32, f32, f32, u32) -> bool, const AVX: bool, const IDX: bool>(
        &self,
        wr: &WatertightRay,
        rb: &RayBoxes,
        t_max: f32,
        mut accept: F,
    ) -> bool {
        let mut leaf = |c: LeafRef| self.leaf_any::<F, IDX>(wr, c, t_max, &mut accept);
        if let Some(root) = self.root_leaf {
            return leaf(root);
        }
        let mut stack = TraversalStack::<u32>::new();
        let mut idx = 0usize;
        loop {
            let node = &self.wide[idx];
            let (mask, _) = node_hits::<AVX>(node, rb, t_max);
            let mut next = u32::MAX;
            for k in lanes(mask) {
                let (index, count) = (node.index[k], node.count[k]);
                if count > 0 {
                    if leaf(LeafRef { block: index, mask: count as u32 }) {
                        return true;
                    }
                } else if next == u32::MAX {
                    next = index;
                } else {
                    stack.push(index);
                }
            }
            if next != u32::MAX {
                idx = next as usize;
                continue;
            }
            let Some(n) = stack.pop() else { return false };
            idx = n as usize;
        }
    }
}
