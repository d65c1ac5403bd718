//! Acceleration structure: a binary bounding volume hierarchy over triangles.
//!
//! * **Build** ([`Bvh::build`]): binned SAH on the centroid bounds, 32 bins
//!   (8 or 16 for nodes of at most 8 or 24 triangles), all three axes tried
//!   below 1024 triangles and only the axis of the largest centroid extent
//!   above;
//!   leaves of up to [`MAX_LEAF`] triangles chosen by a SAH leaf-cost test
//!   (traversal step 1.5, triangle test 1); a median split takes over near
//!   the depth bound, for coincident centroids and for non-finite extents.
//!   Large subtrees are built in parallel with `rayon::join` and large nodes
//!   are binned in parallel; the tree is identical for any thread count.
//! * **Layout**: the build produces 32-byte binary nodes (bounds, offset,
//!   count/axis) in depth-first order; traversal uses an 8-wide tree
//!   collapsed from them (`wide.rs`: eight child boxes per 256-byte node,
//!   tested in one 256-bit pass when the processor has x86-64-v3, where
//!   [`Bvh::intersect`] and [`Bvh::occluded`] run a copy of the traversal
//!   compiled for it) whose leaves are lanes of blocks of four
//!   triangles in SIMD layout (`tri4.rs`; small leaves share a block, and
//!   each lane keeps the caller's triangle index). Two leaf layouts
//!   ([`LeafLayout`]): the vertices copied into the blocks (default), or
//!   their indices into one copy of an indexed mesh's positions
//!   ([`Bvh::build_indexed`]; less memory, a gather per leaf test, the same
//!   hits).
//! * **Traversal** (`traverse.rs`): iterative with a fixed, uninitialised stack on the
//!   machine stack, deep enough for any tree the builder makes (no
//!   allocation, no initialisation per query); in closest-hit queries a
//!   node's leaf children are tested nearest first while they start before
//!   the closest hit, then the nearest interior child is entered (the others
//!   are pushed with their entry distance and skipped on pop when beyond the
//!   closest hit); a four-lane
//!   edge-function pre-test in the leaves, and a
//!   SIMD slab test on the precomputed inverse direction made conservative
//!   by a few ulps (pbrt-v4's `1 + 2 gamma(3)` scaling of `t_far`, plus
//!   outward-padded node bounds), and the watertight triangle test of
//!   [`crate::geometry::intersect_triangle`], whose per-ray setup is hoisted
//!   out of the loop and whose axis permutation is a compile-time constant.
//!   [`Bvh::intersect`] and [`Bvh::occluded`] give exactly the answers of a
//!   brute-force loop over that test.
//! * **Filtered traversal** ([`Bvh::intersect_filtered`],
//!   [`Bvh::occluded_filtered`]): the same loops with a per-candidate accept
//!   callback (alpha); the unfiltered queries instantiate it with a constant
//!   `true`, which compiles away.
//! * **Other primitives** ([`BoxBvh`]): the same builder over bounding
//!   boxes, traversed in the paired-child layout (`pair.rs`), with caller
//!   closures as leaf tests (analytic shapes, the top level over object
//!   instances).
//! * **Embree** (`--features embree`: `EmbreeScene`): the
//!   Embree 3 kernel over the same triangles, for the comparison in
//!   `benches/bvh.rs`.

mod boxes;
mod build;
#[cfg(feature = "embree")]
mod embree;
mod pages;
mod pair;
#[cfg(target_arch = "x86_64")]
mod prepared;
#[cfg(test)]
mod tests;
mod traverse;
mod tree;
mod tri4;
mod wide;

use std::fmt;

pub use boxes::BoxBvh;
#[cfg(feature = "embree")]
pub use embree::{EmbreeError, EmbreeIsa, EmbreeOptions, EmbreeScene};
pub use tree::{BoxTree, BoxTreeNode};

use crate::geometry::{Aabb, Ray};
use crate::math::{Vec3, Vec4};
use pages::PageVec;
#[cfg(target_arch = "x86_64")]
pub(crate) use prepared::Prepared8;
use traverse::SLAB_SCALE;
pub(crate) use traverse::{PreparedRay, RayBoxes};
#[cfg(test)]
use traverse::{TraversalStack, WIDE_STACK};

/// Largest number of triangles in a leaf.
pub const MAX_LEAF: usize = 4;

