//! Binned-SAH BVH construction.
//!
//! Recursive top-down build over an array of primitive references that is
//! partitioned in place. Each node bins the reference centroids into [`BINS`]
//! buckets (8 or 16 for nodes of at most 8 or 24 references) on all three
//! axes (only the axis of the largest centroid extent for nodes of at least
//! [`ONE_AXIS`] references) and evaluates the SAH at every bucket boundary;
//! a SAH leaf-cost test
//! decides when to stop (at most [`MAX_LEAF`] triangles per leaf). The
//! bounds of both children are accumulated while partitioning.
//!
//! Subtrees of at least [`PAR_SPLIT`] references are built with `rayon::join`
//! (the right one into its own node vector, appended afterwards), and the
//! binning of large nodes is a parallel reduction of exact min/max/count
//! merges, so the tree is bit-identical for any number of threads.
//!
//! Boxes are SIMD `Vec4`s whose `w` lane is ignored (a reference keeps its
//! triangle index in `lo.w`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;

use super::pages::PageVec;
use super::{decode, encode, Node, MAX_LEAF, STACK_SIZE};
use crate::geometry::Aabb;
use crate::math::{Vec3, Vec4};
use glam::BVec4A;

/// Buckets per axis for large nodes; small nodes use fewer, which is cheaper
/// and loses little when there are few references.
const BINS: usize = 32;
/// Nodes of at least this many references are binned on the axis of the
/// largest centroid extent only (a third of the bucket updates; the split
/// there is almost always on that axis anyway).
const ONE_AXIS: usize = 1024;
/// SAH cost of visiting a node, relative to one triangle test.
const C_TRAV: f32 = 1.5;
/// SAH cost of one triangle test.
const C_TRI: f32 = 1.0;
/// A node of at most [`MAX_LEAF`] triangles whose boxes' areas add up to at
/// least this multiple of its box's area is made a leaf without binning:
/// overlapping pieces of one surface, which the wide collapse mostly merged
/// back into one leaf (its own test, `wide::MERGE_AREA_RATIO`, looks at the
/// split's leaf boxes, which this one cannot know without splitting) after
/// the builder had split them. A heuristic, chosen by measurement
/// (callgrind): on the 1M-triangle sphere 1.4 saves 6.9 % of
/// the build's instructions (0.8 saved 12 %, 1.2 saved 11 %) with the same
/// closest-hit instructions per ray; on the Cornell box, where walls meet at
/// right angles, 1.4 leaves the render's tree and instruction count as they
/// were, while 1.3 made the render 12 % and 1.2 and below 13–14 % more
/// expensive.
const EARLY_LEAF_RATIO: f32 = 1.4;
/// Subtrees at least this large are built in parallel.
const PAR_SPLIT: usize = 4096;
/// Nodes at least this large are binned in parallel chunks of this size.
const PAR_BIN: usize = 32 * 1024;
/// Hard depth bound (root at depth 0), kept below the traversal stack size.
pub(super) const MAX_DEPTH: usize = STACK_SIZE - 4;

/// An axis-aligned box in SIMD registers; `w` lanes are ignored.
#[derive(Clone, Copy, Debug)]
struct Box4 {
    min: Vec4,
    max: Vec4,
}

impl Box4 {
    const EMPTY: Box4 = Box4 { min: Vec4::splat(f32::INFINITY), max: Vec4::splat(f32::NEG_INFINITY) };

