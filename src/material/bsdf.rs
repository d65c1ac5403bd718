use crate::math::sampling::{cosine_hemisphere, cosine_hemisphere_pdf};
use crate::math::{Vec2, Vec3};
use crate::spectrum::Rgb;
use std::f32::consts::FRAC_1_PI;

/// A BSDF in the local shading frame. Closed set → enum dispatch on the hot path.
///
/// Directions are unit vectors pointing away from the surface; `wo.z > 0` is
/// guaranteed by the caller (the frame is flipped to the viewer's side), so
/// these reflect on either side of a surface, as pbrt's do.
#[derive(Clone, Copy, Debug)]
pub enum Bsdf {
    /// Lambertian: `f = R / π`.
    Diffuse {
        /// Albedo.
        reflectance: Rgb,
    },
    /// Ideal mirror: `f = R δ(ωi − reflect(ωo)) / |cos θi|`.
    Mirror {
        /// Reflectance.
        reflectance: Rgb,
    },
    /// Rough (or smooth) conductor.
    Conductor(super::RoughConductor),
    /// Rough (or smooth) dielectric interface.
    Dielectric(super::Dielectric),
    /// Thin dielectric slab.
    ThinDielectric(super::ThinDielectric),
    /// Lambertian reflection + transmission.
    DiffuseTransmission(super::DiffuseTransmission),
    /// Dielectric coating over a diffuse or conductor base (stochastic
    /// layered model).
    Layered(super::Layered),
    /// No surface (pbrt `interface`): integrators continue the ray through
    /// it without counting a bounce. Black, never sampled.
    Null,
}

/// A sampled incident direction.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    /// Incident direction (local frame).
    pub wi: Vec3,
    /// `f(wo, wi) |cos θi| / pdf`: the throughput multiplier.
    pub weight: Rgb,
    /// Solid-angle pdf; for Dirac lobes, the discrete probability of the
    /// chosen lobe (1 when there is only one) and never used for MIS.
    pub pdf: f32,
    /// True for a Dirac lobe: light sampling cannot reach it, MIS does not apply.
    pub specular: bool,
    /// True when `wi` is on the other side of the surface (`wi.z` and `wo.z`
    /// have opposite signs).
    pub transmission: bool,
    /// Relative index of refraction crossed by a transmission (pbrt-v4
    /// `BSDFSample::eta`: `η_wi-side / η_wo-side`); 1 for reflection and for
    /// non-refracting transmission.
    pub eta: f32,
}

impl BsdfSample {
    /// A reflection sample (`transmission = false`, `eta = 1`).
    #[inline]
    pub fn reflection(wi: Vec3, weight: Rgb, pdf: f32, specular: bool) -> BsdfSample {
        BsdfSample { wi, weight, pdf, specular, transmission: false, eta: 1.0 }
    }
}

/// Lobe kinds of a BSDF, as pbrt-v4 `BxDFFlags` (a small bit set).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct BsdfFlags(pub u8);

impl BsdfFlags {
    /// No lobes (black).
    pub const UNSET: BsdfFlags = BsdfFlags(0);
    /// Has reflection lobes.
    pub const REFLECTION: BsdfFlags = BsdfFlags(1);
    /// Has transmission lobes.
    pub const TRANSMISSION: BsdfFlags = BsdfFlags(2);
    /// Has diffuse lobes.
    pub const DIFFUSE: BsdfFlags = BsdfFlags(4);
    /// Has glossy (non-Dirac, non-diffuse) lobes.
    pub const GLOSSY: BsdfFlags = BsdfFlags(8);
    /// Has Dirac lobes.
    pub const SPECULAR: BsdfFlags = BsdfFlags(16);

    /// True when every bit of `other` is set in `self`.
    #[inline]
    pub fn contains(self, other: BsdfFlags) -> bool {
        self.0 & other.0 == other.0
    }
    /// True when reflection lobes are present.
    #[inline]
    pub fn is_reflective(self) -> bool {
        self.contains(BsdfFlags::REFLECTION)
    }
    /// True when transmission lobes are present.
    #[inline]
    pub fn is_transmissive(self) -> bool {
        self.contains(BsdfFlags::TRANSMISSION)
    }
    /// True when some lobe is not Dirac (light sampling is useful): pbrt `IsNonSpecular`.
    #[inline]
    pub fn is_non_specular(self) -> bool {
        self.0 & (BsdfFlags::DIFFUSE.0 | BsdfFlags::GLOSSY.0) != 0
    }
    /// True when there is a Dirac lobe.
    #[inline]
    pub fn is_specular(self) -> bool {
        self.contains(BsdfFlags::SPECULAR)
    }
}

