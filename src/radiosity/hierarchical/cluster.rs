//! Clustering for hierarchical radiosity (Smits, Arvo & Greenberg 1994;
//! Sillion 1995).
//!
//! Without clusters, hierarchical radiosity starts by linking every pair of
//! the `s` input patches: O(s²) links before any refinement. Here a volume
//! hierarchy over the patches (the BVH's binned-SAH builder, [`BoxTree`])
//! adds **cluster** nodes above the patch quadtrees, and the solve starts
//! from one link, the root cluster to itself. Cluster links are refined
//! top-down, recursively in one pass, on a conservative bound of what they
//! carry, `ρ_max · B_src · A_src / (π d²)` with `d` the gap between the two
//! bounding spheres (cos ≤ 1 at both ends): two clusters that are far apart
//! or dark keep one link, so the links grow about as `s log s`.
//!
//! A kept cluster link carries a form factor estimated by Monte Carlo over
//! point pairs drawn by area on the contents at both ends, with the real
//! cosines and shadow rays: the source side is non-isotropic (each patch
//! emits along its own normal), the receiver's gather is spread evenly over
//! its contents, and the bound keeps that error under `ε`.
//!
//! Cluster ids carry [`CLUSTER`] so that links, radiances and gathers can
//! address clusters and quadtree nodes alike.

use super::link::{Link, LinkContext};
use super::tree::Hierarchy;
use crate::accel::BoxTree;
use crate::geometry::intersect::spawn_ray_to;
use crate::geometry::Aabb;
use crate::math::Vec3;
use crate::sampler::mix64;
use crate::spectrum::Rgb;
use std::ops::Range;

/// Bit set in the id of a cluster (ids without it are quadtree nodes).
pub const CLUSTER: u32 = 1 << 31;

/// True when `id` names a cluster.
#[inline]
pub fn is_cluster(id: u32) -> bool {
    id & CLUSTER != 0
}

/// Shadow-ray point pairs per cluster link.
const CLUSTER_RAYS: u32 = 16;

/// A node of the volume hierarchy over the input patches.
#[derive(Clone, Debug)]
pub struct Cluster {
    /// Centre of the bounding sphere (the box centre).
    pub center: Vec3,
    /// Radius of the bounding sphere.
    pub radius: f32,
    /// Free area of the patches inside.
    pub area: f32,
    /// Largest reflectance component inside (for the error bound).
    pub rho: f32,
    /// Children (cluster or node ids) in `Clusters::children`.
    pub children: Range<u32>,
    /// The patches inside: slots of `Clusters::items`.
    pub items: Range<u32>,
    /// Depth below the root cluster.
    pub level: u8,
}

/// The volume hierarchy; cluster 0 is the root and children come after
/// their parents.
#[derive(Clone, Debug, Default)]
pub struct Clusters {
    /// The clusters, in pre-order.
    pub clusters: Vec<Cluster>,
    /// Child ids of every cluster.
    pub children: Vec<u32>,
    /// Quadtree nodes (the free frontier) in hierarchy order.
    pub items: Vec<u32>,
    /// Prefix sums of the items' areas (one more entry than items), for
    /// drawing points by area.
    pub prefix: Vec<f64>,
}

impl Clusters {
    /// Builds the hierarchy over the quadtree nodes `frontier` (the free
    /// nodes nearest the patch roots). `None` with fewer than two nodes.
    pub fn build(h: &Hierarchy, frontier: &[u32]) -> Option<Clusters> {
        if frontier.len() < 2 {
            return None;
        }
        let boxes: Vec<Aabb> = frontier
            .iter()
            .map(|&i| {
                let n = &h.nodes[i as usize];
                let mut b = Aabb::EMPTY;
                for &c in n.polygon() {
                    b = Aabb { min: b.min.min(c), max: b.max.max(c) };
                }
                b
            })
            .collect();
        let tree = BoxTree::build(&boxes);
        let items: Vec<u32> = tree.prims.iter().map(|&k| frontier[k as usize]).collect();
        let mut prefix = Vec::with_capacity(items.len() + 1);
        let mut acc = 0.0f64;
        prefix.push(0.0);
        for &i in &items {
            acc += h.nodes[i as usize].area as f64;
            prefix.push(acc);
        }
        let mut out = Clusters { clusters: Vec::new(), children: Vec::new(), items, prefix };
        let root = out.add(h, &tree, 0, 0);
        debug_assert!(root == CLUSTER);
        Some(out)
    }

