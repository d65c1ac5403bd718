//! Materials with texture-valued parameters, turned into a [`Bsdf`] at each
//! shading point (pbrt-v4 `Material::GetBxDF` with a texture evaluator).

use super::{roughness_to_alpha, Bsdf, Dielectric, DiffuseTransmission, LayerBase, Layered, RoughConductor};
use crate::spectrum::Rgb;
use crate::texture::{FloatParam, SpectrumParam, TexCtx, Textures};

/// pbrt's `uroughness` / `vroughness` (defaulting to `roughness`) and
/// `remaproughness`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Roughness {
    /// Roughness along `u` (local `x`).
    pub u: FloatParam,
    /// Roughness along `v` (local `y`).
    pub v: FloatParam,
    /// Map roughness to alpha with `sqrt` (pbrt `remaproughness`, default true).
    pub remap: bool,
}

impl Roughness {
    /// Trowbridge–Reitz alphas at `ctx`.
    #[inline]
    pub fn alphas(&self, t: &Textures, ctx: &TexCtx) -> (f32, f32) {
        let a = |r: f32| if self.remap { roughness_to_alpha(r) } else { r.max(0.0) };
        (a(t.eval(self.u, ctx)), a(t.eval(self.v, ctx)))
    }

    /// The alphas if neither roughness is textured.
    pub fn constant(&self) -> Option<(f32, f32)> {
        let (u, v) = (self.u.constant()?, self.v.constant()?);
        Some(self.alphas(&Textures::default(), &TexCtx { p: Default::default(), uv: Default::default() }))
            .filter(|_| u.is_finite() && v.is_finite())
    }
}

/// Clamps a reflectance-like value to `[0, 1]` (pbrt's albedo spectra).
#[inline]
fn albedo(c: Rgb) -> Rgb {
    Rgb::new(c.r.clamp(0.0, 1.0), c.g.clamp(0.0, 1.0), c.b.clamp(0.0, 1.0))
}

/// How a textured conductor gets its Fresnel term.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConductorSpec {
    /// Complex index (constant).
    EtaK {
        /// Real part per channel.
        eta: Rgb,
        /// Imaginary part per channel.
        k: Rgb,
    },
    /// pbrt's `reflectance` parameterisation (textured).
    Reflectance(SpectrumParam),
}

/// A material with at least one textured parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TexturedMaterial {
    /// `diffuse` with a textured `reflectance`.
    Diffuse {
        /// `reflectance`.
        reflectance: SpectrumParam,
    },
    /// `diffusetransmission` with textured `reflectance` / `transmittance`.
    DiffuseTransmission {
        /// `reflectance`.
        reflectance: SpectrumParam,
        /// `transmittance`.
        transmittance: SpectrumParam,
        /// `scale` (constant).
        scale: f32,
    },
    /// `conductor` with textured roughness or `reflectance`.
    Conductor {
        /// Fresnel parameters.
        spec: ConductorSpec,
        /// Roughness.
        roughness: Roughness,
    },
    /// `dielectric` with textured roughness.
    Dielectric {
        /// `eta`.
        eta: f32,
        /// Roughness.
        roughness: Roughness,
    },
}

impl TexturedMaterial {
    /// The BSDF at `ctx`.
    pub fn bsdf(&self, t: &Textures, ctx: &TexCtx) -> Bsdf {
        match *self {
            TexturedMaterial::Diffuse { reflectance } => {
                Bsdf::Diffuse { reflectance: albedo(t.eval(reflectance, ctx)) }
            }
            TexturedMaterial::DiffuseTransmission { reflectance, transmittance, scale } => {
                Bsdf::DiffuseTransmission(DiffuseTransmission::new(
                    albedo(t.eval(reflectance, ctx)) * scale,
                    albedo(t.eval(transmittance, ctx)) * scale,
                ))
            }
            TexturedMaterial::Conductor { spec, roughness } => {
                let (ax, ay) = roughness.alphas(t, ctx);
                Bsdf::Conductor(match spec {
                    ConductorSpec::EtaK { eta, k } => RoughConductor::new(eta, k, ax, ay),
                    ConductorSpec::Reflectance(r) => RoughConductor::from_reflectance(albedo(t.eval(r, ctx)), ax, ay),
                })
            }
            TexturedMaterial::Dielectric { eta, roughness } => {
                let (ax, ay) = roughness.alphas(t, ctx);
                Bsdf::Dielectric(Dielectric::new(eta, ax, ay))
            }
        }
    }

