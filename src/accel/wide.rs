//! The triangle BVH's traversal layout: an 8-wide BVH collapsed from the
//! binary build.
//!
//! Each node holds the boxes of up to eight children as structure of arrays
//! in four cache lines. The x86-64-v3 traversal tests all eight with one
//! 256-bit operation per step ([`WideNode::hits_avx`]), the portable one
//! with two 128-bit halves ([`WideNode::hits`]); both give the same answers
//! bit for bit. A collapsed node replaces up to seven binary nodes: on the
//! Cornell-box render a closest-hit ray takes 1.38 node steps (3.41 with
//! four-wide nodes, about ten binary pair nodes before those).
//!
//! The collapse chooses each node's children by a dynamic programme over the
//! binary tree that minimises the total surface area of the wide nodes
//! ([`Plan::interior`], which the builder runs as it finishes each node, in
//! parallel and while the node is in cache); small coherent subtrees (at
//! most four triangles) become single leaves.

use super::pages::PageVec;
use super::{Node, RayBoxes};
use crate::math::Vec4;

/// Number of children of a wide node.
pub(crate) const WIDTH: usize = 8;

/// Subtrees of at most this many triangles become one leaf (one block test
/// instead of a node test and a block test per leaf) when they are coherent
/// (see [`MERGE_AREA_RATIO`]).
const MERGE_LEAF: usize = super::MAX_LEAF;

/// A small subtree is merged into one leaf only when the areas of its leaf
/// boxes add up to at least this fraction of its own box's area: pieces of
/// one surface (a mesh patch, whose halves' areas add up to more than the
/// whole), not walls at an angle, whose merged box a ray enters for
/// triangles behind it or beyond its hit. On the 1M sphere all merge (72.2
/// -> 64.7 bytes/triangle, -2 % closest-hit instructions); on the Cornell box
/// render some merges at 0.5 cost +10 % instructions, none at 0.8.
const MERGE_AREA_RATIO: f32 = 0.8;

/// An 8-wide node: per-axis child boxes, child references and a child mask.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct WideNode {
    /// Lower corners, `lo[axis]` lane `k` = child `k`.
    lo: [Lanes; 3],
    /// Upper corners.
    hi: [Lanes; 3],
    /// Interior: wide-node index. Leaf: payload ([`collapse`]: the first
    /// triangle slot; the BVH then stores the triangle block).
    pub index: [u32; WIDTH],
    /// 0 for an interior child, else the leaf's triangle count
    /// ([`collapse`]; the BVH then stores the leaf's lane mask in its block).
    pub count: [u8; WIDTH],
    /// Bit `k` set when child `k` exists.
    valid: u32,
}

const _: () = assert!(std::mem::size_of::<WideNode>() == 256);

/// One `f32` per child: eight lanes as two four-lane halves (two SIMD
/// operations per step; the same IEEE operations for every instruction set).
pub(crate) type Lanes = [Vec4; 2];

impl Default for WideNode {
    fn default() -> WideNode {
        WideNode { lo: [[Vec4::ZERO; 2]; 3], hi: [[Vec4::ZERO; 2]; 3], index: [0; WIDTH], count: [0; WIDTH], valid: 0 }
    }
}

impl WideNode {
    /// Feeds every field, bit for bit, to `word` (see
    /// [`super::Bvh::structure_hash`]).
    pub(crate) fn hash_words(&self, word: &mut impl FnMut(u32)) {
        for lanes in self.lo.iter().chain(&self.hi) {
            lanes.iter().flat_map(|h| h.to_array()).for_each(|x| word(x.to_bits()));
        }
        self.index.iter().for_each(|&i| word(i));
        self.count.iter().for_each(|&c| word(c as u32));
        word(self.valid);
    }

