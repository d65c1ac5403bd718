//! A small, fast reader for Stanford PLY triangle meshes (as used by pbrt's
//! `Shape "plymesh"`).
//!
//! Supports `ascii 1.0`, `binary_little_endian 1.0` and `binary_big_endian
//! 1.0`, optionally gzip-compressed (detected by the magic bytes, not the file
//! name). The `vertex` element gives positions `x y z`, optional normals
//! `nx ny nz` and optional texture coordinates (`u v`, `s t`, `texture_u
//! texture_v` or `texture_s texture_t`); the `face` element gives polygons in
//! a list property `vertex_indices` (or `vertex_index`). Triangles are kept,
//! quads are split into `(0,1,2)`, `(0,2,3)` and larger polygons are
//! fan-triangulated (with a warning). Every other element and property is
//! skipped, whatever its type.
//!
//! The whole file is read into memory and parsed in place, without
//! allocations per element. Malformed input gives a [`SceneError::Io`] naming
//! the file and the problem; it never panics.

use std::io::Read;
use std::path::Path;

use crate::math::{Vec2, Vec3};
use crate::scene::error::one_line;
use crate::scene::SceneError;

/// A triangle mesh read from a PLY file (object space, as stored).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlyMesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Per-vertex normals (same length as `positions`) or empty.
    pub normals: Vec<Vec3>,
    /// Per-vertex texture coordinates (same length as `positions`) or empty.
    pub uvs: Vec<Vec2>,
    /// Per-vertex linear radiance `radiance_r radiance_g radiance_b` (as
    /// written by `eclat radiosity --ply`; same length as `positions`) or empty.
    pub radiance: Vec<Vec3>,
    /// Triangles as vertex index triples (all in range).
    pub indices: Vec<[u32; 3]>,
    /// Things accepted but worth reporting (e.g. polygons with more than four
    /// vertices), without the file name.
    pub warnings: Vec<String>,
}

/// Reads a PLY file (plain or gzip-compressed).
///
/// Errors are [`SceneError::Io`] with `path` the file name and `message`
/// what went wrong (the OS reason, or e.g. `vertex index 12 out of range (8
/// vertices) in face 3`).
pub fn read_ply(path: &Path) -> Result<PlyMesh, SceneError> {
    let name = one_line(&path.display().to_string());
    let bytes = read_file(path).map_err(|message| SceneError::Io { path: name.clone(), message })?;
    parse_ply(&bytes, &name)
}

/// Reads a regular file whole, returning the OS reason (without the "(os
/// error N)" suffix) on failure.
fn read_file(path: &Path) -> Result<Vec<u8>, String> {
    let reason = |e: std::io::Error| e.to_string().split(" (os error").next().unwrap_or_default().to_string();
    let meta = std::fs::metadata(path).map_err(reason)?;
    if meta.is_dir() {
        return Err("Is a directory".to_string());
    }
    if !meta.is_file() {
        return Err("not a regular file".to_string());
    }
    std::fs::read(path).map_err(reason)
}

/// Parses the bytes of a PLY file (plain or gzip-compressed); `name` is the
/// file name used in error messages.
pub fn parse_ply(bytes: &[u8], name: &str) -> Result<PlyMesh, SceneError> {
    let err = |message: String| SceneError::Io { path: name.to_string(), message: one_line(&message) };
    if bytes.starts_with(&[0x1f, 0x8b]) {
        let mut out = Vec::new();
        flate2::read::MultiGzDecoder::new(bytes)
            .read_to_end(&mut out)
            .map_err(|e| err(format!("cannot decompress gzip data: {e}")))?;
        parse_plain(&out).map_err(err)
    } else {
        parse_plain(bytes).map_err(err)
    }
}

/// A PLY scalar type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
}

/// One property of an element.
#[derive(Clone, Debug)]
struct Property {
    name: String,
    /// `Some(count type)` for list properties.
    list: Option<Scalar>,
    ty: Scalar,
}

/// One element declaration.
#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Ascii,
    Little,
    Big,
}

/// Parsed header plus the offset of the body.
struct Header {
    format: Format,
    elements: Vec<Element>,
    body: usize,
}

/// Where a vertex property goes: x y z nx ny nz u v.
const NO_SLOT: usize = usize::MAX;

fn vertex_slot(name: &str) -> usize {
    match name {
        "x" => 0,
        "y" => 1,
        "z" => 2,
        "nx" => 3,
        "ny" => 4,
        "nz" => 5,
        "u" | "s" | "texture_u" | "texture_s" => 6,
        "v" | "t" | "texture_v" | "texture_t" => 7,
        "radiance_r" => 8,
        "radiance_g" => 9,
        "radiance_b" => 10,
        _ => NO_SLOT,
    }
}

