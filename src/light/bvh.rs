//! A light BVH for choosing which light to sample from a shading point
//! (Conty Estevez & Kulla 2018; pbrt-v4 `BVHLightSampler`).
//!
//! Each node bounds its lights' positions, total power and emission
//! directions (a cone of normals `w, θo` plus the spread `θe` of emission
//! around each normal). From a point `p` the importance of a node is its
//! power over the squared distance, times the cosine of the smallest angle
//! any of its lights can make between its emission cone and `p` (and
//! between `p`'s normal and the node). Sampling descends the tree choosing a
//! child in proportion to importance; the probability of the light reached is
//! the product of those choices, recomputed for MIS by replaying the light's
//! path (a bit trail) from the root. Lights far away or facing away are
//! chosen rarely, so the cost of next-event estimation stops growing with the
//! number of lights.

use crate::math::{Vec3, Vec4};
use glam::BVec4A;
use std::f32::consts::PI;

/// What a light BVH knows about a light or a group of lights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightBounds {
    /// Lower corner of the positions.
    pub lo: Vec3,
    /// Upper corner of the positions.
    pub hi: Vec3,
    /// Power (any consistent unit; only ratios matter).
    pub phi: f32,
    /// Axis of the cone of emission normals.
    pub w: Vec3,
    /// Cosine of the cone's half-angle (−1: all directions).
    pub cos_theta_o: f32,
    /// Cosine of the angle around each normal within which light is emitted
    /// (0 for a Lambertian emitter: a hemisphere).
    pub cos_theta_e: f32,
    /// Emits on both sides of its normals.
    pub two_sided: bool,
}

fn safe_sqrt(x: f32) -> f32 {
    x.max(0.0).sqrt()
}

fn safe_acos(x: f32) -> f32 {
    x.clamp(-1.0, 1.0).acos()
}

/// `cos(max(0, a − b))` from the cosines and sines of `a` and `b`.
#[inline]
fn cos_sub_clamped(sin_a: f32, cos_a: f32, sin_b: f32, cos_b: f32) -> f32 {
    if cos_a > cos_b {
        1.0
    } else {
        cos_a * cos_b + sin_a * sin_b
    }
}

/// `sin(max(0, a − b))` from the cosines and sines of `a` and `b`.
#[inline]
fn sin_sub_clamped(sin_a: f32, cos_a: f32, sin_b: f32, cos_b: f32) -> f32 {
    if cos_a > cos_b {
        0.0
    } else {
        sin_a * cos_b - cos_a * sin_b
    }
}

/// Union of two direction cones `(w, cos θ)` (pbrt-v4 `DirectionCone::Union`).
fn cone_union(a: (Vec3, f32), b: (Vec3, f32)) -> (Vec3, f32) {
    let (ta, tb) = (safe_acos(a.1), safe_acos(b.1));
    let td = safe_acos(a.0.dot(b.0));
    if (td + tb).min(PI) <= ta {
        return a;
    }
    if (td + ta).min(PI) <= tb {
        return b;
    }
    let to = 0.5 * (ta + td + tb);
    if to >= PI {
        return (a.0, -1.0);
    }
    let tr = to - ta;
    let axis = a.0.cross(b.0);
    if axis.length_squared() < 1e-12 {
        return (a.0, -1.0);
    }
    let w = glam::Quat::from_axis_angle(axis.normalize(), tr) * a.0;
    (w.normalize(), to.cos())
}

impl LightBounds {
    /// The bounds of both `self` and `o`.
    pub fn union(&self, o: &LightBounds) -> LightBounds {
        if self.phi == 0.0 {
            return *o;
        }
        if o.phi == 0.0 {
            return *self;
        }
        let (w, cos_theta_o) = cone_union((self.w, self.cos_theta_o), (o.w, o.cos_theta_o));
        LightBounds {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
            phi: self.phi + o.phi,
            w,
            cos_theta_o,
            cos_theta_e: self.cos_theta_e.min(o.cos_theta_e),
            two_sided: self.two_sided || o.two_sided,
        }
    }

    fn centroid(&self) -> Vec3 {
        0.5 * (self.lo + self.hi)
    }

    /// Importance of these lights for a point `p` with surface normal `n`
    /// (zero `n`: a point not on a surface), pbrt-v4 `LightBounds::Importance`.
    pub fn importance(&self, p: Vec3, n: Vec3) -> f32 {
        NodeImportance::new(self).importance(p, n)
    }

