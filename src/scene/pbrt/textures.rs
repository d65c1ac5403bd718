//! `Texture` directives and texture-valued material parameters
//! (`"texture reflectance" "name"`).
//!
//! As in pbrt-v4, named textures are global (not scoped by
//! `AttributeBegin`), float and spectrum textures have separate name spaces,
//! and redefining a name is an error. A texture (or material) can only use
//! textures defined before it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::DMat4;

use super::params::{PType, Param, ParamList};
use super::{Loc, Result};
use crate::scene::SceneError;
use crate::spectrum::Rgb;
use crate::texture::{
    CheckerMapping, Encoding, Filter, FloatParam, ImageMap, NamedTexture, Param as TexParam, SpectrumParam, TexImage,
    Texture, Textures, UvMapping, WrapMode,
};

/// Texture classes of pbrt-v4 we do not implement.
const UNSUPPORTED: &[&str] =
    &["bilerp", "directionmix", "dots", "fbm", "marble", "ptex", "windy", "wrinkled", "spherical", "cylindrical"];

/// The textures defined so far, their names and the image cache.
#[derive(Default)]
pub(super) struct TextureState {
    /// The store that goes into the scene.
    pub store: Textures,
    float_names: HashMap<String, u32>,
    spectrum_names: HashMap<String, u32>,
    images: HashMap<(PathBuf, String), Arc<TexImage>>,
}

/// Directory that relative file names of a directive at `loc` are resolved
/// against: that of the file containing the directive.
fn base_dir(loc: &Loc) -> PathBuf {
    Path::new(&*loc.file).parent().map(Path::to_path_buf).unwrap_or_default()
}

fn single_num(q: &Param, name: &str) -> Result<f64> {
    match *q.nums() {
        [v] => Ok(v),
        _ => Err(q.loc.error(format!("float parameter {name:?} needs exactly 1 value, got {}", q.nums().len()))),
    }
}

impl TextureState {
    /// A float-valued parameter: `float name` or `texture name`.
    pub fn float(&self, p: &ParamList, name: &str, default: f32) -> Result<FloatParam> {
        match p.find(name, &[PType::Float, PType::Texture])? {
            None => Ok(TexParam::Const(default)),
            Some(q) if q.ty == PType::Texture => self.lookup_float(q),
            Some(q) => Ok(TexParam::Const(single_num(q, name)? as f32)),
        }
    }

    fn lookup_float(&self, q: &Param) -> Result<FloatParam> {
        let [n] = q.strs() else {
            return Err(q.loc.error(format!("texture parameter {:?} needs exactly 1 texture name", q.name)));
        };
        match self.float_names.get(n) {
            Some(&i) => Ok(TexParam::Tex(i)),
            None if self.spectrum_names.contains_key(n) => Err(q.loc.error(format!(
                "texture {n:?} for parameter {:?} is a spectrum texture; expected a float texture",
                q.name
            ))),
            None => Err(q.loc.error(format!("unknown float texture {n:?} for parameter {:?}", q.name))),
        }
    }

    /// A spectrum texture named by a `texture` parameter.
    pub fn lookup_spectrum(&self, q: &Param) -> Result<SpectrumParam> {
        let [n] = q.strs() else {
            return Err(q.loc.error(format!("texture parameter {:?} needs exactly 1 texture name", q.name)));
        };
        match self.spectrum_names.get(n) {
            Some(&i) => Ok(TexParam::Tex(i)),
            None if self.float_names.contains_key(n) => Err(q.loc.error(format!(
                "texture {n:?} for parameter {:?} is a float texture; expected a spectrum texture",
                q.name
            ))),
            None => Err(q.loc.error(format!("unknown spectrum texture {n:?} for parameter {:?}", q.name))),
        }
    }

    /// A spectrum-valued texture parameter: `rgb name`, `float name` (grey)
    /// or `texture name`.
    fn spectrum_in_texture(&self, p: &ParamList, name: &str, default: Rgb) -> Result<SpectrumParam> {
        match p.find(name, &[PType::Rgb, PType::Float, PType::Texture, PType::Spectrum, PType::Blackbody])? {
            None => Ok(TexParam::Const(default)),
            Some(q) => match q.ty {
                PType::Texture => self.lookup_spectrum(q),
                PType::Float => Ok(TexParam::Const(Rgb::splat(single_num(q, name)? as f32))),
                PType::Rgb => match *q.nums() {
                    [r, g, b] => Ok(TexParam::Const(Rgb::new(r as f32, g as f32, b as f32))),
                    _ => Err(q.loc.error(format!("rgb parameter {name:?} needs 3 values"))),
                },
                _ => Err(q.loc.error(format!("{} parameter {name:?} is not supported yet (use rgb)", q.ty_written))),
            },
        }
    }

