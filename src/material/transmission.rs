//! Lambertian reflection plus Lambertian transmission: pbrt-v4
//! `DiffuseTransmissionBxDF`.

use super::bsdf::{BsdfFlags, BsdfSample};
use crate::math::sampling::{cosine_hemisphere, cosine_hemisphere_pdf};
use crate::math::{Vec2, Vec3};
use crate::spectrum::Rgb;
use std::f32::consts::FRAC_1_PI;

/// `f = r/π` on `wo`'s side, `t/π` on the other side; sampled by picking a
/// side with probability proportional to `max(r)` and `max(t)`, then a
/// cosine-weighted direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiffuseTransmission {
    /// Diffuse reflectance (pbrt `reflectance`).
    pub r: Rgb,
    /// Diffuse transmittance (pbrt `transmittance`).
    pub t: Rgb,
}

impl DiffuseTransmission {
    /// From reflectance and transmittance (pbrt also multiplies both by `scale`).
    pub fn new(r: Rgb, t: Rgb) -> DiffuseTransmission {
        DiffuseTransmission { r, t }
    }

    /// Lobe kinds: diffuse reflection and/or transmission.
    pub fn flags(&self) -> BsdfFlags {
        let mut f = BsdfFlags::UNSET;
        if !self.r.is_black() {
            f = f | BsdfFlags::REFLECTION | BsdfFlags::DIFFUSE;
        }
        if !self.t.is_black() {
            f = f | BsdfFlags::TRANSMISSION | BsdfFlags::DIFFUSE;
        }
        f
    }

    /// Probabilities of choosing reflection and transmission.
    fn lobe_probs(&self) -> (f32, f32) {
        let (pr, pt) = (self.r.max_component(), self.t.max_component());
        let s = pr + pt;
        if s > 0.0 {
            (pr / s, pt / s)
        } else {
            (0.0, 0.0)
        }
    }

    /// `f(wo, wi)`.
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Rgb {
        if wo.z * wi.z > 0.0 {
            self.r * FRAC_1_PI
        } else if wo.z * wi.z < 0.0 {
            self.t * FRAC_1_PI
        } else {
            Rgb::ZERO
        }
    }

    /// Solid-angle pdf of [`sample`](Self::sample).
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let (pr, pt) = self.lobe_probs();
        let c = cosine_hemisphere_pdf(wi.z.abs());
        if wo.z * wi.z > 0.0 {
            pr * c
        } else if wo.z * wi.z < 0.0 {
            pt * c
        } else {
            0.0
        }
    }

    /// Samples `wi`: `uc` picks the side, `u` the cosine-weighted direction.
    pub fn sample(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        let (pr, pt) = self.lobe_probs();
        if wo.z == 0.0 || pr + pt == 0.0 {
            return None;
        }
        let mut wi = cosine_hemisphere(u);
        if wi.z == 0.0 {
            return None;
        }
        let transmission = uc >= pr;
        let (p, f) = if transmission { (pt, self.t) } else { (pr, self.r) };
        // Put wi on wo's side for reflection, the other side for transmission.
        if (wo.z < 0.0) != transmission {
            wi.z = -wi.z;
        }
        let pdf = p * cosine_hemisphere_pdf(wi.z.abs());
        // f cos / pdf = (f/π) cos / (p cos/π) = f / p.
        Some(BsdfSample { wi, weight: f * (1.0 / p), pdf, specular: false, transmission, eta: 1.0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sides_and_weights() {
        let b = DiffuseTransmission::new(Rgb::splat(0.25), Rgb::splat(0.75));
        let wo = Vec3::new(0.0, 0.6, -0.8);
        let s = b.sample(wo, 0.1, Vec2::new(0.3, 0.6)).unwrap();
        assert!(!s.transmission && s.wi.z < 0.0 && (s.weight.r - 1.0).abs() < 1e-6);
        let s = b.sample(wo, 0.9, Vec2::new(0.3, 0.6)).unwrap();
        assert!(s.transmission && s.wi.z > 0.0 && (s.pdf - b.pdf(wo, s.wi)).abs() < 1e-6);
        assert_eq!(b.eval(wo, s.wi), Rgb::splat(0.75 * FRAC_1_PI));
        assert!(b.flags().is_transmissive() && b.flags().is_non_specular());
    }
}
