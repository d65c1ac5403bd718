//! The analytic method: Lambert's contour integral from points to polygons.
//!
//! The form factor from a differential area at `p` (unit normal `n`) to a
//! polygon with vertices `vₖ` is (Lambert; Nusselt's projected solid angle)
//!
//! `F = 1/(2π) Σₖ γₖ n · (aₖ × aₖ₊₁)/|aₖ × aₖ₊₁|`, `aₖ = vₖ − p`,
//!
//! with `γₖ` the angle subtended by edge `k` (the sign follows the winding).
//! It is exact only for the part of the polygon above `p`'s horizon, so the
//! polygon is first clipped to the half-space in front of `p`. By
//! reciprocity `Fᵢⱼ` is `F_{dAᵢ→Aⱼ}` averaged over `Aᵢ` (a Gauss rule whose
//! order grows as the pair gets closer), multiplied by the unoccluded
//! fraction of jittered shadow rays.

use super::{gauss_legendre, key, unit, FormFactors, Geo};
use crate::math::Vec3;
use crate::sampler::mix64;
use glam::DVec3;
use std::sync::OnceLock;

/// Most vertices handled without splitting the polygon into a fan
/// (the clipped polygon has at most one more).
const MAX_DIRECT: usize = 8;

/// Point-to-polygon form factor (Lambert/Nusselt contour integral): `F` from
/// a differential area at `p` with unit normal `n` to the planar polygon
/// `poly` (counter-clockwise seen from its front), without visibility.
///
/// The polygon is clipped to the half-space in front of `p`
/// (Sutherland–Hodgman) first, so polygons straddling `p`'s horizon are
/// exact. Returns 0 if the polygon faces away from `p` (or `p` lies in its
/// plane), for fewer than 3 vertices and for a zero normal; the result is
/// clamped to `[0, 1]`. Computed in `f64`.
pub fn point_to_polygon(p: Vec3, n: Vec3, poly: &[Vec3]) -> f64 {
    if poly.len() <= MAX_DIRECT {
        let mut buf = [DVec3::ZERO; MAX_DIRECT];
        for (b, v) in buf.iter_mut().zip(poly) {
            *b = v.as_dvec3();
        }
        point_to_polygon_d(p.as_dvec3(), n.as_dvec3(), &buf[..poly.len()])
    } else {
        let d: Vec<DVec3> = poly.iter().map(|v| v.as_dvec3()).collect();
        point_to_polygon_d(p.as_dvec3(), n.as_dvec3(), &d)
    }
}

/// [`point_to_polygon`] in `f64`.
pub(crate) fn point_to_polygon_d(p: DVec3, n: DVec3, poly: &[DVec3]) -> f64 {
    let n = n.normalize_or_zero();
    if poly.len() < 3 || n == DVec3::ZERO || !p.is_finite() {
        return 0.0;
    }
    // Newell normal (2 × area vector) and facing test.
    let mut m = DVec3::ZERO;
    for k in 0..poly.len() {
        m += poly[k].cross(poly[(k + 1) % poly.len()]);
    }
    // (Also rejects NaN.)
    if (p - poly[0]).dot(m).partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return 0.0;
    }
    let f = if poly.len() <= MAX_DIRECT {
        contour(p, n, poly)
    } else {
        // Contour integrals are additive over a fan (and clipping each
        // triangle separately is still exact).
        (1..poly.len() - 1).map(|k| contour(p, n, &[poly[0], poly[k], poly[k + 1]])).sum()
    };
    if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Clip to `(x − p)·n ≥ 0`, then the contour sum. `poly.len() <= MAX_DIRECT`.