    #[inline(always)]
    fn union(&self, o: &Box4) -> Box4 {
        Box4 { min: self.min.min(o.min), max: self.max.max(o.max) }
    }
    #[inline(always)]
    fn grow(&mut self, p: Vec4) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }
    /// Half the surface area (0 when empty); only ratios matter for the SAH.
    #[inline(always)]
    fn half_area(&self) -> f32 {
        let d = self.max - self.min;
        if d.x < 0.0 || d.y < 0.0 || d.z < 0.0 {
            return 0.0;
        }
        d.x * d.y + d.y * d.z + d.z * d.x
    }
    /// [`Box4::half_area`] of a box known to be non-empty (the SAH sweep's
    /// unions of occupied buckets): the same value without the test.
    #[inline(always)]
    fn half_area_nonempty(&self) -> f32 {
        let d = self.max - self.min;
        d.x * d.y + d.y * d.z + d.z * d.x
    }
    fn aabb(&self) -> Aabb {
        Aabb { min: self.min.truncate(), max: self.max.truncate() }
    }
}

/// A primitive reference: the triangle's box, with the index into the
/// compacted input [`encode`]d in `lo.w` (a normal float: no denormal
/// slowdowns in the centroid arithmetic). 32 bytes.
#[derive(Clone, Copy, Debug)]
struct Ref {
    lo: Vec4,
    hi: Vec4,
}

impl Ref {
    fn new(t: &[Vec3; 3], id: u32) -> Ref {
        let (min, max) = (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
        Ref { lo: min.extend(encode(id)), hi: max.extend(0.0) }
    }
    /// Stands for an invalid triangle until it is removed (see [`build`]):
    /// an id no valid reference has.
    const INVALID: Ref = Ref { lo: Vec4::new(0.0, 0.0, 0.0, f32::NAN), hi: Vec4::ZERO };
    fn is_invalid(&self) -> bool {
        self.lo.w.is_nan()
    }
    fn from_box(b: &Aabb, id: u32) -> Ref {
        Ref { lo: b.min.extend(encode(id)), hi: b.max.extend(0.0) }
    }
    #[inline(always)]
    fn id(&self) -> u32 {
        decode(self.lo.w)
    }
    /// Box centre, computed without overflow for huge coordinates.
    #[inline(always)]
    fn centroid(&self) -> Vec4 {
        0.5 * self.lo + 0.5 * self.hi
    }
}

/// Bounds of a set of references and of their centroids.
#[derive(Clone, Copy, Debug)]
struct Extent {
    bounds: Box4,
    cbounds: Box4,
}

impl Extent {
    const EMPTY: Extent = Extent { bounds: Box4::EMPTY, cbounds: Box4::EMPTY };

    #[inline(always)]
    fn add(&mut self, r: &Ref) {
        self.add_with(r, r.centroid());
    }
    /// [`Extent::add`] with the centroid `c` of `r` already computed.
    #[inline(always)]
    fn add_with(&mut self, r: &Ref, c: Vec4) {
        self.bounds.min = self.bounds.min.min(r.lo);
        self.bounds.max = self.bounds.max.max(r.hi);
        self.cbounds.grow(c);
    }
    fn union(&self, o: &Extent) -> Extent {
        Extent { bounds: self.bounds.union(&o.bounds), cbounds: self.cbounds.union(&o.cbounds) }
    }
}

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
    origin: Vec4,
    scale: Vec4,
    last: usize,
}

