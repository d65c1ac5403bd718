//! The triangle BVH's traversal layout: a 4-wide BVH collapsed from the
//! binary build.
//!
//! Each node holds the boxes of up to four children as structure of arrays
//! (one SIMD slab test covers all four) and fills two cache lines. A
//! collapsed node replaces up to three levels of the binary tree, so a ray
//! runs far fewer node steps: on the Cornell box a closest-hit query visited
//! about ten binary pair nodes.
//!
//! The collapse repeatedly opens the interior child with the largest surface
//! area until a node has four children (or only leaves are left); small
//! coherent subtrees (at most four triangles) become single leaves.

use super::{Node, RayBoxes};
use crate::math::Vec4;

/// Number of children of a wide node.
pub(crate) const WIDTH: usize = 4;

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

/// A 4-wide node: per-axis child boxes, child references and a child mask.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct WideNode {
    /// Lower corners, `lo[axis]` lane `k` = child `k`.
    lo: [Vec4; 3],
    /// Upper corners.
    hi: [Vec4; 3],
    /// Interior: wide-node index. Leaf: payload ([`collapse`]: the first
    /// triangle slot; the BVH then stores the triangle block).
    pub index: [u32; WIDTH],
    /// 0 for an interior child, else the leaf's triangle count
    /// ([`collapse`]; the BVH then stores the leaf's lane mask in its block).
    pub count: [u8; WIDTH],
    /// Bit `k` set when child `k` exists.
    valid: u32,
}

const _: () = assert!(std::mem::size_of::<WideNode>() == 128);

impl Default for WideNode {
    fn default() -> WideNode {
        WideNode { lo: [Vec4::ZERO; 3], hi: [Vec4::ZERO; 3], index: [0; WIDTH], count: [0; WIDTH], valid: 0 }
    }
}

impl WideNode {
    /// Slab test of the children: a bit mask of the children the ray may
    /// enter within `(0, t_max)`, and their entry distances. Conservative in
    /// the same way as [`super::pair::PairNode::hits`].
    #[inline(always)]
    pub fn hits(&self, rb: &RayBoxes, t_max: f32, scale: f32) -> (u32, Vec4) {
        let o = rb.o;
        let inv = rb.inv_d;
        let (ox, oy, oz) = (Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z));
        let (ix, iy, iz) = (Vec4::splat(inv.x), Vec4::splat(inv.y), Vec4::splat(inv.z));
        let (ax, bx) = ((self.lo[0] - ox) * ix, (self.hi[0] - ox) * ix);
        let (ay, by) = ((self.lo[1] - oy) * iy, (self.hi[1] - oy) * iy);
        let (az, bz) = ((self.lo[2] - oz) * iz, (self.hi[2] - oz) * iz);
        let near = ax.min(bx).max(ay.min(by)).max(az.min(bz)).max(Vec4::ZERO);
        let far = ax.max(bx).min(ay.max(by)).min(az.max(bz)).min(Vec4::splat(t_max)) * scale;
        (near.cmple(far).bitmask() & self.valid, near)
    }
}

/// Surface area of a binary node's box (the collapse heuristic).
fn area(n: &Node) -> f32 {
    let d = n.hi.truncate() - n.lo.truncate();
    d.x * d.y + d.y * d.z + d.z * d.x
}

/// Collapses the depth-first binary layout into wide nodes. Leaf children
/// get `index` = the binary leaf's offset (first triangle) and their count;
/// returns the nodes and, when the whole tree is a single leaf, that leaf as
/// `(offset, count)`.
pub(crate) fn collapse(nodes: &[Node]) -> (Vec<WideNode>, Option<(u32, u32)>) {
    if nodes.is_empty() {
        return (Vec::new(), None);
    }
    // Triangles below each node (children come after their parent).
    let mut below = vec![0u32; nodes.len()];
    let mut leaf_area = vec![0f32; nodes.len()];
    for i in (0..nodes.len()).rev() {
        let n = &nodes[i];
        if n.count() > 0 {
            below[i] = n.count() as u32;
            leaf_area[i] = area(n);
        } else {
            let o = n.offset() as usize;
            below[i] = below[i + 1] + below[o];
            leaf_area[i] = leaf_area[i + 1] + leaf_area[o];
        }
    }
    // A small, coherent subtree is one leaf (see MERGE_LEAF); its triangles
    // are contiguous slots starting at its leftmost leaf.
    let is_leaf = |c: usize| {
        nodes[c].count() > 0 || (below[c] as usize <= MERGE_LEAF && leaf_area[c] >= MERGE_AREA_RATIO * area(&nodes[c]))
    };
    let as_leaf = |c: usize| {
        is_leaf(c).then(|| {
            let mut f = c;
            while nodes[f].count() == 0 {
                f += 1;
            }
            (nodes[f].offset(), below[c])
        })
    };
    if let Some(leaf) = as_leaf(0) {
        return (Vec::new(), Some(leaf));
    }
    let mut wide = vec![WideNode::default()];
    // (binary interior node, wide slot to fill)
    let mut stack = vec![(0usize, 0usize)];
    while let Some((b, slot)) = stack.pop() {
        let n = &nodes[b];
        let mut kids = [b + 1, n.offset() as usize, 0, 0];
        let mut len = 2;
        while len < WIDTH {
            // Open the interior child with the largest area (the last of
            // equal ones, as `Iterator::max_by` picks).
            let mut best: Option<(usize, f32)> = None;
            for (k, &c) in kids[..len].iter().enumerate() {
                if !is_leaf(c) {
                    let a = area(&nodes[c]);
                    if best.is_none_or(|(_, ba)| a.total_cmp(&ba).is_ge()) {
                        best = Some((k, a));
                    }
                }
            }
            let Some((k, _)) = best else { break };
            let c = kids[k];
            kids.copy_within(k + 1..len, k + 2);
            kids[k] = c + 1;
            kids[k + 1] = nodes[c].offset() as usize;
            len += 1;
        }
        let kids = &kids[..len];
        let mut w = WideNode::default();
        let (mut lo, mut hi) = ([[0.0f32; WIDTH]; 3], [[0.0f32; WIDTH]; 3]);
        for (k, &c) in kids.iter().enumerate() {
            let cn = &nodes[c];
            for a in 0..3 {
                lo[a][k] = cn.lo[a];
                hi[a][k] = cn.hi[a];
            }
            w.valid |= 1 << k;
            if let Some((first, count)) = as_leaf(c) {
                w.index[k] = first;
                w.count[k] = count as u8;
            } else {
                w.index[k] = wide.len() as u32;
                wide.push(WideNode::default());
                stack.push((c, w.index[k] as usize));
            }
        }
        w.lo = lo.map(Vec4::from_array);
        w.hi = hi.map(Vec4::from_array);
        wide[slot] = w;
    }
    (wide, None)
}