/// Traversal stack size. The builder bounds the tree depth so a path from the
/// root never needs more entries.
const STACK_SIZE: usize = 64;

/// Largest number of triangles [`Bvh::build`] accepts (indices are stored in
/// float lanes, see [`encode`]).
pub(crate) const MAX_TRIANGLES: usize = 1 << 30;

/// Stores an integer below 2^30 in a float lane as the bits of a *normal*
/// float in `[1, f32::MAX]`: finite, and never a denormal (which would slow
/// down the SIMD arithmetic that passes over the lane).
#[inline(always)]
pub(crate) fn encode(u: u32) -> f32 {
    f32::from_bits(u + 0x3f80_0000)
}

/// Inverse of [`encode`].
#[inline(always)]
pub(crate) fn decode(f: f32) -> u32 {
    f.to_bits().wrapping_sub(0x3f80_0000)
}

/// A flattened BVH node: 32 bytes, 32-byte aligned (never straddles a cache
/// line), loaded as two SIMD registers.
///
/// `lo.xyz` / `hi.xyz` are the box corners, padded outward by a few ulps.
/// `lo.w` holds `offset`, `hi.w` holds `count << 2 | axis` (see [`encode`]).
/// Interior: `count == 0`, the first child is the next node, `offset` is the
/// second child, `axis` the split axis. Leaf: `count` triangles starting at
/// `offset` in the BVH's triangle arrays.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct Node {
    lo: Vec4,
    hi: Vec4,
}

// SAFETY: `Node` is eight `f32`s without padding (`repr(C)`, 32 bytes), so
// all-zero bytes are a valid node (an empty interior node).
#[allow(unsafe_code)]
unsafe impl pages::Zeroable for Node {}

impl Node {
    /// Builds a node from padded corners, `offset` and `count << 2 | axis`.
    fn new(min: [f32; 3], max: [f32; 3], offset: u32, meta: u32) -> Node {
        Node {
            lo: Vec4::new(min[0], min[1], min[2], encode(offset)),
            hi: Vec4::new(max[0], max[1], max[2], encode(meta)),
        }
    }
    /// Second child (interior) or first triangle (leaf).
    #[inline(always)]
    fn offset(&self) -> u32 {
        decode(self.lo.w)
    }
    #[inline(always)]
    fn meta(&self) -> u32 {
        decode(self.hi.w)
    }
    /// Number of triangles (0 for interior nodes).
    #[inline(always)]
    fn count(&self) -> usize {
        (self.meta() >> 2) as usize
    }
    /// Split axis of an interior node.
    #[inline(always)]
    fn axis(&self) -> u32 {
        self.meta() & 3
    }
    /// Sets the offset (second child) of an interior node.
    fn set_offset(&mut self, offset: u32) {
        self.lo.w = encode(offset);
    }
    /// Makes the node interior: second child `offset`, split `axis`.
    fn set_interior(&mut self, offset: u32, axis: u32) {
        self.lo.w = encode(offset);
        self.hi.w = encode(axis);
    }
    /// Half the surface area of the (padded) box, never empty: the area of
    /// the builder's SAH sums and of the wide collapse's costs (only ratios
    /// matter to either).
    #[inline(always)]
    fn half_area(&self) -> f32 {
        let d = self.hi.truncate() - self.lo.truncate();
        d.x * d.y + d.y * d.z + d.z * d.x
    }
    /// Lower corner.
    #[cfg(test)]
    fn min(&self) -> Vec3 {
        self.lo.truncate()
    }
    /// Upper corner.
    #[cfg(test)]
    fn max(&self) -> Vec3 {
        self.hi.truncate()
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
    /// Build output: binary nodes in depth-first order (kept for the
    /// structural tests only; traversal uses `wide`).
    #[cfg(test)]
    nodes: Vec<Node>,
    /// Traversal nodes: 8-wide, collapsed from the binary build (see [`wide`]).
    wide: PageVec<wide::WideNode>,
    /// Number of binary nodes the builder produced.
    binary_nodes: usize,
    /// The whole tree when it is a single leaf.
    root_leaf: Option<LeafRef>,
    /// Triangle vertices in leaf order (kept for the structural tests only;
    /// traversal uses `leaves`).
    #[cfg(test)]
    tris: Vec<[Vec3; 3]>,
    /// The leaf triangles.
    leaves: Leaves,
    /// For each entry of `tris`, the caller's triangle index (kept for the
    /// structural tests only; the blocks hold the indices of their lanes).
    #[cfg(test)]
    prims: Vec<u32>,
    /// Number of triangles stored.
    len: usize,
    /// Exact bounds of all (valid) triangles.
    bounds: Aabb,
    /// SAH cost of the binary build (see [`Bvh::sah_cost`]).
    sah: f32,
    /// The traversal copy queries run, for `render::v3_enabled()` when the
    /// BVH was built (the answer is fixed for the process) and the leaf
    /// layout. Read from here, it costs a field load per query instead of a
    /// `OnceLock` check.
    kernel: Kernel,
    /// Closest-hit queries prefetch (a large tree, either leaf layout, see
    /// [`PREFETCH_BYTES`]).
    prefetch: bool,
}

/// Trees whose nodes and leaf blocks take at least this many bytes are
/// traversed with software prefetches: a random ray into them waits on
/// memory for most node and block fetches, and asking for all children the
/// slab test kept at once overlaps those waits. Smaller trees stay in the
/// caches, where the prefetches would only cost instructions.
const PREFETCH_BYTES: usize = 4 << 20;

/// A leaf of the traversal tree: a triangle block and the bit mask of the
/// leaf's lanes in it (in slot order: ascending lanes are ascending slots).
#[derive(Clone, Copy, Debug)]
struct LeafRef {
    block: u32,
    mask: u32,
}

/// How a [`Bvh`] stores the triangles of its leaves.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LeafLayout {
    /// The vertices copied into the leaf blocks in SIMD layout: the fastest
    /// tests, about 45 bytes per triangle.
    #[default]
    Vertices,
    /// Vertex indices into one copy of the mesh's positions held by the BVH:
    /// about 16 bytes per triangle plus 12 per vertex (a closed mesh has
    /// about half as many vertices as triangles), for a gather of the
    /// vertices per leaf test. For scenes that would not fit otherwise.
    Indexed,
}