    /// Slab test of the children: a bit mask of the children the ray may
    /// enter within `(0, t_max)`, and their entry distances. Conservative in
    /// the same way as [`super::pair::PairNode::hits`].
    #[inline(always)]
    pub fn hits(&self, rb: &RayBoxes, t_max: f32, scale: f32) -> (u32, [f32; WIDTH]) {
        let o = rb.o;
        let inv = rb.inv_d;
        let (ox, oy, oz) = (Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z));
        let (ix, iy, iz) = (Vec4::splat(inv.x), Vec4::splat(inv.y), Vec4::splat(inv.z));
        let t_max = Vec4::splat(t_max);
        let half = |h: usize| {
            let (ax, bx) = ((self.lo[0][h] - ox) * ix, (self.hi[0][h] - ox) * ix);
            let (ay, by) = ((self.lo[1][h] - oy) * iy, (self.hi[1][h] - oy) * iy);
            let (az, bz) = ((self.lo[2][h] - oz) * iz, (self.hi[2][h] - oz) * iz);
            let near = ax.min(bx).max(ay.min(by)).max(az.min(bz)).max(Vec4::ZERO);
            let far = ax.max(bx).min(ay.max(by)).min(az.max(bz)).min(t_max) * scale;
            (near.cmple(far).bitmask(), near)
        };
        let ((m0, n0), (m1, n1)) = (half(0), half(1));
        ((m0 | m1 << 4) & self.valid, join(n0, n1))
    }

    /// [`WideNode::hits`] with one 256-bit operation per step: the same IEEE
    /// operations on the same operands (min/max with `minps`/`maxps`
    /// operand order), so the same mask and entry distances bit for bit.
    /// Callers must have checked the processor's features
    /// (`render::v3_enabled`): calling it is `unsafe` outside such code.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
    #[inline]
    pub fn hits_avx(&self, rb: &RayBoxes, t_max: f32, scale: f32) -> (u32, [f32; WIDTH]) {
        use std::arch::x86_64::*;
        let lanes = |h: &[Vec4; 2]| _mm256_set_m128(h[1].into(), h[0].into());
        let (o, inv) = (rb.o, rb.inv_d);
        let (ox, oy, oz) = (_mm256_set1_ps(o.x), _mm256_set1_ps(o.y), _mm256_set1_ps(o.z));
        let (ix, iy, iz) = (_mm256_set1_ps(inv.x), _mm256_set1_ps(inv.y), _mm256_set1_ps(inv.z));
        let ax = _mm256_mul_ps(_mm256_sub_ps(lanes(&self.lo[0]), ox), ix);
        let bx = _mm256_mul_ps(_mm256_sub_ps(lanes(&self.hi[0]), ox), ix);
        let ay = _mm256_mul_ps(_mm256_sub_ps(lanes(&self.lo[1]), oy), iy);
        let by = _mm256_mul_ps(_mm256_sub_ps(lanes(&self.hi[1]), oy), iy);
        let az = _mm256_mul_ps(_mm256_sub_ps(lanes(&self.lo[2]), oz), iz);
        let bz = _mm256_mul_ps(_mm256_sub_ps(lanes(&self.hi[2]), oz), iz);
        let near = _mm256_max_ps(
            _mm256_max_ps(_mm256_max_ps(_mm256_min_ps(ax, bx), _mm256_min_ps(ay, by)), _mm256_min_ps(az, bz)),
            _mm256_setzero_ps(),
        );
        let far = _mm256_min_ps(
            _mm256_min_ps(_mm256_min_ps(_mm256_max_ps(ax, bx), _mm256_max_ps(ay, by)), _mm256_max_ps(az, bz)),
            _mm256_set1_ps(t_max),
        );
        let far = _mm256_mul_ps(far, _mm256_set1_ps(scale));
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(near, far)) as u32;
        let (n0, n1) = (Vec4::from(_mm256_castps256_ps128(near)), Vec4::from(_mm256_extractf128_ps::<1>(near)));
        (mask & self.valid, join(n0, n1))
    }
}

/// The eight lanes of two four-lane halves.
#[inline(always)]
fn join(lo: Vec4, hi: Vec4) -> [f32; WIDTH] {
    let (lo, hi) = (lo.to_array(), hi.to_array());
    std::array::from_fn(|k| if k < 4 { lo[k] } else { hi[k - 4] })
}

/// The collapse's choices for one binary node, kept for the top-down pass:
/// how to cover its subtree with at most `j + 1` children of a wide node.
/// (The costs of those covers are needed only by its parent's plan, so they
/// travel up the build's recursion in [`Below`] instead: 16 bytes per node
/// stay, not 52.)
#[derive(Clone, Copy, Debug)]
pub(crate) struct Plan {
    /// `take[j]`: 0 when the node itself is the one child (a leaf, or a wide
    /// node of its own), else the numbers of children given to its left and
    /// right binary children, packed as `left << 4 | right`.
    take: [u8; WIDTH],
    /// How a wide node made from this one shares its `WIDTH` children
    /// between its two binary children (packed as `take`).
    open: u8,
    /// The node's triangle count when it is a leaf of the wide tree (a
    /// binary leaf, or a small coherent subtree, see [`MERGE_LEAF`]), else 0.
    leaf: u8,
    /// The number of wide nodes below the one made from this node (by
    /// `open`): the size of its part of the wide array, which lets the
    /// collapse fill subtrees in parallel.
    inner: u32,
}

