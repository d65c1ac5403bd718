//! `Material`/`MakeNamedMaterial` and `AreaLightSource` parameters.

use super::params::{PType, Param, ParamList};
use super::{Loc, Result};
use crate::material::{Dielectric, DiffuseTransmission, Material, RoughConductor, ThinDielectric};
use crate::scene::AreaEmission;
use crate::spectrum::Rgb;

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
        PType::Texture => return Err(q.loc.error("textures are not supported yet")),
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

/// A float-texture parameter as far as we support it (a constant `float`).
fn float_tex(p: &ParamList, name: &str, default: f64) -> Result<f64> {
    match p.find(name, &[PType::Float, PType::Texture])? {
        None => Ok(default),
        Some(q) if q.ty == PType::Texture => Err(q.loc.error("textures are not supported yet")),
        Some(q) => match *q.nums() {
            [v] => Ok(v),
            _ => Err(q.loc.error(format!("float parameter {name:?} needs exactly 1 value, got {}", q.nums().len()))),
        },
    }
}

fn to_rgb(c: [f64; 3]) -> Rgb {
    Rgb::new(c[0] as f32, c[1] as f32, c[2] as f32)
}

/// Converts a pbrt material. Returns its type name (for naming anonymous
/// materials) and the material.
pub(super) fn make_material(
    ty: &str,
    p: &ParamList,
    loc: &Loc,
    warnings: &mut Vec<String>,
) -> Result<(&'static str, Material)> {
    let name = match ty {
        "diffuse" => "diffuse",
        "conductor" => "conductor",
        "dielectric" => "dielectric",
        "thindielectric" => "thindielectric",
        "diffusetransmission" => "diffusetransmission",
        "coateddiffuse" | "coatedconductor" | "mix" | "measured" | "subsurface" | "hair" | "interface" | "none"
        | "" => {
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
        "diffuse" => {
            let r = rgb_param(p, "reflectance", true)?.map_or(Rgb::splat(0.5), |(c, _)| to_rgb(c));
            Material::Diffuse { reflectance: r }
        }
        "conductor" => conductor(p, loc)?,
        "dielectric" => {
            let (ax, ay) = alphas(p)?;
            Material::Dielectric(Dielectric::new(eta_param(p, loc)?, ax, ay))
        }
        "thindielectric" => Material::ThinDielectric(ThinDielectric::new(eta_param(p, loc)?)),
        _ => {
            let r = rgb_param(p, "reflectance", true)?.map_or(Rgb::splat(0.25), |(c, _)| to_rgb(c));
            let t = rgb_param(p, "transmittance", true)?.map_or(Rgb::splat(0.25), |(c, _)| to_rgb(c));
            let scale = p.float_opt("scale")?.map_or(1.0, |(v, _)| v) as f32;
            Material::DiffuseTransmission(DiffuseTransmission::new(r * scale, t * scale))
        }
    };
    Ok((name, material))
}

/// Trowbridge–Reitz alphas from pbrt's `roughness` / `uroughness` /
/// `vroughness` / `remaproughness` (alpha = sqrt(roughness) when remapping).
fn alphas(p: &ParamList) -> Result<(f32, f32)> {
    let roughness = float_tex(p, "roughness", 0.0)?;
    let u = float_tex(p, "uroughness", roughness)?;
    let v = float_tex(p, "vroughness", roughness)?;
    let remap = p.bool("remaproughness", true)?;
    let alpha = |r: f64| if remap { r.max(0.0).sqrt() } else { r.max(0.0) } as f32;
    Ok((alpha(u), alpha(v)))
}

/// Index of refraction: `float eta` (default 1.5) or one of pbrt's named
/// glass spectra, taken at the sodium d line (587.6 nm).
fn eta_param(p: &ParamList, loc: &Loc) -> Result<f32> {
    if let Some(q) = p.find("eta", &[PType::Float, PType::Spectrum, PType::Texture])? {
        let eta = match q.ty {
            PType::Float => match *q.nums() {
                [v] => v,
                _ => return Err(q.loc.error("float parameter \"eta\" needs exactly 1 value")),
            },
            PType::Texture => return Err(q.loc.error("textures are not supported yet")),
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
                            .error(format!("spectrum {other:?} for \"eta\" is not supported (use a float)")))
                    }
                },
                _ => return Err(q.loc.error("spectrum parameter \"eta\" is not supported yet (use a float)")),
            },
        };
        if !(eta > 0.0) {
            return Err(q.loc.error(format!("\"eta\" must be positive, got {eta}")));
        }
        return Ok(eta as f32);
    }
    let _ = loc;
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
fn conductor(p: &ParamList, loc: &Loc) -> Result<Material> {
    let (ax, ay) = alphas(p)?;
    let reflectance = rgb_param(p, "reflectance", true)?;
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
    let eta = named_or_rgb("eta")?;
    let k = named_or_rgb("k")?;
    Ok(Material::Conductor(match reflectance {
        Some(_) if eta.is_some() || k.is_some() => {
            return Err(loc.error("material \"conductor\" cannot have both \"reflectance\" and \"eta\"/\"k\""));
        }
        Some((r, _)) => RoughConductor::from_reflectance(to_rgb(r), ax, ay),
        None => RoughConductor::new(to_rgb(eta.unwrap_or(COPPER_ETA)), to_rgb(k.unwrap_or(COPPER_K)), ax, ay),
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
