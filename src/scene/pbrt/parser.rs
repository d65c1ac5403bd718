//! Directive reader: turns tokens into calls on the [`Builder`], and handles
//! `Include`/`Import` by parsing the named file in place.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use super::build::{Builder, Which};
use super::lexer::{short, Lexer, Tok, Token};
use super::params::{parse_number, parse_params};
use super::transform;
use super::{Loc, Result};
use crate::scene::error::one_line;
use crate::scene::SceneError;

/// Deepest allowed nesting of `Include`/`Import`.
pub(crate) const MAX_INCLUDE_DEPTH: u32 = 32;

/// Reads a whole file, returning the OS reason (without the "(os error N)"
/// suffix) on failure. Only regular files are read.
pub(crate) fn read_file(path: &Path) -> std::result::Result<Vec<u8>, String> {
    let reason = |e: io::Error| e.to_string().split(" (os error").next().unwrap_or_default().to_string();
    let meta = fs::metadata(path).map_err(reason)?;
    if meta.is_dir() {
        return Err("Is a directory".to_string());
    }
    if !meta.is_file() {
        return Err("not a regular file".to_string());
    }
    fs::read(path).map_err(reason)
}

/// Parses the top-level file.
pub(crate) fn parse_top(b: &mut Builder, src: &[u8], file: Rc<str>, base_dir: &Path) -> Result<()> {
    let mut p = Parser { b, top_dir: base_dir.to_path_buf() };
    let end = p.parse_file(src, file, base_dir, 0)?;
    p.b.eof = Some(end);
    Ok(())
}

struct Parser<'b> {
    b: &'b mut Builder,
    top_dir: PathBuf,
}

/// Reads a quoted-string argument of `directive`.
fn string_arg(lex: &mut Lexer, directive: &str) -> Result<(String, Loc)> {
    match lex.next()? {
        Some(Token { tok: Tok::Str(s), line, col }) => Ok((s, Loc { file: lex.file().clone(), line, col })),
        Some(t) => {
            Err(lex.loc(&t).error(format!("expected a quoted string after {directive}, found {}", t.describe())))
        }
        None => Err(lex.here().error(format!("unexpected end of file: expected a quoted string after {directive}"))),
    }
}

/// Reads one numeric argument of `directive`.
fn number_arg(lex: &mut Lexer, directive: &str) -> Result<f64> {
    match lex.next()? {
        Some(t) => {
            if let Tok::Word(w) = &t.tok {
                match parse_number(w) {
                    Some(Ok(v)) => return Ok(v),
                    Some(Err(())) => return Err(lex.loc(&t).error(format!("argument of {directive} is not finite"))),
                    None => {}
                }
            }
            Err(lex.loc(&t).error(format!("expected a number after {directive}, found {}", t.describe())))
        }
        None => Err(lex.here().error(format!("unexpected end of file: expected a number after {directive}"))),
    }
}

fn numbers<const N: usize>(lex: &mut Lexer, directive: &str) -> Result<[f64; N]> {
    let mut v = [0.0; N];
    for x in &mut v {
        *x = number_arg(lex, directive)?;
    }
    Ok(v)
}

/// Reads `[ 16 numbers ]` for `Transform`/`ConcatTransform`.
fn matrix_arg(lex: &mut Lexer, directive: &str) -> Result<[f64; 16]> {
    let bracket = |lex: &mut Lexer, want: Tok, what: &str| -> Result<()> {
        match lex.next()? {
            Some(t) if t.tok == want => Ok(()),
            Some(t) => Err(lex.loc(&t).error(format!("expected {what} in {directive}, found {}", t.describe()))),
            None => Err(lex.here().error(format!("unexpected end of file: expected {what} in {directive}"))),
        }
    };
    bracket(lex, Tok::Open, "\"[\" and 16 numbers")?;
    let m = numbers::<16>(lex, directive)?;
    bracket(lex, Tok::Close, "\"]\" after 16 numbers")?;
    Ok(m)
}

