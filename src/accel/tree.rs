//! The BVH as an explicit tree of boxes, for algorithms that walk the
//! hierarchy itself instead of tracing rays through it: radiosity
//! clustering builds its volume hierarchy over the input patches with the
//! same binned-SAH builder as the ray-tracing BVH.

use super::build;
use crate::geometry::Aabb;
use std::ops::Range;

/// One node of a [`BoxTree`].
#[derive(Clone, Debug, PartialEq)]
pub struct BoxTreeNode {
    /// Bounds of everything below (padded outward by a few ulps).
    pub bounds: Aabb,
    /// The two children (node indices) of an interior node; `None` for a leaf.
    pub children: Option<[u32; 2]>,
    /// Slots of [`BoxTree::prims`] below this node (contiguous: a subtree's
    /// primitives are stored together).
    pub prims: Range<u32>,
}

/// A binned-SAH hierarchy over boxes; node 0 is the root, children come
/// after their parent (pre-order).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoxTree {
    /// Nodes in pre-order.
    pub nodes: Vec<BoxTreeNode>,
    /// Caller's box index of each primitive slot.
    pub prims: Vec<u32>,
}

impl BoxTree {
    /// Builds the tree over `boxes`; empty or non-finite boxes are left out.
    /// Deterministic for any number of threads (as the BVH build is).
    pub fn build(boxes: &[Aabb]) -> BoxTree {
        let (flat, prims, _) = build::build_boxes(boxes);
        let mut nodes = Vec::with_capacity(flat.len());
        if !flat.is_empty() {
            convert(&flat, 0, &mut nodes);
        }
        BoxTree { nodes, prims }
    }
}

/// Appends flattened node `i` and its subtree in pre-order; returns its index.
/// Depth is bounded by the builder's depth limit.
fn convert(flat: &[super::Node], i: usize, out: &mut Vec<BoxTreeNode>) -> u32 {
    let n = &flat[i];
    let bounds = Aabb { min: n.lo.truncate(), max: n.hi.truncate() };
    let me = out.len() as u32;
    if n.count() > 0 {
        let first = n.offset();
        out.push(BoxTreeNode { bounds, children: None, prims: first..first + n.count() as u32 });
        return me;
    }
    out.push(BoxTreeNode { bounds, children: None, prims: 0..0 });
    let a = convert(flat, i + 1, out);
    let b = convert(flat, n.offset() as usize, out);
    let prims = out[a as usize].prims.start.min(out[b as usize].prims.start)
        ..out[a as usize].prims.end.max(out[b as usize].prims.end);
    out[me as usize].children = Some([a, b]);
    out[me as usize].prims = prims;
    me
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

    #[test]
    fn every_box_once_and_subtrees_contiguous() {
        let boxes: Vec<Aabb> = (0..1000)
            .map(|i| {
                let p = Vec3::new((i % 10) as f32, ((i / 10) % 10) as f32, (i / 100) as f32);
                Aabb { min: p, max: p + Vec3::splat(0.5) }
            })
            .collect();
        let t = BoxTree::build(&boxes);
        let mut seen = t.prims.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..1000).collect::<Vec<u32>>());
        assert_eq!(t.nodes[0].prims, 0..1000);
        for n in &t.nodes {
            if let Some([a, b]) = n.children {
                let (a, b) = (&t.nodes[a as usize], &t.nodes[b as usize]);
                assert_eq!(a.prims.end, b.prims.start);
                assert_eq!((a.prims.start, b.prims.end), (n.prims.start, n.prims.end));
            }
            for &p in &t.prims[n.prims.start as usize..n.prims.end as usize] {
                let bx = &boxes[p as usize];
                assert!(n.bounds.min.cmple(bx.min).all() && bx.max.cmple(n.bounds.max).all());
            }
        }
    }
}
