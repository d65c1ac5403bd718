//! The traversal layout of [`super::BoxBvh`] (the triangle BVH uses the
//! 4-wide layout of [`super::wide`]): each interior node stores the boxes of
//! *both* children in one 64-byte cache line.
//!
//! Profiling the binary layout (one box per node) on a million-triangle mesh
//! showed more than half the closest-hit time waiting on node loads, many of
//! them for nodes whose box the ray then missed. With the children's boxes
//! in the parent, a ray tests both children with one SIMD pass over one
//! cache line and only ever loads nodes it enters.

use super::{Node, RayBoxes};
use crate::math::Vec4;
use glam::Vec4Swizzles;

/// Reference to a child: an interior pair node, or a leaf's triangle range.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct ChildRef {
    /// Pair-node index (interior) or leaf payload: the first primitive
    /// ([`super::BoxBvh`]) or the triangle block ([`super::Bvh`]).
    pub index: u32,
    /// Triangle count (leaf), 0 for an interior child.
    pub count: u16,
    /// The parent's split axis (kept in `child[0]`; packing it here keeps
    /// [`PairNode`] at 64 bytes).
    pub axis: u16,
}

/// Two children's boxes, laid out per axis as `(min₀, min₁, max₀, max₁)`:
/// exactly one 64-byte cache line.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct PairNode {
    x: Vec4,
    y: Vec4,
    z: Vec4,
    /// The two children (`child[0].axis` is the split axis).
    pub child: [ChildRef; 2],
}

const _: () = assert!(std::mem::size_of::<PairNode>() == 64);

impl PairNode {
    /// Split axis (for front-to-back order).
    #[inline(always)]
    pub fn axis(&self) -> u32 {
        self.child[0].axis as u32
    }

    /// Slab test of both children; returns `(hit₀, hit₁, t_near₀, t_near₁)`.
    #[inline(always)]
    pub fn hits(&self, rb: &RayBoxes, t_max: f32, scale: f32) -> (bool, bool, f32, f32) {
        let o = rb.o;
        let inv = rb.inv_d;
        let tx = (self.x - Vec4::splat(o.x)) * Vec4::splat(inv.x);
        let ty = (self.y - Vec4::splat(o.y)) * Vec4::splat(inv.y);
        let tz = (self.z - Vec4::splat(o.z)) * Vec4::splat(inv.z);
        // Lanes 0,1: near distances of child 0,1; lanes 2,3 mirror them.
        let near = tx.min(tx.zwxy()).max(ty.min(ty.zwxy())).max(tz.min(tz.zwxy())).max(Vec4::ZERO);
        let far = tx.max(tx.zwxy()).min(ty.max(ty.zwxy())).min(tz.max(tz.zwxy())).min(Vec4::splat(t_max)) * scale;
        (near.x <= far.x, near.y <= far.y, near.x, near.y)
    }
}

/// Converts the depth-first binary layout into pair nodes. Returns the pair
/// nodes and, when the whole tree is a single leaf, that leaf.
pub(crate) fn convert(nodes: &[Node]) -> (Vec<PairNode>, Option<ChildRef>) {
    if nodes.is_empty() {
        return (Vec::new(), None);
    }
    if nodes[0].count() > 0 {
        return (Vec::new(), Some(ChildRef { index: nodes[0].offset(), count: nodes[0].count() as u16, axis: 0 }));
    }
    let interior = nodes.iter().filter(|n| n.count() == 0).count();
    let mut pairs = Vec::with_capacity(interior);
    // Depth-first, iterative: (binary node index, pair slot to fill).
    let mut stack = vec![0usize];
    let mut slot_of = vec![u32::MAX; nodes.len()];
    slot_of[0] = 0;
    pairs.push(PairNode::default());
    while let Some(b) = stack.pop() {
        let n = &nodes[b];
        let me = slot_of[b] as usize;
        let kids = [b + 1, n.offset() as usize];
        let mut p = PairNode::default();
        let (mut lo, mut hi) = ([[0.0f32; 2]; 3], [[0.0f32; 2]; 3]);
        for (k, &c) in kids.iter().enumerate() {
            let cn = &nodes[c];
            for a in 0..3 {
                lo[a][k] = cn.lo[a];
                hi[a][k] = cn.hi[a];
            }
            p.child[k] = if cn.count() > 0 {
                ChildRef { index: cn.offset(), count: cn.count() as u16, axis: 0 }
            } else {
                let s = pairs.len() as u32;
                pairs.push(PairNode::default());
                slot_of[c] = s;
                stack.push(c);
                ChildRef { index: s, count: 0, axis: 0 }
            };
        }
        p.child[0].axis = n.axis() as u16;
        p.x = Vec4::new(lo[0][0], lo[0][1], hi[0][0], hi[0][1]);
        p.y = Vec4::new(lo[1][0], lo[1][1], hi[1][0], hi[1][1]);
        p.z = Vec4::new(lo[2][0], lo[2][1], hi[2][0], hi[2][1]);
        pairs[me] = p;
    }
    (pairs, None)
}