fn contour(p: DVec3, n: DVec3, poly: &[DVec3]) -> f64 {
    let mut clipped = [DVec3::ZERO; MAX_DIRECT + 1];
    let mut len = 0usize;
    let dist = |v: DVec3| (v - p).dot(n);
    for k in 0..poly.len() {
        let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
        let (da, db) = (dist(a), dist(b));
        if da >= 0.0 {
            clipped[len] = a - p;
            len += 1;
        }
        if (da >= 0.0) != (db >= 0.0) {
            let t = da / (da - db);
            // Exactly on the horizon plane: drop the rounding-error height.
            let q = a + (b - a) * t - p;
            clipped[len] = q - n * q.dot(n);
            len += 1;
        }
    }
    if len < 3 {
        return 0.0;
    }
    let mut sum = 0.0f64;
    for k in 0..len {
        let (a, b) = (clipped[k], clipped[(k + 1) % len]);
        let c = a.cross(b);
        let cl = c.length();
        if cl > 0.0 {
            let gamma = cl.atan2(a.dot(b));
            sum += gamma * c.dot(n) / cl;
        }
    }
    // Counter-clockwise seen from the front, the front facing p: the sum is negative.
    -sum / (2.0 * std::f64::consts::PI)
}

/// Gauss rules of 1..=6 points on `[0, 1]`.
fn rules() -> &'static [Vec<(f64, f64)>; 6] {
    static RULES: OnceLock<[Vec<(f64, f64)>; 6]> = OnceLock::new();
    RULES.get_or_init(|| std::array::from_fn(|k| gauss_legendre(k + 1)))
}

/// Gauss points per axis on the emitter for a pair whose centroids are
/// `ratio` × the larger element diameter apart. `F_{dx→Aⱼ}` varies over the
/// emitter on the scale of the distance, so the midpoint rule's relative
/// error is a few times `(diameter/distance)²/24` — and it has the same sign
/// for all the pairs of two patches, so it does not average out. The
/// centroid is used only beyond 16 diameters (≲ 0.05 %); a 2 × 2 Gauss rule
/// (error `O((d/r)⁴)`) down to 4, more points for closer and touching pairs
/// (whose `F_{dx→Aⱼ}` has a logarithmic slope at the shared edge).
#[inline]
fn emitter_points(ratio: f64) -> usize {
    if ratio >= 16.0 {
        1
    } else if ratio >= 4.0 {
        2
    } else if ratio >= 1.5 {
        3
    } else if ratio >= 0.8 {
        4
    } else {
        6
    }
}

/// `F_{dAᵢ→Aⱼ}` averaged over `Aᵢ` with an `m × m` Gauss rule.
pub(crate) fn area_to_polygon(gi: &Geo, gj: &Geo, m: usize) -> f64 {
    let rule = &rules()[m.clamp(1, 6) - 1];
    let (mut f, mut wsum) = (0.0f64, 0.0f64);
    for &(s, ws) in rule {
        for &(t, wt) in rule {
            let (x, jac) = gi.map(s, t);
            let w = ws * wt * jac;
            f += w * point_to_polygon_d(x, gi.normal, gj.polygon());
            wsum += w;
        }
    }
    if wsum > 0.0 {
        f / wsum
    } else {
        0.0
    }
}

/// Row `i` by the analytic method.
pub(super) fn row(ff: &FormFactors, i: usize, rays: u32, out: &mut Vec<(u32, f32)>) {
    let gi = &ff.geo[i];
    super::for_each_target(ff.geo.len(), out, |j| {
        if !ff.pair_faces(i, j) {
            return None;
        }
        let gj = &ff.geo[j];
        let ratio = gi.center.distance(gj.center) / gi.diam.max(gj.diam);
        let mut f = area_to_polygon(gi, gj, emitter_points(ratio));
        if f > 0.0 && rays > 0 {
            f *= visible_fraction(ff, i, j, rays);
        }
        (f > 0.0).then_some(f as f32)
    });
}