/// The traversal copy a [`Bvh`]'s queries run: portable or compiled for
/// x86-64-v3 (with the 256-bit node test), for either leaf layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
enum Kernel {
    Portable,
    PortableIndexed,
    V3,
    V3Indexed,
}

/// The leaf triangles in one of the two layouts (the other's arrays empty).
#[derive(Clone, Default)]
struct Leaves {
    layout: LeafLayout,
    /// [`LeafLayout::Vertices`]: the triangles of the leaves in SIMD
    /// layout, several small leaves sharing a block; leaf children of `wide`
    /// (and `root_leaf`) name a block and their lanes in it.
    blocks: PageVec<tri4::TriBlock>,
    /// [`LeafLayout::Indexed`]: the same blocks holding vertex indices.
    iblocks: PageVec<tri4::IndexBlock>,
    /// [`LeafLayout::Indexed`]: the coordinates of the vertices `iblocks`
    /// index, three floats each, then one padding float.
    positions: PageVec<f32>,
}

/// Collapses the binary `tree` (by its plans) into the traversal tree and packs its leaves
/// (slots mapped to the caller's triangles by `prims`) into blocks written by
/// `set`.
fn pack<B: tri4::Block + Send + Sync>(
    tree: &mut build::Tree,
    prims: &[u32],
    set: impl Fn(&mut B, usize, u32) + Sync,
    ahead: impl Fn(u32, u8) + Sync,
) -> (PageVec<wide::WideNode>, Option<LeafRef>, PageVec<B>) {
    let nodes = &tree.nodes;
    let (mut wide, root) = wide::collapse(nodes, &tree.plans);
    // Leaf children point at their triangle block and lanes instead of the
    // first slot. A leaf opens at most one block, and a binary tree of n
    // nodes has (n + 1) / 2 leaves.
    // The lane map goes into the plans' pages, dead once collapsed and
    // already faulted in (4.5 MB of the sphere's 12: less fresh memory).
    let plans = std::mem::take(&mut tree.plans);
    let mut packer = tri4::Packer::new_in(plans.recycle(tree.count / 2 + 1));
    let root_leaf = root.map(|(first, count)| {
        let (block, mask) = packer.place(first, count as usize);
        LeafRef { block, mask }
    });
    for w in wide.iter_mut() {
        for k in 0..wide::WIDTH {
            if w.count[k] > 0 {
                let (block, mask) = packer.place(w.index[k], w.count[k] as usize);
                (w.index[k], w.count[k]) = (block, mask as u8);
            }
        }
    }
    (wide, root_leaf, packer.finish(prims, set, ahead, std::mem::take(&mut tree.spare)))
}

