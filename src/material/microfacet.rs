//! Trowbridge–Reitz (GGX) microfacet distribution (pbrt-v4
//! `TrowbridgeReitzDistribution`), with height-correlated Smith masking and
//! visible-normal sampling (Heitz 2018).

use crate::math::{Vec2, Vec3};
use std::f32::consts::PI;

/// pbrt-v4 `RoughnessToAlpha`: `alpha = sqrt(roughness)`, used when a pbrt
/// material has `remaproughness true` (its default).
#[inline]
pub fn roughness_to_alpha(roughness: f32) -> f32 {
    roughness.max(0.0).sqrt()
}

/// `cos² θ` of a local-frame direction.
#[inline]
pub(crate) fn cos2_theta(w: Vec3) -> f32 {
    w.z * w.z
}

/// `sin² θ` of a local-frame direction.
#[inline]
pub(crate) fn sin2_theta(w: Vec3) -> f32 {
    (1.0 - cos2_theta(w)).max(0.0)
}

/// `tan² θ` of a local-frame direction (infinite at the horizon).
#[inline]
pub(crate) fn tan2_theta(w: Vec3) -> f32 {
    sin2_theta(w) / cos2_theta(w)
}

/// `(cos φ, sin φ)` of a local-frame direction (`(1, 0)` at the pole).
#[inline]
fn cos_sin_phi(w: Vec3) -> (f32, f32) {
    let s = sin2_theta(w).sqrt();
    if s == 0.0 {
        (1.0, 0.0)
    } else {
        ((w.x / s).clamp(-1.0, 1.0), (w.y / s).clamp(-1.0, 1.0))
    }
}

/// Anisotropic Trowbridge–Reitz distribution of microfacet normals in the
/// local frame (`z` = macro normal).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrowbridgeReitz {
    /// Roughness along the local `x` axis (pbrt `uroughness` after remapping).
    pub alpha_x: f32,
    /// Roughness along the local `y` axis (pbrt `vroughness` after remapping).
    pub alpha_y: f32,
}

impl TrowbridgeReitz {
    /// A distribution with the given alphas (not remapped). Tiny alphas are
    /// raised to `1e-4` as in pbrt-v4 so that `D` stays finite; such a
    /// distribution is [`effectively_smooth`](Self::effectively_smooth) anyway.
    pub fn new(alpha_x: f32, alpha_y: f32) -> TrowbridgeReitz {
        let (mut alpha_x, mut alpha_y) = (alpha_x.max(0.0), alpha_y.max(0.0));
        if !alpha_x.is_finite() || !alpha_y.is_finite() {
            alpha_x = 1.0;
            alpha_y = 1.0;
        }
        if !(alpha_x.max(alpha_y) >= 1e-3) {
            // pbrt-v4 keeps both < 1e-3 but > 0 so D is defined.
            alpha_x = alpha_x.max(1e-4);
            alpha_y = alpha_y.max(1e-4);
        }
        TrowbridgeReitz { alpha_x, alpha_y }
    }

    /// From pbrt roughness parameters, remapped with [`roughness_to_alpha`]
    /// when `remap` is true (pbrt's `remaproughness`).
    pub fn from_roughness(u_roughness: f32, v_roughness: f32, remap: bool) -> TrowbridgeReitz {
        if remap {
            TrowbridgeReitz::new(roughness_to_alpha(u_roughness), roughness_to_alpha(v_roughness))
        } else {
            TrowbridgeReitz::new(u_roughness, v_roughness)
        }
    }

    /// True when the surface should be treated as perfectly smooth
    /// (`max(alpha_x, alpha_y) < 1e-3`): Dirac lobes instead of microfacets.
    #[inline]
    pub fn effectively_smooth(&self) -> bool {
        self.alpha_x.max(self.alpha_y) < 1e-3
    }

    /// Microfacet normal density `D(wm)` (normalised so that
    /// `∫ D(wm) cos θm dωm = 1`).
    pub fn d(&self, wm: Vec3) -> f32 {
        let tan2 = tan2_theta(wm);
        if !tan2.is_finite() {
            return 0.0;
        }
        let cos4 = cos2_theta(wm) * cos2_theta(wm);
        if cos4 < 1e-16 {
            return 0.0;
        }
        let (c, s) = cos_sin_phi(wm);
        let e = tan2 * ((c / self.alpha_x).powi(2) + (s / self.alpha_y).powi(2));
        1.0 / (PI * self.alpha_x * self.alpha_y * cos4 * (1.0 + e) * (1.0 + e))
    }

    /// Smith's auxiliary function `Λ(w)`.
    pub fn lambda(&self, w: Vec3) -> f32 {
        let tan2 = tan2_theta(w);
        if !tan2.is_finite() {
            return 0.0;
        }
        let (c, s) = cos_sin_phi(w);
        let alpha2 = (c * self.alpha_x).powi(2) + (s * self.alpha_y).powi(2);
        ((1.0 + alpha2 * tan2).sqrt() - 1.0) / 2.0
    }