    /// Adds tree node `t` (and its subtree) and returns its id: a cluster,
    /// or the item itself for a leaf holding one patch.
    fn add(&mut self, h: &Hierarchy, tree: &BoxTree, t: u32, level: u8) -> u32 {
        let node = &tree.nodes[t as usize];
        if node.children.is_none() && node.prims.len() == 1 {
            return self.items[node.prims.start as usize];
        }
        let k = self.clusters.len() as u32;
        let items = node.prims.clone();
        let (center, radius) = {
            let b = node.bounds;
            (0.5 * (b.min + b.max), 0.5 * (b.max - b.min).length())
        };
        let area = (self.prefix[items.end as usize] - self.prefix[items.start as usize]) as f32;
        let rho = self.items[items.start as usize..items.end as usize]
            .iter()
            .map(|&i| h.reflectance[h.nodes[i as usize].patch as usize].max_component())
            .fold(0.0f32, f32::max);
        self.clusters.push(Cluster { center, radius, area, rho, children: 0..0, items, level });
        let ids: Vec<u32> = match node.children {
            Some([a, b]) => vec![self.add(h, tree, a, level + 1), self.add(h, tree, b, level + 1)],
            None => node.prims.clone().map(|p| self.items[p as usize]).collect(),
        };
        let start = self.children.len() as u32;
        self.children.extend(ids);
        self.clusters[k as usize].children = start..self.children.len() as u32;
        k | CLUSTER
    }

    /// The cluster of id `id` (which must carry [`CLUSTER`]).
    #[inline]
    pub fn get(&self, id: u32) -> &Cluster {
        &self.clusters[(id & !CLUSTER) as usize]
    }

    /// Child ids of cluster `id`.
    #[inline]
    pub fn children_of(&self, id: u32) -> &[u32] {
        let r = &self.get(id).children;
        &self.children[r.start as usize..r.end as usize]
    }

    /// Memory held, in bytes.
    pub fn memory_bytes(&self) -> usize {
        self.clusters.len() * std::mem::size_of::<Cluster>() + (self.children.len() + self.items.len()) * 4
    }
}

/// Bounding sphere (centre, radius), area and largest reflectance of any
/// link end.
fn extent(h: &Hierarchy, id: u32) -> (Vec3, f32, f32, f32) {
    if is_cluster(id) {
        let c = h.clusters.get(id);
        (c.center, c.radius, c.area, c.rho)
    } else {
        let n = &h.nodes[id as usize];
        let r = n.polygon().iter().map(|p| p.distance(n.center)).fold(0.0f32, f32::max);
        (n.center, r, n.area, h.reflectance[n.patch as usize].max_component())
    }
}

/// Upper bound on the form factor between two link ends (cos ≤ 1, the
/// nearest points of the bounding spheres); infinite when they overlap.
pub(super) fn factor_bound(h: &Hierarchy, recv: u32, src: u32) -> f32 {
    let (cr, rr, _, _) = extent(h, recv);
    let (cs, rs, area_s, _) = extent(h, src);
    let d = cr.distance(cs) - rr - rs;
    if recv == src || !(d > 0.0) {
        return f32::INFINITY;
    }
    (area_s / (std::f32::consts::PI * d * d)).min(1.0)
}

/// How to refine a link with a cluster at one end.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum ClusterSplit {
    Keep,
    Receiver,
    Source,
    /// A cluster's self-link: every ordered pair of its children.
    Both,
}

/// The clustering oracle: keep the link when its bound
/// `ρ_max · B_src · F_bound` is at most `epsilon`, else split the cluster
/// end with the larger bounding sphere.
pub(super) fn cluster_oracle(h: &Hierarchy, recv: u32, src: u32, b_src: f32, epsilon: f32) -> ClusterSplit {
    if recv == src {
        return ClusterSplit::Both;
    }
    let fb = factor_bound(h, recv, src);
    let (_, rr, _, rho) = extent(h, recv);
    let (_, rs, _, _) = extent(h, src);
    let carries = if fb.is_infinite() { f32::INFINITY } else { rho * b_src * fb };
    if carries <= epsilon {
        return ClusterSplit::Keep;
    }
    match (is_cluster(recv), is_cluster(src)) {
        (true, true) if rr >= rs => ClusterSplit::Receiver,
        (true, false) => ClusterSplit::Receiver,
        _ => ClusterSplit::Source,
    }
}

