//! Binned-SAH BVH construction.
//!
//! Recursive top-down build over an array of primitive references that is
//! partitioned in place; on large meshes a reference can stand for up to
//! four consecutive triangles, each sharing an edge with the one before
//! (see [`grow_group`]), so meshes stored as quads or strips are built over a
//! half to a quarter as many references, and the SAH counts triangles, not
//! references. Each node bins the reference centroids into [`BINS`]
//! buckets (8 or 16 for nodes of at most 8 or 24 references) on all three
//! axes (only the axis of the largest centroid extent for nodes of at least
//! [`ONE_AXIS`] references, or elongated along it, see [`ELONGATED`]) and
//! evaluates the SAH at every bucket boundary (triangle nodes of three or
//! four references instead try every split, see [`small`]);
//! a SAH leaf-cost test
//! decides when to stop (at most [`MAX_LEAF`] triangles per leaf). The
//! bounds of both children are accumulated while partitioning. For
//! triangles, each node's plan for the wide collapse ([`super::wide`]) is
//! made as soon as its children are, and the leaves write the leaf order of
//! the input indices. The binning and the SAH sweeps are in [`bins`].
//!
//! Subtrees of at least [`PAR_SPLIT`] references are built with `rayon::join`
//! (the right one into its own node vector, appended afterwards), and the
//! binning of large nodes is a parallel reduction of exact min/max/count
//! merges, so the tree is bit-identical for any number of threads.
//!
//! Boxes are SIMD `Vec4`s whose `w` lane is ignored (a reference keeps its
//! triangle index in `lo.w`).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;

mod bins;
mod out;
mod small;

use bins::{best_bucket_split, best_pair_split, bin_count, Binner};
use out::Out;
pub(super) use out::Tree;

use super::pages::{fill_vec, ChunkOut, PageVec};
use super::wide::{Below, Plan};
use super::{decode, encode, Node, MAX_LEAF, STACK_SIZE};
use crate::geometry::Aabb;
use crate::math::{Vec3, Vec4};
use glam::Vec4Swizzles;

/// Buckets per axis for large nodes; small nodes use fewer, which is cheaper
/// and loses little when there are few references.
const BINS: usize = 32;
/// Nodes of at least this many references are binned on the axis of the
/// largest centroid extent only (a third of the bucket updates; the split
/// there is almost always on that axis anyway).
const ONE_AXIS: usize = 1024;
/// Nodes binned with [`BINS`] buckets whose centroids extend at least this
/// many times further along one axis than along the others are binned on
/// that axis only (see [`elongated`]). Measured (callgrind,
/// `examples/bvh_build.rs`): sphere build -3.9 % instructions, closest-hit
/// instructions per ray +0.1 %, SAH 87.77 -> 87.89; `veach-bidir` SAH
/// 21.85 -> 21.79, render instructions -0.2 % with the same image; the
/// Cornell box's tree unchanged. (2.0 saved 1.5 %.)
const ELONGATED: f32 = 1.5;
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
    /// Half the surface area (only ratios matter for the SAH) of a box known
    /// to be non-empty (a reference, a node's bounds, the SAH sweep's
    /// unions of occupied buckets: the builder's references all have
    /// `lo <= hi`), so without an emptiness test; the three products in one
    /// SIMD multiply, added in the order of [`Node::half_area`].
    #[inline(always)]
    fn half_area_nonempty(&self) -> f32 {
        let d = self.max - self.min;
        let p = d * d.yzxw();
        p.x + p.y + p.z
    }
    fn aabb(&self) -> Aabb {
        Aabb { min: self.min.truncate(), max: self.max.truncate() }
    }
}

/// A primitive reference: the box of a triangle, or of up to four
/// consecutive triangles (see [`grow_group`]), with the (first) triangle's
/// input index [`encode`]d in `lo.w` and the number of triangles in `hi.w`
/// ([`Ref::weight`]; normal floats: no denormal slowdowns in the centroid
/// arithmetic). 32 bytes.
#[derive(Clone, Copy, Debug)]
struct Ref {
    lo: Vec4,
    hi: Vec4,
}

