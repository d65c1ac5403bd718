//! Materials and their BSDFs.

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
