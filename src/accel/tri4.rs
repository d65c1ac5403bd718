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
    /// Unused lanes hold zeros; callers mask them out by the leaf's lanes.
    const EMPTY: TriBlock = TriBlock { v: [[Vec4::ZERO; 3]; 3], prim: [0; 4] };

    /// Stores triangle `t` (the caller's index `prim`) in lane `j`.
    fn set(&mut self, j: usize, t: &[Vec3; 3], prim: u32) {
        for (k, vk) in self.v.iter_mut().enumerate() {
            for (a, c) in vk.iter_mut().enumerate() {
                c[j] = t[k][a];
            }
        }
        self.prim[j] = prim;
    }

    /// Bit mask of the lanes among `mask` that `wr` may hit (the others
    /// certainly miss), and the sheared lanes that finish the test
    /// ([`WatertightRay::hit_lane`]).
    #[inline(always)]
    pub fn candidates<const K: usize>(&self, wr: &WatertightRay, mask: u32) -> (u32, Sheared4) {
        let (m, sheared) = wr.candidates4::<K>(&self.v);
        (m & mask, sheared)
    }
}

/// Packs leaves of one to four triangles into blocks, several small leaves
/// sharing one block (a leaf takes consecutive lanes of one block).
///
/// Best fit among the most recent open block of each free-lane count, so
/// leaves placed one after the other (siblings) mostly share blocks.
pub(crate) struct Packer<'a> {
    triangles: &'a [[Vec3; 3]],
    prims: &'a [u32],
    blocks: PageVec<TriBlock>,
    /// `open[f]`: a block with `f` free lanes (the last ones).
    open: [Option<u32>; 4],
}

impl<'a> Packer<'a> {
    /// Packer over the caller's `triangles`, with leaf slots mapped to them
    /// by `prims`; `capacity` bounds the block count (an upper bound costs
    /// only address space: the blocks are in huge pages when many, see
    /// [`super::pages`]).
    pub fn new(triangles: &'a [[Vec3; 3]], prims: &'a [u32], capacity: usize) -> Packer<'a> {
        Packer { triangles, prims, blocks: PageVec::with_capacity(capacity), open: [None; 4] }
    }

    /// Places the leaf of slots `first..first + count` (`1 <= count <= 4`);
    /// returns its block and lane mask.
    pub fn place(&mut self, first: u32, count: usize) -> (u32, u32) {
        debug_assert!((1..=4).contains(&count));
        let found = (count..4).find_map(|f| self.open[f].take().map(|b| (b, f)));
        let (b, free) = found.unwrap_or_else(|| {
            self.blocks.push(TriBlock::EMPTY);
            ((self.blocks.len() - 1) as u32, 4)
        });
        let lane0 = 4 - free;
        let block = &mut self.blocks[b as usize];
        for j in 0..count {
            let prim = self.prims[first as usize + j];
            block.set(lane0 + j, &self.triangles[prim as usize], prim);
        }
        if free > count {
            self.open[free - count] = Some(b);
        }
        (b, ((1u32 << count) - 1) << lane0)
    }

    /// The blocks.
    pub fn finish(mut self) -> PageVec<TriBlock> {
        self.blocks.shrink_to_fit();
        self.blocks
    }
}
