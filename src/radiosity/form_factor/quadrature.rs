//! The quadrature method: a Gauss–Legendre tensor rule on both elements.
//!
//! `Aᵢ Fᵢⱼ = ∫∫ cos θᵢ cos θⱼ V / (π r²)` is evaluated with `order²` points on
//! each element (quads: the bilinear map and its Jacobian; triangles: Duffy's
//! collapsed square, Jacobian `2A s`) and a shadow ray per point pair. The
//! kernel is nearly singular where elements touch (a shared edge at a
//! corner), so pairs whose centroids are closer than twice the larger
//! diameter are split (the larger element, or both, into 4 in parameter
//! space) and recursed, to a depth of [`MAX_DEPTH`]. Sub-pairs still near at
//! that depth (those along a shared edge, where Gauss points converge only
//! like `2^-depth`) integrate the inner, singular integral exactly with the
//! contour integral ([`point_to_polygon`](super::point_to_polygon)) at the
//! emitter's Gauss points, each weighted by the visible fraction of its
//! shadow rays to the receiver's Gauss points.

use super::analytic::point_to_polygon_d;
use super::{FormFactors, Geo};
use glam::DVec3;

/// Deepest subdivision of near pairs (each level splits into 4 × 4 or 4 sub-pairs).
pub(crate) const MAX_DEPTH: u32 = 2;
/// Most Gauss points per element (order ≤ 8).
const MAX_POINTS: usize = 64;

/// A parameter-space rectangle `[s0, s1] × [t0, t1]` of an element.
#[derive(Clone, Copy, Debug)]
struct Rect {
    s0: f64,
    s1: f64,
    t0: f64,
    t1: f64,
}

impl Rect {
    const FULL: Rect = Rect { s0: 0.0, s1: 1.0, t0: 0.0, t1: 1.0 };

    fn quarters(&self) -> [Rect; 4] {
        let (sm, tm) = (0.5 * (self.s0 + self.s1), 0.5 * (self.t0 + self.t1));
        [
            Rect { s0: self.s0, s1: sm, t0: self.t0, t1: tm },
            Rect { s0: sm, s1: self.s1, t0: self.t0, t1: tm },
            Rect { s0: self.s0, s1: sm, t0: tm, t1: self.t1 },
            Rect { s0: sm, s1: self.s1, t0: tm, t1: self.t1 },
        ]
    }

    /// Centre and diameter of the mapped region.
    fn extent(&self, g: &Geo) -> (DVec3, f64) {
        let c = [
            g.map(self.s0, self.t0).0,
            g.map(self.s1, self.t0).0,
            g.map(self.s1, self.t1).0,
            g.map(self.s0, self.t1).0,
        ];
        let mut d = 0.0f64;
        for a in 0..4 {
            for b in a + 1..4 {
                d = d.max(c[a].distance(c[b]));
            }
        }
        (g.map(0.5 * (self.s0 + self.s1), 0.5 * (self.t0 + self.t1)).0, d)
    }
}

/// Row `i` by quadrature.
pub(super) fn row(ff: &FormFactors, i: usize, out: &mut Vec<(u32, f32)>) {
    let gi = &ff.geo[i];
    super::for_each_target(ff.geo.len(), out, |j| {
        if !ff.pair_faces(i, j) {
            return None;
        }
        let f = integrate(ff, i, Rect::FULL, j, Rect::FULL, 0) / gi.area;
        (f > 0.0 && f.is_finite()).then_some(f as f32)
    });
}

/// `∫_{ri} ∫_{rj} cos θᵢ cos θⱼ V / (π r²)` over the sub-rectangles, recursing on near pairs.
fn integrate(ff: &FormFactors, i: usize, ri: Rect, j: usize, rj: Rect, depth: u32) -> f64 {
    let (gi, gj) = (&ff.geo[i], &ff.geo[j]);
    let (ci, di) = ri.extent(gi);
    let (cj, dj) = rj.extent(gj);
    let near = ci.distance(cj) < 2.0 * di.max(dj);
    if near && depth >= MAX_DEPTH {
        return semi_analytic(ff, gi, ri, gj, rj);
    }
    if near {
        let mut sum = 0.0;
        if di > 2.0 * dj {
            for q in ri.quarters() {
                sum += integrate(ff, i, q, j, rj, depth + 1);
            }
        } else if dj > 2.0 * di {
            for q in rj.quarters() {
                sum += integrate(ff, i, ri, j, q, depth + 1);
            }
        } else {
            for qi in ri.quarters() {
                for qj in rj.quarters() {
                    sum += integrate(ff, i, qi, j, qj, depth + 1);
                }
            }
        }
        return sum;
    }
    gauss(ff, gi, ri, gj, rj)
}

