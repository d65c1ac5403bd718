//! Binned-SAH BVH construction.
//!
//! Recursive top-down build over an array of primitive references that is
//! partitioned in place. Each node bins the reference centroids into [`BINS`]
//! buckets (8 or 16 for nodes of at most 8 or 24 references) on all three
//! axes and evaluates the SAH at every bucket boundary.
//! Subtrees of at least [`PAR_SPLIT`] references are built with `rayon::join`
//! (the right one into its own node vector, appended afterwards), and the
//! binning of large nodes is a parallel reduction of exact min/max/count
//! merges, so the tree is bit-identical for any number of threads.

use rayon::prelude::*;

use super::{Node, MAX_LEAF, STACK_SIZE};
use crate::geometry::Aabb;
use crate::math::Vec3;

/// Buckets per axis for large nodes; small nodes use fewer (see
/// [`choose_split`]), which is cheaper and loses nothing when there are
/// fewer references than buckets.
const BINS: usize = 32;
/// SAH cost of visiting a node, relative to one triangle test.
const C_TRAV: f32 = 1.0;
/// SAH cost of one triangle test.
const C_TRI: f32 = 1.0;
/// Subtrees at least this large are built in parallel.
const PAR_SPLIT: usize = 4096;
/// Nodes at least this large are binned in parallel chunks of this size.
const PAR_BIN: usize = 32 * 1024;
/// Hard depth bound (root at depth 0), kept below the traversal stack size.
pub(super) const MAX_DEPTH: usize = STACK_SIZE - 4;

/// A primitive reference: bounds and the index into the compacted input.
/// Padded to 32 bytes so partition swaps are two aligned 16-byte moves.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
struct Ref {
    min: Vec3,
    max: Vec3,
    id: u32,
}

impl Ref {
    /// Box centre, computed without overflow for huge coordinates.
    #[inline(always)]
    fn centroid(&self) -> Vec3 {
        0.5 * self.min + 0.5 * self.max
    }
}

/// Bucket contents: bounds of the references and their number.
#[derive(Clone, Copy, Debug)]
struct Bin {
    bounds: Aabb,
    count: u32,
}

const EMPTY_BIN: Bin = Bin { bounds: Aabb::EMPTY, count: 0 };


/// How a node is split.
enum Split {
    /// Make a leaf.
    Leaf,
    /// SAH split: references whose bucket (of `nb`) on `axis` is `< bin` go left.
    Sah { axis: usize, bin: usize, nb: usize },
    /// Object median on `axis` (depth limit, or SAH found no split).
    Median { axis: usize },
}

/// Centroid-to-bucket mapping of one node; shared by binning and partitioning
/// so both agree exactly.
#[derive(Clone, Copy)]
struct Binner {
    origin: Vec3,
    scale: Vec3,
    last: usize,
}

impl Binner {
    /// `nb` buckets over the centroid bounds `cb`.
    fn new(cb: &Aabb, nb: usize) -> Binner {
        let ext = cb.diagonal();
        let s = |e: f32| if e > 0.0 && e.is_finite() { nb as f32 / e } else { 0.0 };
        Binner { origin: cb.min, scale: Vec3::new(s(ext.x), s(ext.y), s(ext.z)), last: nb - 1 }
    }
    #[inline(always)]
    fn bin(&self, c: Vec3, axis: usize) -> usize {
        // `as usize` saturates (negative and NaN give 0).
        (((c[axis] - self.origin[axis]) * self.scale[axis]) as usize).min(self.last)
    }
}

/// Bucket count for a node of `n` references.
fn bin_count(n: usize) -> usize {
    if n <= 8 {
        8
    } else if n <= 24 {
        16
    } else {
        BINS
    }
}

/// Builds the tree. Returns the nodes, the input index of each leaf-ordered
/// triangle and the exact bounds of the valid triangles.
pub(super) fn build(triangles: &[[Vec3; 3]]) -> (Vec<Node>, Vec<u32>, Aabb) {
    let mut refs: Vec<Ref> = triangles
        .par_iter()
        .enumerate()
        .filter(|(_, t)| t.iter().all(|v| v.is_finite()))
        .map(|(i, t)| Ref { min: t[0].min(t[1]).min(t[2]), max: t[0].max(t[1]).max(t[2]), id: i as u32 })
        .collect();
    if refs.is_empty() {
        return (Vec::new(), Vec::new(), Aabb::EMPTY);
    }
    // About 2n/3 nodes for typical SAH trees with small leaves.
    let mut nodes = Vec::with_capacity(refs.len() * 3 / 4 + 1);
    let ext = extent(&refs);
    build_rec(&mut refs, 0, 0, ext, &mut nodes);
    nodes.shrink_to_fit();
    let prims = refs.iter().map(|r| r.id).collect();
    (nodes, prims, ext.bounds)
}

