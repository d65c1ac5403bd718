//! `Material`/`MakeNamedMaterial` and `AreaLightSource` parameters.

use super::params::{PType, Param, ParamList};
use super::{Loc, Result};
use crate::material::Material;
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
        "dielectric"
        | "thindielectric"
        | "coateddiffuse"
        | "coatedconductor"
        | "diffusetransmission"
        | "mix"
        | "measured"
        | "subsurface"
        | "hair"
        | "interface"
        | "none"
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
    let material = if name == "diffuse" {
        let r = rgb_param(p, "reflectance", true)?.map_or(Rgb::splat(0.5), |(c, _)| to_rgb(c));
        Material::Diffuse { reflectance: r }
    } else {
        conductor(p, loc, warnings)?
    };
    Ok((name, material))
}

/// pbrt's smooth conductor as a mirror with the normal-incidence Fresnel
/// reflectance `((η-1)² + k²) / ((η+1)² + k²)` per channel.
fn conductor(p: &ParamList, loc: &Loc, warnings: &mut Vec<String>) -> Result<Material> {
    let roughness = float_tex(p, "roughness", 0.0)?;
    let u = float_tex(p, "uroughness", roughness)?;
    let v = float_tex(p, "vroughness", roughness)?;
    let remap = p.bool("remaproughness", true)?;
    // pbrt: alpha = sqrt(roughness) when remapping; smooth when alpha < 1e-3.
    let alpha = |r: f64| if remap { r.max(0.0).sqrt() } else { r };
    if alpha(u).max(alpha(v)) >= 1e-3 {
        return Err(loc.error("material \"conductor\" with nonzero roughness is not supported yet"));
    }
    let reflectance = rgb_param(p, "reflectance", true)?;
    let named_or_rgb = |name: &str, cu_name: &str, cu: [f64; 3]| -> Result<Option<[f64; 3]>> {
        match spectrum(p, name)? {
            None => Ok(None),
            Some((Spec::Named(s), _)) if s == cu_name => Ok(Some(cu)),
            Some((Spec::Named(s), q)) => {
                Err(q.loc.error(format!("spectrum {s:?} for parameter {name:?} is not supported yet (use rgb)")))
            }
            Some((Spec::Rgb(c), q)) if c.iter().any(|&x| x < 0.0) => {
                Err(q.loc.error(format!("rgb parameter {name:?} has a negative component")))
            }
            Some((Spec::Rgb(c), _)) => Ok(Some(c)),
        }
    };
    let eta = named_or_rgb("eta", "metal-Cu-eta", COPPER_ETA)?;
    let k = named_or_rgb("k", "metal-Cu-k", COPPER_K)?;
    let f0 = match reflectance {
        Some(_) if eta.is_some() => {
            return Err(loc.error("material \"conductor\" cannot have both \"reflectance\" and \"eta\""));
        }
        // pbrt clamps the reflectance to 0.9999 and derives k from it; at
        // normal incidence the Fresnel term is then the reflectance itself.
        Some((r, _)) => r.map(|c| c.min(0.9999)),
        None => {
            let (eta, k) = (eta.unwrap_or(COPPER_ETA), k.unwrap_or(COPPER_K));
            [0, 1, 2].map(|i| {
                let (e, k) = (eta[i], k[i]);
                ((e - 1.0).powi(2) + k * k) / ((e + 1.0).powi(2) + k * k)
            })
        }
    };
    let r = to_rgb(f0);
    warnings.push(loc.warning(format!(
        "conductor approximated by a mirror with its normal-incidence Fresnel reflectance ({:.3}, {:.3}, {:.3})",
        r.r, r.g, r.b
    )));
    Ok(Material::Mirror { reflectance: r })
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
