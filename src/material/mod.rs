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
    /// Ideal specular mirror (a Dirac BRDF), pbrt `conductor` with roughness 0
    /// (reflectance from the conductor's Fresnel at normal incidence) or
    /// an explicit `reflectance`.
    Mirror {
        /// Reflectance per channel.
        reflectance: Rgb,
    },
}

impl Material {
    /// The BSDF of this material (no textures yet, so position-independent).
    #[inline]
    pub fn bsdf(&self) -> Bsdf {
        match *self {
            Material::Diffuse { reflectance } => Bsdf::Diffuse { reflectance },
            Material::Mirror { reflectance } => Bsdf::Mirror { reflectance },
        }
    }

    /// Hemispherical albedo (used where a diffuse approximation is needed).
    pub fn albedo(&self) -> Rgb {
        match *self {
            Material::Diffuse { reflectance } | Material::Mirror { reflectance } => reflectance,
        }
    }

    /// pbrt type name, for reports.
    pub fn type_name(&self) -> &'static str {
        match self {
            Material::Diffuse { .. } => "diffuse",
            Material::Mirror { .. } => "mirror",
        }
    }
}