impl Binner {
    /// `nb` buckets over the centroid bounds `cb`.
    fn new(cb: &Box4, nb: usize) -> Binner {
        let ext = cb.max - cb.min;
        // `nb / e` where `e > 0` and finite, else 0 (and 0 in `w`).
        let ok = ext.cmpgt(Vec4::ZERO) & ext.cmplt(Vec4::INFINITY) & BVec4A::new(true, true, true, false);
        Binner { origin: cb.min, scale: Vec4::select(ok, Vec4::splat(nb as f32) / ext, Vec4::ZERO), last: nb - 1 }
    }
    /// Buckets of centroid `c` on the three axes (the binner has `NB` buckets):
    /// `(f as usize).min(last)` per lane, with `f = (c - origin) * scale`
    /// clamped to `[0, last]` first (NaN gives 0: `max` returns its second
    /// operand), so the conversion is an exact truncation of a small
    /// non-negative float (one `cvttss2si` per lane, no range tests).
    #[inline(always)]
    fn bins<const NB: usize>(&self, c: Vec4) -> [usize; 3] {
        debug_assert!(self.last == NB - 1 && NB.is_power_of_two());
        let f = ((c - self.origin) * self.scale).max(Vec4::ZERO).min(Vec4::splat((NB - 1) as f32));
        // SAFETY: every lane of `f` is in `[0, NB - 1]`: `max` returns its
        // second operand (0) for a NaN lane, and the clamp bounds the rest;
        // the truncations are therefore valid `i32`s. (Checked conversions
        // add a saturation and a NaN test per lane.)
        #[allow(unsafe_code)]
        let i = |x: f32| unsafe { x.to_int_unchecked::<i32>() } as usize & (NB - 1);
        [i(f.x), i(f.y), i(f.z)]
    }
    /// The bucket of `r` on `axis` alone, by the same operations as
    /// [`Binner::bins`] on that lane (so the same bucket), in scalar code:
    /// the one-axis binning of large nodes needs no other lane.
    #[inline(always)]
    fn bin_on<const NB: usize>(&self, axis: usize, r: &Ref) -> usize {
        let (lo, hi): (&[f32; 4], &[f32; 4]) = (r.lo.as_ref(), r.hi.as_ref());
        let (o, s): (&[f32; 4], &[f32; 4]) = (self.origin.as_ref(), self.scale.as_ref());
        let k = axis & 3;
        let c = 0.5 * lo[k] + 0.5 * hi[k];
        let f = ((c - o[k]) * s[k]).max(0.0).min((NB - 1) as f32);
        // SAFETY: `f` is in `[0, NB - 1]`: `f32::max` returns its other
        // operand for NaN, so `f` is never NaN, and the clamp bounds it; its
        // truncation is therefore a valid `i32`. (The checked `as` conversion
        // adds a saturation and a NaN test to every reference.)
        #[allow(unsafe_code)]
        let i = unsafe { f.to_int_unchecked::<i32>() };
        i as usize & (NB - 1)
    }
    /// Predicate "bucket of `c` on `axis` is below `bin`" (`1 <= bin <=
    /// last`) for [`partition`]: the same answer as comparing the bucket
    /// index (`(f as usize).min(last)`, with `f` finite since centroids and
    /// the scale of a split axis are), tested in SIMD on the float.
    fn below(&self, axis: usize, bin: usize) -> impl Fn(Vec4) -> bool + '_ {
        debug_assert!(bin >= 1 && bin <= self.last);
        let limit = Vec4::splat(bin as f32);
        let bit = 1 << axis;
        move |c| ((c - self.origin) * self.scale).cmplt(limit).bitmask() & bit != 0
    }
    fn is_degenerate(&self) -> bool {
        self.scale == Vec4::ZERO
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

/// Builds the tree over `n` triangles, `triangle(i)` giving the vertices of
/// triangle `i` (`None`, like a non-finite vertex, skips it). Returns the
/// nodes, the input index of each leaf-ordered triangle and the exact bounds
/// of the valid triangles.
pub(super) fn build(n: usize, triangle: impl Fn(usize) -> Option<[Vec3; 3]> + Sync) -> (PageVec<Node>, Vec<u32>, Aabb) {
    let valid = |i: usize| triangle(i).filter(|t| t.iter().all(|v| v.is_finite())).map(|t| Ref::new(&t, i as u32));
    // Small inputs stay on the calling thread (waking the pool costs more).
    if n < PAR_SPLIT {
        return build_refs::<true>(PageVec::from_vec((0..n).filter_map(valid).collect()));
    }
    // One reference per triangle, written in place in parallel (in huge
    // pages when large, see `pages`); the rare invalid triangles leave a
    // marked reference, removed afterwards.
    let mut refs = PageVec::from_elem(Ref::INVALID, n);
    let invalid = AtomicBool::new(false);
    refs.par_iter_mut().enumerate().for_each(|(i, r)| match valid(i) {
        Some(v) => *r = v,
        None => invalid.store(true, Ordering::Relaxed),
    });
    if invalid.into_inner() {
        refs = PageVec::from_vec(refs.iter().copied().filter(|r| !r.is_invalid()).collect());
    }
    build_refs::<true>(refs)
}

/// Builds a tree over boxes (any primitive type); boxes that are empty or
/// not finite are skipped. Same output as [`build`].
pub(super) fn build_boxes(boxes: &[Aabb]) -> (PageVec<Node>, Vec<u32>, Aabb) {
    let refs = boxes
        .iter()
        .enumerate()
        .filter(|(_, b)| b.min.is_finite() && b.max.is_finite() && b.min.cmple(b.max).all())
        .map(|(i, b)| Ref::from_box(b, i as u32))
        .collect();
    build_refs::<false>(PageVec::from_vec(refs))
}

/// `MERGE`: triangles, whose small coherent nodes become leaves at once
/// (see [`choose_split`]).
fn build_refs<const MERGE: bool>(mut refs: PageVec<Ref>) -> (PageVec<Node>, Vec<u32>, Aabb) {
    if refs.is_empty() {
        return (PageVec::with_capacity(0), Vec::new(), Aabb::EMPTY);
    }
    // Typical SAH trees with small leaves have about n nodes.
    let mut nodes = PageVec::with_capacity(refs.len() + refs.len() / 4);
    let ext = extent(&refs);
    // Not shrunk: every caller converts the nodes and drops them.
    build_rec::<MERGE>(&mut refs, 0, 0, ext, &mut nodes);
    let prims = refs.iter().map(Ref::id).collect();
    (nodes, prims, ext.bounds.aabb())
}

/// Node with the box padded outward by a few ulps, so the slab test stays
/// conservative: each plane moves by `8 ε |x|` plus the smallest normal
/// float (at least the `4 ε |x|` and one ulp of a scalar pad, in four SIMD
/// operations).
#[inline(always)]
fn node(b: &Box4, offset: usize, meta: u32) -> Node {
    let rel = Vec4::splat(8.0 * f32::EPSILON);
    let tiny = Vec4::splat(f32::MIN_POSITIVE);
    let lo = b.min - (b.min.abs() * rel + tiny);
    let hi = b.max + (b.max.abs() * rel + tiny);
    Node::new(lo.truncate().to_array(), hi.truncate().to_array(), offset as u32, meta)
}

/// Builds the subtree over `refs` (which start at `first` in the global
/// reference array and have extent `ext`), appending its nodes to `nodes`
/// in depth-first order. Interior offsets are indices into `nodes`.
fn build_rec<const MERGE: bool>(refs: &mut [Ref], first: usize, depth: usize, ext: Extent, nodes: &mut PageVec<Node>) {
    let n = refs.len();
    let me = nodes.len();
    nodes.push(node(&ext.bounds, first, (n as u32) << 2));
    let (axis, mid, lext, rext) = match choose_split::<MERGE>(refs, &ext, depth) {
        Split::Leaf => return,
        Split::Sah { axis, bin, nb } => {
            let binner = Binner::new(&ext.cbounds, nb);
            let (mid, l, r) = partition(refs, binner.below(axis, bin));
            (axis, mid, l, r)
        }
        Split::Median { axis } => {
            let mid = n / 2;
            refs.select_nth_unstable_by(mid, |a, b| {
                a.centroid()[axis].total_cmp(&b.centroid()[axis]).then(a.id().cmp(&b.id()))
            });
            (axis, mid, extent(&refs[..mid]), extent(&refs[mid..]))
        }
    };
    let (left, right) = refs.split_at_mut(mid);
    let second = if n >= PAR_SPLIT {
        build_children_par::<MERGE>(left, right, first, depth, (lext, rext), nodes)
    } else {
        build_rec::<MERGE>(left, first, depth + 1, lext, nodes);
        let base = nodes.len();
        build_rec::<MERGE>(right, first + mid, depth + 1, rext, nodes);
        base
    };
    nodes[me] = node(&ext.bounds, second, axis as u32);
}

/// Builds the two subtrees of a node in parallel (`rayon::join`); returns
/// the index of the second child. The right subtree goes straight after the
/// left one when it runs after it (always, on one thread), else (stolen by
/// another thread) into its own vector that is appended afterwards: the
/// same nodes either way.
fn build_children_par<const MERGE: bool>(
    left: &mut [Ref],
    right: &mut [Ref],
    first: usize,
    depth: usize,
    (lext, rext): (Extent, Extent),
    nodes: &mut PageVec<Node>,
) -> usize {
    let mid = left.len();
    // `.0`: the end of the left subtree once it is built.
    let shared = Mutex::new((None, nodes));
    let ((), right_nodes) = rayon::join(
        || {
            let mut g = shared.lock().unwrap();
            build_rec::<MERGE>(left, first, depth + 1, lext, g.1);
            g.0 = Some(g.1.len());
        },
        || {
            if let Ok(mut g) = shared.try_lock() {
                if g.0.is_some() {
                    build_rec::<MERGE>(right, first + mid, depth + 1, rext, g.1);
                    return None;
                }
            }
            let mut own = PageVec::with_capacity(right.len() + right.len() / 4);
            build_rec::<MERGE>(right, first + mid, depth + 1, rext, &mut own);
            Some(own)
        },
    );
    let (left_end, nodes) = shared.into_inner().unwrap();
    let Some(right_nodes) = right_nodes else { return left_end.unwrap() };
    let base = nodes.len();
    for mut nd in right_nodes.iter().copied() {
        if nd.count() == 0 {
            nd.set_offset(nd.offset() + base as u32);
        }
        nodes.push(nd);
    }
    base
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

/// Bucket boxes and counts on `A` axes: all three (`A == 3`), or only
/// [`Bins::axis`] (`A == 1`).
struct Bins<const NB: usize, const A: usize> {
    boxes: [[Box4; NB]; A],
    counts: [[u32; NB]; A],
    /// The binned axis when `A == 1`.
    axis: usize,
}

impl<const NB: usize, const A: usize> Bins<NB, A> {
    fn new(axis: usize) -> Self {
        debug_assert!(A == 3 || (A == 1 && axis < 3));
        Bins { boxes: [[Box4::EMPTY; NB]; A], counts: [[0; NB]; A], axis }
    }
    /// The axis of bucket set `slot`.
    #[inline(always)]
    fn axis_of(&self, slot: usize) -> usize {
        if A == 3 {
            slot
        } else {
            self.axis
        }
    }
    /// Adds `r` to bucket `i` of bucket set `slot`.
    #[inline(always)]
    fn put(&mut self, slot: usize, i: usize, r: &Ref) {
        let bx = &mut self.boxes[slot][i];
        bx.min = bx.min.min(r.lo);
        bx.max = bx.max.max(r.hi);
        self.counts[slot][i] += 1;
    }
    /// Adds `r` to its buckets.
    #[inline(always)]
    fn add_one(&mut self, r: &Ref, binner: &Binner) {
        if A == 1 {
            self.put(0, binner.bin_on::<NB>(self.axis, r), r);
        } else {
            let b = binner.bins::<NB>(r.centroid());
            for (slot, &i) in b.iter().enumerate().take(A) {
                self.put(slot, i, r);
            }
        }
    }
    fn add(&mut self, refs: &[Ref], binner: &Binner) {
        if refs.len() < 4 * NB {
            for r in refs {
                self.add_one(r, binner);
            }
            return;
        }
        // Neighbouring references mostly fall into the same buckets; two
        // bucket sets (merged exactly at the end) halve the chains of
        // dependent updates.
        let mut other = Self::new(self.axis);
        let mut pairs = refs.chunks_exact(2);
        for p in &mut pairs {
            self.add_one(&p[0], binner);
            other.add_one(&p[1], binner);
        }
        for r in pairs.remainder() {
            self.add_one(r, binner);
        }
        self.merge_from(&other);
    }
    fn merge_from(&mut self, o: &Self) {
        for slot in 0..A {
            for i in 0..NB {
                self.boxes[slot][i] = self.boxes[slot][i].union(&o.boxes[slot][i]);
                self.counts[slot][i] += o.counts[slot][i];
            }
        }
    }
}

/// Best SAH bucket boundary with `NB` buckets on all three axes (`A == 3`)
/// or on `axis` alone (`A == 1`):
/// `(area-weighted cost, axis, bin)`, or `None` when no boundary has
/// references on both sides.
///
/// The sweep visits only the occupied buckets: the boundaries between two
/// neighbouring occupied buckets all split the references the same way and
/// have bit-identical costs (min/max unions are exact), so the first of them,
/// which a sweep over all boundaries would keep, is the one reported.
fn best_bucket_split<const NB: usize, const A: usize>(
    refs: &[Ref],
    binner: &Binner,
    axis: usize,
) -> Option<(f32, usize, usize)> {
    // Filled in place (a `Bins` is kilobytes: moving it costs a memcpy).
    let mut bins = Bins::<NB, A>::new(axis);
    if refs.len() >= PAR_BIN {
        bins = refs
            .par_chunks(PAR_BIN)
            .map(|c| {
                let mut b = Bins::<NB, A>::new(axis);
                b.add(c, binner);
                b
            })
            .reduce(
                || Bins::new(axis),
                |mut a, b| {
                    a.merge_from(&b);
                    a
                },
            );
    } else {
        bins.add(refs, binner);
    }
    let mut best: Option<(f32, usize, usize)> = None;
    for slot in 0..A {
        let axis = bins.axis_of(slot);
        if binner.scale[axis] == 0.0 {
            continue;
        }
        let (boxes, counts) = (&bins.boxes[slot], &bins.counts[slot]);
        let mut occupied = [0usize; NB];
        let mut k = 0;
        for (i, &c) in counts.iter().enumerate() {
            occupied[k] = i;
            k += (c != 0) as usize;
        }
        let occupied = &occupied[..k];
        // Right-to-left sweep: cost contribution of the upper side at each boundary.
        let mut right_cost = [0.0f32; NB];
        let (mut rb, mut rn) = (Box4::EMPTY, 0u32);
        for j in (1..k).rev() {
            let i = occupied[j];
            rb = rb.union(&boxes[i]);
            rn += counts[i];
            right_cost[j] = rb.half_area_nonempty() * rn as f32;
        }
        let (mut lb, mut ln) = (Box4::EMPTY, 0u32);
        for j in 1..k {
            let i = occupied[j - 1];
            lb = lb.union(&boxes[i]);
            ln += counts[i];
            let cost = lb.half_area_nonempty() * ln as f32 + right_cost[j];
            if best.is_none_or(|(c, ..)| cost < c) {
                best = Some((cost, axis, i + 1));
            }
        }
    }
    best
}

/// [`best_bucket_split`] for two references (8 buckets), without the
/// buckets: any boundary between them gives the cost `A(first) + A(second)`
/// (the same on every axis: `+` commutes), so the first axis on which they
/// fall into different buckets wins, at the boundary above the lower one.
fn best_pair_split(refs: &[Ref], binner: &Binner) -> Option<(f32, usize, usize)> {
    let [a, b] = refs else { unreachable!("two references") };
    let (ba, bb) = (binner.bins::<8>(a.centroid()), binner.bins::<8>(b.centroid()));
    let axis = (0..3).find(|&k| ba[k] != bb[k])?;
    let area = |r: &Ref| Box4 { min: r.lo, max: r.hi }.half_area();
    let (lo, hi) = if ba[axis] < bb[axis] { (a, b) } else { (b, a) };
    // The general sweep's `area × count` with counts of 1 (`x * 1.0 == x`).
    Some((area(lo) + area(hi), axis, ba[axis].min(bb[axis]) + 1))
}

/// SAH cost of a depth-first binary tree (see [`super::Bvh::sah_cost`]).
pub(super) fn sah_cost(nodes: &[Node]) -> f32 {
    let Some(root) = nodes.first() else { return 0.0 };
    let area = |n: &Node| Box4 { min: n.lo, max: n.hi }.half_area() as f64;
    let sum: f64 = nodes
        .iter()
        .map(|n| if n.count() == 0 { C_TRAV as f64 * area(n) } else { (C_TRI as f64) * n.count() as f64 * area(n) })
        .sum();
    (sum / area(root).max(f64::MIN_POSITIVE)) as f32
}

/// `ceil(log2(n))`, the depth a median split needs to reach single references.
fn ceil_log2(n: usize) -> usize {
    (usize::BITS - n.saturating_sub(1).leading_zeros()) as usize
}

/// Chooses how to split a node of `refs`, or to make it a leaf.
///
/// With `MERGE` (triangles), a node of at most [`MAX_LEAF`] references whose
/// boxes' areas add up to at least [`EARLY_LEAF_RATIO`] times its own box's
/// area is a leaf without a split (see there).
fn choose_split<const MERGE: bool>(refs: &[Ref], ext: &Extent, depth: usize) -> Split {
    let n = refs.len();
    if n <= 1 {
        return Split::Leaf;
    }
    if MERGE && n <= MAX_LEAF {
        let sum: f32 = refs.iter().map(|r| Box4 { min: r.lo, max: r.hi }.half_area()).sum();
        if sum >= EARLY_LEAF_RATIO * ext.bounds.half_area() {
            return Split::Leaf;
        }
    }
    let cext = ext.cbounds.max - ext.cbounds.min;
    let largest = if cext.x >= cext.y && cext.x >= cext.z {
        0
    } else if cext.y >= cext.z {
        1
    } else {
        2
    };
    let fallback = if n <= MAX_LEAF { Split::Leaf } else { Split::Median { axis: largest } };
    // Near the depth bound, median splits (halving) keep the tree shallow.
    if depth + ceil_log2(n) + 1 >= MAX_DEPTH {
        return fallback;
    }
    let nb = bin_count(n);
    let binner = Binner::new(&ext.cbounds, nb);
    if binner.is_degenerate() {
        // All centroids coincide (or the extent is not finite).
        return fallback;
    }
    let best = match nb {
        _ if n == 2 => best_pair_split(refs, &binner),
        8 => best_bucket_split::<8, 3>(refs, &binner, 0),
        16 => best_bucket_split::<16, 3>(refs, &binner, 0),
        _ if n >= ONE_AXIS => best_bucket_split::<BINS, 1>(refs, &binner, largest),
        _ => best_bucket_split::<BINS, 3>(refs, &binner, 0),
    };
    let Some((cost, axis, bin)) = best else { return fallback };
    let area = ext.bounds.half_area();
    let split_cost = C_TRAV * area + C_TRI * cost;
    let leaf_cost = C_TRI * n as f32 * area;
    if n <= MAX_LEAF && leaf_cost <= split_cost {
        Split::Leaf
    } else {
        Split::Sah { axis, bin, nb }
    }
}

/// In-place partition (Hoare) by a predicate on the centroid; returns the
/// number of elements satisfying `pred` (moved to the front) and the extents
/// of both sides, accumulated while partitioning so the children need no
/// extra pass. Deterministic.
fn partition(refs: &mut [Ref], pred: impl Fn(Vec4) -> bool) -> (usize, Extent, Extent) {
    let (mut left, mut right) = (Extent::EMPTY, Extent::EMPTY);
    let (mut i, mut j) = (0, refs.len());
    loop {
        // refs[i] goes right once the scan stops (ci its centroid).
        let mut ci = Vec4::ZERO;
        while i < j {
            ci = refs[i].centroid();
            if !pred(ci) {
                break;
            }
            left.add_with(&refs[i], ci);
            i += 1;
        }
        let mut cj = Vec4::ZERO;
        while i < j {
            cj = refs[j - 1].centroid();
            if pred(cj) {
                break;
            }
            right.add_with(&refs[j - 1], cj);
            j -= 1;
        }
        if i >= j {
            return (i, left, right);
        }
        // refs[i] goes right, refs[j - 1] goes left (distinct elements).
        right.add_with(&refs[i], ci);
        left.add_with(&refs[j - 1], cj);
        refs.swap(i, j - 1);
        i += 1;
        j -= 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::accel::tests::Rng;

    /// A finite float: uniform in `[-1, 1)` scaled by a random power of two
    /// from `2^-100` to `2^99`.
    fn finite(rng: &mut Rng) -> f32 {
        let x = rng.range(-1.0, 1.0) * 2f32.powi((rng.next_u64() % 200) as i32 - 100);
        if x.is_finite() {
            x
        } else {
            0.0
        }
    }

    /// The bucket by the definition, `(f as usize).min(last)`, with Rust's
    /// checked (saturating, NaN to 0) conversion of the unclamped `f`: it
    /// does not share the clamp that the fast paths rely on.
    fn reference(binner: &Binner, c: Vec4, k: usize, nb: usize) -> usize {
        let f = (c[k] - binner.origin[k]) * binner.scale[k];
        (f as usize).min(nb - 1)
    }

    fn check<const NB: usize>(rng: &mut Rng) {
        for _ in 0..4000 {
            // Centroid bounds of every shape: ordinary, tiny, huge, flat
            // (a zero extent gives a zero scale on that axis).
            let (a, b) =
                (Vec3::new(finite(rng), finite(rng), finite(rng)), Vec3::new(finite(rng), finite(rng), finite(rng)));
            let mut cb = Box4 { min: a.min(b).extend(0.0), max: a.max(b).extend(0.0) };
            if rng.next_u64().is_multiple_of(4) {
                cb.max.y = cb.min.y;
            }
            let binner = Binner::new(&cb, NB);
            for _ in 0..8 {
                // References inside the bounds, on them, and far outside.
                let mut p = |k: usize| match rng.next_u64() % 4 {
                    0 => cb.min[k],
                    1 => cb.max[k],
                    2 => cb.min[k] + (cb.max[k] - cb.min[k]) * rng.f(),
                    _ => finite(rng),
                };
                let (lo, hi) = (Vec3::new(p(0), p(1), p(2)), Vec3::new(p(0), p(1), p(2)));
                let r = Ref { lo: lo.min(hi).extend(encode(7)), hi: lo.max(hi).extend(0.0) };
                let c = r.centroid();
                let lanes = binner.bins::<NB>(c);
                for (k, &lane) in lanes.iter().enumerate() {
                    let want = reference(&binner, c, k, NB);
                    assert_eq!(lane, want, "three-lane bucket, axis {k}, centroid {c:?}, binner {:?}", binner.origin);
                    assert_eq!(binner.bin_on::<NB>(k, &r), want, "one-axis bucket, axis {k}, centroid {c:?}");
                    if binner.scale[k] != 0.0 {
                        for bin in 1..NB {
                            assert_eq!(binner.below(k, bin)(c), want < bin, "partition test, axis {k}, bin {bin}");
                        }
                    }
                }
            }
        }
    }

    /// The unchecked truncations in `Binner::bins` and `Binner::bin_on` give
    /// the buckets of the checked definition, and the partition's
    /// predicate agrees with them, for centroids inside, on and far outside
    /// the binned bounds, flat axes included.
    #[test]
    fn bucket_indices_match_the_checked_definition() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        check::<8>(&mut rng);
        check::<16>(&mut rng);
        check::<32>(&mut rng);
    }
}