fn parse_header(bytes: &[u8]) -> Result<Header, String> {
    let mut pos = 0usize;
    let next_line = |pos: &mut usize| -> Option<&[u8]> {
        if *pos >= bytes.len() {
            return None;
        }
        let rest = &bytes[*pos..];
        let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        *pos += (end + 1).min(rest.len());
        let line = &rest[..end];
        Some(line.strip_suffix(b"\r").unwrap_or(line))
    };
    match next_line(&mut pos) {
        Some(l) if l.trim_ascii() == b"ply" => {}
        _ => return Err("not a PLY file (does not start with \"ply\")".into()),
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut line_no = 1usize;
    loop {
        line_no += 1;
        let Some(line) = next_line(&mut pos) else {
            return Err("unexpected end of file in the header (no \"end_header\")".into());
        };
        let text = String::from_utf8_lossy(line);
        let words: Vec<&str> = text.split_ascii_whitespace().collect();
        let bad = |what: &str| format!("malformed header line {line_no} ({what}): {:?}", short(&text));
        match words.as_slice() {
            [] => {}
            ["end_header"] => break,
            ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, version] => {
                if *version != "1.0" {
                    return Err(format!("unsupported PLY version {:?}", short(version)));
                }
                format = Some(match *f {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::Little,
                    "binary_big_endian" => Format::Big,
                    _ => return Err(format!("unsupported format {:?}", short(f))),
                });
            }
            ["format", ..] => return Err(bad("expected \"format TYPE 1.0\"")),
            ["element", name, count] => {
                let count: usize = count.parse().map_err(|_| bad("bad element count"))?;
                elements.push(Element { name: name.to_string(), count, props: Vec::new() });
            }
            ["element", ..] => return Err(bad("expected \"element NAME COUNT\"")),
            ["property", rest @ ..] => {
                let Some(el) = elements.last_mut() else {
                    return Err(bad("property before any element"));
                };
                let scalar = |s: &str| Scalar::parse(s).ok_or_else(|| format!("unknown property type {:?}", short(s)));
                let prop = match rest {
                    ["list", count_ty, ty, name] => {
                        let count_ty = scalar(count_ty)?;
                        if matches!(count_ty, Scalar::F32 | Scalar::F64) {
                            return Err(format!("list property {:?} has a floating-point count type", short(name)));
                        }
                        Property { name: name.to_string(), list: Some(count_ty), ty: scalar(ty)? }
                    }
                    ["list", ..] => return Err(bad("expected \"property list COUNT_TYPE TYPE NAME\"")),
                    [ty, name] => Property { name: name.to_string(), list: None, ty: scalar(ty)? },
                    _ => return Err(bad("expected \"property TYPE NAME\"")),
                };
                el.props.push(prop);
            }
            [w, ..] => return Err(format!("unknown header keyword {:?} on line {line_no}", short(w))),
        }
    }
    let format = format.ok_or("the header has no \"format\" line")?;
    Ok(Header { format, elements, body: pos })
}

/// Shortens `s` for messages.
fn short(s: &str) -> String {
    if s.chars().count() <= 40 {
        s.to_string()
    } else {
        format!("{}...", s.chars().take(40).collect::<String>())
    }
}

/// A stream of values from the body.
trait Source {
    /// The next value of type `ty`, or `None` at the end of the data.
    fn value(&mut self, ty: Scalar) -> Option<f64>;
    /// Bytes left (a bound on the number of values still available).
    fn remaining(&self) -> usize;
}

/// Binary body reader.
struct Binary<'a> {
    data: &'a [u8],
    pos: usize,
    big: bool,
}

impl Binary<'_> {
    #[inline]
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let end = self.pos.checked_add(N)?;
        let b: [u8; N] = self.data.get(self.pos..end)?.try_into().ok()?;
        self.pos = end;
        Some(b)
    }
}

macro_rules! num {
    ($self:ident, $t:ty) => {{
        let b = $self.take::<{ std::mem::size_of::<$t>() }>()?;
        (if $self.big { <$t>::from_be_bytes(b) } else { <$t>::from_le_bytes(b) }) as f64
    }};
}

impl Source for Binary<'_> {
    #[inline]
    fn value(&mut self, ty: Scalar) -> Option<f64> {
        Some(match ty {
            Scalar::I8 => num!(self, i8),
            Scalar::U8 => num!(self, u8),
            Scalar::I16 => num!(self, i16),
            Scalar::U16 => num!(self, u16),
            Scalar::I32 => num!(self, i32),
            Scalar::U32 => num!(self, u32),
            Scalar::F32 => num!(self, f32),
            Scalar::F64 => num!(self, f64),
        })
    }
    fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }
}

