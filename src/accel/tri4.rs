//! Leaf triangles in SIMD layout: blocks of four lanes, one triangle per
//! lane, each leaf (at most [`super::MAX_LEAF`] = 4 triangles) in
//! consecutive lanes of one block; small leaves share blocks.
//!
//! Traversal first runs the edge-function part of the watertight test on all
//! four lanes at once ([`WatertightRay::candidates4`]), which rejects most
//! triangles a ray passes by, and then finishes the scalar test only on the
//! lanes that survive, from the sheared vertices and edge values of the SIMD
//! pass ([`WatertightRay::hit_lane`]). The SIMD pass performs exactly the
//! scalar test's `f32` operations, so the answers are bit-identical to
//! testing every triangle with the scalar test.
//!
//! Two block types: [`TriBlock`] copies the vertices (the fast layout);
//! [`IndexBlock`] keeps vertex indices into the BVH's shared positions and
//! gathers them per test (the compact layout).

use super::pages::PageVec;
use crate::geometry::intersect::{Sheared4, WatertightRay};
use crate::math::{Vec3, Vec4};

/// Up to four triangles, structure of arrays.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(16))]
pub(crate) struct TriBlock {
    /// `v[k][a]`: coordinate `a` of vertex `k`; lane `j` is one triangle.
    pub v: [[Vec4; 3]; 3],
    /// The caller's triangle index of each lane.
    pub prim: [u32; 4],
}

const _: () = assert!(std::mem::size_of::<TriBlock>() == 160);

impl TriBlock {
    /// Stores triangle `t` (the caller's index `prim`) in lane `j`.
    fn set(&mut self, j: usize, t: &[Vec3; 3], prim: u32) {
        // Through the lanes' array view: `Vec4`'s `IndexMut` is a `match` on
        // the lane, a jump table whose target the processor mispredicts
        // (about three times per leaf in a build).
        for (k, vk) in self.v.iter_mut().enumerate() {
            for (a, c) in vk.iter_mut().enumerate() {
                let lanes: &mut [f32; 4] = c.as_mut();
                lanes[j] = t[k][a];
            }
        }
        self.prim[j] = prim;
    }

    /// Bit mask of the lanes among `mask` that `wr` may hit (the others
    /// certainly miss), and the sheared lanes that finish the test
    /// ([`WatertightRay::hit_lane`]).
    #[inline(always)]
    pub fn candidates(&self, wr: &WatertightRay, mask: u32) -> (u32, Sheared4) {
        let (m, sheared) = wr.candidates4(&self.v);
        (m & mask, sheared)
    }
}

/// Up to four triangles of an indexed mesh: the vertex indices of each lane
/// instead of its vertices (the compact layout, [`super::LeafLayout::Indexed`]),
/// one 64-byte cache line.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct IndexBlock {
    /// `vi[k][j]`: index of vertex `k` of lane `j` in the BVH's positions.
    pub vi: [[u32; 4]; 3],
    /// The caller's triangle index of each lane.
    pub prim: [u32; 4],
}

const _: () = assert!(std::mem::size_of::<IndexBlock>() == 64);

impl IndexBlock {
    /// Stores the triangle of vertex indices `t` (the caller's index `prim`)
    /// in lane `j`.
    fn set(&mut self, j: usize, t: [u32; 3], prim: u32) {
        for (k, &i) in t.iter().enumerate() {
            self.vi[k][j] = i;
        }
        self.prim[j] = prim;
    }

    /// The block's vertices in the layout of [`TriBlock::v`], gathered from
    /// `coords` (`x y z` of each vertex, then one padding float; see
    /// [`renumber_vertices`]): a 16-byte load and a 4×4 transpose per
    /// vertex slot, the fourth float (the next vertex's `x`) discarded.
    #[inline(always)]
    pub fn vertices(&self, coords: &[f32]) -> [[Vec4; 3]; 3] {
        let slot = |k: usize| {
            let p = self.vi[k].map(|i| {
                let o = 3 * i as usize;
                Vec4::from_slice(&coords[o..o + 4])
            });
            let m = glam::Mat4::from_cols(p[0], p[1], p[2], p[3]).transpose();
            [m.x_axis, m.y_axis, m.z_axis]
        };
        [slot(0), slot(1), slot(2)]
    }
}

/// The vertices `blocks` use, copied from `positions` in the order the
/// blocks first name them (lane by lane, block by block), with the blocks'
/// indices renumbered to match: neighbouring leaves' vertices then share
/// cache lines, where the mesh's own order (rows of a grid, say) spreads a
/// leaf's vertices over several. Vertices no triangle uses are dropped.
/// Returned as `x y z` per vertex (12 bytes) and one padding float, so
/// [`IndexBlock::vertices`] can load any vertex as four floats.
pub(crate) fn renumber_vertices(blocks: &mut [IndexBlock], positions: &[Vec3]) -> PageVec<f32> {
    if blocks.is_empty() {
        return PageVec::default();
    }
    let mut new_index = vec![u32::MAX; positions.len()];
    let mut out = Vec::new();
    for b in blocks.iter_mut() {
        for j in 0..4 {
            for k in 0..3 {
                let v = b.vi[k][j] as usize;
                if new_index[v] == u32::MAX {
                    new_index[v] = (out.len() / 3) as u32;
                    out.extend_from_slice(&positions[v].to_array());
                }
                b.vi[k][j] = new_index[v];
            }
        }
    }
    out.push(0.0);
    PageVec::from_vec(out)
}

