//! `Material`/`MakeNamedMaterial` and `AreaLightSource` parameters.

use super::params::{PType, Param, ParamList};
use super::textures::TextureState;
use super::{Loc, Result};
use crate::material::{
    CoatedConductorParams, CoatedDiffuseParams, ConductorSpec, Dielectric, DiffuseTransmission, Material,
    RoughConductor, Roughness, TexturedMaterial, ThinDielectric,
};
use crate::scene::AreaEmission;
use crate::spectrum::Rgb;
use crate::texture::{FloatParam, SpectrumParam};

/// pbrt's default conductor (copper, `metal-Cu-eta`), as RGB.
const COPPER_ETA: [f64; 3] = [0.2004, 0.9240, 1.1022];
/// pbrt's default conductor (copper, `metal-Cu-k`), as RGB.
const COPPER_K: [f64; 3] = [3.9129, 2.4528, 2.1421];

/// The material in effect before any `Material` directive (pbrt: diffuse 0.5).
pub(super) fn default_material() -> Material {
    Material::Diffuse { reflectance: Rgb::splat(0.5) }
}

/// A spectrum-valued parameter as far as we support it.
enum Spec {
    Rgb([f64; 3]),
    /// A named spectrum (`"spectrum eta" "metal-Cu-eta"`).
    Named(String),
}

/// Looks up a spectrum parameter (`rgb`, `spectrum`, `blackbody` or `texture`).
fn spectrum<'a>(p: &'a ParamList, name: &str) -> Result<Option<(Spec, &'a Param)>> {
    let Some(q) = p.find(name, &[PType::Rgb, PType::Spectrum, PType::Blackbody, PType::Texture])? else {
        return Ok(None);
    };
    let spec = match q.ty {
        PType::Rgb => match *q.nums() {
            [r, g, b] => Spec::Rgb([r, g, b]),
            _ => return Err(q.loc.error(format!("rgb parameter {name:?} needs 3 values"))),
        },
        PType::Texture => return Err(q.loc.error(format!("parameter {name:?} cannot be a texture here"))),
        PType::Spectrum => match q.strs() {
            [s] => Spec::Named(s.clone()),
            _ => return Err(q.loc.error(format!("spectrum parameter {name:?} is not supported yet (use rgb)"))),
        },
        _ => return Err(q.loc.error(format!("blackbody parameter {name:?} is not supported yet (use rgb)"))),
    };
    Ok(Some((spec, q)))
}

/// An RGB spectrum parameter with nonnegative components; `albedo` also
/// requires them to be at most 1 (pbrt `SpectrumType::Albedo`).
fn rgb_param(p: &ParamList, name: &str, albedo: bool) -> Result<Option<([f64; 3], Loc)>> {
    match spectrum(p, name)? {
        None => Ok(None),
        Some((Spec::Named(s), q)) => {
            Err(q.loc.error(format!("spectrum {s:?} for parameter {name:?} is not supported yet (use rgb)")))
        }
        Some((Spec::Rgb(c), q)) => {
            if c.iter().any(|&v| v < 0.0) {
                return Err(q.loc.error(format!("rgb parameter {name:?} has a negative component")));
            }
            if albedo && c.iter().any(|&v| v > 1.0) {
                return Err(q.loc.error(format!("rgb parameter {name:?} has a component greater than 1")));
            }
            Ok(Some((c, q.loc.clone())))
        }
    }
}

/// A reflectance-like spectrum parameter (`rgb` in `[0,1]` or a texture).
fn albedo_param(p: &ParamList, name: &str, default: Rgb, tex: &TextureState) -> Result<SpectrumParam> {
    if let Some(q) = p.find(name, &[PType::Rgb, PType::Spectrum, PType::Blackbody, PType::Texture])? {
        if q.ty == PType::Texture {
            return tex.lookup_spectrum(q);
        }
    }
    Ok(SpectrumParam::Const(rgb_param(p, name, true)?.map_or(default, |(c, _)| to_rgb(c))))
}

fn to_rgb(c: [f64; 3]) -> Rgb {
    Rgb::new(c[0] as f32, c[1] as f32, c[2] as f32)
}