impl Parser<'_> {
    /// Parses one file; returns the location of its end.
    fn parse_file(&mut self, src: &[u8], file: Rc<str>, dir: &Path, depth: u32) -> Result<Loc> {
        let mut lex = Lexer::new(src, file)?;
        while let Some(t) = lex.next()? {
            let loc = lex.loc(&t);
            match t.tok {
                Tok::Word(w) if parse_number(&w).is_some() => {
                    return Err(loc.error(format!("unexpected number {}: expected a directive", short(&w))))
                }
                Tok::Word(w) => self.directive(&mut lex, &w, loc, dir, depth)?,
                Tok::Str(s) => {
                    return Err(loc.error(format!("unexpected string {:?}: expected a directive", short(&s))))
                }
                Tok::Open | Tok::Close => {
                    return Err(loc.error(format!("unexpected {}: expected a directive", t.describe())))
                }
            }
        }
        Ok(lex.here())
    }

    fn directive(&mut self, lex: &mut Lexer, name: &str, loc: Loc, dir: &Path, depth: u32) -> Result<()> {
        let b = &mut *self.b;
        match name {
            "AttributeBegin" => b.attribute_begin(loc),
            "AttributeEnd" => b.attribute_end(loc),
            "TransformBegin" => b.transform_begin(loc),
            "TransformEnd" => b.transform_end(loc),
            "Attribute" => {
                let (target, _) = string_arg(lex, name)?;
                let params = parse_params(lex)?;
                b.attribute(&target, params, loc)
            }
            "ActiveTransform" => {
                let which = match lex.next()? {
                    Some(Token { tok: Tok::Word(w), .. }) if w == "All" => Which::All,
                    Some(Token { tok: Tok::Word(w), .. }) if w == "StartTime" => Which::Start,
                    Some(Token { tok: Tok::Word(w), .. }) if w == "EndTime" => Which::End,
                    Some(t) => {
                        return Err(lex.loc(&t).error(format!(
                            "expected All, StartTime or EndTime after ActiveTransform, found {}",
                            t.describe()
                        )))
                    }
                    None => return Err(lex.here().error("unexpected end of file: expected All, StartTime or EndTime")),
                };
                b.active_transform(which);
                Ok(())
            }
            "TransformTimes" => {
                let [start, end] = numbers::<2>(lex, name)?;
                b.transform_times(start, end, loc)
            }
            "Identity" => {
                b.set_transform(glam::DMat4::IDENTITY);
                Ok(())
            }
            "Translate" => {
                let d = numbers::<3>(lex, name)?;
                b.concat(transform::translate(d));
                Ok(())
            }
            "Scale" => {
                let s = numbers::<3>(lex, name)?;
                b.concat(transform::scale(s));
                Ok(())
            }
            "Rotate" => {
                let [angle, x, y, z] = numbers::<4>(lex, name)?;
                b.concat(transform::rotate(angle, [x, y, z]).map_err(|m| loc.error(m))?);
                Ok(())
            }
            "LookAt" => {
                let v = numbers::<9>(lex, name)?;
                let m = transform::look_at([v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]])
                    .map_err(|m| loc.error(m))?;
                b.concat(m);
                Ok(())
            }
            "Transform" => {
                let m = matrix_arg(lex, name)?;
                b.set_transform(transform::from_pbrt(m));
                Ok(())
            }
            "ConcatTransform" => {
                let m = matrix_arg(lex, name)?;
                b.concat(transform::from_pbrt(m));
                Ok(())
            }
            "CoordinateSystem" => {
                let (n, _) = string_arg(lex, name)?;
                b.coordinate_system(n);
                Ok(())
            }
            "CoordSysTransform" => {
                let (n, _) = string_arg(lex, name)?;
                b.coord_sys_transform(&n, loc);
                Ok(())
            }
            "ReverseOrientation" => b.reverse_orientation(loc),
            "ColorSpace" => {
                let (n, _) = string_arg(lex, name)?;
                b.color_space(&n, loc);
                Ok(())
            }
            "Option" => {
                let (n, _) = string_arg(lex, name)?;
                if lex.next()?.is_none() {
                    return Err(lex.here().error(format!("unexpected end of file: expected a value for Option {n:?}")));
                }
                b.warn(&loc, format!("Option {n:?} is ignored"));
                Ok(())
            }
            "Camera" | "Film" | "Sampler" | "Integrator" | "PixelFilter" | "Accelerator" | "Shape" | "Material"
            | "MakeNamedMaterial" | "AreaLightSource" | "LightSource" | "MakeNamedMedium" => {
                let (arg, _) = string_arg(lex, name)?;
                let params = parse_params(lex)?;
                match name {
                    "Camera" => b.camera(&arg, params, loc),
                    "Film" => b.film(&arg, params, loc),
                    "Sampler" => b.sampler(&arg, params, loc),
                    "Integrator" => b.integrator(&arg, params, loc),
                    "PixelFilter" => b.pixel_filter(&arg, params, loc),
                    "Accelerator" => b.accelerator(&arg, params, loc),
                    "Shape" => b.shape(&arg, params, loc),
                    "Material" => b.material(&arg, params, loc),
                    "MakeNamedMaterial" => b.make_named_material(&arg, params, loc),
                    "AreaLightSource" => b.area_light_source(&arg, params, loc),
                    "LightSource" => b.light_source(&arg, params, loc),
                    _ => b.make_named_medium(&arg, params, loc),
                }
            }
            "NamedMaterial" => {
                let (n, _) = string_arg(lex, name)?;
                b.named_material(n, loc)
            }
            "MediumInterface" => {
                let (inside, _) = string_arg(lex, name)?;
                let outside = match lex.peek()? {
                    Some(Token { tok: Tok::Str(_), .. }) => string_arg(lex, name)?.0,
                    _ => inside.clone(),
                };
                b.medium_interface(&inside, &outside, loc)
            }
            "Texture" => {
                let (tex_name, _) = string_arg(lex, name)?;
                let (ty, _) = string_arg(lex, name)?;
                let (class, _) = string_arg(lex, name)?;
                let params = parse_params(lex)?;
                b.texture(&tex_name, &ty, &class, params, loc)
            }
            "ObjectBegin" => {
                let (n, _) = string_arg(lex, name)?;
                b.object_begin(&n, loc)
            }
            "ObjectEnd" => b.object_end(loc),
            "ObjectInstance" => {
                let (n, _) = string_arg(lex, name)?;
                b.object_instance(&n, loc)
            }
            "WorldBegin" => b.world_begin(loc),
            "WorldEnd" => {
                b.warn(&loc, "WorldEnd is a pbrt-v3 directive; ignored");
                Ok(())
            }
            "Include" | "Import" => self.include(lex, name, loc, dir, depth),
            _ => Err(loc.error(format!("unknown directive {:?}", short(name)))),
        }
    }

    fn include(&mut self, lex: &mut Lexer, directive: &str, loc: Loc, dir: &Path, depth: u32) -> Result<()> {
        let (fname, _) = string_arg(lex, directive)?;
        let import = directive == "Import";
        if import {
            self.b.require_world("Import", &loc)?;
        }
        if depth + 1 > MAX_INCLUDE_DEPTH {
            return Err(loc.error(format!(
                "{directive} of {fname:?} nested more than {MAX_INCLUDE_DEPTH} levels deep (recursive include?)"
            )));
        }
        let path = self.resolve(dir, &fname);
        let what = if import { "imported" } else { "included" };
        let bytes = read_file(&path).map_err(|reason| SceneError::Io {
            path: loc.to_string(),
            message: format!("cannot open {what} file {fname:?}: {reason}"),
        })?;
        let shown: Rc<str> = one_line(&path.display().to_string()).into();
        let sub_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        if import {
            let saved = self.b.begin_import();
            self.parse_file(&bytes, shown, &sub_dir, depth + 1)?;
            self.b.end_import(saved, &loc)
        } else {
            self.parse_file(&bytes, shown, &sub_dir, depth + 1).map(drop)
        }
    }

    /// Resolves a file name against the including file's directory; when that
    /// does not exist, against the top-level file's directory (where pbrt
    /// itself looks).
    fn resolve(&self, dir: &Path, fname: &str) -> PathBuf {
        let p = Path::new(fname);
        if p.is_absolute() {
            return p.to_path_buf();
        }
        let here = dir.join(p);
        if !here.exists() && dir != self.top_dir {
            let top = self.top_dir.join(p);
            if top.exists() {
                return top;
            }
        }
        here
    }
}