/// Pads a box outward by a few ulps so the slab test stays conservative.
fn padded(b: &Aabb) -> ([f32; 3], [f32; 3]) {
    const REL: f32 = 4.0 * f32::EPSILON;
    let lo = |x: f32| (x - x.abs() * REL).next_down();
    let hi = |x: f32| (x + x.abs() * REL).next_up();
    ([lo(b.min.x), lo(b.min.y), lo(b.min.z)], [hi(b.max.x), hi(b.max.y), hi(b.max.z)])
}

fn leaf_node(b: &Aabb, first: usize, count: usize) -> Node {
    let (min, max) = padded(b);
    Node::new(min, max, first as u32, (count as u32) << 2)
}

/// Builds the subtree over `refs` (which start at `first` in the global
/// reference array and have extent `ext`), appending its nodes to `nodes`
/// in depth-first order. Interior offsets are indices into `nodes`.
fn build_rec(refs: &mut [Ref], first: usize, depth: usize, ext: Extent, nodes: &mut Vec<Node>) {
    let n = refs.len();
    let me = nodes.len();
    nodes.push(leaf_node(&ext.bounds, first, n));
    let split = choose_split(refs, &ext, depth);
    let (axis, mid, lext, rext) = match split {
        Split::Leaf => return,
        Split::Sah { axis, bin, nb } => {
            let binner = Binner::new(&ext.cbounds, nb);
            let (mid, l, r) = partition(refs, |r| binner.bin(r.centroid(), axis) < bin);
            (axis, mid, l, r)
        }
        Split::Median { axis } => {
            let mid = n / 2;
            refs.select_nth_unstable_by(mid, |a, b| {
                a.centroid()[axis].total_cmp(&b.centroid()[axis]).then(a.id.cmp(&b.id))
            });
            (axis, mid, extent(&refs[..mid]), extent(&refs[mid..]))
        }
    };
    let (left, right) = refs.split_at_mut(mid);
    let second = if n >= PAR_SPLIT {
        let mut right_nodes = Vec::with_capacity(right.len() * 3 / 4 + 1);
        rayon::join(
            || build_rec(left, first, depth + 1, lext, nodes),
            || build_rec(right, first + mid, depth + 1, rext, &mut right_nodes),
        );
        let base = nodes.len();
        nodes.extend(right_nodes.into_iter().map(|mut nd| {
            if nd.count() == 0 {
                nd.set_offset(nd.offset() + base as u32);
            }
            nd
        }));
        base
    } else {
        build_rec(left, first, depth + 1, lext, nodes);
        let base = nodes.len();
        build_rec(right, first + mid, depth + 1, rext, nodes);
        base
    };
    let (min, max) = padded(&ext.bounds);
    nodes[me] = Node::new(min, max, second as u32, axis as u32);
}

/// Bounds of a set of references and of their centroids.
#[derive(Clone, Copy, Debug)]
struct Extent {
    bounds: Aabb,
    cbounds: Aabb,
}

impl Extent {
    const EMPTY: Extent = Extent { bounds: Aabb::EMPTY, cbounds: Aabb::EMPTY };
    #[inline(always)]
    fn add(&mut self, r: &Ref) {
        self.bounds.min = self.bounds.min.min(r.min);
        self.bounds.max = self.bounds.max.max(r.max);
        self.cbounds.grow(r.centroid());
    }
    fn union(&self, o: &Extent) -> Extent {
        Extent { bounds: self.bounds.union(&o.bounds), cbounds: self.cbounds.union(&o.cbounds) }
    }
}

/// Extent of `refs` (parallel for large slices; min/max merges are exact, so
/// the result does not depend on the chunking).
fn extent(refs: &[Ref]) -> Extent {
    let seq = |rs: &[Ref]| {
        let mut e = Extent::EMPTY;
        for r in rs {
            e.add(r);
        }
        e
    };
    if refs.len() >= PAR_BIN {
        refs.par_chunks(PAR_BIN).map(seq).reduce(|| Extent::EMPTY, |a, b| a.union(&b))
    } else {
        seq(refs)
    }
}

/// Bins the references on all three axes into `NB` buckets.
fn bin_refs<const NB: usize>(refs: &[Ref], binner: &Binner) -> [[Bin; NB]; 3] {
    let seq = |rs: &[Ref]| {
        let mut bins = [[EMPTY_BIN; NB]; 3];
        for r in rs {
            let c = r.centroid();
            for (axis, axis_bins) in bins.iter_mut().enumerate() {
                let b = &mut axis_bins[binner.bin(c, axis)];
                b.bounds.min = b.bounds.min.min(r.min);
                b.bounds.max = b.bounds.max.max(r.max);
                b.count += 1;
            }
        }
        bins
    };
    if refs.len() >= PAR_BIN {
        refs.par_chunks(PAR_BIN).map(seq).reduce(
            || [[EMPTY_BIN; NB]; 3],
            |mut a, b| {
                for (aa, ba) in a.iter_mut().zip(b.iter()) {
                    for (x, y) in aa.iter_mut().zip(ba.iter()) {
                        x.bounds = x.bounds.union(&y.bounds);
                        x.count += y.count;
                    }
                }
                a
            },
        )
    } else {
        seq(refs)
    }
}

