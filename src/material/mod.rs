//! Materials and their BSDFs.
//!
//! A [`Material`] is what the scene says; a [`Bsdf`] is what the integrator
//! evaluates at a shading point, in the local shading frame (`z` = normal,
//! both directions pointing away from the surface).

mod bsdf;
mod conductor;
mod dielectric;
pub mod fresnel;
pub mod microfacet;
mod transmission;
pub use bsdf::{Bsdf, BsdfFlags, BsdfSample};
pub use conductor::RoughConductor;
pub use dielectric::{Dielectric, ThinDielectric};
pub use microfacet::{roughness_to_alpha, TrowbridgeReitz};
pub use transmission::DiffuseTransmission;

use crate::spectrum::Rgb;

/// A surface material as described by the scene (pbrt `Material`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Material {
    /// Ideal diffuse (Lambertian) reflector, pbrt `diffuse`.
    Diffuse {
        /// Albedo in `[0,1]` per channel.
        reflectance: Rgb,
    },
    /// Ideal specular mirror with a constant reflectance (a Dirac BRDF).
    Mirror {
        /// Reflectance per channel.
        reflectance: Rgb,
    },
    /// pbrt `conductor`: Fresnel of a complex index `eta + i k` per channel,
    /// Trowbridge–Reitz roughness (a Dirac mirror when effectively smooth).
    Conductor(RoughConductor),
    /// pbrt `dielectric`: glass-like interface of relative index `eta`
    /// (inside over outside), smooth or rough.
    Dielectric(Dielectric),
    /// pbrt `thindielectric`: a thin slab (window pane), no refraction offset.
    ThinDielectric(ThinDielectric),
    /// pbrt `diffusetransmission`: Lambertian reflection and transmission.
    DiffuseTransmission(DiffuseTransmission),
}

impl Material {
    /// The BSDF of this material (no textures yet, so position-independent).
    #[inline]
    pub fn bsdf(&self) -> Bsdf {
        match *self {
            Material::Diffuse { reflectance } => Bsdf::Diffuse { reflectance },
            Material::Mirror { reflectance } => Bsdf::Mirror { reflectance },
            Material::Conductor(c) => Bsdf::Conductor(c),
            Material::Dielectric(d) => Bsdf::Dielectric(d),
            Material::ThinDielectric(d) => Bsdf::ThinDielectric(d),
            Material::DiffuseTransmission(d) => Bsdf::DiffuseTransmission(d),
        }
    }

    /// Hemispherical reflectance used where a diffuse approximation is needed
    /// (radiosity): the albedo, or the normal-incidence Fresnel reflectance.
    pub fn albedo(&self) -> Rgb {
        match *self {
            Material::Diffuse { reflectance } | Material::Mirror { reflectance } => reflectance,
            Material::Conductor(c) => c.fresnel(1.0),
            Material::Dielectric(d) => Rgb::splat(fresnel::fr_dielectric(1.0, d.eta)),
            Material::ThinDielectric(d) => Rgb::splat(d.reflectance(1.0).0),
            Material::DiffuseTransmission(d) => d.r,
        }
    }

    /// Type name, for reports.
    pub fn type_name(&self) -> &'static str {
        match self {
            Material::Diffuse { .. } => "diffuse",
            Material::Mirror { .. } => "mirror",
            Material::Conductor(_) => "conductor",
            Material::Dielectric(_) => "dielectric",
            Material::ThinDielectric(_) => "thindielectric",
            Material::DiffuseTransmission(_) => "diffusetransmission",
        }
    }
}
