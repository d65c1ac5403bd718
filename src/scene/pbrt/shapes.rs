//! `Shape` directives: triangle and bilinear-patch meshes and PLY files,
//! brought to world space with pbrt's orientation rules baked in, and the
//! analytic `sphere`, `disk` and `cylinder` (kept exact, plus a tessellation
//! for triangle-only consumers).

use std::path::{Path, PathBuf};

use glam::{DMat4, DVec3, Vec2, Vec3};

use super::params::{PType, Param, ParamList};
use super::{transform, Loc, Result};
use crate::geometry::{Quadric, QuadricKind, TriangleMesh};
use crate::scene::{ply, SceneError, Surface};

/// A converted shape: tessellation or mesh, exact surface and constant alpha.
pub(super) struct ShapeGeom {
    /// World-space triangles.
    pub mesh: TriangleMesh,
    /// Exact surface.
    pub surface: Surface,
    /// Constant alpha in `[0, 1]`.
    pub alpha: f32,
}

/// Tessellation resolution of analytic shapes (azimuth × polar segments).
const TESS: (usize, usize) = (48, 24);

/// Object-space mesh data, validated.
struct RawMesh {
    p: Vec<DVec3>,
    n: Vec<DVec3>,
    uv: Vec<Vec2>,
    tris: Vec<[u32; 3]>,
}

/// Converts a `Shape`; `None` when it has no geometry (with a warning).
pub(super) fn make_shape(
    ty: &str,
    p: &ParamList,
    ctm: &DMat4,
    reverse_orientation: bool,
    loc: &Loc,
    warnings: &mut Vec<String>,
) -> Result<Option<ShapeGeom>> {
    let raw = match ty {
        "trianglemesh" => indexed_mesh(p, 3, loc, warnings)?,
        "bilinearmesh" => indexed_mesh(p, 4, loc, warnings)?,
        "plymesh" => ply_mesh(p, loc, warnings)?,
        "sphere" | "disk" | "cylinder" => None,
        "loopsubdiv" | "curve" | "cone" | "paraboloid" | "hyperboloid" => {
            return Err(loc.error(format!(
                "shape {ty:?} is not supported (supported: trianglemesh, bilinearmesh, plymesh, sphere, disk, cylinder)"
            )));
        }
        _ => return Err(loc.error(format!("unknown shape {ty:?}"))),
    };
    let alpha = match p.find("alpha", &[PType::Float, PType::Texture])? {
        None => 1.0,
        // Resolved against the named textures by the builder.
        Some(q) if q.ty == PType::Texture => 1.0,
        Some(q) => match q.nums() {
            [a] if a.is_finite() => a.clamp(0.0, 1.0) as f32,
            _ => return Err(q.loc.error("\"float alpha\" expects one finite value in [0, 1]")),
        },
    };
    p.ignore(&["S", "faceIndices"]);
    if let Some((_, l)) = p.string_opt("emissionfilename")? {
        warnings.push(l.warning("\"emissionfilename\" is not supported; ignored"));
    }
    if let Some(kind) = quadric_kind(ty, p, loc, warnings)? {
        let Some(q) = Quadric::new(kind, *ctm, reverse_orientation) else {
            return Err(loc.error(format!("the {ty}'s transform is singular or not finite")));
        };
        let mesh = q.tessellate(TESS.0, if ty == "disk" { 4 } else { TESS.1 });
        if mesh.is_empty() || mesh.positions.iter().any(|v| !v.is_finite()) {
            warnings.push(loc.warning(format!("{ty} has no area after transformation; skipped")));
            return Ok(None);
        }
        return Ok(Some(ShapeGeom { mesh, surface: Surface::Analytic(Box::new(q)), alpha }));
    }
    match raw {
        Some(raw) => Ok(to_world(raw, ty, ctm, reverse_orientation, loc, warnings)?.map(|mesh| ShapeGeom {
            mesh,
            surface: Surface::Mesh,
            alpha,
        })),
        None => Ok(None),
    }
}