    /// Smith masking `G1(w) = 1 / (1 + Λ(w))`.
    #[inline]
    pub fn g1(&self, w: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(w))
    }

    /// Height-correlated masking-shadowing `G(wo, wi) = 1 / (1 + Λ(wo) + Λ(wi))`.
    #[inline]
    pub fn g(&self, wo: Vec3, wi: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(wo) + self.lambda(wi))
    }

    /// Distribution of normals visible from `w`:
    /// `D_w(wm) = G1(w) max(0, w·wm) D(wm) / cos θ` (absolute values as pbrt,
    /// so `w` may be below the surface; callers only pass normals visible
    /// from `w` or `-w`, back-facing ones are their responsibility).
    #[inline]
    pub fn d_visible(&self, w: Vec3, wm: Vec3) -> f32 {
        let cos = w.z.abs();
        if cos == 0.0 {
            return 0.0;
        }
        self.g1(w) / cos * self.d(wm) * w.dot(wm).abs()
    }

    /// Solid-angle pdf of [`sample_wm`](Self::sample_wm): `D_w(wm)`.
    #[inline]
    pub fn pdf(&self, w: Vec3, wm: Vec3) -> f32 {
        self.d_visible(w, wm)
    }

    /// Samples a visible microfacet normal (upper hemisphere) for `w`
    /// (pbrt-v4 `Sample_wm`; Heitz 2018 with the disk warp). `w` may be below
    /// the surface; the sampled normal is then visible from `-w`.
    pub fn sample_wm(&self, w: Vec3, u: Vec2) -> Vec3 {
        // Stretch to the hemisphere configuration.
        let mut wh = Vec3::new(self.alpha_x * w.x, self.alpha_y * w.y, w.z).normalize();
        if wh.z < 0.0 {
            wh = -wh;
        }
        let t1 = if wh.z < 0.99999 { Vec3::Z.cross(wh).normalize() } else { Vec3::X };
        let t2 = wh.cross(t1);
        // Uniform disk (polar), then warp to the visible half.
        let r = u.x.sqrt();
        let phi = 2.0 * PI * u.y;
        let (px, mut py) = (r * phi.cos(), r * phi.sin());
        let h = (1.0 - px * px).max(0.0).sqrt();
        let t = (1.0 + wh.z) / 2.0;
        py = (1.0 - t) * h + t * py;
        let pz = (1.0 - px * px - py * py).max(0.0).sqrt();
        let nh = px * t1 + py * t2 + pz * wh;
        // Unstretch.
        Vec3::new(self.alpha_x * nh.x, self.alpha_y * nh.y, nh.z.max(1e-6)).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::sampling::uniform_sphere;

    /// Midpoint quadrature over the sphere of `f(w)`.
    fn integrate(n: usize, f: impl Fn(Vec3) -> f64) -> f64 {
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                let w = uniform_sphere(Vec2::new((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32));
                s += f(w);
            }
        }
        s * 4.0 * std::f64::consts::PI / (n * n) as f64
    }

    #[test]
    fn d_is_normalised_and_visible_normals_too() {
        for (ax, ay) in [(0.5f32, 0.5f32), (0.3, 0.8), (0.9, 0.6)] {
            let d = TrowbridgeReitz::new(ax, ay);
            let total = integrate(1024, |w| (d.d(w) * w.z.max(0.0)) as f64);
            assert!((total - 1.0).abs() < 5e-3, "∫D cos = {total} for {ax},{ay}");
            let wo = Vec3::new(0.4, -0.3, 0.6).normalize();
            let vis = integrate(1024, |w| if w.z > 0.0 && w.dot(wo) > 0.0 { d.d_visible(wo, w) as f64 } else { 0.0 });
            assert!((vis - 1.0).abs() < 5e-3, "∫D_wo = {vis} for {ax},{ay}");
        }
    }

    #[test]
    fn smoothness_and_remap() {
        assert!(TrowbridgeReitz::new(0.0, 0.0).effectively_smooth());
        assert!(TrowbridgeReitz::from_roughness(1e-7, 0.0, true).effectively_smooth());
        assert!(!TrowbridgeReitz::from_roughness(0.01, 0.0, true).effectively_smooth());
        assert_eq!(TrowbridgeReitz::from_roughness(0.25, 0.04, true), TrowbridgeReitz::new(0.5, 0.2));
        assert_eq!(TrowbridgeReitz::from_roughness(0.25, 0.04, false), TrowbridgeReitz::new(0.25, 0.04));
        let d = TrowbridgeReitz::new(0.3, 0.3);
        assert_eq!(d.g1(Vec3::Z), 1.0);
        let w = Vec3::new(0.8, 0.0, 0.6);
        assert!((d.g(w, w) - 1.0 / (1.0 + 2.0 * d.lambda(w))).abs() < 1e-6);
    }
}
