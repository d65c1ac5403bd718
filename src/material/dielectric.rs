//! Dielectric interfaces: pbrt-v4 `DielectricBxDF` (smooth and rough) and
//! `ThinDielectricBxDF`.
//!
//! Conventions (as pbrt): the local `z` axis is the *geometric outside* of
//! the interface, and `eta = η_inside / η_outside`. `wo.z < 0` means the path
//! is inside; `wi.z` of the opposite sign to `wo.z` is a transmission. All
//! transmission values are for radiance transport (pbrt
//! `TransportMode::Radiance`): they include the `1/η²` factor, with
//! `η = BsdfSample::eta` the relative index crossed.

use super::bsdf::{BsdfFlags, BsdfSample};
use super::fresnel::{fr_dielectric, reflect, refract};
use super::microfacet::TrowbridgeReitz;
use crate::math::{Vec2, Vec3};
use crate::spectrum::Rgb;

/// A dielectric interface (glass, water) with a Trowbridge–Reitz microfacet
/// distribution; effectively smooth alphas give the Dirac specular
/// reflection/refraction pair, chosen by the Fresnel reflectance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dielectric {
    /// Relative index of refraction `η_inside / η_outside` (pbrt `eta`).
    pub eta: f32,
    /// Microfacet distribution.
    pub distrib: TrowbridgeReitz,
}

impl Dielectric {
    /// A dielectric with the given relative index and (already remapped) alphas.
    pub fn new(eta: f32, alpha_x: f32, alpha_y: f32) -> Dielectric {
        Dielectric { eta, distrib: TrowbridgeReitz::new(alpha_x, alpha_y) }
    }

    /// The same interface seen from the other side (`eta → 1/eta`), for a
    /// caller whose frame `z` points inside.
    pub fn flipped(&self) -> Dielectric {
        Dielectric { eta: 1.0 / self.eta, distrib: self.distrib }
    }

    /// True when the Dirac (smooth) model applies: smooth distribution or
    /// index-matched interface.
    #[inline]
    fn is_smooth(&self) -> bool {
        self.eta == 1.0 || self.distrib.effectively_smooth()
    }

    /// Lobe kinds (pbrt-v4 `DielectricBxDF::Flags`).
    pub fn flags(&self) -> BsdfFlags {
        let lobes =
            if self.eta == 1.0 { BsdfFlags::TRANSMISSION } else { BsdfFlags::REFLECTION | BsdfFlags::TRANSMISSION };
        // pbrt-v4 says Glossy for a rough index-matched interface, but that
        // case samples a Dirac pass-through: report it as Specular.
        lobes | if self.is_smooth() { BsdfFlags::SPECULAR } else { BsdfFlags::GLOSSY }
    }

    /// Generalised half vector of `(wo, wi)` facing `+z`, with the relative
    /// index `etap` crossed and whether it is a reflection; `None` for
    /// degenerate or back-facing configurations.
    fn half_vector(&self, wo: Vec3, wi: Vec3) -> Option<(Vec3, f32, bool)> {
        let (cos_o, cos_i) = (wo.z, wi.z);
        if cos_i == 0.0 || cos_o == 0.0 {
            return None;
        }
        let reflect = cos_i * cos_o > 0.0;
        let etap = if reflect {
            1.0
        } else if cos_o > 0.0 {
            self.eta
        } else {
            1.0 / self.eta
        };
        let wm = wi * etap + wo;
        if wm.length_squared() == 0.0 {
            return None;
        }
        let mut wm = wm.normalize();
        if wm.z < 0.0 {
            wm = -wm;
        }
        // Discard back-facing microfacets.
        if wm.dot(wi) * cos_i < 0.0 || wm.dot(wo) * cos_o < 0.0 {
            return None;
        }
        Some((wm, etap, reflect))
    }

    /// `f(wo, wi)` in radiance mode (zero for the smooth case).
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Rgb {
        if self.is_smooth() {
            return Rgb::ZERO;
        }
        let Some((wm, etap, is_reflect)) = self.half_vector(wo, wi) else { return Rgb::ZERO };
        let d = &self.distrib;
        let f = fr_dielectric(wo.dot(wm), self.eta);
        let v = if is_reflect {
            d.d(wm) * d.g(wo, wi) * f / (4.0 * wi.z * wo.z).abs()
        } else {
            let denom = (wi.dot(wm) + wo.dot(wm) / etap).powi(2) * wi.z * wo.z;
            let ft = d.d(wm) * (1.0 - f) * d.g(wo, wi) * (wi.dot(wm) * wo.dot(wm) / denom).abs();
            ft / (etap * etap)
        };
        Rgb::splat(v)
    }

