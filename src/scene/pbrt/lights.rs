//! `LightSource` directives: `point`, `spot`, `distant` and `infinite`
//! (constant or an environment image), with pbrt-v4's defaults.

use std::path::{Path, PathBuf};

use glam::{DMat4, DVec3};

use super::params::{PType, ParamList};
use super::{Loc, Result};
use crate::image::{read_exr_rgb, read_pfm, RgbImage};
use crate::light::{EnvMapping, EnvironmentMap, LightDesc};
use crate::math::Vec3;
use crate::spectrum::Rgb;

/// An RGB parameter (`I` or `L`): nonnegative, `default` when absent.
fn rgb(p: &ParamList, name: &str, default: [f64; 3]) -> Result<[f64; 3]> {
    let Some(q) = p.find(name, &[PType::Rgb, PType::Spectrum, PType::Blackbody])? else {
        return Ok(default);
    };
    match (q.ty, q.nums()) {
        (PType::Rgb, &[r, g, b]) => {
            if [r, g, b].iter().any(|&v| v < 0.0 || !v.is_finite()) {
                return Err(q.loc.error(format!("rgb parameter {name:?} has a negative or non-finite component")));
            }
            Ok([r, g, b])
        }
        (PType::Rgb, _) => Err(q.loc.error(format!("rgb parameter {name:?} needs 3 values"))),
        (ty, _) => Err(q.loc.error(format!("{} parameter {name:?} is not supported yet (use rgb)", ty.name()))),
    }
}

/// A single `point3` parameter.
fn point(p: &ParamList, name: &str, default: DVec3) -> Result<DVec3> {
    match p.find(name, &[PType::Point3])? {
        None => Ok(default),
        Some(q) => match *q.nums() {
            [x, y, z] => Ok(DVec3::new(x, y, z)),
            _ => Err(q.loc.error(format!("point3 parameter {name:?} needs 3 values"))),
        },
    }
}

/// `scale` (nonnegative, default 1).
fn scale(p: &ParamList) -> Result<f64> {
    match p.float_opt("scale")? {
        None => Ok(1.0),
        Some((s, _)) if s >= 0.0 => Ok(s),
        Some((s, at)) => Err(at.error(format!("\"scale\" must not be negative, got {s}"))),
    }
}

fn to_rgb(c: [f64; 3], s: f64) -> Rgb {
    Rgb::new((c[0] * s) as f32, (c[1] * s) as f32, (c[2] * s) as f32)
}

fn to_vec3(v: DVec3) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

/// Warns about a parameter we read but do not honour.
fn unsupported(p: &ParamList, name: &str, warnings: &mut Vec<String>) -> Result<()> {
    if let Some((_, at)) = p.float_opt(name)? {
        warnings.push(at.warning(format!("{name:?} is not supported; ignored")));
    }
    Ok(())
}

/// Converts `LightSource ty params` under the transform `ctm` (light to world).
pub(super) fn make_light(
    ty: &str,
    p: &ParamList,
    ctm: &DMat4,
    loc: &Loc,
    warnings: &mut Vec<String>,
) -> Result<LightDesc> {
    let dir = |v: DVec3| to_vec3(ctm.transform_vector3(v)).normalize_or_zero();
    let desc = match ty {
        "point" => {
            let from = point(p, "from", DVec3::ZERO)?;
            let i = rgb(p, "I", [1.0; 3])?;
            let s = scale(p)?;
            unsupported(p, "power", warnings)?;
            LightDesc::Point { position: to_vec3(ctm.transform_point3(from)), intensity: to_rgb(i, s) }
        }
        "spot" => {
            let from = point(p, "from", DVec3::ZERO)?;
            let to = point(p, "to", DVec3::new(0.0, 0.0, 1.0))?;
            let i = rgb(p, "I", [1.0; 3])?;
            let s = scale(p)?;
            let cone = p.float("coneangle", 30.0)?;
            let delta = p.float("conedelta", 5.0)?;
            unsupported(p, "power", warnings)?;
            let direction = dir(to - from);
            if direction == Vec3::ZERO {
                return Err(loc.error("spot light \"from\" and \"to\" must differ"));
            }
            LightDesc::Spot {
                position: to_vec3(ctm.transform_point3(from)),
                direction,
                intensity: to_rgb(i, s),
                cos_falloff_start: (cone - delta).to_radians().cos() as f32,
                cos_total_width: cone.to_radians().cos() as f32,
            }
        }
        "distant" => {
            let from = point(p, "from", DVec3::ZERO)?;
            let to = point(p, "to", DVec3::new(0.0, 0.0, 1.0))?;
            let l = rgb(p, "L", [1.0; 3])?;
            let s = scale(p)?;
            unsupported(p, "illuminance", warnings)?;
            let direction = dir(from - to);
            if direction == Vec3::ZERO {
                return Err(loc.error("distant light \"from\" and \"to\" must differ"));
            }
            LightDesc::Distant { direction, radiance: to_rgb(l, s) }
        }
        "infinite" => infinite(p, ctm, loc, warnings)?,
        "goniometric" | "projection" => return Err(loc.error(format!("light {ty:?} is not supported yet"))),
        _ => return Err(loc.error(format!("unknown light {ty:?}"))),
    };
    let bad = match &desc {
        LightDesc::Point { intensity: c, .. } | LightDesc::Spot { intensity: c, .. } => !c.is_finite(),
        LightDesc::Distant { radiance: c, .. } | LightDesc::Infinite { radiance: c, .. } => !c.is_finite(),
    };
    if bad {
        return Err(loc.error("light emission is not finite"));
    }
    Ok(desc)
}

