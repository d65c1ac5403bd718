//! Links of hierarchical radiosity: a form factor with its visibility between
//! two nodes, and the refinement oracle that decides whether to split them.

use super::occluders::Occluders;
use super::tree::{Hierarchy, Node};
use crate::geometry::intersect::spawn_ray_to;
use crate::radiosity::form_factor::point_to_polygon;
use crate::sampler::mix64;

/// Energy transfer from `src` to `recv`: `recv` gathers `f · B(src)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    /// Receiving node.
    pub recv: u32,
    /// Source node.
    pub src: u32,
    /// Unoccluded form factor from the receiver's centre to the source polygon,
    /// times the visible fraction.
    pub f: f32,
    /// Visible fraction (0 occluded, 1 visible, between: partial).
    pub v: f32,
    /// The factor without visibility.
    pub fu: f32,
    /// Spread (max − min) of the unoccluded point-to-polygon factor over the
    /// receiver's quadrature points: how much the leaves below the receiver
    /// would see differently.
    pub df: f32,
}

/// Geometry and visibility for computing links.
pub(super) struct LinkContext<'a> {
    pub h: &'a Hierarchy,
    pub occ: &'a dyn Occluders,
    pub rays: u32,
    pub seed: u64,
}

/// Do `a` and `b` face each other at all (some corner of each in front of the other)?
#[inline]
pub(super) fn facing(a: &Node, b: &Node) -> bool {
    let front = |x: &Node, y: &Node| y.polygon().iter().any(|&p| (p - x.center).dot(x.normal) > 1e-6 * x.area.sqrt());
    a.patch != b.patch && front(a, b) && front(b, a)
}