    /// pbrt-v4's split cost: power × orientation measure × box area, with a
    /// penalty for thin boxes split across their thin axis.
    fn cost(&self, axis: usize, parent_diag: Vec3) -> f32 {
        let theta_o = safe_acos(self.cos_theta_o);
        let theta_e = safe_acos(self.cos_theta_e);
        let theta_w = (theta_o + theta_e).min(PI);
        let sin_o = theta_o.sin();
        let m_omega = 2.0 * PI * (1.0 - self.cos_theta_o)
            + PI / 2.0
                * (2.0 * theta_w * sin_o - (theta_o - 2.0 * theta_w).cos() - 2.0 * theta_o * sin_o + self.cos_theta_o);
        let kr = parent_diag.max_element() / parent_diag[axis].max(1e-20);
        let d = self.hi - self.lo;
        let area = 2.0 * (d.x * d.y + d.y * d.z + d.z * d.x);
        self.phi * m_omega * kr * area.max(1e-20)
    }
}

/// The constants of [`LightBounds::importance`] that depend only on the
/// bounds, computed once per node: sampling evaluates two nodes per tree
/// level for every shading point, and these cost three square roots each.
#[derive(Clone, Copy, Debug)]
struct NodeImportance {
    /// Centre of the position box.
    pc: Vec3,
    /// pbrt's lower bound of the squared distance, half the box diagonal.
    d2_min: f32,
    /// Squared radius of the bounding sphere.
    r2: f32,
    phi: f32,
    w: Vec3,
    cos_theta_o: f32,
    sin_theta_o: f32,
    cos_theta_e: f32,
    two_sided: bool,
}

impl NodeImportance {
    fn new(b: &LightBounds) -> NodeImportance {
        let diag = b.hi - b.lo;
        NodeImportance {
            pc: b.centroid(),
            d2_min: 0.5 * diag.length(),
            r2: 0.25 * diag.length_squared(),
            phi: b.phi,
            w: b.w,
            cos_theta_o: b.cos_theta_o,
            sin_theta_o: safe_sqrt(1.0 - b.cos_theta_o * b.cos_theta_o),
            cos_theta_e: b.cos_theta_e,
            two_sided: b.two_sided,
        }
    }

    /// [`LightBounds::importance`] (the same operations, so the same value).
    #[inline(always)]
    fn importance(&self, p: Vec3, n: Vec3) -> f32 {
        let pc = self.pc;
        let dc2 = p.distance_squared(pc);
        let d2 = dc2.max(self.d2_min);
        if !(d2 > 0.0) {
            return self.phi;
        }
        let wi = (p - pc).normalize_or_zero();
        let mut cos_w = self.w.dot(wi);
        if self.two_sided {
            cos_w = cos_w.abs();
        }
        let sin_w = safe_sqrt(1.0 - cos_w * cos_w);
        // Cone of directions the bounding sphere subtends from p.
        let cos_b = if dc2 < self.r2 { -1.0 } else { safe_sqrt(1.0 - self.r2 / dc2) };
        let sin_b = safe_sqrt(1.0 - cos_b * cos_b);
        let (cos_o, sin_o) = (self.cos_theta_o, self.sin_theta_o);
        let cos_x = cos_sub_clamped(sin_w, cos_w, sin_o, cos_o);
        let sin_x = sin_sub_clamped(sin_w, cos_w, sin_o, cos_o);
        let cos_p = cos_sub_clamped(sin_x, cos_x, sin_b, cos_b);
        if cos_p <= self.cos_theta_e {
            return 0.0;
        }
        let mut imp = self.phi * cos_p / d2;
        if n != Vec3::ZERO {
            let cos_i = wi.dot(n).abs();
            let sin_i = safe_sqrt(1.0 - cos_i * cos_i);
            imp *= cos_sub_clamped(sin_i, cos_i, sin_b, cos_b);
        }
        if imp.is_finite() {
            imp.max(0.0)
        } else {
            0.0
        }
    }
}

/// The [`NodeImportance`] constants of an interior node's two children in
/// SIMD lanes (lanes 0 and 1; 2 and 3 repeat them), so that sampling
/// evaluates both children's importance in one pass, with the scalar
/// version's operations in the same order (the same values; a test checks).
#[derive(Clone, Copy, Debug)]
struct PairImportance {
    pc: [Vec4; 3],
    d2_min: Vec4,
    r2: Vec4,
    phi: Vec4,
    w: [Vec4; 3],
    cos_theta_o: Vec4,
    sin_theta_o: Vec4,
    cos_theta_e: Vec4,
    two_sided: BVec4A,
}