/// Fraction of `rays` shadow rays between stratified points of elements `i`
/// and `j` that are unoccluded. Emitter points: jittered strata in `s`, a
/// rotated golden-ratio lattice in `t`; receiver points: the same lattice,
/// independently rotated, visited in the order `k·a mod rays` (`a` coprime).
/// Rays whose ends do not face each other (possible when an element
/// straddles the other's plane) are not counted unless all are like that.
fn visible_fraction(ff: &FormFactors, i: usize, j: usize, rays: u32) -> f64 {
    const PHI: f64 = 0.618_033_988_749_894_9;
    let (ei, ej) = (&ff.mesh.elements[i], &ff.mesh.elements[j]);
    let (ni, nj) = (ff.geo[i].normal, ff.geo[j].normal);
    let k0 = key(ff.seed, i as u64, j as u64);
    let (ti, sj, tj) = (unit(mix64(k0 ^ 1)), unit(mix64(k0 ^ 2)), unit(mix64(k0 ^ 3)));
    let n = rays as u64;
    let (mut valid, mut valid_free, mut free) = (0u32, 0u32, 0u32);
    for k in 0..n {
        let s = (k as f64 + unit(mix64(k0.wrapping_add(k << 8 | 4)))) / n as f64;
        let t = (k as f64 * PHI + ti).fract();
        let kj = (k * ff.lattice_mul as u64) % n;
        let u = (kj as f64 / n as f64 + sj).fract();
        let v = (kj as f64 * PHI + tj).fract();
        let x = ei.point_at(s as f32, t as f32).as_dvec3();
        let y = ej.point_at(u as f32, v as f32).as_dvec3();
        let facing = (y - x).dot(ni) > 0.0 && (x - y).dot(nj) > 0.0;
        let vis = ff.visible(x, ni, y, nj);
        free += vis as u32;
        if facing {
            valid += 1;
            valid_free += vis as u32;
        }
    }
    if valid > 0 {
        valid_free as f64 / valid as f64
    } else {
        free as f64 / rays as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Howell B-3 style: differential area parallel to a rectangle `a × b` at
    /// height `c`, its normal through a corner of the rectangle.
    fn corner_parallel(a: f64, b: f64, c: f64) -> f64 {
        let (x, y) = (a / c, b / c);
        let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
        (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * PI)
    }

    /// A rectangle `[x0,x1]×[y0,y1]` at height `z`, facing down (−z), CCW from below.
    fn rect_down(x0: f32, x1: f32, y0: f32, y1: f32, z: f32) -> [Vec3; 4] {
        [Vec3::new(x0, y0, z), Vec3::new(x0, y1, z), Vec3::new(x1, y1, z), Vec3::new(x1, y0, z)]
    }

    /// Brute-force `∫ cos θ_p cos θ_q / (π r²) dA` over a planar convex polygon
    /// (midpoint rule on a fine grid of its bilinear/triangle map), one-sided.
    fn brute(p: DVec3, n: DVec3, poly: &[Vec3], k: usize) -> f64 {
        let e = super::super::Geo {
            corners: std::array::from_fn(|i| poly.get(i).copied().unwrap_or(Vec3::ZERO).as_dvec3()),
            n: poly.len(),
            center: DVec3::ZERO,
            normal: {
                let c = poly.iter().map(|v| v.as_dvec3()).collect::<Vec<_>>();
                (c[1] - c[0]).cross(c[2] - c[0]).normalize()
            },
            area: 1.0,
            diam: 1.0,
        };
        let h = 1.0 / k as f64;
        let mut f = 0.0;
        for a in 0..k {
            for b in 0..k {
                let (q, jac) = e.map((a as f64 + 0.5) * h, (b as f64 + 0.5) * h);
                let r = q - p;
                let r2 = r.length_squared();
                let (cp, cq) = (r.dot(n), -r.dot(e.normal));
                if cp > 0.0 && cq > 0.0 {
                    f += cp * cq / (PI * r2 * r2) * jac * h * h;
                }
            }
        }
        f
    }

    #[test]
    fn parallel_rectangle_through_corner_matches_closed_form() {
        for (a, b, c) in [(1.0f32, 1.0f32, 1.0f32), (2.0, 0.5, 1.0), (0.3, 3.0, 0.7), (5.0, 5.0, 0.1)] {
            let f = point_to_polygon(Vec3::ZERO, Vec3::Z, &rect_down(0.0, a, 0.0, b, c));
            let e = corner_parallel(a as f64, b as f64, c as f64);
            assert!((f - e).abs() < 1e-6 * e.max(1e-3), "{a} {b} {c}: {f} vs {e}");
        }
        // Centred square = 4 corner pieces; a huge square → 1.
        let f = point_to_polygon(Vec3::ZERO, Vec3::Z, &rect_down(-1.0, 1.0, -1.0, 1.0, 1.0));
        assert!((f - 4.0 * corner_parallel(1.0, 1.0, 1.0)).abs() < 1e-6);
        let f = point_to_polygon(Vec3::ZERO, Vec3::Z, &rect_down(-1e4, 1e4, -1e4, 1e4, 1.0));
        assert!((f - 1.0).abs() < 1e-3, "{f}");
    }

    #[test]
    fn winding_and_facing_are_one_sided() {
        let r = rect_down(0.0, 1.0, 0.0, 1.0, 1.0);
        let mut rev = r;
        rev.reverse();
        // Reversed winding faces up, away from p.
        assert_eq!(point_to_polygon(Vec3::ZERO, Vec3::Z, &rev), 0.0);
        // p above the rectangle, looking down at its back.
        assert_eq!(point_to_polygon(Vec3::new(0.5, 0.5, 2.0), -Vec3::Z, &r), 0.0);
        // Behind p's horizon entirely.
        assert_eq!(point_to_polygon(Vec3::ZERO, -Vec3::Z, &r), 0.0);
        // Degenerate input.
        assert_eq!(point_to_polygon(Vec3::ZERO, Vec3::Z, &r[..2]), 0.0);
        assert_eq!(point_to_polygon(Vec3::ZERO, Vec3::ZERO, &r), 0.0);
        assert_eq!(point_to_polygon(Vec3::ZERO, Vec3::Z, &[Vec3::X; 4]), 0.0);
    }

    #[test]
    fn horizon_straddling_polygons_match_brute_force() {
        // A wall perpendicular to the receiver, crossing its horizon: the
        // part below the horizon must not count (nor count negatively).
        let wall = [
            Vec3::new(1.0, -1.0, -0.5),
            Vec3::new(1.0, -1.0, 1.0),
            Vec3::new(1.0, 1.0, 1.0),
            Vec3::new(1.0, 1.0, -0.5),
        ];
        // A tilted triangle straddling a tilted receiver.
        let tri = [Vec3::new(-0.5, 1.0, -2.0), Vec3::new(1.5, 1.0, 2.0), Vec3::new(0.0, 1.0, 1.5)];
        let n2 = DVec3::new(0.3, 0.2, 1.0).normalize();
        for (poly, n) in [(&wall[..], DVec3::Z), (&tri[..], n2)] {
            let p = DVec3::new(0.0, 0.0, 0.0);
            let exact = point_to_polygon(p.as_vec3(), n.as_vec3(), poly);
            // Unclipped contour integral differs (so the clip matters) ...
            let unclipped = {
                let v: Vec<DVec3> = poly.iter().map(|v| v.as_dvec3()).collect();
                let mut s = 0.0;
                for k in 0..v.len() {
                    let (a, b) = (v[k] - p, v[(k + 1) % v.len()] - p);
                    let c = a.cross(b);
                    s += c.length().atan2(a.dot(b)) * c.dot(n) / c.length();
                }
                -s / (2.0 * PI)
            };
            let bf = brute(p, n, poly, 1500);
            assert!(exact > 0.01, "{exact}");
            assert!((unclipped - bf).abs() > 0.05 * bf, "clip should matter: {unclipped} vs {bf}");
            // ... and the clipped one matches brute force (midpoint error ~1e-7 here).
            assert!((exact - bf).abs() < 1e-5 * bf, "{exact} vs brute force {bf}");
        }
    }

    #[test]
    fn fans_of_many_vertices_match_the_quad() {
        // A 12-gon tracing the same square (extra collinear vertices).
        let sq = rect_down(-0.3, 0.8, -0.2, 0.9, 0.6);
        let mut many = Vec::new();
        for k in 0..4 {
            for s in 0..3 {
                many.push(sq[k].lerp(sq[(k + 1) % 4], s as f32 / 3.0));
            }
        }
        let p = Vec3::new(0.1, -0.1, 0.0);
        let n = Vec3::new(0.1, 0.0, 1.0).normalize();
        let a = point_to_polygon(p, n, &sq);
        let b = point_to_polygon(p, n, &many);
        // The extra vertices are f32-rounded, hence not exactly collinear.
        assert!((a - b).abs() < 1e-6 * a, "{a} vs {b}");
    }
}