    /// A value parameter of a texture of kind `float` or `spectrum`.
    fn value<T: Value>(&self, p: &ParamList, name: &str, default: f32) -> Result<TexParam<T>> {
        T::param(self, p, name, default)
    }

    /// `Texture "name" "float"|"spectrum" "class" params`.
    #[allow(clippy::too_many_arguments)]
    pub fn define(
        &mut self,
        name: &str,
        ty: &str,
        class: &str,
        p: &ParamList,
        ctm: &DMat4,
        loc: &Loc,
        warnings: &mut Vec<String>,
    ) -> Result<()> {
        let names = match ty {
            "float" => &self.float_names,
            "spectrum" => &self.spectrum_names,
            _ => {
                return Err(loc.error(format!("texture type {ty:?} unknown; expected \"float\" or \"spectrum\"")));
            }
        };
        if names.contains_key(name) {
            return Err(loc.error(format!("redefining {ty} texture {name:?}")));
        }
        if ty == "float" {
            let t = self.make::<f32>(class, p, ctm, loc, warnings)?;
            self.float_names.insert(name.to_string(), self.store.float.len() as u32);
            self.store.float.push(NamedTexture { name: name.to_string(), texture: t });
        } else {
            let t = self.make::<Rgb>(class, p, ctm, loc, warnings)?;
            self.spectrum_names.insert(name.to_string(), self.store.spectrum.len() as u32);
            self.store.spectrum.push(NamedTexture { name: name.to_string(), texture: t });
        }
        Ok(())
    }

    fn make<T: Value>(
        &mut self,
        class: &str,
        p: &ParamList,
        ctm: &DMat4,
        loc: &Loc,
        warnings: &mut Vec<String>,
    ) -> Result<Texture<T>> {
        Ok(match class {
            "constant" => match self.value::<T>(p, "value", 1.0)? {
                TexParam::Const(v) => Texture::Constant(v),
                t => Texture::Scale { tex: t, scale: TexParam::Const(1.0) },
            },
            "scale" => Texture::Scale { tex: self.value::<T>(p, "tex", 1.0)?, scale: self.float(p, "scale", 1.0)? },
            "mix" => Texture::Mix {
                tex1: self.value::<T>(p, "tex1", 0.0)?,
                tex2: self.value::<T>(p, "tex2", 1.0)?,
                amount: self.float(p, "amount", 0.5)?,
            },
            "checkerboard" => {
                let mapping = match p.int("dimension", 2)? {
                    2 => CheckerMapping::D2(uv_mapping(p, loc)?),
                    3 => {
                        let inv = ctm.inverse();
                        if !inv.is_finite() {
                            return Err(loc.error("the texture's transform is singular"));
                        }
                        CheckerMapping::D3(inv.as_mat4())
                    }
                    d => {
                        let at = p.int_opt("dimension")?.map(|(_, l)| l).unwrap_or_else(|| loc.clone());
                        return Err(at.error(format!("checkerboard \"dimension\" must be 2 or 3, got {d}")));
                    }
                };
                if p.string_opt("aamode")?.is_some() {
                    warnings.push(loc.warning("checkerboard \"aamode\" is ignored (no antialiasing)"));
                }
                Texture::Checkerboard {
                    mapping,
                    tex1: self.value::<T>(p, "tex1", 1.0)?,
                    tex2: self.value::<T>(p, "tex2", 0.0)?,
                }
            }
            "imagemap" => Texture::Image(self.image_map(p, loc, warnings)?),
            c if UNSUPPORTED.contains(&c) => return Err(loc.error(format!("texture class {c:?} is not supported yet"))),
            c => return Err(loc.error(format!("unknown texture class {c:?}"))),
        })
    }