impl LinkContext<'_> {
    /// What splitting the source of `link` would change in the radiance
    /// gathered at the receiver's centre: `|Σ_c v_c F_c B_c − v F B|` over
    /// the source's children `c`, visibility included when the link is not
    /// fully visible. This catches radiance that varies with the kernel (a
    /// bright spot seen more directly) and, above all, with visibility: a
    /// receiver that sees only the lit part of a partly hidden source must
    /// not gather the source's average. 0 for a leaf source.
    ///
    /// `limit`: the caller only needs to know whether the change exceeds it;
    /// a cheap bound (`F·max B_c` for partly visible links, `F·(max − min) B_c`
    /// for visible ones, F ≥ every child's factor) skips the exact estimate
    /// when it cannot, returning the bound instead.
    pub fn source_split_change(&self, b: &[crate::spectrum::Rgb], link: &Link, limit: f32) -> f32 {
        let h = self.h;
        if h.nodes[link.src as usize].is_leaf() {
            return 0.0;
        }
        let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
        for c in h.children(link.src) {
            let v = b[c as usize].max_component();
            lo = lo.min(v);
            hi = hi.max(v);
        }
        let bound = link.fu * if link.v < 1.0 { hi } else { (hi - lo).max(0.0) };
        if bound <= limit {
            return bound;
        }
        let r = &h.nodes[link.recv as usize];
        let s = &h.nodes[link.src as usize];
        let whole =
            link.v * point_to_polygon(r.center, r.normal, s.polygon()) as f32 * b[link.src as usize].max_component();
        let parts: f32 = h
            .children(link.src)
            .map(|c| {
                let cn = &h.nodes[c as usize];
                let f = point_to_polygon(r.center, r.normal, cn.polygon()) as f32;
                if !(f > 0.0) {
                    return 0.0;
                }
                let v = if link.v < 1.0 { self.visibility(link.recv, c) } else { 1.0 };
                v * f * b[c as usize].max_component()
            })
            .sum();
        (parts - whole).abs()
    }

    /// The link from `src` to `recv`, or `None` when they exchange nothing.
    pub fn link(&self, recv: u32, src: u32) -> Option<Link> {
        let (r, s) = (&self.h.nodes[recv as usize], &self.h.nodes[src as usize]);
        let free = |i: u32| self.h.contact[i as usize] == super::tree::Contact::Free;
        if !facing(r, s) || !free(recv) || !free(src) {
            return None;
        }
        let (f, df) = area_averaged_factor(r, s);
        // Keep links whose average is 0 but whose spread is not: the source's
        // plane cuts the receiver, part of which does see it.
        if !(f > 0.0 || df > 0.0) {
            return None;
        }
        let v = self.visibility(recv, src);
        Some(Link { recv, src, f: f * v, v, fu: f, df })
    }

    /// Fraction of `rays` shadow rays between stratified points on both nodes
    /// that are unoccluded; the points are a deterministic function of the
    /// node pair and the seed.
    fn visibility(&self, recv: u32, src: u32) -> f32 {
        if self.rays == 0 {
            return 1.0;
        }
        let (r, s) = (&self.h.nodes[recv as usize], &self.h.nodes[src as usize]);
        // Coarse links are few but carry much energy, and a wrong "occluded"
        // there starves everything downstream of light (and so of
        // refinement): they get more rays, 64 between two input patches,
        // halving per level down to the base count.
        let levels = (r.level as u32 + s.level as u32).min(6);
        let n = self.rays.max(64 >> levels);
        let key = mix64(self.seed ^ mix64(((recv as u64) << 32) | src as u64));
        let side = (n as f32).sqrt().ceil() as u32;
        let unit = |h: u64| (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32);
        // Each ray is weighted by the point-to-point kernel cosθ cosθ' / r²
        // (softened by the smaller node's size so near pairs cannot
        // dominate): the fraction of the *transfer* that gets through, not
        // of the point pairs. Occluders mostly hide far parts, where the
        // kernel is small, so an unweighted fraction is biased dark.
        let soft = 0.25 * r.area.min(s.area);
        let (mut sum_w, mut sum_v, mut visible) = (0.0f32, 0.0f32, 0u32);
        for k in 0..n {
            let h0 = mix64(key ^ k as u64);
            let h1 = mix64(h0);
            // Stratified on a side×side grid, the source's strata permuted.
            let (a, b) = (k % side, (k / side) % side);
            let k2 = (k * 7 + 3) % n;
            let (c, d) = (k2 % side, (k2 / side) % side);
            let jitter = |cell: u32, h: u64| (cell as f32 + unit(h)) / side as f32;
            let x = r.point_at(jitter(a, h0), jitter(b, h0 << 24));
            let y = s.point_at(jitter(c, h1), jitter(d, h1 << 24));
            let d = y - x;
            let d2 = d.length_squared();
            let w = (r.normal.dot(d).max(0.0) * (-s.normal.dot(d)).max(0.0))
                / (d2 * (d2 + soft) * (d2 + soft)).max(1e-30)
                * d2;
            let (ray, t_max) = spawn_ray_to(x, r.normal, y, s.normal);
            let v = !self.occ.occluded(&ray, t_max);
            sum_w += w;
            if v {
                sum_v += w;
                visible += 1;
            }
        }
        if sum_w > 0.0 && sum_w.is_finite() {
            (sum_v / sum_w).clamp(0.0, 1.0)
        } else {
            visible as f32 / n as f32
        }
    }
}