    /// Diffuse approximation with textures at their mean.
    pub fn albedo(&self, t: &Textures) -> Rgb {
        match *self {
            TexturedMaterial::Diffuse { reflectance } => albedo(t.average(reflectance)),
            TexturedMaterial::DiffuseTransmission { reflectance, scale, .. } => albedo(t.average(reflectance)) * scale,
            TexturedMaterial::Conductor { spec: ConductorSpec::Reflectance(r), .. } => albedo(t.average(r)),
            TexturedMaterial::Conductor { spec: ConductorSpec::EtaK { eta, k }, .. } => {
                super::fresnel::fr_complex_rgb(1.0, eta, k)
            }
            TexturedMaterial::Dielectric { eta, .. } => Rgb::splat(super::fresnel::fr_dielectric(1.0, eta)),
        }
    }

    /// pbrt type name.
    pub fn type_name(&self) -> &'static str {
        match self {
            TexturedMaterial::Diffuse { .. } => "diffuse",
            TexturedMaterial::DiffuseTransmission { .. } => "diffusetransmission",
            TexturedMaterial::Conductor { .. } => "conductor",
            TexturedMaterial::Dielectric { .. } => "dielectric",
        }
    }
}

/// pbrt `coateddiffuse` parameters, any of which may be textured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoatedDiffuseParams {
    /// Base `reflectance` (default 0.5).
    pub reflectance: SpectrumParam,
    /// Medium `albedo` (default 0).
    pub albedo: SpectrumParam,
    /// Coating roughness (default 0: smooth).
    pub roughness: Roughness,
    /// `thickness` (default 0.01).
    pub thickness: FloatParam,
    /// `g` (default 0).
    pub g: FloatParam,
    /// Coating `eta` (default 1.5; 0 means 1).
    pub eta: f32,
    /// `maxdepth` (default 10).
    pub max_depth: u32,
    /// `nsamples` (default 1).
    pub n_samples: u32,
}

impl CoatedDiffuseParams {
    /// The layered BSDF at `ctx`.
    pub fn at(&self, t: &Textures, ctx: &TexCtx) -> Layered {
        let (ax, ay) = self.roughness.alphas(t, ctx);
        Layered {
            coat: Dielectric::new(if self.eta == 0.0 { 1.0 } else { self.eta }, ax, ay),
            base: LayerBase::Diffuse(albedo(t.eval(self.reflectance, ctx))),
            thickness: t.eval(self.thickness, ctx).max(f32::MIN_POSITIVE),
            albedo: albedo(t.eval(self.albedo, ctx)),
            g: t.eval(self.g, ctx).clamp(-0.99, 0.99),
            max_depth: self.max_depth,
            n_samples: self.n_samples.max(1),
        }
    }

    /// True when no parameter is textured.
    pub fn is_constant(&self) -> bool {
        self.reflectance.constant().is_some()
            && self.albedo.constant().is_some()
            && self.roughness.constant().is_some()
            && self.thickness.constant().is_some()
            && self.g.constant().is_some()
    }

    /// Diffuse approximation: the layered model's hemispherical albedo with
    /// textures at their mean.
    pub fn albedo(&self, t: &Textures) -> Rgb {
        let mean = CoatedDiffuseParams {
            reflectance: SpectrumParam::Const(t.average(self.reflectance)),
            albedo: SpectrumParam::Const(t.average(self.albedo)),
            roughness: Roughness {
                u: FloatParam::Const(t.average(self.roughness.u)),
                v: FloatParam::Const(t.average(self.roughness.v)),
                remap: self.roughness.remap,
            },
            thickness: FloatParam::Const(t.average(self.thickness)),
            g: FloatParam::Const(t.average(self.g)),
            ..*self
        };
        mean.at(&Textures::default(), &TexCtx { p: Default::default(), uv: Default::default() }).albedo_estimate()
    }
}