/// Converts a pbrt material (all but `mix`, which the builder resolves).
/// Returns its type name (for naming anonymous materials) and the material.
pub(super) fn make_material(
    ty: &str,
    p: &ParamList,
    loc: &Loc,
    tex: &TextureState,
    warnings: &mut Vec<String>,
) -> Result<(&'static str, Material)> {
    let name = match ty {
        "diffuse" => "diffuse",
        "conductor" => "conductor",
        "dielectric" => "dielectric",
        "thindielectric" => "thindielectric",
        "diffusetransmission" => "diffusetransmission",
        "coateddiffuse" => "coateddiffuse",
        // pbrt-v4: no material at all, only a boundary.
        "interface" | "none" | "" => {
            p.ignore(&["type"]);
            return Ok(("interface", Material::Interface));
        }
        "coatedconductor" => "coatedconductor",
        "mix" | "measured" | "subsurface" | "hair" => {
            return Err(loc.error(format!("material {ty:?} is not supported yet")));
        }
        _ => return Err(loc.error(format!("unknown material {ty:?}"))),
    };
    p.ignore(&["type"]);
    if let Some(q) = p.find("displacement", &[PType::Float, PType::Texture])? {
        warnings.push(q.loc.warning("\"displacement\" is not supported; ignored"));
    }
    if let Some((_, l)) = p.string_opt("normalmap")? {
        warnings.push(l.warning("\"normalmap\" is not supported; ignored"));
    }
    let material = match name {
        "diffuse" => match albedo_param(p, "reflectance", Rgb::splat(0.5), tex)? {
            SpectrumParam::Const(r) => Material::Diffuse { reflectance: r },
            r => Material::Textured(TexturedMaterial::Diffuse { reflectance: r }),
        },
        "conductor" => conductor(p, loc, tex)?,
        "dielectric" => {
            let eta = eta_param(p, loc)?;
            let roughness = roughness(p, tex, "")?;
            match roughness.constant() {
                Some((ax, ay)) => Material::Dielectric(Dielectric::new(eta, ax, ay)),
                None => Material::Textured(TexturedMaterial::Dielectric { eta, roughness }),
            }
        }
        "thindielectric" => Material::ThinDielectric(ThinDielectric::new(eta_param(p, loc)?)),
        "coateddiffuse" => coated_diffuse(p, loc, tex)?,
        "coatedconductor" => coated_conductor(p, loc, tex)?,
        _ => {
            let r = albedo_param(p, "reflectance", Rgb::splat(0.25), tex)?;
            let t = albedo_param(p, "transmittance", Rgb::splat(0.25), tex)?;
            let scale = p.float_opt("scale")?.map_or(1.0, |(v, _)| v) as f32;
            match (r, t) {
                (SpectrumParam::Const(r), SpectrumParam::Const(t)) => {
                    Material::DiffuseTransmission(DiffuseTransmission::new(r * scale, t * scale))
                }
                (reflectance, transmittance) => {
                    Material::Textured(TexturedMaterial::DiffuseTransmission { reflectance, transmittance, scale })
                }
            }
        }
    };
    Ok((name, material))
}

/// `mix`: the names of its two materials and its `amount`.
pub(super) fn mix_params(p: &ParamList, loc: &Loc, tex: &TextureState) -> Result<([String; 2], FloatParam)> {
    p.ignore(&["type"]);
    let Some(q) = p.find("materials", &[PType::String])? else {
        return Err(loc.error("material \"mix\" needs a \"string materials\" parameter with two material names"));
    };
    let [a, b] = q.strs() else {
        return Err(q.loc.error(format!("\"materials\" needs exactly 2 material names, got {}", q.strs().len())));
    };
    let amount = tex.float(p, "amount", 0.5)?;
    Ok(([a.clone(), b.clone()], amount))
}

/// The medium and walk parameters shared by pbrt's layered materials:
/// `albedo`, `thickness`, `g`, `maxdepth`, `nsamples`.
type LayerParams = (SpectrumParam, FloatParam, FloatParam, u32, u32);

fn layer_params(p: &ParamList, loc: &Loc, tex: &TextureState) -> Result<LayerParams> {
    let albedo = albedo_param(p, "albedo", Rgb::ZERO, tex)?;
    let thickness = tex.float(p, "thickness", 0.01)?;
    if let Some(t) = thickness.constant() {
        if !(t > 0.0) {
            let at = p.float_opt("thickness")?.map(|(_, l)| l).unwrap_or_else(|| loc.clone());
            return Err(at.error(format!("\"thickness\" must be positive, got {t}")));
        }
    }
    let g = tex.float(p, "g", 0.0)?;
    if let Some(g) = g.constant() {
        if !(g.abs() < 1.0) {
            let at = p.float_opt("g")?.map(|(_, l)| l).unwrap_or_else(|| loc.clone());
            return Err(at.error(format!("\"g\" must be in (-1, 1), got {g}")));
        }
    }
    let count = |name: &str, default: i32, min: i32| -> Result<u32> {
        match p.int_opt(name)? {
            None => Ok(default as u32),
            Some((v, l)) if v < min || v > 10_000 => {
                Err(l.error(format!("{name:?} must be between {min} and 10000, got {v}")))
            }
            Some((v, _)) => Ok(v as u32),
        }
    };
    Ok((albedo, thickness, g, count("maxdepth", 10, 0)?, count("nsamples", 1, 1)?))
}