/// Reads the parameters of an analytic shape (`None` for meshes, or, with
/// a warning, for shapes without area).
fn quadric_kind(ty: &str, p: &ParamList, loc: &Loc, warnings: &mut Vec<String>) -> Result<Option<QuadricKind>> {
    let positive = |name: &str, default: f64| -> Result<f64> {
        let v = p.float(name, default)?;
        if v > 0.0 && v.is_finite() {
            Ok(v)
        } else {
            let at = p.float_opt(name)?.map(|(_, l)| l).unwrap_or_else(|| loc.clone());
            Err(at.error(format!("{ty} \"{name}\" must be a positive finite number (got {v})")))
        }
    };
    let finite = |name: &str, default: f64| -> Result<f64> {
        let v = p.float(name, default)?;
        if v.is_finite() {
            Ok(v)
        } else {
            let at = p.float_opt(name)?.map(|(_, l)| l).unwrap_or_else(|| loc.clone());
            Err(at.error(format!("{ty} \"{name}\" must be finite")))
        }
    };
    let kind = match ty {
        "sphere" => {
            let r = positive("radius", 1.0)?;
            QuadricKind::sphere(r, finite("zmin", -r)?, finite("zmax", r)?, finite("phimax", 360.0)?)
        }
        "disk" => {
            let r = positive("radius", 1.0)?;
            let ri = finite("innerradius", 0.0)?;
            if !(0.0..r).contains(&ri) {
                let at = p.float_opt("innerradius")?.map(|(_, l)| l).unwrap_or_else(|| loc.clone());
                return Err(at.error(format!("disk \"innerradius\" must be in [0, radius = {r}) (got {ri})")));
            }
            QuadricKind::disk(finite("height", 0.0)?, r, ri, finite("phimax", 360.0)?)
        }
        "cylinder" => QuadricKind::cylinder(
            positive("radius", 1.0)?,
            finite("zmin", -1.0)?,
            finite("zmax", 1.0)?,
            finite("phimax", 360.0)?,
        ),
        _ => return Ok(None),
    };
    if !(kind.area() > 0.0) {
        warnings.push(loc.warning(format!("{ty} has zero area (check zmin/zmax/phimax); skipped")));
        return Ok(None);
    }
    Ok(Some(kind))
}

/// Directory that relative file names of a shape declared at `loc` are
/// resolved against: that of the file containing the directive.
fn base_dir(loc: &Loc) -> PathBuf {
    Path::new(&*loc.file).parent().map(Path::to_path_buf).unwrap_or_default()
}

/// `Shape "plymesh"`: reads `string filename` (relative to the directory of
/// the file declaring the shape).
fn ply_mesh(p: &ParamList, loc: &Loc, warnings: &mut Vec<String>) -> Result<Option<RawMesh>> {
    let Some((fname, _)) = p.string_opt("filename")? else {
        return Err(loc.error("plymesh needs a \"string filename\" parameter"));
    };
    if let Some(q) = p.find("displacement", &[PType::Float, PType::Texture])? {
        warnings.push(q.loc.warning("\"displacement\" is not supported; the mesh is not displaced"));
    }
    p.ignore(&["edgelength"]);
    let path = Path::new(&fname);
    let path = if path.is_absolute() { path.to_path_buf() } else { base_dir(loc).join(path) };
    let mesh = ply::read_ply(&path).map_err(|e| {
        let reason = match e {
            SceneError::Io { message, .. } => message,
            other => other.to_string(),
        };
        SceneError::Io { path: loc.to_string(), message: format!("cannot read PLY {fname:?}: {reason}") }
    })?;
    for w in &mesh.warnings {
        warnings.push(loc.warning(format!("PLY {fname:?}: {w}")));
    }
    if mesh.positions.is_empty() || mesh.indices.is_empty() {
        warnings.push(loc.warning(format!("PLY {fname:?} has no triangles; skipped")));
        return Ok(None);
    }
    let n = mesh.normals.iter().map(|v| v.as_dvec3()).collect();
    Ok(Some(RawMesh { p: mesh.positions.iter().map(|v| v.as_dvec3()).collect(), n, uv: mesh.uvs, tris: mesh.indices }))
}

fn triples(q: &Param) -> Vec<DVec3> {
    q.nums().chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect()
}

/// Reads `P`, `indices` (`per` per face: 3 triangles, 4 bilinear patches),
/// `N` and `uv`, checks them, and splits faces into triangles.
fn indexed_mesh(p: &ParamList, per: usize, loc: &Loc, warnings: &mut Vec<String>) -> Result<Option<RawMesh>> {
    let what = if per == 3 { "trianglemesh" } else { "bilinearmesh" };
    let positions = p.nums("P", PType::Point3)?.map(triples).unwrap_or_default();
    let indices = p.find("indices", &[PType::Integer])?;
    let normals = p.nums("N", PType::Normal)?;
    let uvs = p.nums("uv", PType::Point2)?;
    let nv = positions.len();
    if nv == 0 {
        warnings.push(loc.warning(format!("{what} has no vertices (\"P\"); skipped")));
        return Ok(None);
    }
    let idx: Vec<u32> = match indices {
        None if nv == per => (0..per as u32).collect(),
        None => {
            return Err(loc.error(format!("{what} needs \"indices\" unless it has exactly {per} vertices ({nv} given)")))
        }
        Some(q) => {
            let ints = q.ints();
            if ints.len() % per != 0 {
                return Err(q.loc.error(format!("\"indices\" has {} values, not a multiple of {per}", ints.len())));
            }
            let mut out = Vec::with_capacity(ints.len());
            for &i in ints {
                match u32::try_from(i) {
                    Ok(u) if (u as usize) < nv => out.push(u),
                    _ => {
                        return Err(q.loc.error(format!(
                            "vertex index {i} in \"indices\" is out of range ({nv} vertices in \"P\")"
                        )))
                    }
                }
            }
            out
        }
    };
    let n = match normals {
        None => Vec::new(),
        Some(q) => {
            let n = triples(q);
            if n.len() != nv {
                return Err(q.loc.error(format!("\"N\" has {} normals but \"P\" has {nv} vertices", n.len())));
            }
            n
        }
    };
    let uv = match uvs {
        None => Vec::new(),
        Some(q) => {
            let uv: Vec<Vec2> = q.nums().chunks_exact(2).map(|c| Vec2::new(c[0] as f32, c[1] as f32)).collect();
            if uv.len() != nv {
                return Err(q.loc.error(format!("\"uv\" has {} values but \"P\" has {nv} vertices", uv.len())));
            }
            uv
        }
    };
    let mut tris = Vec::with_capacity(idx.len() / per * (per - 2));
    let mut non_planar = 0usize;
    for f in idx.chunks_exact(per) {
        match *f {
            [a, b, c] => tris.push([a, b, c]),
            // Bilinear patch p00 p10 p01 p11: pbrt's normal is
            // (p10 - p00) × (p01 - p00); both triangles keep it.
            [p00, p10, p01, p11] => {
                if !is_planar(&positions, [p00, p10, p01, p11]) {
                    non_planar += 1;
                }
                tris.push([p00, p10, p11]);
                tris.push([p00, p11, p01]);
            }
            _ => {}
        }
    }
    if non_planar > 0 {
        warnings.push(loc.warning(format!(
            "bilinearmesh has {non_planar} non-planar patch(es); each is approximated by two triangles"
        )));
    }
    if tris.is_empty() {
        warnings.push(loc.warning(format!("{what} has no faces; skipped")));
        return Ok(None);
    }
    Ok(Some(RawMesh { p: positions, n, uv, tris }))
}