/// Gauss points `(position, weight × Jacobian)` of `r` on `g`; returns the count.
fn points(ff: &FormFactors, g: &Geo, r: Rect, out: &mut [(DVec3, f64); MAX_POINTS]) -> usize {
    let mut n = 0;
    let (ls, lt) = (r.s1 - r.s0, r.t1 - r.t0);
    for &(a, wa) in &ff.gauss {
        for &(b, wb) in &ff.gauss {
            let (p, jac) = g.map(r.s0 + ls * a, r.t0 + lt * b);
            if n < MAX_POINTS {
                out[n] = (p, wa * wb * ls * lt * jac);
                n += 1;
            }
        }
    }
    n
}

/// The tensor rule on one sub-pair, with a shadow ray per point pair.
fn gauss(ff: &FormFactors, gi: &Geo, ri: Rect, gj: &Geo, rj: Rect) -> f64 {
    let mut pi = [(DVec3::ZERO, 0.0); MAX_POINTS];
    let mut pj = [(DVec3::ZERO, 0.0); MAX_POINTS];
    let ni = points(ff, gi, ri, &mut pi);
    let nj = points(ff, gj, rj, &mut pj);
    let mut sum = 0.0;
    for &(x, wx) in &pi[..ni] {
        for &(y, wy) in &pj[..nj] {
            let r = y - x;
            let r2 = r.length_squared();
            let (cos_i, cos_j) = (r.dot(gi.normal), -r.dot(gj.normal));
            if cos_i > 0.0 && cos_j > 0.0 && r2 > 0.0 && ff.visible(x, gi.normal, y, gj.normal) {
                sum += wx * wy * cos_i * cos_j / (std::f64::consts::PI * r2 * r2);
            }
        }
    }
    sum
}

/// Near sub-pair at the deepest level: Gauss points on `ri`, the exact
/// point-to-polygon factor to the sub-quad `rj` (the image of a parameter
/// rectangle is a planar quad for both maps), times the fraction of shadow
/// rays from the point to `rj`'s Gauss points that are unoccluded.
fn semi_analytic(ff: &FormFactors, gi: &Geo, ri: Rect, gj: &Geo, rj: Rect) -> f64 {
    let mut pi = [(DVec3::ZERO, 0.0); MAX_POINTS];
    let mut pj = [(DVec3::ZERO, 0.0); MAX_POINTS];
    let ni = points(ff, gi, ri, &mut pi);
    let nj = points(ff, gj, rj, &mut pj);
    let sub = [gj.map(rj.s0, rj.t0).0, gj.map(rj.s1, rj.t0).0, gj.map(rj.s1, rj.t1).0, gj.map(rj.s0, rj.t1).0];
    let mut sum = 0.0;
    for &(x, wx) in &pi[..ni] {
        let f = point_to_polygon_d(x, gi.normal, &sub);
        if f <= 0.0 {
            continue;
        }
        // Visible fraction, weighted like the receiver's Gauss points.
        let (mut seen, mut total) = (0.0, 0.0);
        for &(y, wy) in &pj[..nj] {
            let r = y - x;
            if r.dot(gi.normal) > 0.0 && r.dot(gj.normal) < 0.0 {
                total += wy;
                if ff.visible(x, gi.normal, y, gj.normal) {
                    seen += wy;
                }
            }
        }
        let v = if total > 0.0 { seen / total } else { 1.0 };
        sum += wx * f * v;
    }
    // ∫ F_{dx→sub} dx: the caller divides by Aᵢ.
    sum
}