/// Bytes of the arrays a traversal reads: the wide nodes and the leaves in
/// either layout (blocks, or index blocks and their positions).
fn traversal_bytes(wide: &[wide::WideNode], l: &Leaves) -> usize {
    std::mem::size_of_val(wide)
        + l.blocks.len() * std::mem::size_of::<tri4::TriBlock>()
        + l.iblocks.len() * std::mem::size_of::<tri4::IndexBlock>()
        + l.positions.len() * std::mem::size_of::<f32>()
}

/// Bytes the leaf blocks of `n` triangles can take at most (a leaf opens at
/// most one block, and there are at most `n` leaves), reserved in the
/// builder's reference mapping so the blocks reuse its faulted-in pages
/// ([`pages::PageVec::recycle`]; only address space beyond what is written).
fn block_room(n: usize) -> usize {
    n.saturating_mul(std::mem::size_of::<tri4::TriBlock>().max(std::mem::size_of::<tri4::IndexBlock>()))
}

impl Bvh {
    /// Binned-SAH build over `triangles`; `prim` in hits is the index into
    /// `triangles`. The leaves copy the vertices ([`LeafLayout::Vertices`]).
    ///
    /// Triangles with a non-finite vertex are skipped (never hit); zero-area
    /// triangles are kept (they are never hit either). Never panics on
    /// degenerate input; 0 triangles gives an empty BVH.
    ///
    /// # Panics
    /// With 2^30 triangles or more (indices are stored in float lanes).
    pub fn build(triangles: &[[Vec3; 3]]) -> Bvh {
        assert!(triangles.len() < MAX_TRIANGLES, "Bvh::build supports fewer than 2^30 triangles");
        let triangle = |i: usize| Some(triangles[i]);
        let (mut tree, prims, bounds) = build::build(triangles.len(), triangle, block_room(triangles.len()));
        let ahead = |prim: u32, _| {
            if let Some(t) = triangles.get(prim as usize) {
                traverse::prefetch_lines(t);
            }
        };
        let (wide, root_leaf, blocks) = pack(&mut tree, &prims, tri4::vertex_lanes(triangle), ahead);
        let leaves = Leaves { layout: LeafLayout::Vertices, blocks, ..Leaves::default() };
        Bvh::assemble(&tree, prims, bounds, (wide, root_leaf, leaves), triangle)
    }

    /// Binned-SAH build over the indexed mesh `positions` / `indices`, with
    /// the leaves in `layout`; `prim` in hits is the index into `indices`.
    /// The same tree, and bit for bit the same hits, as [`Bvh::build`] over
    /// the mesh's triangle soup, in either layout.
    ///
    /// [`LeafLayout::Indexed`] keeps one copy of the vertices the triangles
    /// use (12 bytes per vertex, renumbered in leaf order) and the leaves'
    /// vertex indices instead of their vertices. Triangles with an index out
    /// of range or a non-finite vertex are skipped.
    ///
    /// # Panics
    /// With 2^30 triangles or more.
    pub fn build_indexed(positions: &[Vec3], indices: &[[u32; 3]], layout: LeafLayout) -> Bvh {
        assert!(indices.len() < MAX_TRIANGLES, "Bvh::build_indexed supports fewer than 2^30 triangles");
        let np = positions.len();
        let triangle = |i: usize| {
            let t = indices[i];
            t.iter().all(|&k| (k as usize) < np).then(|| t.map(|k| positions[k as usize]))
        };
        let (mut tree, prims, bounds) = build::build(indices.len(), triangle, block_room(indices.len()));
        // The index triple first, then (once it is in cache) its vertices.
        let ahead = |prim: u32, stage: u8| {
            let Some(t) = indices.get(prim as usize) else { return };
            if stage == 0 {
                traverse::prefetch_lines(t);
            } else {
                for &k in t {
                    if let Some(p) = positions.get(k as usize) {
                        traverse::prefetch_lines(p);
                    }
                }
            }
        };
        let packed = match layout {
            LeafLayout::Vertices => {
                let (wide, root_leaf, blocks) = pack(&mut tree, &prims, tri4::vertex_lanes(triangle), ahead);
                (wide, root_leaf, Leaves { layout, blocks, ..Leaves::default() })
            }
            LeafLayout::Indexed => {
                let only_indices = |prim: u32, stage: u8| {
                    if stage == 0 {
                        ahead(prim, 0);
                    }
                };
                let (wide, root_leaf, mut iblocks) = pack(&mut tree, &prims, tri4::index_lanes(indices), only_indices);
                let positions = tri4::renumber_vertices(&mut iblocks, positions);
                (wide, root_leaf, Leaves { layout, iblocks, positions, ..Leaves::default() })
            }
        };
        Bvh::assemble(&tree, prims, bounds, packed, triangle)
    }