impl Ref {
    fn new(t: &[Vec3; 3], id: u32) -> Ref {
        let (min, max) = (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
        Ref { lo: min.extend(encode(id)), hi: max.extend(Ref::weight(1)) }
    }
    /// `hi.w` of a reference of `n` triangles: `n` in the low bits of the
    /// mantissa of 1.0, a normal float (see [`Ref::tris`]).
    const fn weight(n: u32) -> f32 {
        f32::from_bits(0x3f80_0000 | n)
    }
    fn from_box(b: &Aabb, id: u32) -> Ref {
        Ref { lo: b.min.extend(encode(id)), hi: b.max.extend(Ref::weight(1)) }
    }
    /// The (first) triangle's index.
    #[inline(always)]
    fn id(&self) -> u32 {
        decode(self.lo.w)
    }
    /// Half the surface area of the box.
    #[inline(always)]
    fn half_area(&self) -> f32 {
        Box4 { min: self.lo, max: self.hi }.half_area_nonempty()
    }
    /// The number of triangles, 1 to [`GROUP`] (the low bits of `hi.w`,
    /// see [`Ref::weight`]: two instructions, where a float-to-integer
    /// conversion took several more per reference and level).
    #[inline(always)]
    fn tris(&self) -> u32 {
        self.hi.w.to_bits() & 0xff
    }
    /// Twice the box centre, `lo + hi`: the builder bins and partitions on
    /// it and on the bounds of it ([`Extent::cbounds`]). Halving is exact
    /// in floats (but for subnormal results), so the buckets
    /// ([`bins::Binner`], whose scale is then half as large) and the
    /// orders are those of the centre `0.5 lo + 0.5 hi` bit for bit,
    /// with one addition instead of two multiplies and an addition per
    /// reference and level. Coordinates beyond `f32::MAX / 2` overflow to
    /// infinity: that reference then goes to the last bucket (or, on an
    /// axis whose doubled extent overflows, the axis is not split on),
    /// which changes the tree's quality, never its validity.
    #[inline(always)]
    fn centroid(&self) -> Vec4 {
        self.lo + self.hi
    }
}

/// Bounds of a set of references and of their doubled centroids
/// ([`Ref::centroid`]).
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
    /// SAH split: references whose bucket (of `nb`) on `axis` is `< bin` go
    /// left, `ltris` triangles.
    Sah { axis: usize, bin: usize, nb: usize, ltris: usize },
    /// Object median on `axis` (depth limit, or SAH found no split).
    Median { axis: usize },
    /// Exact SAH split of a node of three or four triangles
    /// ([`small::best_subset_split`]): reference `i` goes left when bit `i`
    /// of `left` is set; `axis` is recorded in the node.
    Subset { left: u8, axis: usize },
}

/// Builds the tree over `n` triangles, `triangle(i)` giving the vertices of
/// triangle `i` (`None`, like a non-finite vertex, skips it). Returns the
/// nodes, the input index of each leaf-ordered triangle and the exact bounds
/// of the valid triangles. The references' mapping reserves at least
/// `spare` bytes (address space only until written), so that
/// [`Tree::spare`] can hold what the caller makes next.
///
/// Runs of up to four consecutive triangles that share edges and overlap
/// ([`grow_group`]) are built over as one reference, which the leaves split
/// again: a half to a quarter as many references to bin and partition on
/// meshes stored as strips or quads, for leaves the SAH would mostly have
/// made anyway. Inputs of
/// fewer than [`PAR_SPLIT`] triangles, whose build takes well under a
/// millisecond, keep one reference per triangle: the finest tree (on the
/// 36-triangle Cornell box pairing made the render 2.8 % more expensive).
pub(super) fn build(
    n: usize,
    triangle: impl Fn(usize) -> Option<[Vec3; 3]> + Sync,
    spare: usize,
) -> (Tree, Vec<u32>, Aabb) {
    // Small inputs stay on the calling thread (waking the pool costs more),
    // ungrouped.
    if n < PAR_SPLIT {
        let mut tris = 0;
        let refs = fill_vec(n, |out| tris = chunk_refs(0, out, &triangle, false));
        return build_refs::<true>(PageVec::from_vec(refs), tris);
    }
    // Written in place in parallel (in huge pages when large, see `pages`).
    let tris = AtomicUsize::new(0);
    let refs = PageVec::with_capacity_and_room(n, spare).par_fill_chunks(n, REF_CHUNK, |c, out| {
        tris.fetch_add(chunk_refs(c * REF_CHUNK, out, &triangle, true), Ordering::Relaxed);
    });
    build_refs::<true>(refs, tris.into_inner())
}