/// Form factor from receiver `r` to source polygon `s`, averaged over the
/// receiver's area: the exact point-to-polygon factor at the points of a
/// degree-2 rule (2×2 Gauss on quads, the 3-point interior rule on
/// triangles). Averaging over the same points for every link of a receiver
/// keeps its factors to a partition of the enclosure summing to exactly 1.
fn area_averaged_factor(r: &Node, s: &Node) -> (f32, f32) {
    let poly = s.polygon();
    // Near pairs (touching or close) get a finer rule: the point factor
    // varies steeply (logarithmically) next to a shared edge.
    let radius = |n: &Node| n.polygon().iter().map(|p| p.distance(n.center)).fold(0.0f32, f32::max);
    let near = r.center.distance(s.center) < 2.0 * (radius(r) + radius(s));
    let order = if near { 4 } else { 2 };
    let mut sum = 0.0f64;
    let mut count = 0usize;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut add = |v: f64| {
        sum += v;
        count += 1;
        lo = lo.min(v);
        hi = hi.max(v);
    };
    if r.n_corners == 4 {
        let g = gauss(order);
        for &a in g {
            for &b in g {
                add(point_to_polygon(r.point_at(a, b), r.normal, poly));
            }
        }
    } else {
        // Midpoints of a regular split of the triangle into order² sub-triangles
        // (equal areas); order 2 gives the 4 sub-triangle centroids.
        let c = &r.corners;
        let n = order as f32;
        for i in 0..order {
            for j in 0..order - i {
                for up in [true, false] {
                    if !up && i + j + 1 >= order {
                        continue;
                    }
                    let (a, b) = if up {
                        ((i as f32 + 1.0 / 3.0) / n, (j as f32 + 1.0 / 3.0) / n)
                    } else {
                        ((i as f32 + 2.0 / 3.0) / n, (j as f32 + 2.0 / 3.0) / n)
                    };
                    add(point_to_polygon(c[0] + (c[1] - c[0]) * a + (c[2] - c[0]) * b, r.normal, poly));
                }
            }
        }
    }
    // The spread also looks at the corners (pulled in by 2 % to stay off
    // shared edges), so a receiver cut by the source's plane — whose
    // quadrature points may all lie behind it — is still refined.
    let mean = sum / count as f64;
    for &c in r.polygon() {
        let v = point_to_polygon(c + 0.02 * (r.center - c), r.normal, poly);
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (mean as f32, (hi - lo) as f32)
}

/// Points on `[0, 1]` with equal weights: the 2-point Gauss–Legendre rule
/// (exact to degree 3) for far pairs, the 4-point midpoint rule for near
/// pairs (robust next to the logarithmic singularity of a shared edge).
fn gauss(order: usize) -> &'static [f32] {
    const G2: [f32; 2] = [0.211_324_87, 0.788_675_1];
    const M4: [f32; 4] = [0.125, 0.375, 0.625, 0.875];
    if order == 2 {
        &G2
    } else {
        &M4
    }
}

/// Which end of a link to split.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Split {
    Keep,
    Receiver,
    Source,
}

/// The refinement oracle, a BF criterion (Hanrahan, Salzman & Aupperle
/// 1991) on the two errors a link makes, each compared with `epsilon` (in
/// radiance):
/// * the receiver's leaves all get the receiver's average factor: error
///   `ρ · B_src · ΔF`, ΔF the factor's spread over the receiver → split the
///   receiver;
/// * the receiver sees the source's average radiance: error
///   `ρ · |Σ_c F_c B_c − F B|` over the source's children `c` (known once
///   the source was refined for its own links; `db_src` is that
///   difference), which catches radiance that varies with the kernel, such
///   as a bright spot seen more directly than the rest → split the source;
/// * partial visibility (a shadow boundary crosses the link): error up to
///   `ρ · B_src · F` → split the larger node.
///
/// Nodes at or below `min_area` are not split. A link whose rays were all
/// blocked is refined like a partial one (a few rays cannot prove a large
/// link fully occluded).
#[allow(clippy::too_many_arguments)]
pub(super) fn oracle(
    r: &Node,
    s: &Node,
    link: &Link,
    rho: f32,
    b_src: f32,
    db_src: f32,
    epsilon: f32,
    min_area: f32,
    bf_plain: bool,
) -> Split {
    let f = link.fu;
    let (can_r, can_s) = (r.area > min_area, s.area > min_area || !s.is_leaf());
    // Partial (or, from a few rays, apparently full) occlusion: a shadow
    // boundary may cross the link; refine while it matters.
    if link.v < 1.0 && rho * b_src * f > epsilon {
        return match (can_r, can_s) {
            (true, true) if r.area >= s.area => Split::Receiver,
            (true, false) => Split::Receiver,
            (_, true) => Split::Source,
            _ => Split::Keep,
        };
    }
    if can_r && rho * b_src * link.df > epsilon {
        return Split::Receiver;
    }
    // Hanrahan's BF criterion on the transported radiance itself (optional:
    // it is implied by the spread criteria where they are accurate, and
    // costs many links in enclosures).
    if bf_plain && rho * b_src * f > epsilon {
        return match (can_r, can_s) {
            (true, true) if r.area >= s.area => Split::Receiver,
            (true, false) => Split::Receiver,
            (_, true) => Split::Source,
            _ => Split::Keep,
        };
    }
    if can_s && rho * db_src > epsilon {
        return Split::Source;
    }
    Split::Keep
}