/// ASCII body reader (whitespace-separated numbers).
struct Ascii<'a> {
    data: &'a [u8],
    pos: usize,
    /// Set when a token is not a number.
    bad_token: Option<String>,
}

impl Source for Ascii<'_> {
    fn value(&mut self, _ty: Scalar) -> Option<f64> {
        let d = self.data;
        while self.pos < d.len() && d[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        let start = self.pos;
        while self.pos < d.len() && !d[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        if start == self.pos {
            return None;
        }
        let tok = &d[start..self.pos];
        match std::str::from_utf8(tok).ok().and_then(|s| s.parse::<f64>().ok()) {
            Some(v) => Some(v),
            None => {
                self.bad_token = Some(String::from_utf8_lossy(tok).into_owned());
                None
            }
        }
    }
    fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }
}

fn parse_plain(bytes: &[u8]) -> Result<PlyMesh, String> {
    let h = parse_header(bytes)?;
    let body = bytes.get(h.body..).unwrap_or_default();
    match h.format {
        Format::Ascii => {
            let mut src = Ascii { data: body, pos: 0, bad_token: None };
            let r = parse_body(&mut src, &h.elements);
            match (r, src.bad_token) {
                (Err(e), Some(tok)) => {
                    Err(e.replacen("unexpected end of file", &format!("bad number {:?}", short(&tok)), 1))
                }
                (r, _) => r,
            }
        }
        Format::Little | Format::Big => {
            let mut src = Binary { data: body, pos: 0, big: h.format == Format::Big };
            parse_body(&mut src, &h.elements)
        }
    }
}

fn eof(el: &Element, i: usize) -> String {
    format!("unexpected end of file in {} {i}", el.name)
}

/// Skips one property value (scalar or list).
#[inline]
fn skip_prop<S: Source>(src: &mut S, p: &Property) -> Option<()> {
    match p.list {
        None => src.value(p.ty).map(drop),
        Some(ct) => {
            let n = list_len(src.value(ct)?)?;
            for _ in 0..n {
                src.value(p.ty)?;
            }
            Some(())
        }
    }
}

/// A list length from its stored value (`None` when negative or not an integer).
fn list_len(v: f64) -> Option<usize> {
    (v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f64).then_some(v as usize)
}

