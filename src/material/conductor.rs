//! Rough (and smooth) conductor: pbrt-v4 `ConductorBxDF`.

use super::bsdf::{BsdfFlags, BsdfSample};
use super::fresnel::{fr_complex_rgb, reflect};
use super::microfacet::TrowbridgeReitz;
use crate::math::{Vec2, Vec3};
use crate::spectrum::Rgb;

/// A conductor with complex index `eta + i k` per RGB channel and a
/// Trowbridge–Reitz microfacet distribution. When the distribution is
/// [effectively smooth](TrowbridgeReitz::effectively_smooth) it is a Dirac
/// mirror weighted by the Fresnel term; otherwise the Torrance–Sparrow BRDF
/// `f = D(wm) F(wo·wm) G(wo, wi) / (4 cos θo cos θi)` sampled with visible
/// normals. Reflection only, on whichever side `wo` is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughConductor {
    /// Real part of the index of refraction (relative to the outside), per channel.
    pub eta: Rgb,
    /// Absorption coefficient (imaginary part of the index), per channel.
    pub k: Rgb,
    /// Microfacet distribution.
    pub distrib: TrowbridgeReitz,
}

impl RoughConductor {
    /// A conductor with the given index and (already remapped) alphas.
    pub fn new(eta: Rgb, k: Rgb, alpha_x: f32, alpha_y: f32) -> RoughConductor {
        RoughConductor { eta, k, distrib: TrowbridgeReitz::new(alpha_x, alpha_y) }
    }

    /// pbrt's `reflectance` parameterisation: eta = 1 and
    /// `k = 2 sqrt(r) / sqrt(1 - r)` with `r` clamped to 0.9999, which makes
    /// the normal-incidence Fresnel reflectance equal to `r`.
    pub fn from_reflectance(r: Rgb, alpha_x: f32, alpha_y: f32) -> RoughConductor {
        let k = |r: f32| {
            let r = r.clamp(0.0, 0.9999);
            2.0 * r.sqrt() / (1.0 - r).sqrt()
        };
        RoughConductor::new(Rgb::ONE, Rgb::new(k(r.r), k(r.g), k(r.b)), alpha_x, alpha_y)
    }

    /// Lobe kinds: specular or glossy reflection.
    pub fn flags(&self) -> BsdfFlags {
        if self.distrib.effectively_smooth() {
            BsdfFlags::REFLECTION | BsdfFlags::SPECULAR
        } else {
            BsdfFlags::REFLECTION | BsdfFlags::GLOSSY
        }
    }

    /// Fresnel reflectance at the given incidence cosine.
    #[inline]
    pub fn fresnel(&self, cos_theta: f32) -> Rgb {
        fr_complex_rgb(cos_theta.abs(), self.eta, self.k)
    }

    /// `f(wo, wi)`; zero for the smooth (Dirac) case and across the surface.
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Rgb {
        if wo.z * wi.z <= 0.0 || self.distrib.effectively_smooth() {
            return Rgb::ZERO;
        }
        let (cos_o, cos_i) = (wo.z.abs(), wi.z.abs());
        let wm = wi + wo;
        if wm.length_squared() == 0.0 {
            return Rgb::ZERO;
        }
        let wm = wm.normalize();
        let f = self.fresnel(wo.dot(wm));
        f * (self.distrib.d(wm) * self.distrib.g(wo, wi) / (4.0 * cos_i * cos_o))
    }

    /// Solid-angle pdf of [`sample`](Self::sample) (0 for the smooth case).
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z * wi.z <= 0.0 || self.distrib.effectively_smooth() {
            return 0.0;
        }
        let wm = wo + wi;
        if wm.length_squared() == 0.0 {
            return 0.0;
        }
        let mut wm = wm.normalize();
        if wm.z < 0.0 {
            wm = -wm;
        }
        self.distrib.pdf(wo, wm) / (4.0 * wo.dot(wm).abs())
    }

    /// Samples `wi` for `wo` (`uc` is unused: one lobe; kept for a uniform
    /// interface). Returns `None` when the sampled direction falls under the
    /// surface.
    pub fn sample(&self, wo: Vec3, _uc: f32, u: Vec2) -> Option<BsdfSample> {
        if self.distrib.effectively_smooth() {
            if wo.z == 0.0 {
                return None;
            }
            let wi = Vec3::new(-wo.x, -wo.y, wo.z);
            // f = F / |cos θi| δ, pdf 1: weight = F.
            return Some(BsdfSample::reflection(wi, self.fresnel(wi.z), 1.0, true));
        }
        if wo.z == 0.0 {
            return None;
        }
        let wm = self.distrib.sample_wm(wo, u);
        let wi = reflect(wo, wm);
        if wo.z * wi.z <= 0.0 {
            return None;
        }
        let pdf = self.distrib.pdf(wo, wm) / (4.0 * wo.dot(wm).abs());
        let (cos_o, cos_i) = (wo.z.abs(), wi.z.abs());
        if cos_o == 0.0 || cos_i == 0.0 || !(pdf > 0.0) {
            return None;
        }
        let f = self.fresnel(wo.dot(wm)) * (self.distrib.d(wm) * self.distrib.g(wo, wi) / (4.0 * cos_i * cos_o));
        Some(BsdfSample::reflection(wi, f * (cos_i / pdf), pdf, false))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_conductor_is_fresnel_mirror() {
        let c = RoughConductor::new(Rgb::new(0.2, 0.9, 1.1), Rgb::new(3.9, 2.4, 2.1), 0.0, 0.0);
        assert!(c.flags().is_specular());
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let s = c.sample(wo, 0.5, Vec2::new(0.3, 0.3)).unwrap();
        assert!(s.specular && !s.transmission && (s.wi - Vec3::new(-0.6, 0.0, 0.8)).length() < 1e-6);
        assert_eq!(s.weight, fr_complex_rgb(0.8, c.eta, c.k));
        assert!(c.eval(wo, s.wi).is_black() && c.pdf(wo, s.wi) == 0.0);
    }

    #[test]
    fn reflectance_parameterisation() {
        let c = RoughConductor::from_reflectance(Rgb::new(0.9, 0.5, 0.1), 0.0, 0.0);
        let f = c.fresnel(1.0);
        assert!((f.r - 0.9).abs() < 1e-4 && (f.g - 0.5).abs() < 1e-4 && (f.b - 0.1).abs() < 1e-4, "{f:?}");
    }

    #[test]
    fn sample_weight_is_f_cos_over_pdf() {
        let c = RoughConductor::new(Rgb::new(0.2, 0.9, 1.1), Rgb::new(3.9, 2.4, 2.1), 0.3, 0.1);
        let wo = Vec3::new(0.3, 0.4, 0.7).normalize();
        for i in 0..64 {
            let u = Vec2::new((i as f32 + 0.5) / 64.0, ((i * 37) % 64) as f32 / 64.0 + 0.005);
            let Some(s) = c.sample(wo, 0.5, u) else { continue };
            let pdf = c.pdf(wo, s.wi);
            assert!((pdf - s.pdf).abs() <= 1e-3 * pdf, "{pdf} vs {}", s.pdf);
            let w = c.eval(wo, s.wi) * (s.wi.z / pdf);
            assert!((w.g - s.weight.g).abs() <= 1e-3 * w.g.max(1e-3));
        }
    }
}