impl LinkContext<'_> {
    /// A point drawn by area on link end `id` (a cluster's patches, or a
    /// node) from two uniform numbers and a third for the patch choice,
    /// with its normal.
    fn sample_end(&self, id: u32, u: f32, v: f32, w: f64) -> (Vec3, Vec3) {
        let h = self.h;
        let node = if is_cluster(id) {
            let c = h.clusters.get(id);
            let (lo, hi) = (h.clusters.prefix[c.items.start as usize], h.clusters.prefix[c.items.end as usize]);
            let target = lo + w * (hi - lo);
            // Last item whose prefix is at most the target.
            let slots = &h.clusters.prefix[c.items.start as usize..c.items.end as usize];
            let k = slots.partition_point(|&p| p <= target).saturating_sub(1);
            h.clusters.items[c.items.start as usize + k]
        } else {
            id
        };
        let n = &h.nodes[node as usize];
        (n.point_at(u, v), n.normal)
    }

    /// The link from `src` to `recv` where one end is a cluster: the form
    /// factor `F = A_src · E[cos θ cos θ' V / (π r²)]` over point pairs drawn
    /// by area on both ends, with shadow rays. `fu` keeps the bound the
    /// oracle used.
    pub fn cluster_link(&self, recv: u32, src: u32) -> Link {
        let (_, _, area_s, _) = extent(self.h, src);
        let key = mix64(self.seed ^ 0xc1u64 ^ mix64(((recv as u64) << 32) | src as u64));
        let unit = |h: u64| (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32);
        let unit64 = |h: u64| (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        let mut sum = 0.0f64;
        for k in 0..CLUSTER_RAYS {
            let (h0, h1, h2) =
                (mix64(key ^ k as u64), mix64(key ^ (k as u64 + 0x100)), mix64(key ^ (k as u64 + 0x200)));
            // Stratified choice of patch at each end.
            let strat = |h: u64| (k as f64 + unit64(h)) / CLUSTER_RAYS as f64;
            let (x, nx) = self.sample_end(recv, unit(h0), unit(h0 << 24), strat(h2));
            let (y, ny) = self.sample_end(src, unit(h1), unit(h1 << 24), unit64(mix64(h2)));
            let d = y - x;
            let d2 = d.length_squared();
            if !(d2 > 0.0) {
                continue;
            }
            let (cx, cy) = (nx.dot(d), -ny.dot(d));
            if cx <= 0.0 || cy <= 0.0 {
                continue;
            }
            let (ray, t_max) = spawn_ray_to(x, nx, y, ny);
            if self.occ.occluded(&ray, t_max) {
                continue;
            }
            sum += (cx * cy / (d2 * d2)) as f64;
        }
        let f = (area_s as f64 * sum / (CLUSTER_RAYS as f64 * std::f64::consts::PI)).min(1.0) as f32;
        Link { recv, src, f, v: 1.0, fu: factor_bound(self.h, recv, src), df: 0.0 }
    }
}

/// Radiance of link end `id`.
#[inline]
pub(super) fn radiance_of(b: &[Rgb], bc: &[Rgb], id: u32) -> Rgb {
    if is_cluster(id) {
        bc[(id & !CLUSTER) as usize]
    } else {
        b[id as usize]
    }
}

/// Pushes the radiance gathered by clusters (`gathered_c`, by cluster index)
/// down to the quadtree nodes they contain, adding it to `gathered`.
pub(super) fn push_clusters(c: &Clusters, gathered_c: &mut [Rgb], gathered: &mut [Rgb]) {
    for k in 0..c.clusters.len() {
        let g = gathered_c[k];
        if g == Rgb::ZERO {
            continue;
        }
        for &child in c.children_of(k as u32 | CLUSTER) {
            if is_cluster(child) {
                gathered_c[(child & !CLUSTER) as usize] += g;
            } else {
                gathered[child as usize] += g;
            }
        }
    }
}

/// Area-weighted radiance of every cluster from its contents' radiance.
pub(super) fn pull_clusters(h: &Hierarchy, b: &[Rgb], out: &mut Vec<Rgb>) {
    let c = &h.clusters;
    out.clear();
    out.resize(c.clusters.len(), Rgb::ZERO);
    for k in (0..c.clusters.len()).rev() {
        let mut acc = Rgb::ZERO;
        for &child in c.children_of(k as u32 | CLUSTER) {
            let (v, a) = if is_cluster(child) {
                (out[(child & !CLUSTER) as usize], c.get(child).area)
            } else {
                (b[child as usize], h.nodes[child as usize].area)
            };
            acc += v * a;
        }
        let area = c.clusters[k].area;
        out[k] = if area > 0.0 { acc * (1.0 / area) } else { Rgb::ZERO };
    }
}

/// Refines one link with a cluster end recursively: kept links (the old
/// one if `old` still passes, else a fresh estimate) and the surface links
/// reached by splitting go to `out`. Returns whether anything was split.
#[allow(clippy::too_many_arguments)]
pub(super) fn refine_cluster_link(
    ctx: &LinkContext,
    b: &[Rgb],
    bc: &[Rgb],
    recv: u32,
    src: u32,
    old: Option<&Link>,
    epsilon: f32,
    out: &mut Vec<Link>,
) -> bool {
    let h = ctx.h;
    if !is_cluster(recv) && !is_cluster(src) {
        out.extend(ctx.link(recv, src));
        return true;
    }
    let split = cluster_oracle(h, recv, src, radiance_of(b, bc, src).max_component(), epsilon);
    // A cluster's children, or a node itself.
    let one = [recv, src];
    let ends = |k: usize| -> &[u32] {
        let id = one[k];
        if is_cluster(id) {
            h.clusters.children_of(id)
        } else {
            &one[k..k + 1]
        }
    };
    match split {
        ClusterSplit::Keep => {
            out.push(match old {
                Some(l) => *l,
                None => ctx.cluster_link(recv, src),
            });
            return false;
        }
        ClusterSplit::Both => {
            let kids = ends(0);
            for &r in kids {
                for &s in kids {
                    refine_cluster_link(ctx, b, bc, r, s, None, epsilon, out);
                }
            }
        }
        ClusterSplit::Receiver => {
            for &r in ends(0) {
                refine_cluster_link(ctx, b, bc, r, src, None, epsilon, out);
            }
        }
        ClusterSplit::Source => {
            for &s in ends(1) {
                refine_cluster_link(ctx, b, bc, recv, s, None, epsilon, out);
            }
        }
    }
    true
}