fn parse_body<S: Source>(src: &mut S, elements: &[Element]) -> Result<PlyMesh, String> {
    let vertex = elements.iter().find(|e| e.name == "vertex").ok_or("the file has no \"vertex\" element")?;
    let nv = vertex.count;
    if nv > u32::MAX as usize {
        return Err(format!("too many vertices ({nv})"));
    }
    let slots: Vec<usize> = vertex.props.iter().map(|p| vertex_slot(&p.name)).collect();
    let mut have = [false; 11];
    for (p, &s) in vertex.props.iter().zip(&slots) {
        if s != NO_SLOT {
            if p.list.is_some() {
                return Err(format!("vertex property {:?} is a list, expected a scalar", short(&p.name)));
            }
            have[s] = true;
        }
    }
    if !(have[0] && have[1] && have[2]) {
        return Err("the \"vertex\" element lacks one of the properties x, y, z".into());
    }
    let has_n = have[3] && have[4] && have[5];
    let has_uv = have[6] && have[7];
    let has_radiance = have[8] && have[9] && have[10];
    let mut mesh = PlyMesh::default();
    let mut polygon: Vec<u32> = Vec::new();
    let (mut fans, mut small) = (0usize, 0usize);
    for el in elements {
        // Cap reservations by what the data could hold, so a lying header
        // cannot make us allocate gigabytes.
        let cap = el.count.min(src.remaining() / el.props.len().max(1) + 1);
        if el.name == "vertex" && std::ptr::eq(el, vertex) {
            mesh.positions.reserve(cap);
            if has_n {
                mesh.normals.reserve(cap);
            }
            if has_uv {
                mesh.uvs.reserve(cap);
            }
            if has_radiance {
                mesh.radiance.reserve(cap);
            }
            for i in 0..el.count {
                let mut v = [0.0f64; 11];
                for (p, &s) in el.props.iter().zip(&slots) {
                    if s == NO_SLOT {
                        skip_prop(src, p).ok_or_else(|| eof(el, i))?;
                    } else {
                        v[s] = src.value(p.ty).ok_or_else(|| eof(el, i))?;
                    }
                }
                mesh.positions.push(Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32));
                if has_n {
                    mesh.normals.push(Vec3::new(v[3] as f32, v[4] as f32, v[5] as f32));
                }
                if has_uv {
                    mesh.uvs.push(Vec2::new(v[6] as f32, v[7] as f32));
                }
                if has_radiance {
                    mesh.radiance.push(Vec3::new(v[8] as f32, v[9] as f32, v[10] as f32));
                }
            }
        } else if el.name == "face" {
            let list_at = el.props.iter().position(|p| p.name == "vertex_indices" || p.name == "vertex_index");
            let Some(list_at) = list_at else {
                return Err("the \"face\" element has no \"vertex_indices\" list property".into());
            };
            if el.props[list_at].list.is_none() {
                return Err(format!("face property {:?} is not a list", el.props[list_at].name));
            }
            mesh.indices.reserve(cap);
            for f in 0..el.count {
                for (k, p) in el.props.iter().enumerate() {
                    if k != list_at {
                        skip_prop(src, p).ok_or_else(|| eof(el, f))?;
                        continue;
                    }
                    let ct = p.list.unwrap_or(Scalar::U8);
                    let raw = src.value(ct).ok_or_else(|| eof(el, f))?;
                    let n = list_len(raw).ok_or_else(|| format!("bad vertex count {raw} in face {f}"))?;
                    polygon.clear();
                    for _ in 0..n {
                        let x = src.value(p.ty).ok_or_else(|| eof(el, f))?;
                        if !(x >= 0.0 && x.fract() == 0.0 && x < nv as f64) {
                            return Err(format!("vertex index {x} out of range ({nv} vertices) in face {f}"));
                        }
                        polygon.push(x as u32);
                    }
                    match polygon.len() {
                        0..=2 => small += 1,
                        3 => mesh.indices.push([polygon[0], polygon[1], polygon[2]]),
                        4 => {
                            mesh.indices.push([polygon[0], polygon[1], polygon[2]]);
                            mesh.indices.push([polygon[0], polygon[2], polygon[3]]);
                        }
                        _ => {
                            fans += 1;
                            for w in polygon[1..].windows(2) {
                                mesh.indices.push([polygon[0], w[0], w[1]]);
                            }
                        }
                    }
                }
            }
        } else if !el.props.is_empty() {
            // (An element without properties has no data, whatever its count.)
            for i in 0..el.count {
                for p in &el.props {
                    skip_prop(src, p).ok_or_else(|| eof(el, i))?;
                }
            }
        }
    }
    if fans > 0 {
        mesh.warnings.push(format!("{fans} polygon(s) with more than 4 vertices were fan-triangulated"));
    }
    if small > 0 {
        mesh.warnings.push(format!("{small} face(s) with fewer than 3 vertices were skipped"));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    const CUBE_HEAD: &str = "ply\nformat ascii 1.0\ncomment hi\nelement vertex 4\nproperty float x\nproperty float y\n\
                             property float z\nproperty uchar red\nelement face 2\nproperty list uchar int vertex_indices\n\
                             end_header\n";

    #[test]
    fn ascii_quad_and_triangle() {
        let src = format!("{CUBE_HEAD}0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n4 0 1 2 3\n3 0 1 2\n");
        let m = parse_ply(src.as_bytes(), "t.ply").unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.indices, vec![[0, 1, 2], [0, 2, 3], [0, 1, 2]]);
        assert!(m.normals.is_empty() && m.uvs.is_empty());
    }

    #[test]
    fn empty_elements_with_huge_counts_take_no_time() {
        let src = format!("ply\nformat ascii 1.0\nelement nothing {}\n{}", usize::MAX, &CUBE_HEAD[32..]);
        let src = format!("{src}0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n3 0 1 2\n3 0 2 3\n");
        assert_eq!(parse_ply(src.as_bytes(), "t.ply").unwrap().indices.len(), 2);
    }

    #[test]
    fn errors_name_the_problem() {
        let src = format!("{CUBE_HEAD}0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n4 0 1 2 9\n");
        let e = parse_ply(src.as_bytes(), "t.ply").unwrap_err().to_string();
        assert_eq!(e, "t.ply: vertex index 9 out of range (4 vertices) in face 0");
        let src = format!("{CUBE_HEAD}0 0 0 1\n1 0 0 2\n1 1");
        let e = parse_ply(src.as_bytes(), "t.ply").unwrap_err().to_string();
        assert_eq!(e, "t.ply: unexpected end of file in vertex 2");
        let e = parse_ply(b"ply\nformat binary_foo 1.0\nend_header\n", "t.ply").unwrap_err().to_string();
        assert_eq!(e, "t.ply: unsupported format \"binary_foo\"");
    }
}