/// `LightSource "infinite"`: constant `L`, or `filename` (square images use
/// pbrt-v4's equal-area octahedral mapping, others are lat-long).
fn infinite(p: &ParamList, ctm: &DMat4, loc: &Loc, warnings: &mut Vec<String>) -> Result<LightDesc> {
    let s = scale(p)?;
    unsupported(p, "illuminance", warnings)?;
    if let Some(q) = p.find("portal", &[PType::Point3])? {
        warnings.push(q.loc.warning("\"portal\" is not supported; ignored"));
    }
    let world_from_light = ctm.as_mat4();
    let filename = p.string_opt("filename")?;
    let has_l = p.find("L", &[PType::Rgb, PType::Spectrum, PType::Blackbody])?.is_some();
    let Some((fname, at)) = filename else {
        let l = rgb(p, "L", [1.0; 3])?;
        return Ok(LightDesc::Infinite { radiance: to_rgb(l, s), image: None, world_from_light });
    };
    if has_l {
        return Err(loc.error("infinite light: cannot give both \"L\" and \"filename\""));
    }
    let path = Path::new(&fname);
    let path = if path.is_absolute() { path.to_path_buf() } else { base_dir(loc).join(path) };
    let img = read_env_image(&path).map_err(|e| at.error(format!("cannot read environment map: {e}")))?;
    if img.width == 0 || img.height == 0 {
        return Err(at.error(format!("environment map {:?} is empty", path.display())));
    }
    if img.data.iter().any(|c| !c.is_finite()) {
        return Err(at.error(format!("environment map {:?} has non-finite pixels", path.display())));
    }
    let mapping = if img.width == img.height { EnvMapping::EqualArea } else { EnvMapping::LatLong };
    let image = EnvironmentMap { width: img.width, height: img.height, data: img.data, mapping };
    Ok(LightDesc::Infinite { radiance: Rgb::splat(s as f32), image: Some(image), world_from_light })
}

/// Directory relative file names are resolved against.
fn base_dir(loc: &Loc) -> PathBuf {
    Path::new(&*loc.file).parent().map(Path::to_path_buf).unwrap_or_default()
}

/// The sRGB transfer function, inverted: 8-bit code to linear.
fn srgb_decode(v: u8) -> f32 {
    let c = v as f32 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Reads an EXR, PFM or PNG (sRGB-decoded) image as linear RGB.
fn read_env_image(path: &Path) -> std::result::Result<RgbImage, String> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match ext.as_str() {
        "exr" => read_exr_rgb(path).map_err(|e| e.to_string()),
        "pfm" => read_pfm(path).map_err(|e| e.to_string()),
        "png" => {
            let img = image::open(path).map_err(|e| format!("{}: {e}", path.display()))?.to_rgb8();
            let (w, h) = img.dimensions();
            Ok(RgbImage::from_fn(w, h, |x, y| {
                let px = img.get_pixel(x, y).0;
                Rgb::new(srgb_decode(px[0]), srgb_decode(px[1]), srgb_decode(px[2]))
            }))
        }
        _ => Err(format!("{}: unsupported image extension {ext:?} (expected .exr, .pfm or .png)", path.display())),
    }
}