/// pbrt's `coateddiffuse` parameters.
fn coated_diffuse(p: &ParamList, loc: &Loc, tex: &TextureState) -> Result<Material> {
    let reflectance = albedo_param(p, "reflectance", Rgb::splat(0.5), tex)?;
    let roughness = roughness(p, tex, "")?;
    let (albedo, thickness, g, max_depth, n_samples) = layer_params(p, loc, tex)?;
    let eta = eta_param(p, loc)?;
    Ok(Material::CoatedDiffuse(CoatedDiffuseParams {
        reflectance,
        albedo,
        roughness,
        thickness,
        g,
        eta,
        max_depth,
        n_samples,
    }))
}

/// pbrt's `roughness` / `uroughness` / `vroughness` (float or texture) and
/// `remaproughness` (alpha = sqrt(roughness) when remapping).
/// `prefix` is `""`, `"interface."` or `"conductor."`.
fn roughness(p: &ParamList, tex: &TextureState, prefix: &str) -> Result<Roughness> {
    let r = tex.float(p, &format!("{prefix}roughness"), 0.0)?;
    let one = |name: String| -> Result<FloatParam> {
        if p.find(&name, &[PType::Float, PType::Texture])?.is_some() {
            tex.float(p, &name, 0.0)
        } else {
            Ok(r)
        }
    };
    let (u, v) = (one(format!("{prefix}uroughness"))?, one(format!("{prefix}vroughness"))?);
    Ok(Roughness { u, v, remap: p.bool("remaproughness", true)? })
}

/// Index of refraction: `float eta` (default 1.5) or one of pbrt's named
/// glass spectra, taken at the sodium d line (587.6 nm).
fn eta_param(p: &ParamList, loc: &Loc) -> Result<f32> {
    let _ = loc;
    eta_named(p, "eta")
}

/// [`eta_param`] for a parameter called `name`.
fn eta_named(p: &ParamList, name: &str) -> Result<f32> {
    if let Some(q) = p.find(name, &[PType::Float, PType::Spectrum, PType::Texture])? {
        let eta = match q.ty {
            PType::Float => match *q.nums() {
                [v] => v,
                _ => return Err(q.loc.error(format!("float parameter {name:?} needs exactly 1 value"))),
            },
            PType::Texture => {
                return Err(q.loc.error(format!("a textured {name:?} is not supported yet (use a float)")))
            }
            _ => match q.strs() {
                [s] => match s.as_str() {
                    "glass-BK7" => 1.5168,
                    "glass-BAF10" => 1.6700,
                    "glass-FK51A" => 1.4866,
                    "glass-LASF9" => 1.8503,
                    "glass-F5" | "glass-SF5" => 1.6727,
                    "glass-F10" | "glass-SF10" => 1.7283,
                    "glass-F11" | "glass-SF11" => 1.7847,
                    other => {
                        return Err(q
                            .loc
                            .error(format!("spectrum {other:?} for {name:?} is not supported (use a float)")))
                    }
                },
                _ => {
                    return Err(q.loc.error(format!("spectrum parameter {name:?} is not supported yet (use a float)")))
                }
            },
        };
        if !(eta > 0.0) {
            return Err(q.loc.error(format!("{name:?} must be positive, got {eta}")));
        }
        return Ok(eta as f32);
    }
    Ok(1.5)
}

/// RGB approximations of pbrt's named metal spectra (η, k), from measured
/// data averaged over the sRGB primaries' bands.
fn named_metal(name: &str) -> Option<[f64; 3]> {
    Some(match name {
        "metal-Cu-eta" => COPPER_ETA,
        "metal-Cu-k" => COPPER_K,
        "metal-Au-eta" => [0.143, 0.374, 1.442],
        "metal-Au-k" => [3.983, 2.385, 1.603],
        "metal-Ag-eta" => [0.155, 0.117, 0.138],
        "metal-Ag-k" => [4.828, 3.122, 2.147],
        "metal-Al-eta" => [1.657, 0.880, 0.521],
        "metal-Al-k" => [9.224, 6.270, 4.837],
        "metal-CuZn-eta" => [0.444, 0.527, 1.094],
        "metal-CuZn-k" => [3.695, 2.765, 1.829],
        _ => return None,
    })
}