/// Best SAH bucket boundary over the three axes with `NB` buckets:
/// `(area-weighted cost, axis, bin)`, or `None` when no boundary has
/// references on both sides.
fn best_bucket_split<const NB: usize>(refs: &[Ref], binner: &Binner) -> Option<(f32, usize, usize)> {
    let n = refs.len();
    let bins = bin_refs::<NB>(refs, binner);
    let mut best: Option<(f32, usize, usize)> = None;
    for (axis, axis_bins) in bins.iter().enumerate() {
        if binner.scale[axis] == 0.0 {
            continue;
        }
        // Right-to-left sweep: cost contribution of the upper side at each boundary.
        let mut right_cost = [0.0f32; NB];
        let (mut rb, mut rn) = (Aabb::EMPTY, 0u32);
        for i in (1..NB).rev() {
            rb = rb.union(&axis_bins[i].bounds);
            rn += axis_bins[i].count;
            right_cost[i] = rb.surface_area() * rn as f32;
        }
        let (mut lb, mut ln) = (Aabb::EMPTY, 0u32);
        for i in 1..NB {
            lb = lb.union(&axis_bins[i - 1].bounds);
            ln += axis_bins[i - 1].count;
            if ln == 0 || ln as usize == n {
                continue;
            }
            let cost = lb.surface_area() * ln as f32 + right_cost[i];
            if best.is_none_or(|(c, ..)| cost < c) {
                best = Some((cost, axis, i));
            }
        }
    }
    best
}

/// `ceil(log2(n))`, the depth a median split needs to reach single references.
fn ceil_log2(n: usize) -> usize {
    (usize::BITS - n.saturating_sub(1).leading_zeros()) as usize
}

/// Chooses how to split a node of `refs`, or to make it a leaf.
fn choose_split(refs: &[Ref], ext: &Extent, depth: usize) -> Split {
    let (bounds, cbounds) = (&ext.bounds, &ext.cbounds);
    let n = refs.len();
    if n <= 1 {
        return Split::Leaf;
    }
    let cext = cbounds.diagonal();
    let largest = if cext.x >= cext.y && cext.x >= cext.z {
        0
    } else if cext.y >= cext.z {
        1
    } else {
        2
    };
    // Near the depth bound, median splits (halving) keep the tree shallow.
    if depth + ceil_log2(n) + 1 >= MAX_DEPTH {
        return if n <= MAX_LEAF { Split::Leaf } else { Split::Median { axis: largest } };
    }
    let nb = bin_count(n);
    let binner = Binner::new(cbounds, nb);
    if binner.scale == Vec3::ZERO {
        // All centroids coincide (or the extent is not finite).
        return if n <= MAX_LEAF { Split::Leaf } else { Split::Median { axis: largest } };
    }
    let best = match nb {
        8 => best_bucket_split::<8>(refs, &binner),
        16 => best_bucket_split::<16>(refs, &binner),
        _ => best_bucket_split::<BINS>(refs, &binner),
    };
    let area = bounds.surface_area();
    match best {
        Some((cost, axis, bin)) => {
            let split_cost = C_TRAV * area + C_TRI * cost;
            let leaf_cost = C_TRI * n as f32 * area;
            if n <= MAX_LEAF && leaf_cost <= split_cost {
                Split::Leaf
            } else {
                Split::Sah { axis, bin, nb }
            }
        }
        None if n <= MAX_LEAF => Split::Leaf,
        None => Split::Median { axis: largest },
    }
}

/// In-place partition (Hoare); returns the number of elements satisfying
/// `pred` (moved to the front) and the extents of both sides, accumulated
/// while partitioning so the children need no extra pass. Deterministic.
fn partition(refs: &mut [Ref], pred: impl Fn(&Ref) -> bool) -> (usize, Extent, Extent) {
    let (mut left, mut right) = (Extent::EMPTY, Extent::EMPTY);
    let (mut i, mut j) = (0, refs.len());
    loop {
        while i < j && pred(&refs[i]) {
            left.add(&refs[i]);
            i += 1;
        }
        while i < j && !pred(&refs[j - 1]) {
            right.add(&refs[j - 1]);
            j -= 1;
        }
        if i >= j {
            return (i, left, right);
        }
        // refs[i] goes right, refs[j - 1] goes left (distinct elements).
        right.add(&refs[i]);
        left.add(&refs[j - 1]);
        refs.swap(i, j - 1);
        i += 1;
        j -= 1;
    }
}