/// Triangles per chunk of the reference pass: groups never straddle two
/// chunks, so the references do not depend on the thread count.
const REF_CHUNK: usize = 4096;

/// Two consecutive triangles sharing an edge become one reference when
/// their boxes' half-areas add up to at least this multiple of their
/// union's: the two halves of a quad (2.0 for an axis-aligned one), not two
/// faces meeting at an angle (below 1.0), whose union box is mostly empty
/// (see [`grow_group`] for larger groups).
const PAIR_RATIO: f32 = 1.2;

/// Pushes the references of triangles `first..first + out.room()` into
/// `out`, with `pair`, grouping greedily from the first ([`grow_group`]);
/// returns the number of triangles they hold, invalid triangles skipped.
/// Each triangle's box and half-area are computed once.
fn chunk_refs(
    first: usize,
    out: &mut ChunkOut<Ref>,
    triangle: &impl Fn(usize) -> Option<[Vec3; 3]>,
    pair: bool,
) -> usize {
    let mut tris = 0;
    let mut emit = |out: &mut ChunkOut<Ref>, r: Ref| {
        tris += r.tris() as usize;
        out.push(r);
    };
    // The open group: its last triangle's vertices, its reference and the
    // sum of its triangles' half-areas.
    let mut open: Option<([Vec3; 3], Ref, f32)> = None;
    let group_max = if pair { GROUP } else { 1 };
    for i in first..first + out.room() {
        let Some(t) = triangle(i).filter(finite) else {
            if let Some((_, r, _)) = open.take() {
                emit(out, r);
            }
            continue;
        };
        let r = Ref::new(&t, i as u32);
        let a = r.half_area();
        let Some((p, g, ga)) = open.take() else {
            open = Some((t, r, a));
            continue;
        };
        match (g.tris() < group_max).then(|| grow_group((&p, &g, ga), (&t, &r, a))).flatten() {
            Some(grown) => open = Some((t, grown, ga + a)),
            None => {
                emit(out, g);
                open = Some((t, r, a));
            }
        }
    }
    if let Some((_, r, _)) = open {
        emit(out, r);
    }
    tris
}

/// At most this many consecutive triangles make one reference: a leaf's
/// worth.
const GROUP: u32 = MAX_LEAF as u32;

/// The group `g` (of half-areas summing to `ga`, its last triangle `t`)
/// grown by the next triangle `u` (reference `ru`, half-area `au`), if it
/// may be: `u` shares an edge (two vertices) with `t`, and the triangles'
/// half-areas add up to at least [`PAIR_RATIO`] times the grown box's for a
/// pair, [`EARLY_LEAF_RATIO`] times for three or four (the test that makes
/// a node a leaf without a split: such a group is a leaf the builder would
/// make anyway, if it brought the triangles together). The group keeps the
/// first triangle's index (the smallest: [`encode`] is monotonic, so the
/// minimum of the boxes' `lo` keeps it).
#[inline(always)]
fn grow_group((t, g, ga): (&[Vec3; 3], &Ref, f32), (u, ru, au): (&[Vec3; 3], &Ref, f32)) -> Option<Ref> {
    let grown = Ref { lo: g.lo.min(ru.lo), hi: g.hi.max(ru.hi).truncate().extend(Ref::weight(g.tris() + 1)) };
    let ratio = if g.tris() >= 2 { EARLY_LEAF_RATIO } else { PAIR_RATIO };
    if ga + au < ratio * grown.half_area() {
        return None;
    }
    // Nine vertex comparisons in SIMD: vertex `j` of `u` is shared when it
    // equals some vertex of `t` in all three coordinates.
    let tv = t.map(|v| v.extend(0.0));
    let shared: u32 = u
        .iter()
        .map(|v| {
            let q = v.extend(0.0);
            (q.cmpeq(tv[0]).all() | q.cmpeq(tv[1]).all() | q.cmpeq(tv[2]).all()) as u32
        })
        .sum();
    (shared >= 2).then_some(grown)
}

