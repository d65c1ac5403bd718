//! Materials and their BSDFs.
//!
//! A [`Material`] is what the scene says; a [`Bsdf`] is what the integrator
//! evaluates at a shading point, in the local shading frame (`z` = normal,
//! both directions pointing away from the surface).

mod bsdf;
mod conductor;
mod dielectric;
pub mod fresnel;
pub(crate) mod hash;
mod layered;
pub mod microfacet;
mod textured;
mod transmission;
pub use bsdf::{Bsdf, BsdfFlags, BsdfSample};
pub use conductor::RoughConductor;
pub use dielectric::{Dielectric, ThinDielectric};
pub use layered::{LayerBase, Layered};
pub use microfacet::{roughness_to_alpha, TrowbridgeReitz};
pub use textured::{CoatedConductorParams, CoatedDiffuseParams, ConductorSpec, Roughness, TexturedMaterial};
pub use transmission::DiffuseTransmission;

use crate::math::Vec3;
use crate::spectrum::Rgb;
use crate::texture::{FloatParam, TexCtx, Textures};

/// A surface material as described by the scene (pbrt `Material`).
///
/// Materials are `Copy`: textures are referred to by index into the scene's
/// [`Textures`], and `mix` refers to its two materials by index into the
/// scene's material list.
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
    /// pbrt `coateddiffuse`: a dielectric coating over a diffuse base
    /// (pbrt-v4's stochastic layered BSDF).
    CoatedDiffuse(CoatedDiffuseParams),
    /// pbrt `coatedconductor`: a dielectric coating over a conductor.
    CoatedConductor(CoatedConductorParams),
    /// A diffuse, diffuse-transmission, conductor or dielectric material
    /// with textured parameters.
    Textured(TexturedMaterial),
    /// pbrt `mix`: per intersection, `materials[1]` with probability
    /// `amount`, else `materials[0]` (chosen by hashing position and
    /// direction, as pbrt-v4).
    Mix {
        /// Indices of the two materials in the scene's material list.
        materials: [u32; 2],
        /// `amount`.
        amount: FloatParam,
    },
    /// pbrt `interface`: no surface, only a boundary (rays pass through).
    Interface,
}

impl Material {
    /// The BSDF when it does not depend on the shading point (no textures,
    /// not a mix); `None` otherwise.
    pub fn constant_bsdf(&self) -> Option<Bsdf> {
        Some(match *self {
            Material::Diffuse { reflectance } => Bsdf::Diffuse { reflectance },
            Material::Mirror { reflectance } => Bsdf::Mirror { reflectance },
            Material::Conductor(c) => Bsdf::Conductor(c),
            Material::Dielectric(d) => Bsdf::Dielectric(d),
            Material::ThinDielectric(d) => Bsdf::ThinDielectric(d),
            Material::DiffuseTransmission(d) => Bsdf::DiffuseTransmission(d),
            Material::CoatedDiffuse(c) if c.is_constant() => Bsdf::Layered(c.at(&Textures::default(), &ORIGIN)),
            Material::CoatedConductor(c) if c.is_constant() => Bsdf::Layered(c.at(&Textures::default(), &ORIGIN)),
            Material::Interface => Bsdf::Null,
            Material::CoatedDiffuse(_)
            | Material::CoatedConductor(_)
            | Material::Textured(_)
            | Material::Mix { .. } => return None,
        })
    }

    /// The BSDF at a shading point. A `mix` is not resolved here (it needs
    /// the material list): it gives [`Bsdf::Null`]; see [`choose_mix`].
    pub fn bsdf_at(&self, textures: &Textures, ctx: &TexCtx) -> Bsdf {
        match self {
            Material::CoatedDiffuse(c) => Bsdf::Layered(c.at(textures, ctx)),
            Material::CoatedConductor(c) => Bsdf::Layered(c.at(textures, ctx)),
            Material::Textured(t) => t.bsdf(textures, ctx),
            Material::Mix { .. } => Bsdf::Null,
            m => m.constant_bsdf().unwrap_or(Bsdf::Null),
        }
    }

    /// Hemispherical reflectance used where a diffuse approximation is needed
    /// (radiosity): the albedo, or the normal-incidence Fresnel reflectance;
    /// textured parameters count as zero (see [`Material::albedo_with`]).
    pub fn albedo(&self) -> Rgb {
        self.albedo_with(&Textures::default())
    }

    /// [`Material::albedo`] with textured parameters at their mean value.
    /// A `mix` (which needs the material list) and `interface` give black.
    pub fn albedo_with(&self, textures: &Textures) -> Rgb {
        match *self {
            Material::Diffuse { reflectance } | Material::Mirror { reflectance } => reflectance,
            Material::Conductor(c) => c.fresnel(1.0),
            Material::Dielectric(d) => Rgb::splat(fresnel::fr_dielectric(1.0, d.eta)),
            Material::ThinDielectric(d) => Rgb::splat(d.reflectance(1.0).0),
            Material::DiffuseTransmission(d) => d.r,
            Material::CoatedDiffuse(c) => c.albedo(textures),
            Material::CoatedConductor(c) => c.albedo(textures),
            Material::Textured(t) => t.albedo(textures),
            Material::Mix { .. } | Material::Interface => Rgb::ZERO,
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
            Material::CoatedDiffuse(_) => "coateddiffuse",
            Material::CoatedConductor(_) => "coatedconductor",
            Material::Textured(t) => t.type_name(),
            Material::Mix { .. } => "mix",
            Material::Interface => "interface",
        }
    }
}

/// The shading point used for constant parameters.
const ORIGIN: TexCtx = TexCtx { p: Vec3::ZERO, uv: crate::math::Vec2::ZERO };

/// pbrt-v4 `MixMaterial::ChooseMaterial`: which of the two materials (index
/// 0 or 1) a mix with weight `amount` uses at point `p` seen from `wo`.
/// The choice is a deterministic hash of `(p, wo, materials)`; the second
/// material is chosen with probability `amount`.
#[inline]
pub fn choose_mix(amount: f32, p: Vec3, wo: Vec3, materials: [u32; 2]) -> usize {
    if amount <= 0.0 {
        return 0;
    }
    if amount >= 1.0 {
        return 1;
    }
    let h = hash::hash_floats(&[
        p.x,
        p.y,
        p.z,
        wo.x,
        wo.y,
        wo.z,
        f32::from_bits(materials[0]),
        f32::from_bits(materials[1]),
    ]);
    let u = hash::hash_to_unit(h);
    if amount < u {
        0
    } else {
        1
    }
}