impl std::ops::BitOr for BsdfFlags {
    type Output = BsdfFlags;
    #[inline]
    fn bitor(self, o: BsdfFlags) -> BsdfFlags {
        BsdfFlags(self.0 | o.0)
    }
}

impl Bsdf {
    /// True for [`Bsdf::Null`] (an `interface` surface to pass through).
    #[inline]
    pub fn is_null(&self) -> bool {
        matches!(self, Bsdf::Null)
    }

    /// True when the BSDF has only Dirac lobes (no point in light sampling).
    #[inline]
    pub fn is_specular(&self) -> bool {
        !self.flags().is_non_specular()
    }

    /// The BSDF seen from the other side of the surface: the integrator
    /// flips the shading frame toward the viewer, so an interface with an
    /// inside and an outside (a dielectric) must swap its indices.
    #[inline]
    pub fn flipped(&self) -> Bsdf {
        match self {
            Bsdf::Dielectric(d) => Bsdf::Dielectric(d.flipped()),
            b => *b,
        }
    }

    /// Lobe kinds of this BSDF.
    #[inline]
    pub fn flags(&self) -> BsdfFlags {
        match self {
            Bsdf::Diffuse { reflectance } if reflectance.is_black() => BsdfFlags::UNSET,
            Bsdf::Diffuse { .. } => BsdfFlags::REFLECTION | BsdfFlags::DIFFUSE,
            Bsdf::Mirror { .. } => BsdfFlags::REFLECTION | BsdfFlags::SPECULAR,
            Bsdf::Conductor(c) => c.flags(),
            Bsdf::Dielectric(d) => d.flags(),
            Bsdf::ThinDielectric(d) => d.flags(),
            Bsdf::DiffuseTransmission(d) => d.flags(),
            Bsdf::Layered(c) => c.flags(),
            Bsdf::Null => BsdfFlags::UNSET,
        }
    }

    /// `f(wo, wi)`; zero for Dirac lobes and for transmission.
    ///
    /// The Lambertian case is inlined into the callers (the render loop's
    /// instruction-set variants); the other models are one call away.
    #[inline(always)]
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Rgb {
        if let Bsdf::Diffuse { reflectance } = *self {
            return if wo.z > 0.0 && wi.z > 0.0 { reflectance * FRAC_1_PI } else { Rgb::ZERO };
        }
        self.eval_general(wo, wi)
    }

    /// [`Bsdf::eval`] for any model.
    #[inline(never)]
    fn eval_general(&self, wo: Vec3, wi: Vec3) -> Rgb {
        match *self {
            Bsdf::Diffuse { reflectance } => {
                if wo.z > 0.0 && wi.z > 0.0 {
                    reflectance * FRAC_1_PI
                } else {
                    Rgb::ZERO
                }
            }
            Bsdf::Mirror { .. } => Rgb::ZERO,
            Bsdf::Conductor(c) => c.eval(wo, wi),
            Bsdf::Dielectric(d) => d.eval(wo, wi),
            Bsdf::ThinDielectric(d) => d.eval(wo, wi),
            Bsdf::DiffuseTransmission(d) => d.eval(wo, wi),
            Bsdf::Layered(c) => c.eval(wo, wi),
            Bsdf::Null => Rgb::ZERO,
        }
    }