    /// Solid-angle pdf of [`sample`](Self::sample) (0 for the smooth case).
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if self.is_smooth() {
            return 0.0;
        }
        let Some((wm, etap, is_reflect)) = self.half_vector(wo, wi) else { return 0.0 };
        let r = fr_dielectric(wo.dot(wm), self.eta);
        let t = 1.0 - r;
        if is_reflect {
            self.distrib.pdf(wo, wm) / (4.0 * wo.dot(wm).abs()) * r / (r + t)
        } else {
            let denom = (wi.dot(wm) + wo.dot(wm) / etap).powi(2);
            let dwm_dwi = wi.dot(wm).abs() / denom;
            self.distrib.pdf(wo, wm) * dwm_dwi * t / (r + t)
        }
    }

    /// Samples `wi` for `wo`: `uc` picks reflection (probability `R`) or
    /// transmission, `u` the microfacet normal.
    pub fn sample(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        if wo.z == 0.0 {
            return None;
        }
        if self.is_smooth() {
            let r = fr_dielectric(wo.z, self.eta);
            let t = 1.0 - r;
            if uc < r / (r + t) {
                let wi = Vec3::new(-wo.x, -wo.y, wo.z);
                // f = R/|cos| δ, probability R: weight 1.
                return Some(BsdfSample::reflection(wi, Rgb::ONE, r / (r + t), true));
            }
            let (wi, etap) = refract(wo, Vec3::Z, self.eta)?;
            // f = T/(|cos| η²) δ, probability T: weight 1/η².
            return Some(BsdfSample {
                wi,
                weight: Rgb::splat(1.0 / (etap * etap)),
                pdf: t / (r + t),
                specular: true,
                transmission: true,
                eta: etap,
            });
        }
        let d = &self.distrib;
        let wm = d.sample_wm(wo, u);
        let r = fr_dielectric(wo.dot(wm), self.eta);
        let t = 1.0 - r;
        if uc < r / (r + t) {
            let wi = reflect(wo, wm);
            if wo.z * wi.z <= 0.0 {
                return None;
            }
            let pdf = d.pdf(wo, wm) / (4.0 * wo.dot(wm).abs()) * r / (r + t);
            let f = d.d(wm) * d.g(wo, wi) * r / (4.0 * wi.z * wo.z);
            if !(pdf > 0.0) {
                return None;
            }
            return Some(BsdfSample::reflection(wi, Rgb::splat(f * wi.z.abs() / pdf), pdf, false));
        }
        let (wi, etap) = refract(wo, wm, self.eta)?;
        if wo.z * wi.z >= 0.0 {
            return None;
        }
        let denom = (wi.dot(wm) + wo.dot(wm) / etap).powi(2);
        let dwm_dwi = wi.dot(wm).abs() / denom;
        let pdf = d.pdf(wo, wm) * dwm_dwi * t / (r + t);
        if !(pdf > 0.0) {
            return None;
        }
        let ft = t * d.d(wm) * d.g(wo, wi) * (wi.dot(wm) * wo.dot(wm) / (wi.z * wo.z * denom)).abs() / (etap * etap);
        Some(BsdfSample {
            wi,
            weight: Rgb::splat(ft * wi.z.abs() / pdf),
            pdf,
            specular: false,
            transmission: true,
            eta: etap,
        })
    }
}

/// A thin dielectric slab (pbrt-v4 `ThinDielectricBxDF`): specular
/// reflection with the multiply-bounced reflectance `R' = R + T² R / (1 − R²)`
/// or straight-through transmission `wi = -wo` (no bending, `eta = 1`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThinDielectric {
    /// Index of refraction of the slab relative to its surroundings.
    pub eta: f32,
}

impl ThinDielectric {
    /// A thin slab of relative index `eta`.
    pub fn new(eta: f32) -> ThinDielectric {
        ThinDielectric { eta }
    }

    /// Lobe kinds: specular reflection and transmission.
    pub fn flags(&self) -> BsdfFlags {
        BsdfFlags::REFLECTION | BsdfFlags::TRANSMISSION | BsdfFlags::SPECULAR
    }

    /// Reflectance `R'` and transmittance `1 − R'` of the slab at `|cos θ|`.
    pub fn reflectance(&self, cos_theta: f32) -> (f32, f32) {
        let mut r = fr_dielectric(cos_theta.abs(), self.eta);
        let mut t = 1.0 - r;
        if r < 1.0 {
            r += t * t * r / (1.0 - r * r);
            t = 1.0 - r;
        }
        (r, t)
    }

    /// Always zero: only Dirac lobes.
    pub fn eval(&self, _wo: Vec3, _wi: Vec3) -> Rgb {
        Rgb::ZERO
    }

    /// Always zero: only Dirac lobes.
    pub fn pdf(&self, _wo: Vec3, _wi: Vec3) -> f32 {
        0.0
    }