    fn image_map(&mut self, p: &ParamList, loc: &Loc, warnings: &mut Vec<String>) -> Result<ImageMap> {
        let Some((fname, floc)) = p.string_opt("filename")? else {
            return Err(loc.error("imagemap needs a \"string filename\" parameter"));
        };
        let mapping = uv_mapping(p, loc)?;
        let filter = match p.string_opt("filter")? {
            None => Filter::Bilinear,
            Some((f, l)) => match f.as_str() {
                "point" => Filter::Point,
                "bilinear" => Filter::Bilinear,
                "trilinear" | "ewa" | "EWA" => {
                    warnings.push(l.warning(format!(
                        "imagemap filter {f:?} is not supported (no ray differentials); using \"bilinear\""
                    )));
                    Filter::Bilinear
                }
                _ => {
                    return Err(
                        l.error(format!("unknown imagemap filter {f:?}; expected point, bilinear, trilinear or ewa"))
                    )
                }
            },
        };
        p.ignore(&["maxanisotropy"]);
        let wrap = match p.string_opt("wrap")? {
            None => WrapMode::Repeat,
            Some((w, l)) => match WrapMode::parse(&w) {
                Some(m) => m,
                None if w == "octahedralsphere" => {
                    return Err(l.error("imagemap wrap mode \"octahedralsphere\" is not supported yet"))
                }
                None => return Err(l.error(format!("unknown wrap mode {w:?}; expected repeat, black or clamp"))),
            },
        };
        let scale = p.float("scale", 1.0)? as f32;
        let invert = p.bool("invert", false)?;
        // Default sRGB for every 8/16-bit format (pbrt-v4 defaults to sRGB only
        // for `.png` and to linear otherwise, which misreads sRGB JPEGs and
        // TGAs); EXR and PFM are linear floats whatever the encoding says.
        let (enc_name, encoding) = match p.string_opt("encoding")? {
            None => ("sRGB".to_string(), Encoding::Srgb),
            Some((e, l)) => match Encoding::parse(&e) {
                Some(enc) => (e, enc),
                None => {
                    return Err(
                        l.error(format!("unknown encoding {e:?}; expected \"sRGB\", \"linear\" or \"gamma <value>\""))
                    )
                }
            },
        };
        let path = Path::new(&fname);
        let path = if path.is_absolute() { path.to_path_buf() } else { base_dir(loc).join(path) };
        let key = (path.clone(), enc_name);
        let image = match self.images.get(&key) {
            Some(i) => i.clone(),
            None => {
                let img = TexImage::read(&path, encoding).map_err(|reason| SceneError::Io {
                    path: floc.to_string(),
                    message: format!("cannot read image {fname:?}: {reason}"),
                })?;
                let img = Arc::new(img);
                self.images.insert(key, img.clone());
                img
            }
        };
        Ok(ImageMap { mapping, image, filter, wrap, scale, invert })
    }
}

/// pbrt's texture mapping parameters; only `"uv"` is supported.
fn uv_mapping(p: &ParamList, loc: &Loc) -> Result<UvMapping> {
    if let Some((m, l)) = p.string_opt("mapping")? {
        match m.as_str() {
            "uv" => {}
            "spherical" | "cylindrical" | "planar" => {
                return Err(l.error(format!("texture mapping {m:?} is not supported yet (only \"uv\")")))
            }
            _ => return Err(l.error(format!("unknown texture mapping {m:?}"))),
        }
    }
    p.ignore(&["v1", "v2"]);
    let _ = loc;
    Ok(UvMapping {
        su: p.float("uscale", 1.0)? as f32,
        sv: p.float("vscale", 1.0)? as f32,
        du: p.float("udelta", 0.0)? as f32,
        dv: p.float("vdelta", 0.0)? as f32,
    })
}

/// Texture value types as the parser reads them.
trait Value: crate::texture::TexValue {
    fn param(t: &TextureState, p: &ParamList, name: &str, default: f32) -> Result<TexParam<Self>>;
}

impl Value for f32 {
    fn param(t: &TextureState, p: &ParamList, name: &str, default: f32) -> Result<FloatParam> {
        t.float(p, name, default)
    }
}

impl Value for Rgb {
    fn param(t: &TextureState, p: &ParamList, name: &str, default: f32) -> Result<SpectrumParam> {
        t.spectrum_in_texture(p, name, Rgb::splat(default))
    }
}