impl PairImportance {
    fn new(a: &NodeImportance, b: &NodeImportance) -> PairImportance {
        let lanes = |f: &dyn Fn(&NodeImportance) -> f32| Vec4::new(f(a), f(b), f(a), f(b));
        PairImportance {
            pc: [lanes(&|n| n.pc.x), lanes(&|n| n.pc.y), lanes(&|n| n.pc.z)],
            d2_min: lanes(&|n| n.d2_min),
            r2: lanes(&|n| n.r2),
            phi: lanes(&|n| n.phi),
            w: [lanes(&|n| n.w.x), lanes(&|n| n.w.y), lanes(&|n| n.w.z)],
            cos_theta_o: lanes(&|n| n.cos_theta_o),
            sin_theta_o: lanes(&|n| n.sin_theta_o),
            cos_theta_e: lanes(&|n| n.cos_theta_e),
            two_sided: BVec4A::new(a.two_sided, b.two_sided, a.two_sided, b.two_sided),
        }
    }

    /// `[first child, second child]` importance for `p` with normal `n`.
    #[inline(always)]
    fn importance(&self, p: Vec3, n: Vec3) -> [f32; 2] {
        let (zero, one) = (Vec4::ZERO, Vec4::ONE);
        let safe_sqrt = |x: Vec4| x.max(zero).sqrt();
        // cos(max(0, a − b)) and sin(max(0, a − b)), as `cos_sub_clamped` / `sin_sub_clamped`.
        let cos_sub = |sa: Vec4, ca: Vec4, sb: Vec4, cb: Vec4| Vec4::select(ca.cmpgt(cb), one, ca * cb + sa * sb);
        let sin_sub = |sa: Vec4, ca: Vec4, sb: Vec4, cb: Vec4| Vec4::select(ca.cmpgt(cb), zero, sa * cb - ca * sb);
        let d = [Vec4::splat(p.x) - self.pc[0], Vec4::splat(p.y) - self.pc[1], Vec4::splat(p.z) - self.pc[2]];
        let dc2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let d2 = dc2.max(self.d2_min);
        // normalize_or_zero
        let rcp = one / dc2.sqrt();
        let rcp = Vec4::select(rcp.is_finite_mask() & rcp.cmpgt(zero), rcp, zero);
        let wi = [d[0] * rcp, d[1] * rcp, d[2] * rcp];
        let cos_w = self.w[0] * wi[0] + self.w[1] * wi[1] + self.w[2] * wi[2];
        let cos_w = Vec4::select(self.two_sided, cos_w.abs(), cos_w);
        let sin_w = safe_sqrt(one - cos_w * cos_w);
        let cos_b = Vec4::select(dc2.cmplt(self.r2), Vec4::splat(-1.0), safe_sqrt(one - self.r2 / dc2));
        let sin_b = safe_sqrt(one - cos_b * cos_b);
        let (cos_o, sin_o) = (self.cos_theta_o, self.sin_theta_o);
        let cos_x = cos_sub(sin_w, cos_w, sin_o, cos_o);
        let sin_x = sin_sub(sin_w, cos_w, sin_o, cos_o);
        let cos_p = cos_sub(sin_x, cos_x, sin_b, cos_b);
        let mut imp = self.phi * cos_p / d2;
        if n != Vec3::ZERO {
            let cos_i = (wi[0] * n.x + wi[1] * n.y + wi[2] * n.z).abs();
            let sin_i = safe_sqrt(one - cos_i * cos_i);
            imp *= cos_sub(sin_i, cos_i, sin_b, cos_b);
        }
        let imp = Vec4::select(imp.is_finite_mask(), imp.max(zero), zero);
        let imp = Vec4::select(cos_p.cmple(self.cos_theta_e), zero, imp);
        let imp = Vec4::select(d2.cmpgt(zero), imp, self.phi);
        [imp.x, imp.y]
    }
}

#[derive(Clone, Copy, Debug)]
struct Node {
    /// Importance constants of the node's bounds.
    bounds: NodeImportance,
    /// Interior: both children's constants in SIMD lanes; `None` marks a leaf.
    kids: Option<PairImportance>,
    /// Leaf: light index; interior: index of the second child (the first
    /// child directly follows the node).
    index: u32,
}