    /// Picks reflection (probability `R'`) or transmission with `uc`; the
    /// weight is 1 either way.
    pub fn sample(&self, wo: Vec3, uc: f32, _u: Vec2) -> Option<BsdfSample> {
        if wo.z == 0.0 {
            return None;
        }
        let (r, t) = self.reflectance(wo.z);
        if uc < r / (r + t) {
            return Some(BsdfSample::reflection(Vec3::new(-wo.x, -wo.y, wo.z), Rgb::ONE, r / (r + t), true));
        }
        Some(BsdfSample { wi: -wo, weight: Rgb::ONE, pdf: t / (r + t), specular: true, transmission: true, eta: 1.0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_dielectric_chooses_by_fresnel() {
        let g = Dielectric::new(1.5, 0.0, 0.0);
        assert!(g.flags().is_specular() && g.flags().is_transmissive());
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let r = fr_dielectric(0.8, 1.5);
        let s = g.sample(wo, r * 0.99, Vec2::ZERO).unwrap();
        assert!(!s.transmission && s.wi.z > 0.0 && (s.pdf - r).abs() < 1e-6 && s.weight == Rgb::ONE);
        let s = g.sample(wo, r * 1.01, Vec2::ZERO).unwrap();
        assert!(s.transmission && s.wi.z < 0.0 && s.eta == 1.5);
        assert!((s.weight.g - 1.0 / 2.25).abs() < 1e-6 && (s.pdf - (1.0 - r)).abs() < 1e-6);
        // From inside beyond the critical angle: always reflects.
        let inside = Vec3::new(0.9, 0.0, -(1.0f32 - 0.81).sqrt());
        for uc in [0.0, 0.5, 0.999] {
            let s = g.sample(inside, uc, Vec2::ZERO).unwrap();
            assert!(!s.transmission && s.wi.z < 0.0);
        }
    }

    #[test]
    fn flipped_is_the_same_interface_seen_from_inside() {
        let g = Dielectric::new(1.5, 0.3, 0.2);
        let f = g.flipped();
        let m = |w: Vec3| Vec3::new(w.x, w.y, -w.z);
        let pairs = [
            (Vec3::new(0.3, 0.4, 0.7), Vec3::new(-0.2, 0.1, -0.9)),
            (Vec3::new(0.1, -0.5, -0.6), Vec3::new(0.6, 0.3, -0.4)),
        ];
        for (wo, wi) in pairs {
            let (wo, wi) = (wo.normalize(), wi.normalize());
            let (a, b) = (g.eval(wo, wi).g, f.eval(m(wo), m(wi)).g);
            assert!((a - b).abs() <= 1e-5 * a.max(b) && a > 0.0, "{a} vs {b}");
            assert!((g.pdf(wo, wi) - f.pdf(m(wo), m(wi))).abs() <= 1e-4 * g.pdf(wo, wi));
        }
        assert_eq!(Dielectric::new(1.0, 0.3, 0.3).flags(), BsdfFlags::TRANSMISSION | BsdfFlags::SPECULAR);
    }

    #[test]
    fn thin_dielectric() {
        let t = ThinDielectric::new(1.5);
        let (r, tr) = t.reflectance(1.0);
        // R = 0.04 → R' = 0.04 + 0.9216·0.04/(1−0.0016) = 2R/(1+R).
        assert!((r - 0.08 / 1.04).abs() < 1e-6 && (r + tr - 1.0).abs() < 1e-6);
        let wo = Vec3::new(0.3, 0.4, 0.866).normalize();
        let s = t.sample(wo, 0.99, Vec2::ZERO).unwrap();
        assert!(s.transmission && s.wi == -wo && s.eta == 1.0 && s.weight == Rgb::ONE);
        let s = t.sample(wo, 0.0, Vec2::ZERO).unwrap();
        assert!(!s.transmission && s.wi.z > 0.0);
    }

    #[test]
    fn rough_sample_matches_eval_and_pdf() {
        for eta in [1.5f32, 1.0 / 1.5] {
            let g = Dielectric::new(eta, 0.3, 0.2);
            for wo in [Vec3::new(0.3, 0.4, 0.7).normalize(), Vec3::new(-0.5, 0.1, -0.6).normalize()] {
                for i in 0..256 {
                    let uc = ((i * 97) % 256) as f32 / 256.0;
                    let u = Vec2::new((i as f32 + 0.5) / 256.0, ((i * 37) % 256) as f32 / 256.0 + 0.001);
                    let Some(s) = g.sample(wo, uc, u) else { continue };
                    assert_eq!(s.transmission, s.wi.z * wo.z < 0.0);
                    let pdf = g.pdf(wo, s.wi);
                    assert!((pdf - s.pdf).abs() <= 2e-3 * pdf, "pdf {pdf} vs {}", s.pdf);
                    let w = g.eval(wo, s.wi) * (s.wi.z.abs() / pdf);
                    assert!((w.g - s.weight.g).abs() <= 2e-3 * w.g.max(1e-3), "{w:?} {:?}", s.weight);
                }
            }
        }
    }
}