/// pbrt's `conductor`: complex Fresnel (`eta`, `k` as rgb or named metal
/// spectra; or `reflectance`), Trowbridge–Reitz roughness.
fn conductor(p: &ParamList, loc: &Loc, tex: &TextureState) -> Result<Material> {
    let roughness = roughness(p, tex, "")?;
    let spec = conductor_spec(p, loc, tex, "conductor", "")?;
    Ok(match (spec, roughness.constant()) {
        (ConductorSpec::EtaK { eta, k }, Some((ax, ay))) => Material::Conductor(RoughConductor::new(eta, k, ax, ay)),
        (ConductorSpec::Reflectance(SpectrumParam::Const(r)), Some((ax, ay))) => {
            Material::Conductor(RoughConductor::from_reflectance(r, ax, ay))
        }
        (spec, _) => Material::Textured(TexturedMaterial::Conductor { spec, roughness }),
    })
}

/// A conductor's Fresnel parameters: `{prefix}eta` / `{prefix}k` (rgb or
/// named metal spectra, default copper) or `reflectance` (maybe textured).
fn conductor_spec(p: &ParamList, loc: &Loc, tex: &TextureState, material: &str, prefix: &str) -> Result<ConductorSpec> {
    let reflectance = match p.find("reflectance", &[PType::Rgb, PType::Spectrum, PType::Blackbody, PType::Texture])? {
        None => None,
        Some(q) => Some((albedo_param(p, "reflectance", Rgb::ONE, tex)?, q.loc.clone())),
    };
    let named_or_rgb = |name: &str| -> Result<Option<[f64; 3]>> {
        match spectrum(p, name)? {
            None => Ok(None),
            Some((Spec::Named(s), q)) => match named_metal(&s) {
                Some(c) => Ok(Some(c)),
                None => {
                    Err(q.loc.error(format!("spectrum {s:?} for parameter {name:?} is not supported yet (use rgb)")))
                }
            },
            Some((Spec::Rgb(c), q)) if c.iter().any(|&x| x < 0.0) => {
                Err(q.loc.error(format!("rgb parameter {name:?} has a negative component")))
            }
            Some((Spec::Rgb(c), _)) => Ok(Some(c)),
        }
    };
    let (eta_name, k_name) = (format!("{prefix}eta"), format!("{prefix}k"));
    let eta = named_or_rgb(&eta_name)?;
    let k = named_or_rgb(&k_name)?;
    Ok(match reflectance {
        Some(_) if eta.is_some() || k.is_some() => {
            return Err(loc
                .error(format!("material {material:?} cannot have both \"reflectance\" and {eta_name:?}/{k_name:?}")));
        }
        Some((r, _)) => ConductorSpec::Reflectance(r),
        None => ConductorSpec::EtaK { eta: to_rgb(eta.unwrap_or(COPPER_ETA)), k: to_rgb(k.unwrap_or(COPPER_K)) },
    })
}

/// pbrt's `coatedconductor`.
fn coated_conductor(p: &ParamList, loc: &Loc, tex: &TextureState) -> Result<Material> {
    let (albedo, thickness, g, max_depth, n_samples) = layer_params(p, loc, tex)?;
    Ok(Material::CoatedConductor(CoatedConductorParams {
        interface_eta: eta_named(p, "interface.eta")?,
        interface_roughness: roughness(p, tex, "interface.")?,
        conductor: conductor_spec(p, loc, tex, "coatedconductor", "conductor.")?,
        conductor_roughness: roughness(p, tex, "conductor.")?,
        albedo,
        thickness,
        g,
        max_depth,
        n_samples,
    }))
}

/// Converts `AreaLightSource "diffuse"`; `None` when it emits nothing.
pub(super) fn make_area_light(
    ty: &str,
    p: &ParamList,
    loc: &Loc,
    warnings: &mut Vec<String>,
) -> Result<Option<AreaEmission>> {
    if ty != "diffuse" {
        return Err(loc.error(format!("unknown area light {ty:?}")));
    }
    if let Some((_, l)) = p.string_opt("filename")? {
        return Err(l.error("image area lights (\"filename\") are not supported yet"));
    }
    // pbrt's default is the colour space's illuminant, i.e. RGB (1,1,1).
    let l = rgb_param(p, "L", false)?.map_or([1.0; 3], |(c, _)| c);
    let scale = match p.float_opt("scale")? {
        None => 1.0,
        Some((s, _)) if s >= 0.0 => s,
        Some((s, at)) => return Err(at.error(format!("\"scale\" must not be negative, got {s}"))),
    };
    let two_sided = p.bool("twosided", false)?;
    if let Some((power, at)) = p.float_opt("power")? {
        if power > 0.0 {
            warnings.push(at.warning("\"power\" is not supported; ignored"));
        }
    }
    let radiance = to_rgb(l.map(|c| c * scale));
    if !radiance.is_finite() {
        return Err(loc.error("area light radiance is not finite"));
    }
    Ok((!radiance.is_black()).then_some(AreaEmission { radiance, two_sided }))
}