const _: () = assert!(std::mem::size_of::<Plan>() == 16);

/// What the plan of a binary node's parent needs to know of its subtree.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Below {
    /// Triangles below the node.
    tris: u32,
    /// Total area of the binary leaves below it.
    leaf_area: f32,
    /// `cost[j]`: the least cost (total surface area of the wide nodes) of
    /// covering the subtree with at most `j + 1` children.
    cost: [f32; WIDTH],
    /// `wides[j]`: the number of wide nodes that cover makes.
    wides: [u32; WIDTH],
}

impl Below {
    /// Stands for the subtree of a tree built without plans.
    pub(crate) const NONE: Below = Below { tris: 0, leaf_area: 0.0, cost: [0.0; WIDTH], wides: [0; WIDTH] };
}

/// `(left, right)` child counts packed into one byte (each at most `WIDTH`).
#[inline(always)]
fn pack2(l: u8, r: u8) -> u8 {
    l << 4 | r
}

/// The two counts of [`pack2`].
#[inline(always)]
fn unpack2(t: u8) -> (u8, u8) {
    (t >> 4, t & 15)
}

// SAFETY: `Plan` is integers only (the bytes between `leaf` and `inner`
// are padding), so all-zero bytes are a valid plan (`Plan::NONE`).
#[allow(unsafe_code)]
unsafe impl super::pages::Zeroable for Plan {}

impl Plan {
    /// A placeholder, overwritten once the node's subtree is built.
    pub(crate) const NONE: Plan = Plan { take: [0; WIDTH], open: 0, leaf: 0, inner: 0 };

    /// The plan of binary leaf `n` (of `1..=MAX_LEAF` triangles).
    #[inline]
    pub(crate) fn leaf(n: &Node) -> (Plan, Below) {
        let tris = n.count() as u32;
        (Plan { leaf: tris as u8, ..Plan::NONE }, Below { tris, leaf_area: n.half_area(), ..Below::NONE })
    }

    /// Optimal collapse (the dynamic programme of Ylitie et al. 2017, with
    /// the leaves fixed): the plan of interior binary node `n` from what its
    /// children's plans left in `l` and `r` (made first: the builder calls
    /// this in post order). The cost of a subtree is the least surface-area
    /// cost of covering it with 1 to `WIDTH` children, where a child is a
    /// leaf or a wide node whose children are chosen the same way. With the
    /// leaves fixed their cost is the same in every collapse, so the cost is
    /// the total area of the wide nodes: the expected number of node steps
    /// of a random ray. Unlike opening the largest child until a node is
    /// full, this avoids the many two-child wide nodes a greedy top-down
    /// collapse leaves near the leaves (on the 1M-triangle sphere 104 156
    /// wide nodes, 46 574 of them with two children, against 66 935 here:
    /// 70.3 -> 61.2 bytes per triangle, 1.5 % fewer closest-hit
    /// instructions per ray).
    ///
    /// A small, coherent subtree is one leaf (see [`MERGE_LEAF`]); its
    /// triangles are contiguous slots starting at its leftmost leaf.
    #[inline]
    pub(crate) fn interior(n: &Node, l: &Below, r: &Below) -> (Plan, Below) {
        let (tris, leaf_area, a) = (l.tris + r.tris, l.leaf_area + r.leaf_area, n.half_area());
        if tris as usize <= MERGE_LEAF && leaf_area >= MERGE_AREA_RATIO * a {
            return (Plan { leaf: tris as u8, ..Plan::NONE }, Below { tris, leaf_area, ..Below::NONE });
        }
        // (A leaf's `Below` is `NONE` but for `tris` and `leaf_area`: an
        // interior one has made at least one wide node.)
        if l.wides[0] == 0 && r.wides[0] == 0 {
            return Self::over_two_leaves(a, tris, leaf_area);
        }
        Self::cover(a, l, r, tris, leaf_area)
    }

    /// [`Plan::interior`] of a node over two leaves, whose costs and wide
    /// counts are all 0, without the dynamic programme: what it computes
    /// from those zeros (checked against it in the tests). Every split then
    /// costs 0, so the first one of each size wins (one child on the left);
    /// the node's own cover costs its area, and any split beats it when
    /// that area is positive. 43 % of the sphere's interior plans.
    #[inline(always)]
    fn over_two_leaves(a: f32, tris: u32, leaf_area: f32) -> (Plan, Below) {
        let mut p = Plan { open: pack2(1, WIDTH as u8 - 1), inner: 0, ..Plan::NONE };
        let mut below = Below { tris, leaf_area, ..Below::NONE };
        // The general `area + split cost`, the split costing 0.
        below.cost[0] = a + 0.0;
        below.wides[0] = 1;
        let split = 0.0 < below.cost[0];
        for j in 1..WIDTH {
            if split {
                (below.cost[j], p.take[j], below.wides[j]) = (0.0, pack2(1, 1), 0);
            } else {
                (below.cost[j], p.take[j], below.wides[j]) = (below.cost[0], 0, 1);
            }
        }
        (p, below)
    }