/// The light BVH over a fixed set of bounded lights.
#[derive(Clone, Debug, Default)]
pub struct LightBvh {
    nodes: Vec<Node>,
    /// Per light: the child choices from the root to its leaf (bit `k` set =
    /// second child at depth `k`), behind a leading 1 bit marking the end;
    /// 0 for lights not in the tree (zero power).
    trails: Vec<u64>,
}

/// Depth limit (trails are 64-bit); deeper subtrees become a leaf chain of
/// median splits, which never happens for fewer than ~2⁶⁰ lights.
const MAX_DEPTH: u32 = 62;

impl LightBvh {
    /// Builds the tree over `lights` (indices into that slice); lights of
    /// zero power are left out (never sampled).
    pub fn build(lights: &[LightBounds]) -> LightBvh {
        let mut bvh = LightBvh { nodes: Vec::new(), trails: vec![0; lights.len()] };
        let mut items: Vec<u32> = (0..lights.len() as u32).filter(|&i| lights[i as usize].phi > 0.0).collect();
        if !items.is_empty() {
            bvh.build_rec(lights, &mut items, 1, 0);
        }
        bvh
    }

    /// True when no light can be sampled.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    fn build_rec(&mut self, lights: &[LightBounds], items: &mut [u32], trail: u64, depth: u32) -> LightBounds {
        let at = self.nodes.len();
        if items.len() == 1 {
            let i = items[0];
            let b = lights[i as usize];
            self.nodes.push(Node { bounds: NodeImportance::new(&b), kids: None, index: i });
            self.trails[i as usize] = trail;
            return b;
        }
        // Placeholder, filled in once both children are built.
        self.nodes.push(Node { bounds: NodeImportance::new(&lights[items[0] as usize]), kids: None, index: 0 });
        let mid = split(lights, items, depth);
        let (a, b) = items.split_at_mut(mid);
        let ba = self.build_rec(lights, a, trail << 1, depth + 1);
        let second = self.nodes.len() as u32;
        let bb = self.build_rec(lights, b, (trail << 1) | 1, depth + 1);
        let bounds = ba.union(&bb);
        let kids = PairImportance::new(&self.nodes[at + 1].bounds, &self.nodes[second as usize].bounds);
        self.nodes[at] = Node { bounds: NodeImportance::new(&bounds), kids: Some(kids), index: second };
        bounds
    }

    /// Chooses a light for point `p` (normal `n`, or zero) with `u`:
    /// `(light index, probability)`, or `None` if no light matters at `p`.
    #[inline(always)]
    pub fn sample(&self, p: Vec3, n: Vec3, mut u: f32) -> Option<(u32, f32)> {
        let mut node = 0usize;
        let mut pmf = 1.0f32;
        // Importance of `node` when its parent computed it already.
        let mut importance = None;
        loop {
            let nd = self.nodes.get(node)?;
            let Some(kids) = &nd.kids else {
                let imp = importance.unwrap_or_else(|| nd.bounds.importance(p, n));
                return (imp > 0.0 && pmf > 0.0).then_some((nd.index, pmf));
            };
            let (c0, c1) = (node + 1, nd.index as usize);
            let [i0, i1] = kids.importance(p, n);
            if !(i0 + i1 > 0.0) {
                return None;
            }
            let p0 = i0 / (i0 + i1);
            if u < p0 {
                node = c0;
                importance = Some(i0);
                pmf *= p0;
                u = (u / p0).min(1.0 - f32::EPSILON / 2.0);
            } else {
                node = c1;
                importance = Some(i1);
                pmf *= 1.0 - p0;
                u = ((u - p0) / (1.0 - p0)).clamp(0.0, 1.0 - f32::EPSILON / 2.0);
            }
        }
    }

    /// Probability that [`LightBvh::sample`] at `p` (normal `n`) chooses `light`.
    pub fn pmf(&self, p: Vec3, n: Vec3, light: u32) -> f32 {
        let Some(&trail) = self.trails.get(light as usize) else { return 0.0 };
        if trail == 0 || self.nodes.is_empty() {
            return 0.0;
        }
        let depth = 63 - trail.leading_zeros();
        let mut node = 0usize;
        let mut pmf = 1.0f32;
        // Importance of `node` when its parent computed it already.
        let mut importance = None;
        for k in (0..depth).rev() {
            let nd = &self.nodes[node];
            // The trail leads through interior nodes only.
            let Some(kids) = &nd.kids else { return 0.0 };
            let (c0, c1) = (node + 1, nd.index as usize);
            let [i0, i1] = kids.importance(p, n);
            if !(i0 + i1 > 0.0) {
                return 0.0;
            }
            if (trail >> k) & 1 == 0 {
                pmf *= i0 / (i0 + i1);
                node = c0;
                importance = Some(i0);
            } else {
                pmf *= i1 / (i0 + i1);
                node = c1;
                importance = Some(i1);
            }
        }
        if importance.unwrap_or_else(|| self.nodes[node].bounds.importance(p, n)) > 0.0 {
            pmf
        } else {
            0.0
        }
    }
}