    /// Solid-angle pdf with which [`Bsdf::sample`] picks `wi` (0 for Dirac
    /// lobes). Lambertian inline, as in [`Bsdf::eval`].
    #[inline(always)]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if let Bsdf::Diffuse { .. } = *self {
            return if wo.z > 0.0 && wi.z > 0.0 { cosine_hemisphere_pdf(wi.z) } else { 0.0 };
        }
        self.pdf_general(wo, wi)
    }

    /// [`Bsdf::pdf`] for any model.
    #[inline(never)]
    fn pdf_general(&self, wo: Vec3, wi: Vec3) -> f32 {
        match *self {
            Bsdf::Diffuse { .. } => {
                if wo.z > 0.0 && wi.z > 0.0 {
                    cosine_hemisphere_pdf(wi.z)
                } else {
                    0.0
                }
            }
            Bsdf::Mirror { .. } => 0.0,
            Bsdf::Conductor(c) => c.pdf(wo, wi),
            Bsdf::Dielectric(d) => d.pdf(wo, wi),
            Bsdf::ThinDielectric(d) => d.pdf(wo, wi),
            Bsdf::DiffuseTransmission(d) => d.pdf(wo, wi),
            Bsdf::Layered(c) => c.pdf(wo, wi),
            Bsdf::Null => 0.0,
        }
    }

    /// Samples an incident direction for outgoing `wo`, using `uc` to choose
    /// a lobe and `u` in `[0,1)²` for the direction. Lambertian inline, as
    /// in [`Bsdf::eval`].
    #[inline(always)]
    pub fn sample(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        if let Bsdf::Diffuse { reflectance } = *self {
            if wo.z <= 0.0 {
                return None;
            }
            let wi = cosine_hemisphere(u);
            let pdf = cosine_hemisphere_pdf(wi.z);
            // f cos / pdf = (R/π) cos / (cos/π) = R.
            return (pdf > 0.0).then(|| BsdfSample::reflection(wi, reflectance, pdf, false));
        }
        self.sample_general(wo, uc, u)
    }

    /// [`Bsdf::sample`] for any model.
    #[inline(never)]
    fn sample_general(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        match *self {
            Bsdf::Conductor(c) => return c.sample(wo, uc, u),
            Bsdf::Dielectric(d) => return d.sample(wo, uc, u),
            Bsdf::ThinDielectric(d) => return d.sample(wo, uc, u),
            Bsdf::DiffuseTransmission(d) => return d.sample(wo, uc, u),
            Bsdf::Layered(c) => return c.sample(wo, uc, u),
            Bsdf::Null => return None,
            _ => {}
        }
        if wo.z <= 0.0 {
            return None;
        }
        match *self {
            Bsdf::Diffuse { reflectance } => {
                let wi = cosine_hemisphere(u);
                let pdf = cosine_hemisphere_pdf(wi.z);
                if pdf <= 0.0 {
                    return None;
                }
                // f cos / pdf = (R/π) cos / (cos/π) = R.
                Some(BsdfSample::reflection(wi, reflectance, pdf, false))
            }
            Bsdf::Mirror { reflectance } => {
                Some(BsdfSample::reflection(Vec3::new(-wo.x, -wo.y, wo.z), reflectance, 1.0, true))
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::sampling::uniform_sphere;

    /// ∫ f cos dω over the hemisphere equals the albedo (energy), estimated
    /// with stratified uniform-sphere samples.
    #[test]
    fn diffuse_albedo_and_reciprocity() {
        let b = Bsdf::Diffuse { reflectance: Rgb::splat(0.8) };
        let wo = Vec3::new(0.3, 0.1, 0.9).normalize();
        let n = 256;
        let mut sum = 0.0f64;
        for i in 0..n {
            for j in 0..n {
                let wi = uniform_sphere(Vec2::new((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32));
                let f = b.eval(wo, wi);
                sum += (f.r * wi.z.max(0.0)) as f64 * 4.0 * std::f64::consts::PI;
                assert_eq!(b.eval(wo, wi), b.eval(wi, wo));
            }
        }
        let albedo = sum / (n * n) as f64;
        assert!((albedo - 0.8).abs() < 2e-3, "albedo {albedo}");
    }

    #[test]
    fn diffuse_sampling_weight_matches_eval_over_pdf() {
        let b = Bsdf::Diffuse { reflectance: Rgb::new(0.2, 0.5, 0.7) };
        let wo = Vec3::Z;
        for i in 0..16 {
            let s = b.sample(wo, 0.5, Vec2::new((i as f32 + 0.5) / 16.0, 0.37)).unwrap();
            let f = b.eval(wo, s.wi);
            let w = f * (s.wi.z / s.pdf);
            assert!((w.g - s.weight.g).abs() < 1e-4);
            assert!((b.pdf(wo, s.wi) - s.pdf).abs() < 1e-5);
        }
    }

    #[test]
    fn mirror_reflects() {
        let b = Bsdf::Mirror { reflectance: Rgb::ONE };
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let s = b.sample(wo, 0.5, Vec2::ZERO).unwrap();
        assert!(s.specular && (s.wi - Vec3::new(-0.6, 0.0, 0.8)).length() < 1e-6);
        assert!(b.eval(wo, s.wi).is_black() && b.pdf(wo, s.wi) == 0.0);
    }
}