    /// The dynamic programme of [`Plan::interior`] for a node of area `a`.
    #[inline(always)]
    fn cover(a: f32, l: &Below, r: &Below, tris: u32, leaf_area: f32) -> (Plan, Below) {
        // split[j]: least cost of giving `j + 1` children to the two sides.
        // (For each `j`, ascending left shares: the first least one wins.)
        let mut split = [(f32::INFINITY, 0u8); WIDTH];
        for (kl, &cl) in l.cost.iter().enumerate().take(WIDTH - 1) {
            for (kr, &cr) in r.cost.iter().enumerate().take(WIDTH - 1 - kl) {
                let c = cl + cr;
                let sj = &mut split[(kl + kr + 1) & (WIDTH - 1)];
                if c < sj.0 {
                    *sj = (c, pack2(kl as u8 + 1, kr as u8 + 1));
                }
            }
        }
        // Wide nodes made by the cover that gives the packed counts `t` to
        // the two sides (`t != 0`: each count at least 1, so `k - 1` below
        // is in range; the mask only spares the bounds test).
        let wides = |t: u8| {
            let (kl, kr) = unpack2(t);
            l.wides[(kl as usize + WIDTH - 1) & (WIDTH - 1)] + r.wides[(kr as usize + WIDTH - 1) & (WIDTH - 1)]
        };
        let open = split[WIDTH - 1].1;
        let mut p = Plan { open, inner: wides(open), ..Plan::NONE };
        let mut below = Below { tris, leaf_area, ..Below::NONE };
        below.cost[0] = a + split[WIDTH - 1].0;
        below.wides[0] = 1 + p.inner;
        // With one more child allowed: the split if it is cheaper, else as before.
        let (mut cost, mut take, mut made) = (below.cost[0], 0, below.wides[0]);
        for (j, &(c, t)) in split.iter().enumerate().skip(1) {
            if c < cost {
                (cost, take, made) = (c, t, wides(t));
            }
            (below.cost[j], p.take[j], below.wides[j]) = (cost, take, made);
        }
        (p, below)
    }
}

/// Appends to `kids` the (at most `k`) children that cover binary node `n`
/// by its plan.
fn collect(nodes: &[Node], plans: &[Plan], n: usize, k: u8, kids: &mut [usize; WIDTH], len: &mut usize) {
    match unpack2(plans[n].take[k as usize - 1]) {
        (0, _) => {
            kids[*len] = n;
            *len += 1;
        }
        (kl, kr) => {
            collect(nodes, plans, n + 1, kl, kids, len);
            collect(nodes, plans, nodes[n].offset() as usize, kr, kids, len);
        }
    }
}

/// Collapses the depth-first binary layout into wide nodes by the nodes'
/// `plans` (in the same order, see [`Plan::interior`]). Leaf children
/// get `index` = the binary leaf's offset (first triangle) and their count;
/// returns the nodes and, when the whole tree is a single leaf, that leaf as
/// `(offset, count)`. The nodes are in huge pages when many
/// ([`super::pages`]).
pub(crate) fn collapse(nodes: &[Node], plans: &[Plan]) -> (PageVec<WideNode>, Option<(u32, u32)>) {
    if nodes.is_empty() {
        return (PageVec::with_capacity(0), None);
    }
    debug_assert_eq!(nodes.len(), plans.len());
    if let Some((first, count)) = as_leaf(nodes, plans, 0) {
        return (PageVec::with_capacity(0), Some((first, count as u32)));
    }
    // Node 0 is the root's; `fill` writes the others, each once.
    let mut wide = PageVec::par_fill(1 + plans[0].inner as usize, WideNode::default(), |_, _| {});
    let (root, below) = wide.split_at_mut(1);
    root[0] = fill(nodes, plans, 0, 1, below);
    (wide, None)
}

/// `(first slot, triangle count)` when binary node `c` is a leaf of the wide
/// tree (its plan's `leaf` count is set): its triangles are contiguous slots from its
/// leftmost binary leaf.
fn as_leaf(nodes: &[Node], plans: &[Plan], c: usize) -> Option<(u32, u8)> {
    (plans[c].leaf > 0).then(|| {
        let mut f = c;
        while nodes[f].count() == 0 {
            f += 1;
        }
        (nodes[f].offset(), plans[c].leaf)
    })
}