    /// The BVH from its built parts; `triangle` gives the vertices of an
    /// input triangle (for the structural tests' copy).
    fn assemble(
        tree: &build::Tree,
        prims: Vec<u32>,
        bounds: Aabb,
        (wide, root_leaf, leaves): (PageVec<wide::WideNode>, Option<LeafRef>, Leaves),
        triangle: impl Fn(usize) -> Option<[Vec3; 3]>,
    ) -> Bvh {
        #[cfg(test)]
        let tris = prims.iter().map(|&i| triangle(i as usize).expect("a valid triangle")).collect();
        #[cfg(not(test))]
        let _ = triangle;
        let prefetch = traversal_bytes(&wide, &leaves) >= PREFETCH_BYTES;
        Bvh {
            sah: tree.sah,
            binary_nodes: tree.count,
            #[cfg(test)]
            nodes: tree.nodes.to_vec(),
            wide,
            root_leaf,
            #[cfg(test)]
            tris,
            len: prims.len(),
            #[cfg(test)]
            prims,
            bounds,
            kernel: match (crate::render::v3_enabled(), leaves.layout) {
                (false, LeafLayout::Vertices) => Kernel::Portable,
                (false, LeafLayout::Indexed) => Kernel::PortableIndexed,
                (true, LeafLayout::Vertices) => Kernel::V3,
                (true, LeafLayout::Indexed) => Kernel::V3Indexed,
            },
            prefetch,
            leaves,
        }
    }

    /// How the leaf triangles are stored.
    pub fn layout(&self) -> LeafLayout {
        self.leaves.layout
    }

