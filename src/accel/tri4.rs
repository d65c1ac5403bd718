//! Leaf triangles in SIMD layout: the (at most [`super::MAX_LEAF`] = 4)
//! triangles of a leaf as one block, one triangle per lane.
//!
//! Traversal first runs the edge-function part of the watertight test on all
//! four lanes at once ([`WatertightRay::candidates4`]), which rejects most
//! triangles a ray passes by, and then runs the full scalar test only on the
//! lanes that survive. The SIMD pass performs exactly the scalar test's `f32`
//! operations, so the answers are bit-identical to testing every triangle
//! with the scalar test.

use crate::geometry::intersect::WatertightRay;
use crate::math::{Vec3, Vec4};

/// Up to four triangles, structure of arrays.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(16))]
pub(crate) struct TriBlock {
    /// `v[k][a]`: coordinate `a` of vertex `k`; lane `j` is triangle slot `first + j`.
    pub v: [[Vec4; 3]; 3],
    /// Slot (index into the BVH's leaf-ordered arrays) of lane 0.
    pub first: u32,
}

impl TriBlock {
    /// Block of `tris` (at most four), whose first triangle is slot `first`.
    /// Unused lanes hold zeros; callers mask them out by the leaf's count.
    pub fn new<'a>(tris: impl IntoIterator<Item = &'a [Vec3; 3]>, first: u32) -> TriBlock {
        let mut v = [[Vec4::ZERO; 3]; 3];
        for (j, t) in tris.into_iter().take(4).enumerate() {
            for (k, vk) in v.iter_mut().enumerate() {
                for (a, c) in vk.iter_mut().enumerate() {
                    c[j] = t[k][a];
                }
            }
        }
        TriBlock { v, first }
    }

    /// The vertices of lane `j`.
    #[inline(always)]
    pub fn tri(&self, j: usize) -> [Vec3; 3] {
        let v = &self.v;
        [0, 1, 2].map(|k| Vec3::new(v[k][0][j], v[k][1][j], v[k][2][j]))
    }

    /// Bit mask of the lanes among the first `count` that `wr` may hit: the
    /// others certainly miss.
    #[inline(always)]
    pub fn candidates<const K: usize>(&self, wr: &WatertightRay, count: u16) -> u32 {
        wr.candidates4::<K>(&self.v) & ((1u32 << count) - 1)
    }
}