/// One child's part of [`fill`]: the binary node, the index of its first
/// descendant, the slots of its descendants, and its own slot.
type FillJob<'a> = (usize, usize, &'a mut [WideNode], &'a mut WideNode);

/// Wide subtrees at least this large are filled in parallel.
const PAR_FILL: usize = 256;

/// The wide node made from binary interior node `b`, whose wide children
/// and their subtrees are written to `region` (`plans[b].inner` nodes,
/// starting at index `base` of the wide array), in the order of a
/// depth-first pass that numbers a node's children together and then
/// visits them last first: the children, then the last one's subtree, …,
/// then the first one's.
fn fill(nodes: &[Node], plans: &[Plan], b: usize, base: usize, region: &mut [WideNode]) -> WideNode {
    let n = &nodes[b];
    let (mut kids, mut len) = ([0usize; WIDTH], 0);
    let (kl, kr) = unpack2(plans[b].open);
    collect(nodes, plans, b + 1, kl, &mut kids, &mut len);
    collect(nodes, plans, n.offset() as usize, kr, &mut kids, &mut len);
    let kids = &kids[..len];
    let mut w = WideNode::default();
    let (mut lo, mut hi) = ([[0.0f32; WIDTH]; 3], [[0.0f32; WIDTH]; 3]);
    // The interior children, in order; they take the first slots of `region`.
    let (mut inner, mut m) = ([0usize; WIDTH], 0);
    for (k, &c) in kids.iter().enumerate() {
        let cn = &nodes[c];
        for a in 0..3 {
            lo[a][k] = cn.lo[a];
            hi[a][k] = cn.hi[a];
        }
        w.valid |= 1 << k;
        if let Some(leaf) = as_leaf(nodes, plans, c) {
            (w.index[k], w.count[k]) = leaf;
        } else {
            w.index[k] = (base + m) as u32;
            inner[m] = c;
            m += 1;
        }
    }
    let halves = |v: [f32; WIDTH]| [Vec4::new(v[0], v[1], v[2], v[3]), Vec4::new(v[4], v[5], v[6], v[7])];
    w.lo = lo.map(halves);
    w.hi = hi.map(halves);
    // Each interior child's subtree, last child first.
    let parallel = region.len() >= PAR_FILL;
    let (slots, mut rest) = region.split_at_mut(m);
    let mut rest_base = base + m;
    let mut jobs: [Option<FillJob>; WIDTH] = Default::default();
    for (job, (&c, slot)) in jobs.iter_mut().zip(inner[..m].iter().zip(slots.iter_mut()).rev()) {
        let (part, tail) = std::mem::take(&mut rest).split_at_mut(plans[c].inner as usize);
        *job = Some((c, rest_base, part, slot));
        rest_base += plans[c].inner as usize;
        rest = tail;
    }
    debug_assert!(rest.is_empty(), "the plans' counts of wide nodes add up");
    let run = |(c, at, part, slot): FillJob| *slot = fill(nodes, plans, c, at, part);
    if parallel {
        use rayon::prelude::*;
        jobs.into_par_iter().flatten().for_each(run);
    } else {
        jobs.into_iter().flatten().for_each(run);
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shortcut for a node over two leaves gives what the dynamic
    /// programme gives, bit for bit, for zero, tiny, ordinary and huge
    /// areas (a zero area makes no split cheaper than the node itself).
    #[test]
    fn two_leaf_shortcut_matches_the_dynamic_programme() {
        for a in [0.0, f32::MIN_POSITIVE, 1e-30, 0.5, 3.0, 1e30, f32::MAX] {
            for (lt, rt) in [(1, 1), (3, 4), (8, 8)] {
                let l = Below { tris: lt, leaf_area: 0.25 * a, ..Below::NONE };
                let r = Below { tris: rt, leaf_area: 0.5 * a, ..Below::NONE };
                let (tris, leaf_area) = (lt + rt, l.leaf_area + r.leaf_area);
                let fast = Plan::over_two_leaves(a, tris, leaf_area);
                let full = Plan::cover(a, &l, &r, tris, leaf_area);
                assert_eq!(format!("{fast:?}"), format!("{full:?}"), "area {a}");
                let bits = |b: &Below| b.cost.map(f32::to_bits);
                assert_eq!(bits(&fast.1), bits(&full.1), "area {a}");
            }
        }
    }
}