/// pbrt `coatedconductor` parameters (`interface.*` for the coat,
/// `conductor.*` for the base); roughnesses, `reflectance`, `albedo`,
/// `thickness` and `g` may be textured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoatedConductorParams {
    /// `interface.eta` (default 1.5; 0 means 1).
    pub interface_eta: f32,
    /// `interface.roughness` etc. (default 0).
    pub interface_roughness: Roughness,
    /// The conductor's `conductor.eta`/`conductor.k` (default copper) or `reflectance`.
    pub conductor: ConductorSpec,
    /// `conductor.roughness` etc. (default 0).
    pub conductor_roughness: Roughness,
    /// Medium `albedo` (default 0).
    pub albedo: SpectrumParam,
    /// `thickness` (default 0.01).
    pub thickness: FloatParam,
    /// `g` (default 0).
    pub g: FloatParam,
    /// `maxdepth` (default 10).
    pub max_depth: u32,
    /// `nsamples` (default 1).
    pub n_samples: u32,
}

impl CoatedConductorParams {
    /// The layered BSDF at `ctx`. As pbrt-v4, the conductor's index is taken
    /// relative to the coat (`eta / interface.eta`, `k / interface.eta`).
    pub fn at(&self, t: &Textures, ctx: &TexCtx) -> Layered {
        let ieta = if self.interface_eta == 0.0 { 1.0 } else { self.interface_eta };
        let (ax, ay) = self.interface_roughness.alphas(t, ctx);
        let (cx, cy) = self.conductor_roughness.alphas(t, ctx);
        let (eta, k) = match self.conductor {
            ConductorSpec::EtaK { eta, k } => (eta, k),
            ConductorSpec::Reflectance(r) => {
                let c = RoughConductor::from_reflectance(albedo(t.eval(r, ctx)), 0.0, 0.0);
                (c.eta, c.k)
            }
        };
        Layered {
            coat: Dielectric::new(ieta, ax, ay),
            base: LayerBase::Conductor(RoughConductor::new(eta * (1.0 / ieta), k * (1.0 / ieta), cx, cy)),
            thickness: t.eval(self.thickness, ctx).max(f32::MIN_POSITIVE),
            albedo: albedo(t.eval(self.albedo, ctx)),
            g: t.eval(self.g, ctx).clamp(-0.99, 0.99),
            max_depth: self.max_depth,
            n_samples: self.n_samples.max(1),
        }
    }

    /// True when no parameter is textured.
    pub fn is_constant(&self) -> bool {
        let refl = match self.conductor {
            ConductorSpec::Reflectance(r) => r.constant().is_some(),
            ConductorSpec::EtaK { .. } => true,
        };
        refl && self.albedo.constant().is_some()
            && self.interface_roughness.constant().is_some()
            && self.conductor_roughness.constant().is_some()
            && self.thickness.constant().is_some()
            && self.g.constant().is_some()
    }

    /// Diffuse approximation: the layered model's hemispherical albedo with
    /// textures at their mean.
    pub fn albedo(&self, t: &Textures) -> Rgb {
        let mean_r = |r: Roughness| Roughness {
            u: FloatParam::Const(t.average(r.u)),
            v: FloatParam::Const(t.average(r.v)),
            remap: r.remap,
        };
        let mean = CoatedConductorParams {
            interface_roughness: mean_r(self.interface_roughness),
            conductor_roughness: mean_r(self.conductor_roughness),
            conductor: match self.conductor {
                ConductorSpec::Reflectance(r) => ConductorSpec::Reflectance(SpectrumParam::Const(t.average(r))),
                c => c,
            },
            albedo: SpectrumParam::Const(t.average(self.albedo)),
            thickness: FloatParam::Const(t.average(self.thickness)),
            g: FloatParam::Const(t.average(self.g)),
            ..*self
        };
        mean.at(&Textures::default(), &TexCtx { p: Default::default(), uv: Default::default() }).albedo_estimate()
    }
}