/// True when the fourth corner lies (nearly) in the plane of the other three.
fn is_planar(p: &[DVec3], idx: [u32; 4]) -> bool {
    let get = |i: u32| p.get(i as usize).copied().unwrap_or(DVec3::ZERO);
    let [p00, p10, p01, p11] = idx.map(get);
    let n = (p10 - p00).cross(p01 - p00);
    let size = (p10 - p00).length().max((p01 - p00).length()).max((p11 - p00).length());
    if n.length() == 0.0 || !n.is_finite() {
        return true; // degenerate; the triangles say so
    }
    (p11 - p00).dot(n.normalize()).abs() <= 1e-6 * size
}

/// Transforms to world space, bakes in the orientation and drops degenerate triangles.
fn to_world(
    raw: RawMesh,
    what: &str,
    ctm: &DMat4,
    reverse_orientation: bool,
    loc: &Loc,
    warnings: &mut Vec<String>,
) -> Result<Option<TriangleMesh>> {
    let positions: Vec<Vec3> = raw.p.iter().map(|&q| transform::point(ctm, q).as_vec3()).collect();
    if positions.iter().any(|v| !v.is_finite()) {
        return Err(loc.error("vertex positions are not finite after transformation"));
    }
    let mut normals = Vec::new();
    if !raw.n.is_empty() {
        let m = transform::normal_matrix(ctm)
            .ok_or_else(|| loc.error("the shape's transform is singular, so its normals cannot be transformed"))?;
        // pbrt-v4 negates shading normals under ReverseOrientation.
        let sign = if reverse_orientation { -1.0 } else { 1.0 };
        normals = raw
            .n
            .iter()
            .map(|&n| {
                let v = (m * n * sign).as_vec3();
                let len = v.length();
                if len > 0.0 && len.is_finite() {
                    v / len
                } else {
                    Vec3::ZERO
                }
            })
            .collect();
        if normals.contains(&Vec3::ZERO) {
            warnings.push(loc.warning("\"N\" has zero-length normals; the mesh's normals are dropped"));
            normals.clear();
        }
    }
    // Without shading normals the winding decides the front: pbrt flips the
    // geometric normal when ReverseOrientation XOR the transform swaps handedness.
    let flip = normals.is_empty() && (reverse_orientation ^ transform::swaps_handedness(ctm));
    let mut indices = Vec::with_capacity(raw.tris.len());
    let mut degenerate = 0usize;
    for [a, b, c] in raw.tris {
        let tri = if flip { [a, c, b] } else { [a, b, c] };
        let corner = |i: u32| positions.get(i as usize).copied();
        let (Some(pa), Some(pb), Some(pc)) = (corner(tri[0]), corner(tri[1]), corner(tri[2])) else {
            degenerate += 1;
            continue;
        };
        if (pb - pa).cross(pc - pa).length_squared() > 0.0 {
            indices.push(tri);
        } else {
            degenerate += 1;
        }
    }
    if degenerate > 0 {
        warnings.push(loc.warning(format!("{what}: dropped {degenerate} degenerate (zero-area) triangle(s)")));
    }
    if indices.is_empty() {
        warnings.push(loc.warning(format!("{what} has no triangles left; skipped")));
        return Ok(None);
    }
    Ok(Some(TriangleMesh { positions, normals, uvs: raw.uv, indices }))
}