/// A leaf block type the [`Packer`] fills.
pub(crate) trait Block: Copy {
    /// A block with no lane in use.
    const EMPTY: Self;
}

impl Block for TriBlock {
    /// Unused lanes hold zeros; callers mask them out by the leaf's lanes.
    const EMPTY: TriBlock = TriBlock { v: [[Vec4::ZERO; 3]; 3], prim: [0; 4] };
}

impl Block for IndexBlock {
    /// Unused lanes name vertex 0, which exists in any BVH with a block;
    /// callers mask them out by the leaf's lanes.
    const EMPTY: IndexBlock = IndexBlock { vi: [[0; 4]; 3], prim: [0; 4] };
}

/// Lane writer for [`TriBlock`]s: stores the vertices `triangle(prim)` of
/// triangle `prim` (one the build kept) in lane `j` of a block.
pub(crate) fn vertex_lanes(
    triangle: impl Fn(usize) -> Option<[Vec3; 3]> + Sync,
) -> impl Fn(&mut TriBlock, usize, u32) + Sync {
    move |b, j, prim| b.set(j, &triangle(prim as usize).expect("a triangle the build kept"), prim)
}

/// Lane writer for [`IndexBlock`]s (vertex indices).
pub(crate) fn index_lanes(indices: &[[u32; 3]]) -> impl Fn(&mut IndexBlock, usize, u32) + Sync + '_ {
    move |b, j, prim| b.set(j, indices[prim as usize], prim)
}

/// Packs leaves of one to four triangles into blocks, several small leaves
/// sharing one block (a leaf takes consecutive lanes of one block).
///
/// Best fit among the most recent open block of each free-lane count, so
/// leaves placed one after the other (siblings) mostly share blocks.
/// [`Packer::place`] only assigns lanes, in order; [`Packer::finish`] then
/// writes the triangles into the blocks in parallel.
pub(crate) struct Packer {
    /// The leaf slot of each lane of each block, [`UNUSED`] for none.
    lanes: PageVec<[u32; 4]>,
    /// `open[f]`: a block with `f` free lanes (the last ones).
    open: [Option<u32>; 4],
}

/// How many blocks ahead [`Packer::finish`] prefetches the triangles'
/// data (twice as far for a first stage, see there).
const AHEAD: usize = 8;

/// An unused lane in [`Packer::lanes`].
const UNUSED: u32 = u32::MAX;

impl Packer {
    /// Packer whose lane map is written into `room`, an empty vector with
    /// room for at most as many blocks as it will open (an upper bound
    /// costs only address space when mapped; a [`PageVec::recycle`]d
    /// mapping reuses pages already faulted in).
    pub fn new_in(room: PageVec<[u32; 4]>) -> Packer {
        debug_assert!(room.is_empty());
        Packer { lanes: room, open: [None; 4] }
    }

    /// Places the leaf of slots `first..first + count` (`1 <= count <= 4`);
    /// returns its block and lane mask.
    pub fn place(&mut self, first: u32, count: usize) -> (u32, u32) {
        debug_assert!((1..=4).contains(&count));
        let found = (count..4).find_map(|f| self.open[f].take().map(|b| (b, f)));
        let (b, free) = found.unwrap_or_else(|| {
            self.lanes.push([UNUSED; 4]);
            ((self.lanes.len() - 1) as u32, 4)
        });
        let lane0 = 4 - free;
        let lanes = &mut self.lanes[b as usize];
        for j in 0..count {
            lanes[lane0 + j] = first + j as u32;
        }
        if free > count {
            self.open[free - count] = Some(b);
        }
        (b, ((1u32 << count) - 1) << lane0)
    }

    /// The blocks, their lanes written by `set` (lane `j` of a block gets
    /// `set(block, j, prims[slot])` for the slot placed there; unused lanes
    /// stay as in [`Block::EMPTY`]), in parallel: the vertex reads are most
    /// of the packing's time. Written into `room` when it is a mapping large
    /// enough ([`PageVec::recycle`]), else into a fresh array.
    ///
    /// `ahead(prim, stage)` is called for the triangles of the blocks
    /// [`AHEAD`] (`stage` 1) and twice that (`stage` 0) places further on,
    /// to prefetch what `set` will read: its reads are gathers in leaf
    /// order, which on their own leave the loop waiting on each miss.
    pub fn finish<B: Block + Send + Sync>(
        self,
        prims: &[u32],
        set: impl Fn(&mut B, usize, u32) + Sync,
        ahead: impl Fn(u32, u8) + Sync,
        room: PageVec<u8>,
    ) -> PageVec<B> {
        let lanes = &self.lanes;
        room.recycle(lanes.len()).par_fill_in(lanes.len(), B::EMPTY, |b, block| {
            for (stage, d) in [(0, 2 * AHEAD), (1, AHEAD)] {
                if let Some(next) = lanes.get(b + d) {
                    for &slot in next {
                        if slot != UNUSED {
                            ahead(prims[slot as usize], stage);
                        }
                    }
                }
            }
            for (j, &slot) in lanes[b].iter().enumerate() {
                if slot != UNUSED {
                    set(block, j, prims[slot as usize]);
                }
            }
        })
    }
}
