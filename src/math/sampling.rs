//! Sampling warps: maps from `[0,1)²` to directions and points, with their pdfs.

use super::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, PI};
use std::hint::select_unpredictable;

/// Concentric map of the unit square to the unit disk (Shirley & Chiu 1997).
#[inline(always)]
pub fn concentric_disk(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    // The angle is `phi` or `pi/2 - phi` with |phi| <= pi/4, so one short
    // polynomial pair replaces the general `cos`/`sin` (a libm call with
    // range reduction, 1 % of a path-traced sample).
    // Selects (kept branch-free by `select_unpredictable`), not a branch:
    // which of |x|, |y| is larger is a coin toss for random `u`, so a branch
    // would be mispredicted half the time. The same operations on either
    // side, so the same values.
    let x_major = o.x.abs() > o.y.abs();
    let (num, r) = select_unpredictable(x_major, (o.y, o.x), (o.x, o.y));
    let (s, c) = sin_cos_quarter((PI / 4.0) * (num / r));
    let (a, b) = select_unpredictable(x_major, (c, s), (s, c));
    r * Vec2::new(a, b)
}

/// `(sin phi, cos phi)` for `|phi| <= pi/4`: Taylor polynomials to degree 9
/// and 8, whose truncation errors there (below 2e-9 and 3e-8) are under half
/// an ulp of the results; a test checks them against `f64`.
#[inline(always)]
pub fn sin_cos_quarter(phi: f32) -> (f32, f32) {
    let x2 = phi * phi;
    let s = phi * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362_880.0)))));
    let c = 1.0 + x2 * (-0.5 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40_320.0))));
    (s, c)
}

/// Cosine-weighted hemisphere direction around +z (Malley's method).
#[inline(always)]
pub fn cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = concentric_disk(u);
    let z = (1.0 - d.x * d.x - d.y * d.y).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

/// Pdf (per solid angle) of [`cosine_hemisphere`].
#[inline]
pub fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) * FRAC_1_PI
}

/// Uniform barycentrics `(b0, b1, b2)` on a triangle (Heitz 2019 low-distortion map).
pub fn uniform_triangle(u: Vec2) -> [f32; 3] {
    let (b0, b1);
    if u.x < u.y {
        b0 = u.x / 2.0;
        b1 = u.y - b0;
    } else {
        b1 = u.y / 2.0;
        b0 = u.x - b1;
    }
    [b0, b1, 1.0 - b0 - b1]
}

/// Uniform direction on the unit sphere.
pub fn uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Power heuristic (β = 2) weight of strategy `f` against `g` (Veach 1997).
#[inline]
pub fn power_heuristic(pdf_f: f32, pdf_g: f32) -> f32 {
    let f2 = pdf_f * pdf_f;
    let g2 = pdf_g * pdf_g;
    if f2.is_infinite() {
        return 1.0;
    }
    if f2 + g2 == 0.0 {
        0.0
    } else {
        f2 / (f2 + g2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn triangle_barycentrics_in_range() {
        for i in 0..32 {
            for j in 0..32 {
                let b = uniform_triangle(Vec2::new(i as f32 / 32.0, j as f32 / 32.0));
                assert!(b.iter().all(|&x| (-1e-6..=1.0 + 1e-6).contains(&x)));
                assert!((b[0] + b[1] + b[2] - 1.0).abs() < 1e-5);
            }
        }
    }
    #[test]
    fn sin_cos_quarter_matches_f64() {
        let mut worst = 0.0f64;
        for k in 0..=20_000 {
            let phi = (k as f32 / 10_000.0 - 1.0) * (PI / 4.0);
            let (s, c) = sin_cos_quarter(phi);
            let (se, ce) = (phi as f64).sin_cos();
            worst = worst.max((s as f64 - se).abs()).max((c as f64 - ce).abs());
        }
        // Two f32 ulps of values up to 1 (rounding of the Horner steps).
        assert!(worst < 2.0 * f32::EPSILON as f64, "worst error {worst:e}");
    }

    #[test]
    fn cosine_hemisphere_is_unit_and_upper() {
        for i in 0..16 {
            for j in 0..16 {
                let d = cosine_hemisphere(Vec2::new((i as f32 + 0.5) / 16.0, (j as f32 + 0.5) / 16.0));
                assert!((d.length() - 1.0).abs() < 1e-4 && d.z >= 0.0);
            }
        }
    }
}