/// Whether all nine coordinates of `t` are finite, branch-free: `x * 0`
/// is (plus or minus) zero for finite `x` and NaN for infinities and NaNs,
/// so one comparison of the sum of those with zero tests them all (a few
/// vector operations instead of nine scalar tests and branches; measured
/// -1.5 % of the sphere build's instructions).
#[inline(always)]
fn finite(t: &[Vec3; 3]) -> bool {
    (t[0] * 0.0 + t[1] * 0.0 + t[2] * 0.0).cmpeq(Vec3::ZERO).all()
}

/// Builds a tree over boxes (any primitive type); boxes that are empty or
/// not finite are skipped. Same output as [`build`], without the plans.
pub(super) fn build_boxes(boxes: &[Aabb]) -> (PageVec<Node>, Vec<u32>, Aabb) {
    let refs = boxes
        .iter()
        .enumerate()
        .filter(|(_, b)| b.min.is_finite() && b.max.is_finite() && b.min.cmple(b.max).all())
        .map(|(i, b)| Ref::from_box(b, i as u32))
        .collect::<Vec<_>>();
    let n = refs.len();
    let (tree, prims, bounds) = build_refs::<false>(PageVec::from_vec(refs), n);
    (tree.nodes, prims, bounds)
}

/// `MERGE`: triangles, whose small coherent nodes become leaves at once
/// (see [`choose_split`]), with the collapse plans. `tris`: the number of
/// triangles (or boxes) the references hold.
fn build_refs<const MERGE: bool>(mut refs: PageVec<Ref>, tris: usize) -> (Tree, Vec<u32>, Aabb) {
    if refs.is_empty() {
        return (Tree::for_refs::<false>(0), Vec::new(), Aabb::EMPTY);
    }
    let mut tree = Tree::for_refs::<MERGE>(refs.len());
    let ext = extent(&refs);
    // Written by the leaves as they are made (in parallel, while their
    // references are in cache).
    let mut prims = vec![0; tris];
    let mut out = tree.out();
    let (_, sah) = build_rec::<MERGE>(&mut refs, &mut prims, 0, 0, (ext, tris), &mut out);
    let (used, unused) = (out.used, out.unused);
    // Not shrunk: every caller converts the nodes and drops them.
    tree.finish(used, unused);
    tree.sah = (sah / node_area(&tree.nodes[0]).max(f64::MIN_POSITIVE)) as f32;
    tree.spare = refs.recycle(0);
    (tree, prims, ext.bounds.aabb())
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

/// Builds the subtree over `refs` (whose `tris` triangles start at `first`
/// in the leaf order, and which have extent `ext`), appending its nodes to `nodes`
/// in depth-first order, and writes the input index of each leaf-ordered
/// triangle to `ids` (`tris` of them). Interior offsets are indices
/// into `nodes`. With `MERGE`, also writes the nodes' plans, each once its
/// children's are made, and returns what the parent's plan needs of the
/// subtree.
fn build_rec<const MERGE: bool>(
    refs: &mut [Ref],
    ids: &mut [u32],
    first: usize,
    depth: usize,
    (ext, tris): (Extent, usize),
    out: &mut Out,
) -> (Below, f64) {
    let n = refs.len();
    let me = out.next();
    out.push(node(&ext.bounds, first, (tris as u32) << 2));
    let (axis, mid, ltris, lext, rext) = match choose_split::<MERGE>(refs, &ext, tris, depth) {
        Split::Leaf => {
            let mut k = 0;
            for r in refs.iter() {
                for j in 0..r.tris() {
                    ids[k + j as usize] = r.id() + j;
                }
                k += r.tris() as usize;
            }
            if !MERGE {
                return (Below::NONE, 0.0);
            }
            let (plan, below) = Plan::leaf(out.node(me));
            out.set_plan(me, plan);
            return (below, C_TRI as f64 * tris as f64 * node_area(out.node(me)));
        }
        Split::Sah { axis, bin, nb, ltris } => {
            let binner = Binner::new(&ext.cbounds, nb);
            let (mid, l, r) = partition(refs, binner.below(axis, bin));
            (axis, mid, ltris, l, r)
        }
        Split::Subset { left, axis } => {
            let mid = small::reorder(refs, left);
            let ltris = count_tris(&refs[..mid]);
            (axis, mid, ltris, extent(&refs[..mid]), extent(&refs[mid..]))
        }
        Split::Median { axis } => {
            let mid = n / 2;
            refs.select_nth_unstable_by(mid, |a, b| {
                a.centroid()[axis].total_cmp(&b.centroid()[axis]).then(a.id().cmp(&b.id()))
            });
            let ltris = count_tris(&refs[..mid]);
            (axis, mid, ltris, extent(&refs[..mid]), extent(&refs[mid..]))
        }
    };
    let (left, right) = refs.split_at_mut(mid);
    let (lids, rids) = ids.split_at_mut(ltris);
    let (lext, rext) = ((lext, ltris), (rext, tris - ltris));
    let (second, lb, rb) = if n >= PAR_SPLIT {
        build_children_par::<MERGE>((left, lids), (right, rids), first, depth, (lext, rext), out)
    } else {
        let lb = build_rec::<MERGE>(left, lids, first, depth + 1, lext, out);
        let base = out.next();
        let rb = build_rec::<MERGE>(right, rids, first + ltris, depth + 1, rext, out);
        (base, lb, rb)
    };
    // The box was padded when the node was pushed.
    out.node(me).set_interior(second as u32, axis as u32);
    if !MERGE {
        return (Below::NONE, 0.0);
    }
    let (plan, below) = Plan::interior(out.node(me), &lb.0, &rb.0);
    out.set_plan(me, plan);
    (below, C_TRAV as f64 * node_area(out.node(me)) + lb.1 + rb.1)
}

/// [`Node::half_area`] in `f64`, the area of the SAH costs [`Tree::sah`]
/// sums.
#[inline(always)]
fn node_area(n: &Node) -> f64 {
    n.half_area() as f64
}

/// Builds the two subtrees of a node in parallel (`rayon::join`); returns
/// the index of the second child and what [`build_rec`] returned for each
/// side.
///
/// The triangle tree's root (`MERGE`, `depth` 0) gives its second subtree
/// the window after the `2 L - 1` slots its first one of `L` references can
/// use at most, so both are written in place at once and the slots the
/// first leaves unused stay zeros. Elsewhere the second subtree goes straight
/// after the first when it runs after it (always, on one thread), else
/// (stolen by another thread) into its own tree, copied in afterwards. Either
/// way the same nodes and plans at the same places for any number of threads
/// (a plan holds no node index). The root's copy was the largest, of half the
/// tree, on one thread while the other waited: 3.4 ms of a two-thread sphere
/// build, 24 ms in its first build (fresh pages written twice).
fn build_children_par<const MERGE: bool>(
    (left, lids): (&mut [Ref], &mut [u32]),
    (right, rids): (&mut [Ref], &mut [u32]),
    first: usize,
    depth: usize,
    (lext, rext): ((Extent, usize), (Extent, usize)),
    out: &mut Out,
) -> (usize, (Below, f64), (Below, f64)) {
    let mid = left.len();
    let ltris = lext.1;
    if MERGE && depth == 0 {
        let slots = 2 * mid - 1;
        let (mut lo, mut ro) = out.split(slots);
        let second = ro.base;
        let (lb, rb) = rayon::join(
            || build_rec::<MERGE>(left, lids, first, depth + 1, lext, &mut lo),
            || build_rec::<MERGE>(right, rids, first + ltris, depth + 1, rext, &mut ro),
        );
        let (l, r) = ((lo.used, lo.unused), (ro.used, ro.unused));
        out.join(slots, l, r);
        return (second, lb, rb);
    }
    // `.0`: the end of the left subtree once it is built.
    let shared = Mutex::new((None, out));
    let (lb, (rb, right_tree)) = rayon::join(
        || {
            let mut g = shared.lock().unwrap();
            let lb = build_rec::<MERGE>(left, lids, first, depth + 1, lext, g.1);
            g.0 = Some(g.1.next());
            lb
        },
        || {
            if let Ok(mut g) = shared.try_lock() {
                if g.0.is_some() {
                    return (build_rec::<MERGE>(right, rids, first + ltris, depth + 1, rext, g.1), None);
                }
            }
            let mut own = Tree::for_refs::<MERGE>(right.len());
            let mut o = own.out();
            let rb = build_rec::<MERGE>(right, rids, first + ltris, depth + 1, rext, &mut o);
            // Below the root's split, so without unused slots.
            let (used, unused) = (o.used, o.unused);
            own.finish(used, unused);
            (rb, Some(own))
        },
    );
    let (left_end, out) = shared.into_inner().unwrap();
    let Some(right_tree) = right_tree else { return (left_end.unwrap(), lb, rb) };
    let base = out.next();
    for mut nd in right_tree.nodes.iter().copied() {
        if nd.count() == 0 {
            nd.set_offset(nd.offset() + base as u32);
        }
        out.push(nd);
    }
    for (k, &p) in right_tree.plans.iter().enumerate() {
        out.set_plan(base + k, p);
    }
    (base, lb, rb)
}

/// The number of triangles `refs` hold.
fn count_tris(refs: &[Ref]) -> usize {
    refs.iter().map(|r| r.tris() as usize).sum()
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

/// SAH cost of a depth-first binary tree (see [`super::Bvh::sah_cost`]),
/// by one pass over the nodes: the check of [`Tree::sah`].
#[cfg(test)]
pub(super) fn sah_cost(nodes: &[Node]) -> f32 {
    let Some(root) = nodes.first() else { return 0.0 };
    let sum: f64 = nodes
        .iter()
        .map(|n| {
            let a = node_area(n);
            if n.count() == 0 {
                C_TRAV as f64 * a
            } else {
                C_TRI as f64 * n.count() as f64 * a
            }
        })
        .sum();
    (sum / node_area(root).max(f64::MIN_POSITIVE)) as f32
}

/// `ceil(log2(n))`, the depth a median split needs to reach single references.
fn ceil_log2(n: usize) -> usize {
    (usize::BITS - n.saturating_sub(1).leading_zeros()) as usize
}

/// Chooses how to split a node of `refs` (`tris` triangles), or to make it
/// a leaf.
///
/// With `MERGE` (triangles), a node of at most [`MAX_LEAF`] triangles whose
/// references' boxes' areas add up to at least [`EARLY_LEAF_RATIO`] times its
/// own box's area is a leaf without a split (see there).
fn choose_split<const MERGE: bool>(refs: &[Ref], ext: &Extent, tris: usize, depth: usize) -> Split {
    let n = refs.len();
    if n <= 1 {
        return Split::Leaf;
    }
    // The references' areas, for the early-leaf test and the small split.
    let mut areas = [0.0f32; MAX_LEAF];
    if MERGE && n <= MAX_LEAF {
        // (References and the nodes over them are never empty boxes.)
        for (a, r) in areas.iter_mut().zip(refs) {
            *a = r.half_area();
        }
        // A group counts its box once per triangle: about its triangles'
        // own boxes.
        let sum: f32 = areas[..n].iter().zip(refs).map(|(a, r)| a * r.tris() as f32).sum();
        if tris <= MAX_LEAF && sum >= EARLY_LEAF_RATIO * ext.bounds.half_area_nonempty() {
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
    let fallback = if tris <= MAX_LEAF { Split::Leaf } else { Split::Median { axis: largest } };
    // Near the depth bound, median splits (halving) keep the tree shallow.
    if depth + ceil_log2(n) + 1 >= MAX_DEPTH {
        return fallback;
    }
    let area = ext.bounds.half_area_nonempty();
    let leaf_cost = C_TRI * tris as f32 * area;
    if MERGE && (3..=MAX_LEAF).contains(&n) {
        // Every split, cheaper than the buckets (see `small`). The axis only
        // labels the node: the triangle tree's traversal orders children by
        // distance.
        let (cost, left) = small::best_subset_split(refs, &areas);
        return if tris <= MAX_LEAF && leaf_cost <= C_TRAV * area + C_TRI * cost {
            Split::Leaf
        } else {
            Split::Subset { left, axis: largest }
        };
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
        _ if n >= ONE_AXIS || elongated(cext, largest) => best_bucket_split::<BINS, 1>(refs, &binner, largest),
        _ => best_bucket_split::<BINS, 3>(refs, &binner, 0),
    };
    let Some((cost, axis, bin, ltris)) = best else { return fallback };
    if tris <= MAX_LEAF && leaf_cost <= C_TRAV * area + C_TRI * cost {
        Split::Leaf
    } else {
        Split::Sah { axis, bin, nb, ltris: ltris as usize }
    }
}

/// Whether a node whose centroids extend `cext` (largest on axis
/// `largest`) is binned on that axis alone whatever its size: when that
/// extent is at least [`ELONGATED`] times each other one.
#[inline(always)]
fn elongated(cext: Vec4, largest: usize) -> bool {
    let others = cext[(largest + 1) % 3].max(cext[(largest + 2) % 3]);
    cext[largest] >= ELONGATED * others
}

/// In-place partition (Hoare) by a predicate on the centroid; returns the
/// number of elements satisfying `pred` (moved to the front) and the extents
/// of both sides, accumulated while partitioning so the children need no
/// extra pass. Deterministic.
fn partition(refs: &mut [Ref], pred: impl Fn(Vec4) -> bool) -> (usize, Extent, Extent) {
    // The unscanned middle is the slice `rest`, narrowed from both ends by
    // `split_first_mut` / `split_last_mut`: its emptiness test is the only
    // bounds test (indexing `refs[i]` and `refs[j - 1]` added one per
    // reference), and the two misplaced references are swapped from the
    // registers their centroids were computed from (`slice::swap` went
    // through the stack).
    let (mut left, mut right) = (Extent::EMPTY, Extent::EMPTY);
    let mut below = 0;
    let mut rest = refs;
    loop {
        // The first reference from the front that goes right, `ci` its centroid.
        let (front, ci, inner) = loop {
            let Some((r, tail)) = std::mem::take(&mut rest).split_first_mut() else {
                return (below, left, right);
            };
            let c = r.centroid();
            if !pred(c) {
                break (r, c, tail);
            }
            left.add_with(r, c);
            below += 1;
            rest = tail;
        };
        // The first reference from the back that goes left.
        rest = inner;
        let (back, cj) = loop {
            let Some((r, head)) = std::mem::take(&mut rest).split_last_mut() else {
                // Everything after `front` goes right, and so does it.
                right.add_with(front, ci);
                return (below, left, right);
            };
            let c = r.centroid();
            if pred(c) {
                rest = head;
                break (r, c);
            }
            right.add_with(r, c);
            rest = head;
        };
        let (a, b) = (*front, *back);
        right.add_with(&a, ci);
        left.add_with(&b, cj);
        *front = b;
        *back = a;
        below += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::tests::Rng;

    /// Bit-exact comparison of two extents.
    fn same(a: &Extent, b: &Extent) -> bool {
        let bits = |e: &Extent| {
            [e.bounds.min, e.bounds.max, e.cbounds.min, e.cbounds.max].map(|v| v.to_array().map(f32::to_bits))
        };
        bits(a) == bits(b)
    }

    /// The partition moves exactly the references satisfying the predicate
    /// to the front, keeps the multiset of references, and returns each
    /// side's extent as a separate pass computes it; for every length from
    /// 0 to 40 and predicates true for none, some or all references.
    #[test]
    fn partition_splits_and_bounds_both_sides() {
        let mut rng = Rng(0x005E_ED0F_9A27);
        for n in 0..=40 {
            for fraction in [0.0, 0.1, 0.5, 0.9, 1.0] {
                let refs: Vec<Ref> = (0..n)
                    .map(|i| {
                        let p = Vec3::new(rng.range(-4.0, 4.0), rng.range(-4.0, 4.0), rng.range(-4.0, 4.0));
                        let q = p + Vec3::new(rng.f(), rng.f(), rng.f());
                        Ref { lo: p.extend(encode(i)), hi: q.extend(0.0) }
                    })
                    .collect();
                // Doubled centroid x (in [-8, 9)) below the threshold goes
                // left: none of them at fraction 0, all at 1.
                let threshold = -8.0 + 17.0 * fraction;
                let pred = |c: Vec4| c.x < threshold;
                let mut out = refs.clone();
                let (mid, l, r) = partition(&mut out, pred);
                assert!(out[..mid].iter().all(|r| pred(r.centroid())), "n {n}");
                assert!(out[mid..].iter().all(|r| !pred(r.centroid())), "n {n}");
                assert_eq!(mid, refs.iter().filter(|r| pred(r.centroid())).count());
                let mut ids: Vec<u32> = out.iter().map(Ref::id).collect();
                ids.sort_unstable();
                assert_eq!(ids, (0..n).collect::<Vec<_>>());
                assert!(same(&l, &extent(&out[..mid])) && same(&r, &extent(&out[mid..])), "n {n}");
            }
        }
    }

    /// The reference pass groups the triangles of a strip of squares two
    /// squares at a time, greedily from the first triangle, and nothing
    /// else: not two faces at a right angle, not triangles without a shared
    /// edge, not across an invalid triangle, and not at all without `pair`.
    #[test]
    fn reference_pass_pairs_the_halves_of_quads() {
        // A strip of unit squares along x, each as two triangles sharing
        // its diagonal b-d (in two vertex orders); the second holds the
        // edge b-c, which the next square's first one shares.
        let mut tris: Vec<[Vec3; 3]> = Vec::new();
        for i in 0..6 {
            let x = i as f32;
            let (a, b, c, d) = (
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x + 1.0, 0.0, 0.0),
                Vec3::new(x + 1.0, 1.0, 0.0),
                Vec3::new(x, 1.0, 0.0),
            );
            tris.push([a, b, d]);
            tris.push(if i % 2 == 0 { [b, c, d] } else { [d, b, c] });
        }
        let refs_of = |tris: &[[Vec3; 3]], first: usize, pair: bool| {
            let triangle = |i: usize| tris.get(i).copied();
            let mut n = 0;
            let refs = fill_vec(tris.len() - first, |out| n = chunk_refs(first, out, &triangle, pair));
            (refs, n)
        };
        // Groups of two squares (four triangles, the most).
        let (refs, n) = refs_of(&tris, 0, true);
        assert_eq!((refs.len(), n), (3, 12));
        for (i, r) in refs.iter().enumerate() {
            assert_eq!((r.id(), r.tris()), (4 * i as u32, 4));
            assert_eq!(r.lo.truncate(), Vec3::new(2.0 * i as f32, 0.0, 0.0));
            assert_eq!(r.hi.truncate(), Vec3::new(2.0 * i as f32 + 2.0, 1.0, 0.0));
        }
        // Starting at the second triangle: with the next square's first
        // half, its box is twice the two triangles' (not a pair), so it
        // stays single, the squares group after it, and the last square
        // is left as a pair.
        let (refs, n) = refs_of(&tris, 1, true);
        assert_eq!(n, 11);
        let ids: Vec<(u32, u32)> = refs.iter().map(|r| (r.id(), r.tris())).collect();
        assert_eq!(ids, [(1, 1), (2, 4), (6, 4), (10, 2)]);
        // Without pairing, one reference per triangle, in order.
        let (refs, n) = refs_of(&tris, 0, false);
        assert_eq!((refs.len(), n), (12, 12));
        assert!(refs.iter().enumerate().all(|(i, r)| (r.id(), r.tris()) == (i as u32, 1)));
        // An invalid triangle between two halves breaks their pair.
        let mut broken = tris.clone();
        broken.insert(1, [Vec3::new(f32::NAN, 0.0, 0.0); 3]);
        let (refs, n) = refs_of(&broken, 0, true);
        assert_eq!(n, 12);
        assert_eq!(refs[..2].iter().map(|r| (r.id(), r.tris())).collect::<Vec<_>>(), [(0, 1), (2, 1)]);
        // Two faces meeting at a right angle (a shared edge, a mostly
        // empty union box) and two overlapping triangles without a shared
        // edge stay single.
        let (o, x, y, z) = (Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z);
        let corner = [[o, x, y], [o, x, z]];
        assert_eq!(refs_of(&corner, 0, true).0.len(), 2);
        let apart = [[o, x, y], [o + 0.01 * z, x + y, y + 0.01 * z]];
        assert_eq!(refs_of(&apart, 0, true).0.len(), 2);
    }

    /// The branch-free test agrees with nine `is_finite` tests on every
    /// kind of float, in every one of the nine places.
    #[test]
    fn finite_matches_is_finite() {
        let values = [
            0.0,
            -0.0,
            1.0,
            -3.5,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
            1e-45,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        for &x in &values {
            for place in 0..9 {
                let mut t = [Vec3::new(1.0, -2.0, f32::MAX); 3];
                t[place / 3][place % 3] = x;
                assert_eq!(finite(&t), x.is_finite(), "{x} at {place}");
            }
        }
    }
}