    /// Closest hit with `t` in `(0, t_max)`.
    #[inline(always)]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        self.intersect_prepared(&PreparedRay::new(ray), t_max)
    }

    /// [`Bvh::intersect`] of a ray whose set-up was made beforehand.
    #[inline(always)]
    #[allow(unsafe_code)]
    pub(crate) fn intersect_prepared(&self, pr: &PreparedRay, t_max: f32) -> Option<Hit> {
        if self.len == 0 {
            return None;
        }
        #[cfg(target_arch = "x86_64")]
        if self.kernel == Kernel::V3 {
            if self.prefetch {
                return self.intersect_prefetch(pr, t_max);
            }
            // SAFETY: the v3 kernels are chosen only when
            // `render::v3_enabled()` holds, which checked that the processor
            // has every feature the v3 copies are compiled with.
            return unsafe { self.intersect_v3(pr, t_max) };
        }
        if self.kernel != Kernel::Portable {
            return self.intersect_indexed(pr, t_max);
        }
        if self.prefetch {
            return self.intersect_prefetch(pr, t_max);
        }
        self.intersect_isa::<false, false, false>(pr, t_max)
    }

    /// [`Bvh::intersect`]'s traversal; `AVX` selects [`wide::WideNode::hits_avx`],
    /// `IDX` the [`LeafLayout::Indexed`] leaves, `PF` the prefetching
    /// traversal of large trees (see [`PREFETCH_BYTES`]).
    #[inline(always)]
    fn intersect_isa<const AVX: bool, const IDX: bool, const PF: bool>(
        &self,
        pr: &PreparedRay,
        t_max: f32,
    ) -> Option<Hit> {
        self.closest::<_, AVX, IDX, PF>(&pr.wr, &pr.rb, t_max, |_, _, _, _| true)
    }

    /// The closest-hit traversal of `ray`, candidates kept
    /// by `accept(t, b1, b2, prim)`.
    #[inline(always)]
    fn closest_filtered<const AVX: bool, const IDX: bool, const PF: bool, F: FnMut(f32, f32, f32, u32) -> bool>(
        &self,
        ray: &Ray,
        t_max: f32,
        accept: F,
    ) -> Option<Hit> {
        let pr = PreparedRay::new(ray);
        self.closest::<_, AVX, IDX, PF>(&pr.wr, &pr.rb, t_max, accept)
    }

    /// [`Bvh::intersect`] compiled for x86-64-v3, with the 256-bit node test.
    /// Called only after `render::v3_enabled`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
    fn intersect_v3(&self, pr: &PreparedRay, t_max: f32) -> Option<Hit> {
        self.intersect_isa::<true, false, false>(pr, t_max)
    }

    /// [`Bvh::intersect_v3`] with prefetching, for large trees.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
    fn intersect_v3_prefetch(&self, pr: &PreparedRay, t_max: f32) -> Option<Hit> {
        self.intersect_isa::<true, false, true>(pr, t_max)
    }

    /// [`Bvh::intersect_v3`] for [`LeafLayout::Indexed`] leaves.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
    fn intersect_v3_indexed(&self, pr: &PreparedRay, t_max: f32) -> Option<Hit> {
        self.intersect_isa::<true, true, false>(pr, t_max)
    }

    /// [`Bvh::intersect_v3_indexed`] with prefetching, for large trees.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
    fn intersect_v3_indexed_prefetch(&self, pr: &PreparedRay, t_max: f32) -> Option<Hit> {
        self.intersect_isa::<true, true, true>(pr, t_max)
    }

    /// [`Bvh::intersect`] for [`LeafLayout::Indexed`] leaves, out of line so the
    /// callers of the common layout stay small.
    #[inline(never)]
    #[allow(unsafe_code)]
    fn intersect_indexed(&self, pr: &PreparedRay, t_max: f32) -> Option<Hit> {
        #[cfg(target_arch = "x86_64")]
        if self.kernel == Kernel::V3Indexed {
            // SAFETY: as in `intersect`.
            return unsafe {
                if self.prefetch {
                    self.intersect_v3_indexed_prefetch(pr, t_max)
                } else {
                    self.intersect_v3_indexed(pr, t_max)
                }
            };
        }
        if self.prefetch {
            return self.intersect_isa::<false, true, true>(pr, t_max);
        }
        self.intersect_isa::<false, true, false>(pr, t_max)
    }

    /// [`Bvh::intersect`] with prefetching (vertex leaves of a large tree),
    /// out of line like [`Bvh::intersect_indexed`]: the small trees' callers
    /// pay one test of `prefetch` and nothing else.
    #[inline(never)]
    #[allow(unsafe_code)]
    fn intersect_prefetch(&self, pr: &PreparedRay, t_max: f32) -> Option<Hit> {
        #[cfg(target_arch = "x86_64")]
        if self.kernel == Kernel::V3 {
            // SAFETY: as in `intersect`.
            return unsafe { self.intersect_v3_prefetch(pr, t_max) };
        }
        self.intersect_isa::<false, false, true>(pr, t_max)
    }

    /// Closest hit with `t` in `(0, t_max)` among the candidate hits that
    /// `accept` keeps (an alpha test: `accept` sees each candidate's `t`,
    /// barycentrics and `prim`, and returns false to let the ray pass).
    /// Slower than [`Bvh::intersect`]; use it only for non-opaque geometry.
    /// Runs the x86-64-v3 copy of the traversal when [`Bvh::intersect`] does.
    #[inline]
    #[allow(unsafe_code)]
    pub fn intersect_filtered(&self, ray: &Ray, t_max: f32, accept: impl FnMut(&Hit) -> bool) -> Option<Hit> {
        if self.len == 0 {
            return None;
        }
        #[cfg(target_arch = "x86_64")]
        if matches!(self.kernel, Kernel::V3 | Kernel::V3Indexed) {
            // SAFETY: as in `intersect`.
            return unsafe { self.intersect_filtered_v3(ray, t_max, accept) };
        }
        self.intersect_filtered_isa::<false>(ray, t_max, accept)
    }

    /// [`Bvh::intersect_filtered`]'s traversal (`AVX`: as in
    /// [`Bvh::intersect_isa`]), for either leaf layout.
    #[inline(always)]
    fn intersect_filtered_isa<const AVX: bool>(
        &self,
        ray: &Ray,
        t_max: f32,
        mut accept: impl FnMut(&Hit) -> bool,
    ) -> Option<Hit> {
        let accept = |t, b1, b2, prim: u32| accept(&Hit { t, b1, b2, prim });
        if self.leaves.layout == LeafLayout::Indexed {
            self.closest_filtered::<AVX, true, false, _>(ray, t_max, accept)
        } else {
            self.closest_filtered::<AVX, false, false, _>(ray, t_max, accept)
        }
    }

    /// [`Bvh::intersect_filtered`] compiled for x86-64-v3 (the alpha test
    /// inlined into it too). Called only after `render::v3_enabled`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
    fn intersect_filtered_v3(&self, ray: &Ray, t_max: f32, accept: impl FnMut(&Hit) -> bool) -> Option<Hit> {
        self.intersect_filtered_isa::<true>(ray, t_max, accept)
    }

    /// True when some candidate hit with `t` in `(0, t_max)` is kept by
    /// `accept` (see [`Bvh::intersect_filtered`]).
    #[inline]
    #[allow(unsafe_code)]
    pub fn occluded_filtered(&self, ray: &Ray, t_max: f32, accept: impl FnMut(&Hit) -> bool) -> bool {
        if self.len == 0 {
            return false;
        }
        #[cfg(target_arch = "x86_64")]
        if matches!(self.kernel, Kernel::V3 | Kernel::V3Indexed) {
            // SAFETY: as in `intersect`.
            return unsafe { self.occluded_filtered_v3(ray, t_max, accept) };
        }
        self.occluded_filtered_isa::<false>(ray, t_max, accept)
    }

    /// [`Bvh::occluded_filtered`]'s traversal, as [`Bvh::intersect_filtered_isa`].
    #[inline(always)]
    fn occluded_filtered_isa<const AVX: bool>(
        &self,
        ray: &Ray,
        t_max: f32,
        mut accept: impl FnMut(&Hit) -> bool,
    ) -> bool {
        let accept = |t, b1, b2, prim: u32| accept(&Hit { t, b1, b2, prim });
        if self.leaves.layout == LeafLayout::Indexed {
            self.any_filtered::<AVX, true, _>(ray, t_max, accept)
        } else {
            self.any_filtered::<AVX, false, _>(ray, t_max, accept)
        }
    }

    /// [`Bvh::occluded_filtered`] compiled for x86-64-v3.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
    fn occluded_filtered_v3(&self, ray: &Ray, t_max: f32, accept: impl FnMut(&Hit) -> bool) -> bool {
        self.occluded_filtered_isa::<true>(ray, t_max, accept)
    }

    /// True when any triangle is hit with `t` in `(0, t_max)`; returns at the
    /// first hit found.
    #[inline(always)]
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.occluded_prepared(&PreparedRay::new(ray), t_max)
    }

    /// [`Bvh::occluded`] of a ray whose set-up was made beforehand.
    #[inline(always)]
    #[allow(unsafe_code)]
    pub(crate) fn occluded_prepared(&self, pr: &PreparedRay, t_max: f32) -> bool {
        if self.len == 0 {
            return false;
        }
        #[cfg(target_arch = "x86_64")]
        if self.kernel == Kernel::V3 {
            // SAFETY: the v3 kernels are chosen only when
            // `render::v3_enabled()` holds, which checked that the processor
            // has every feature the v3 copies are compiled with.
            return unsafe { self.occluded_v3(pr, t_max) };
        }
        if self.kernel != Kernel::Portable {
            return self.occluded_indexed(pr, t_max);
        }
        self.occluded_isa::<false, false>(pr, t_max)
    }

    /// [`Bvh::occluded`]'s traversal; `AVX` selects [`wide::WideNode::hits_avx`],
    /// `IDX` the [`LeafLayout::Indexed`] leaves.
    #[inline(always)]
    fn occluded_isa<const AVX: bool, const IDX: bool>(&self, pr: &PreparedRay, t_max: f32) -> bool {
        self.any::<_, AVX, IDX>(&pr.wr, &pr.rb, t_max, |_, _, _, _| true)
    }

    /// The any-hit traversal of `ray`, candidates kept by
    /// `accept(t, b1, b2, prim)`.
    #[inline(always)]
    fn any_filtered<const AVX: bool, const IDX: bool, F: FnMut(f32, f32, f32, u32) -> bool>(
        &self,
        ray: &Ray,
        t_max: f32,
        accept: F,
    ) -> bool {
        let pr = PreparedRay::new(ray);
        self.any::<_, AVX, IDX>(&pr.wr, &pr.rb, t_max, accept)
    }

    /// [`Bvh::occluded`] compiled for x86-64-v3, with the 256-bit node test.
    /// Called only after `render::v3_enabled`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
    fn occluded_v3(&self, pr: &PreparedRay, t_max: f32) -> bool {
        self.occluded_isa::<true, false>(pr, t_max)
    }

    /// [`Bvh::occluded_v3`] for [`LeafLayout::Indexed`] leaves.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
    fn occluded_v3_indexed(&self, pr: &PreparedRay, t_max: f32) -> bool {
        self.occluded_isa::<true, true>(pr, t_max)
    }

    /// [`Bvh::occluded`] for [`LeafLayout::Indexed`] leaves, out of line so the
    /// callers of the common layout stay small.
    #[inline(never)]
    #[allow(unsafe_code)]
    fn occluded_indexed(&self, pr: &PreparedRay, t_max: f32) -> bool {
        #[cfg(target_arch = "x86_64")]
        if self.kernel == Kernel::V3Indexed {
            // SAFETY: as in `occluded`.
            return unsafe { self.occluded_v3_indexed(pr, t_max) };
        }
        self.occluded_isa::<false, true>(pr, t_max)
    }

    /// Bounds of all (valid) triangles; [`Aabb::EMPTY`] when empty.
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Number of nodes (interior and leaves).
    pub fn node_count(&self) -> usize {
        self.binary_nodes
    }

    /// SAH cost of the binary tree the builder made, relative to the root
    /// box: `Σ C_trav A(interior) + Σ C_tri n A(leaf)` over `A(root)`, with
    /// the builder's costs (node step 1.5, triangle test 1); 0 when empty.
    /// A measure of tree quality (lower is better) for comparing builders.
    pub fn sah_cost(&self) -> f32 {
        self.sah
    }

    /// A hash of the traversal tree's layout: every wide node, leaf block
    /// (vertices and triangle indices) and the root leaf, bit for bit. Two
    /// builds give the same value only when they produced the same arrays;
    /// for checking that a builder change leaves the output unchanged.
    #[doc(hidden)]
    pub fn structure_hash(&self) -> u64 {
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        let mut word = |x: u32| h = (h ^ x as u64).wrapping_mul(0x100_0000_01b3);
        for w in self.wide.iter() {
            w.hash_words(&mut word);
        }
        for b in self.leaves.blocks.iter() {
            b.v.iter().flatten().flat_map(|c| c.to_array()).for_each(|x| word(x.to_bits()));
            b.prim.iter().for_each(|&p| word(p));
        }
        for b in self.leaves.iblocks.iter() {
            b.vi.iter().flatten().chain(&b.prim).for_each(|&i| word(i));
        }
        self.leaves.positions.iter().for_each(|x| word(x.to_bits()));
        if let Some(r) = self.root_leaf {
            word(r.block);
            word(r.mask);
        }
        h
    }

    /// Bytes held by the BVH: nodes and leaf blocks (which hold the
    /// triangles' indices too), and in the [`LeafLayout::Indexed`] layout
    /// its copy of the positions.
    pub fn memory_bytes(&self) -> usize {
        traversal_bytes(&self.wide, &self.leaves)
    }

    /// Number of triangles stored (input triangles minus skipped non-finite ones).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the BVH holds no triangle.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl fmt::Debug for Bvh {
    /// A summary (the node and triangle arrays are far too large to print).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Bvh")
            .field("triangles", &self.len())
            .field("nodes", &self.node_count())
            .field("wide_nodes", &self.wide.len())
            .field("layout", &self.leaves.layout)
            .field("blocks", &(self.leaves.blocks.len() + self.leaves.iblocks.len()))
            .field("memory_bytes", &self.memory_bytes())
            .field("sah_cost", &self.sah)
            .field("bounds", &self.bounds)
            .finish()
    }
}