/// Partitions `items` for a split and returns the size of the first part:
/// the cheapest of 12 buckets per axis by [`LightBounds::cost`], or the
/// median on the widest axis when no split is cheaper or near the depth limit.
fn split(lights: &[LightBounds], items: &mut [u32], depth: u32) -> usize {
    const BUCKETS: usize = 12;
    let mut all = lights[items[0] as usize];
    let (mut clo, mut chi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for &i in items.iter() {
        let b = &lights[i as usize];
        all = all.union(b);
        clo = clo.min(b.centroid());
        chi = chi.max(b.centroid());
    }
    let diag = all.hi - all.lo;
    let extent = chi - clo;
    let mut best: Option<(f32, usize, usize)> = None;
    if depth + 8 < MAX_DEPTH {
        for axis in 0..3 {
            if !(extent[axis] > 0.0) {
                continue;
            }
            let bucket = |b: &LightBounds| {
                let t = (b.centroid()[axis] - clo[axis]) / extent[axis];
                ((t * BUCKETS as f32) as usize).min(BUCKETS - 1)
            };
            let mut bins: [Option<LightBounds>; BUCKETS] = [None; BUCKETS];
            for &i in items.iter() {
                let b = &lights[i as usize];
                let k = bucket(b);
                bins[k] = Some(bins[k].map_or(*b, |x| x.union(b)));
            }
            for cut in 1..BUCKETS {
                let side = |r: std::ops::Range<usize>| {
                    bins[r]
                        .iter()
                        .flatten()
                        .fold(None, |acc: Option<LightBounds>, b| Some(acc.map_or(*b, |a| a.union(b))))
                };
                let (Some(l), Some(r)) = (side(0..cut), side(cut..BUCKETS)) else { continue };
                let c = l.cost(axis, diag) + r.cost(axis, diag);
                if best.is_none_or(|(bc, _, _)| c < bc) {
                    best = Some((c, axis, cut));
                }
            }
        }
    }
    let n = items.len();
    if let Some((_, axis, cut)) = best {
        let t = |i: &u32| {
            let c = lights[*i as usize].centroid()[axis];
            ((((c - clo[axis]) / extent[axis]) * BUCKETS as f32) as usize).min(BUCKETS - 1) < cut
        };
        let mut k = 0;
        for j in 0..n {
            if t(&items[j]) {
                items.swap(j, k);
                k += 1;
            }
        }
        if k > 0 && k < n {
            return k;
        }
    }
    // Median on the widest centroid axis (deterministic: ties by index).
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    items.sort_by(|a, b| {
        let (ca, cb) = (lights[*a as usize].centroid()[axis], lights[*b as usize].centroid()[axis]);
        ca.total_cmp(&cb).then(a.cmp(b))
    });
    n / 2
}

#[cfg(test)]
mod pair_tests {
    use super::*;

    /// The two-lane importance gives exactly the scalar values (bits, with
    /// -0 = +0), over random bounds, points and normals, including points
    /// inside the boxes, two-sided and Dirac-cone bounds.
    #[test]
    fn pair_importance_matches_scalar() {
        let state = std::cell::Cell::new(0x1234_5678_9abc_def0u64);
        let rnd = || {
            state.set(crate::sampler::mix64(state.get().wrapping_add(0x9e37_79b9_7f4a_7c15)));
            (state.get() >> 40) as f32 / (1u64 << 24) as f32
        };
        let bounds = || {
            let lo = Vec3::new(rnd(), rnd(), rnd()) * 4.0 - 2.0;
            let hi = lo + Vec3::new(rnd(), rnd(), rnd()) * if rnd() < 0.2 { 0.0 } else { 1.5 };
            let w = (Vec3::new(rnd(), rnd(), rnd()) * 2.0 - 1.0).normalize_or(Vec3::Z);
            NodeImportance::new(&LightBounds {
                lo,
                hi,
                phi: rnd() * 10.0,
                w,
                cos_theta_o: [1.0, -1.0, rnd() * 2.0 - 1.0][(rnd() * 3.0) as usize % 3],
                cos_theta_e: [0.0, 1.0, rnd()][(rnd() * 3.0) as usize % 3],
                two_sided: rnd() < 0.3,
            })
        };
        for _ in 0..20_000 {
            let (a, b) = (bounds(), bounds());
            let pair = PairImportance::new(&a, &b);
            let p = Vec3::new(rnd(), rnd(), rnd()) * 6.0 - 3.0;
            let n =
                if rnd() < 0.3 { Vec3::ZERO } else { (Vec3::new(rnd(), rnd(), rnd()) * 2.0 - 1.0).normalize_or_zero() };
            let got = pair.importance(p, n);
            let want = [a.importance(p, n), b.importance(p, n)];
            for k in 0..2 {
                assert!(got[k] == want[k] && (got[k] != 0.0 || want[k] == 0.0), "{got:?} vs {want:?}");
                assert_eq!(got[k].abs().to_bits(), want[k].abs().to_bits(), "{got:?} vs {want:?}");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri_bounds(c: Vec3, n: Vec3, phi: f32) -> LightBounds {
        LightBounds {
            lo: c - Vec3::splat(0.05),
            hi: c + Vec3::splat(0.05),
            phi,
            w: n,
            cos_theta_o: 1.0,
            cos_theta_e: 0.0,
            two_sided: false,
        }
    }

    fn grid() -> Vec<LightBounds> {
        let mut v = Vec::new();
        for i in 0..7 {
            for j in 0..5 {
                let c = Vec3::new(i as f32, 2.0, j as f32 * 1.3);
                let n = if (i + j) % 3 == 0 { Vec3::Y } else { -Vec3::Y };
                v.push(tri_bounds(c, n, 1.0 + (i * j) as f32 * 0.1));
            }
        }
        v.push(tri_bounds(Vec3::new(3.0, 0.5, 3.0), Vec3::X, 0.0)); // no power
        v
    }

    #[test]
    fn pmf_sums_to_one_and_matches_sampling() {
        let lights = grid();
        let bvh = LightBvh::build(&lights);
        for &(p, n) in &[(Vec3::new(3.0, 0.0, 2.0), Vec3::Y), (Vec3::new(-2.0, 1.0, 8.0), Vec3::ZERO)] {
            let total: f32 = (0..lights.len() as u32).map(|i| bvh.pmf(p, n, i)).sum();
            assert!((total - 1.0).abs() < 1e-4, "pmf sums to {total}");
            assert_eq!(bvh.pmf(p, n, lights.len() as u32 - 1), 0.0, "zero-power light");
            // Sampled probabilities equal the replayed pmf, and frequencies follow them.
            let m = 20000;
            let mut counts = vec![0u32; lights.len()];
            for k in 0..m {
                let u = (k as f32 + 0.5) / m as f32;
                let (i, pmf) = bvh.sample(p, n, u).expect("some light matters");
                assert!((pmf - bvh.pmf(p, n, i)).abs() <= 1e-5 * pmf.max(1e-3));
                counts[i as usize] += 1;
            }
            for (i, &c) in counts.iter().enumerate() {
                let expect = bvh.pmf(p, n, i as u32) * m as f32;
                assert!((c as f32 - expect).abs() <= 2.0 + 0.01 * expect, "light {i}: {c} vs {expect}");
            }
        }
    }

    #[test]
    fn lights_facing_away_are_not_chosen() {
        // A one-sided light facing +y cannot reach a point below it.
        let lights = vec![tri_bounds(Vec3::ZERO, Vec3::Y, 1.0), tri_bounds(Vec3::new(5.0, 0.0, 0.0), -Vec3::Y, 1.0)];
        let bvh = LightBvh::build(&lights);
        let p = Vec3::new(0.0, -1.0, 0.0);
        assert_eq!(bvh.pmf(p, Vec3::ZERO, 0), 0.0);
        assert!((bvh.pmf(p, Vec3::ZERO, 1) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn cone_union_contains_both() {
        let (w, c) = cone_union((Vec3::X, 0.9), (Vec3::Y, 0.9));
        let half = 0.9f32.acos();
        for a in [Vec3::X, Vec3::Y] {
            assert!(safe_acos(w.dot(a)) + half <= safe_acos(c) + 1e-4);
        }
    }
}
