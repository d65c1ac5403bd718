//! The builder's output ([`Tree`]) and the windows of it that the
//! recursion writes ([`Out`]), so that two subtrees can be written at once
//! at places chosen before either is built.

use crate::accel::pages::PageVec;
use crate::accel::wide::Plan;
use crate::accel::Node;

/// The builder's output: binary nodes in depth-first order and, for
/// triangles (`MERGE`), the wide collapse's plan of each node (computed as
/// the build finishes the node; empty for boxes).
pub(crate) struct Tree {
    /// The binary nodes. With `MERGE`, the root's second child sits where
    /// it was placed before its first child was built (see
    /// `build::build_children_par`): the slots between are unused zeros, reached
    /// by no link.
    pub(crate) nodes: PageVec<Node>,
    /// `plans[i]`: the plan of `nodes[i]` (see [`Plan::interior`]).
    pub(crate) plans: PageVec<Plan>,
    /// The number of nodes made (`nodes.len()` less the unused slots).
    pub(crate) count: usize,
    /// SAH cost of the tree (see [`crate::accel::Bvh::sah_cost`]), summed as the
    /// build makes the nodes (`MERGE` only; else 0).
    pub(crate) sah: f32,
    /// The references' buffer, dead once the tree is built, for the caller
    /// to [`PageVec::recycle`] (empty when there was none to give).
    pub(crate) spare: PageVec<u8>,
}

impl Tree {
    /// An empty tree with slots for the nodes over `refs` references:
    /// `2 refs - 1`, the most a binary tree over them can have, as zeros
    /// that cost address space only until written ([`PageVec::zeroed`]).
    pub(super) fn for_refs<const MERGE: bool>(refs: usize) -> Tree {
        let cap = (2 * refs).saturating_sub(1);
        Tree {
            nodes: PageVec::zeroed(cap),
            plans: PageVec::zeroed(if MERGE { cap } else { 0 }),
            count: 0,
            sah: 0.0,
            spare: PageVec::default(),
        }
    }
    /// All of the tree's slots, as the window a build writes.
    pub(super) fn out(&mut self) -> Out<'_> {
        Out { nodes: &mut self.nodes, plans: &mut self.plans, base: 0, used: 0, unused: 0 }
    }
    /// Keeps the slots a finished build's window used (`out.used`, of which
    /// `out.unused` were skipped) and counts the nodes.
    pub(super) fn finish(&mut self, used: usize, unused: usize) {
        self.nodes.truncate(used);
        self.plans.truncate(used);
        self.count = used - unused;
    }
}

/// Where `build::build_rec` appends its nodes: a window of a [`Tree`]'s slots,
/// which starts at index `base` of the tree and holds at least `2 n - 1`
/// slots for a subtree over `n` references.
///
/// Aligned to two cache lines: the root's two windows sit side by side on
/// its stack while two threads push through them, and sharing a line made
/// every push a cache-line transfer (two-thread sphere builds took
/// 172–179 ms instead of 153–156).
#[repr(align(128))]
pub(crate) struct Out<'a> {
    nodes: &'a mut [Node],
    /// The same slots' plans (empty without `MERGE`).
    plans: &'a mut [Plan],
    pub(super) base: usize,
    /// Slots used from the window's start (written, or skipped).
    pub(super) used: usize,
    /// Of those, the slots skipped by [`Out::split`]s: never written.
    pub(super) unused: usize,
}

impl Out<'_> {
    /// The tree index of the next node.
    #[inline(always)]
    pub(super) fn next(&self) -> usize {
        self.base + self.used
    }
    #[inline(always)]
    pub(super) fn push(&mut self, n: Node) {
        self.nodes[self.used] = n;
        self.used += 1;
    }
    /// Node `i` (a tree index inside the window).
    #[inline(always)]
    pub(super) fn node(&mut self, i: usize) -> &mut Node {
        &mut self.nodes[i - self.base]
    }
    #[inline(always)]
    pub(super) fn set_plan(&mut self, i: usize, p: Plan) {
        self.plans[i - self.base] = p;
    }
    /// The unwritten rest of the window as two windows: its next `first`
    /// slots and the others. Once both are built, [`Out::join`] takes
    /// their slots back.
    pub(super) fn split(&mut self, first: usize) -> (Out<'_>, Out<'_>) {
        let at = self.used;
        let (ln, rn) = self.nodes[at..].split_at_mut(first);
        let start = at.min(self.plans.len());
        let plans = &mut self.plans[start..];
        let (lp, rp) = plans.split_at_mut(first.min(plans.len()));
        let base = self.base + at;
        (
            Out { nodes: ln, plans: lp, base, used: 0, unused: 0 },
            Out { nodes: rn, plans: rp, base: base + first, used: 0, unused: 0 },
        )
    }
    /// Takes back the slots of the two windows of a [`Out::split`] at
    /// `first` (`lo`'s `used` and `unused`, `ro`'s): the part of the first
    /// `first` slots that `lo` left unused is skipped.
    pub(super) fn join(
        &mut self,
        first: usize,
        (lo_used, lo_unused): (usize, usize),
        (ro_used, ro_unused): (usize, usize),
    ) {
        self.used += first + ro_used;
        self.unused += (first - lo_used) + lo_unused + ro_unused;
    }
}
