//! Wavefront OBJ + MTL loader (via `tobj`), and the defaults shared with the
//! glTF loader for files that carry no camera, lights or render settings.
//!
//! Faces are triangulated; each OBJ model (object/group, split further by
//! `usemtl`) becomes one [`Shape`]. MTL materials map as follows:
//!
//! | MTL | Eclat |
//! |---|---|
//! | `Ni` with `d` < 1 or `Tr` > 0 | [`Material::Dielectric`] of index `Ni` (1.5 if absent) |
//! | `illum` 3/5/7, or `Ks` ≥ 0.9 with `Ns` ≥ 100 | mirror-like conductor from `Ks` (`alpha = sqrt(2/(Ns+2))`; smooth when tiny) |
//! | otherwise | [`Material::Diffuse`] of `Kd` clamped to `[0,1]` (0.5 if absent) |
//! | `Ke` non-black | the shape is a one-sided area emitter of radiance `Ke` |
//! | `map_*` textures | ignored with a warning |
//!
//! A missing MTL file gives a warning and the default diffuse 0.5. Scenes
//! without emitters get a default "sky light" (see [`finish_scene`]).

use std::cell::RefCell;
use std::io::{BufRead, Read};
use std::path::Path;

use super::error::one_line;
use super::{AreaEmission, CameraDesc, FilmSettings, NamedMaterial, SamplerSettings, Scene, SceneError, Shape};
use crate::geometry::TriangleMesh;
use crate::material::{Dielectric, Material, RoughConductor};
use crate::math::{Mat4, Vec2, Vec3, Vec4};
use crate::scene::{IntegratorSettings, SamplerKind};
use crate::spectrum::Rgb;

/// Default film width (and height when the file gives no aspect ratio).
pub(crate) const DEFAULT_RES: (u32, u32) = (1024, 768);

/// Loads a Wavefront OBJ file (and the MTL libraries it names).
pub fn load_obj(path: &Path) -> Result<Scene, SceneError> {
    let name = one_line(&path.display().to_string());
    let bytes = std::fs::read(path).map_err(|e| SceneError::Io { path: name.clone(), message: e.to_string() })?;
    let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
    let mut warnings = Vec::new();
    let mtl_error: RefCell<Option<SceneError>> = RefCell::new(None);
    let mtl_warnings: RefCell<Vec<String>> = RefCell::new(Vec::new());
    let options = tobj::LoadOptions { single_index: true, triangulate: true, ..Default::default() };
    let mut reader = LineCounter::new(&bytes);
    let result = tobj::load_obj_buf(&mut reader, &options, |mtl_path| {
        let full = dir.join(mtl_path);
        let mtl_name = one_line(&full.display().to_string());
        match std::fs::read(&full) {
            Ok(data) => {
                let mut r = LineCounter::new(&data);
                let res = tobj::load_mtl_buf(&mut r);
                if let Err(e) = &res {
                    mtl_error.borrow_mut().get_or_insert(SceneError::Parse {
                        file: mtl_name,
                        line: r.error_line(),
                        col: 1,
                        message: format!("MTL {e}"),
                    });
                }
                res
            }
            Err(e) => {
                mtl_warnings.borrow_mut().push(format!(
                    "{name}: cannot open material library \"{}\" ({e}); using diffuse 0.5",
                    one_line(&mtl_path.display().to_string())
                ));
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    });
    if let Some(e) = mtl_error.into_inner() {
        return Err(e);
    }
    let (models, materials) = result.map_err(|e| obj_error(&name, &bytes, &reader, e))?;
    warnings.extend(mtl_warnings.into_inner());
    let mtl_materials = materials.unwrap_or_default();

    let mut scene_materials: Vec<NamedMaterial> = Vec::new();
    let mut emissions: Vec<Option<Rgb>> = Vec::new();
    for m in &mtl_materials {
        let (material, emission) = convert_mtl(m, &name, &mut warnings);
        scene_materials.push(NamedMaterial { name: m.name.clone(), material });
        emissions.push(emission);
    }
    let mut default_material = None;
    let mut shapes = Vec::new();
    for model in &models {
        let mesh = &model.mesh;
        let origin = format!("{name}: object \"{}\"", one_line(&model.name));
        let Some(tm) = obj_mesh(mesh, &origin, &mut warnings)? else { continue };
        let (material, emission) = match mesh.material_id.filter(|&i| i < scene_materials.len()) {
            Some(i) => (i, emissions[i]),
            None => {
                let i = *default_material.get_or_insert_with(|| {
                    scene_materials.push(NamedMaterial { name: "default".into(), material: diffuse(Rgb::splat(0.5)) });
                    scene_materials.len() - 1
                });
                (i, None)
            }
        };
        let emission = emission.map(|radiance| AreaEmission { radiance, two_sided: false });
        shapes.push(Shape::from_mesh(tm, material, emission, origin));
    }
    if shapes.is_empty() {
        return Err(SceneError::Invalid { message: format!("{name}: no triangles in file") });
    }
    Ok(finish_scene(path, shapes, scene_materials, None, warnings))
}

/// A `BufRead` over bytes that counts the lines handed out, so a parse error
/// reported by `tobj` after reading line `n` can be located at line `n`.
struct LineCounter<'a> {
    data: &'a [u8],
    pos: usize,
    lines: u32,
}

impl<'a> LineCounter<'a> {
    fn new(data: &'a [u8]) -> LineCounter<'a> {
        LineCounter { data, pos: 0, lines: 0 }
    }
    /// The 1-based line of the last line read.
    fn error_line(&self) -> u32 {
        let partial = self.pos > 0 && self.data[self.pos - 1] != b'\n';
        (self.lines + u32::from(partial)).max(1)
    }
}

impl Read for LineCounter<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let avail = self.fill_buf()?;
        let n = avail.len().min(buf.len());
        buf[..n].copy_from_slice(&avail[..n]);
        self.consume(n);
        Ok(n)
    }
}

impl BufRead for LineCounter<'_> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        Ok(&self.data[self.pos..])
    }
    fn consume(&mut self, amt: usize) {
        let end = (self.pos + amt).min(self.data.len());
        self.lines += self.data[self.pos..end].iter().filter(|&&b| b == b'\n').count() as u32;
        self.pos = end;
    }
}

/// Turns a `tobj` error into a located [`SceneError`]. Out-of-bounds face
/// indices are only detected when a group ends, so those are located by
/// rescanning the file for the first offending face.
fn obj_error(name: &str, bytes: &[u8], reader: &LineCounter, e: tobj::LoadError) -> SceneError {
    use tobj::LoadError as E;
    let line = match e {
        E::FaceVertexOutOfBounds | E::FaceTexCoordOutOfBounds | E::FaceNormalOutOfBounds | E::FaceColorOutOfBounds => {
            find_bad_face(bytes).unwrap_or_else(|| reader.error_line())
        }
        _ => reader.error_line(),
    };
    SceneError::Parse { file: name.to_string(), line, col: 1, message: e.to_string() }
}

/// The 1-based line of the first face with an out-of-range index, if any.
fn find_bad_face(bytes: &[u8]) -> Option<u32> {
    let text = String::from_utf8_lossy(bytes);
    let (mut nv, mut nt, mut nn) = (0i64, 0i64, 0i64);
    for (k, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => nv += 1,
            Some("vt") => nt += 1,
            Some("vn") => nn += 1,
            Some("f") => {
                for w in words {
                    for (idx, count) in w.split('/').zip([nv, nt, nn]) {
                        if idx.is_empty() {
                            continue;
                        }
                        let Ok(i) = idx.parse::<i64>() else { continue };
                        let ok = if i > 0 { i <= count } else { i < 0 && -i <= count };
                        if !ok {
                            return Some(k as u32 + 1);
                        }
                    }
                }
            }
            _ => {}
        }
    }
    None
}

/// Converts one `tobj` mesh, dropping degenerate triangles.
fn obj_mesh(mesh: &tobj::Mesh, origin: &str, warnings: &mut Vec<String>) -> Result<Option<TriangleMesh>, SceneError> {
    let positions: Vec<Vec3> = mesh.positions.chunks_exact(3).map(|p| Vec3::new(p[0], p[1], p[2])).collect();
    let n = positions.len();
    let mut normals: Vec<Vec3> =
        mesh.normals.chunks_exact(3).map(|p| Vec3::new(p[0], p[1], p[2]).normalize_or_zero()).collect();
    if normals.len() != n || normals.contains(&Vec3::ZERO) {
        if !normals.is_empty() {
            warnings.push(format!("{origin}: incomplete or zero-length normals; the mesh's normals are dropped"));
        }
        normals.clear();
    }
    let mut uvs: Vec<Vec2> = mesh.texcoords.chunks_exact(2).map(|p| Vec2::new(p[0], p[1])).collect();
    if uvs.len() != n {
        uvs.clear();
    }
    if positions.iter().any(|p| !p.is_finite()) {
        return Err(SceneError::Invalid { message: format!("{origin}: vertex positions are not finite") });
    }
    let tris = triangles(&positions, mesh.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]), origin, warnings)?;
    if tris.is_empty() {
        return Ok(None);
    }
    Ok(Some(TriangleMesh { positions, normals, uvs, indices: tris }))
}

/// Validates triangle indices against `positions` (an out-of-range index is
/// an error) and drops zero-area triangles with a warning.
pub(crate) fn triangles(
    positions: &[Vec3],
    tris: impl Iterator<Item = [u32; 3]>,
    origin: &str,
    warnings: &mut Vec<String>,
) -> Result<Vec<[u32; 3]>, SceneError> {
    let mut out = Vec::new();
    let mut degenerate = 0usize;
    for t in tris {
        if let Some(&bad) = t.iter().find(|&&i| i as usize >= positions.len()) {
            return Err(SceneError::Invalid {
                message: format!("{origin}: vertex index {bad} out of range ({} vertices)", positions.len()),
            });
        }
        let [a, b, c] = t.map(|i| positions[i as usize]);
        if (b - a).cross(c - a).length_squared() > 0.0 {
            out.push(t);
        } else {
            degenerate += 1;
        }
    }
    if degenerate > 0 {
        warnings.push(format!("{origin}: dropped {degenerate} degenerate (zero-area) triangle(s)"));
    }
    if out.is_empty() {
        warnings.push(format!("{origin}: no triangles; skipped"));
    }
    Ok(out)
}

fn diffuse(r: Rgb) -> Material {
    Material::Diffuse { reflectance: clamp01(r) }
}

/// Clamps each channel to `[0,1]` (non-finite values become 0).
pub(crate) fn clamp01(r: Rgb) -> Rgb {
    let c = |v: f32| if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
    Rgb::new(c(r.r), c(r.g), c(r.b))
}

fn rgb(v: [f32; 3]) -> Rgb {
    Rgb::new(v[0], v[1], v[2])
}

/// Maps an MTL material to an Eclat material and its emission (if any).
fn convert_mtl(m: &tobj::Material, file: &str, warnings: &mut Vec<String>) -> (Material, Option<Rgb>) {
    let label = format!("{file}: material \"{}\"", one_line(&m.name));
    let textures =
        [&m.diffuse_texture, &m.specular_texture, &m.normal_texture, &m.shininess_texture].iter().any(|t| t.is_some())
            || m.unknown_param.keys().any(|k| k.starts_with("map_") || k == "bump" || k == "disp");
    if textures {
        warnings.push(format!("{label}: textures are not supported yet; using Kd"));
    }
    let kd = m.diffuse.map(rgb).unwrap_or(Rgb::splat(0.5));
    let ks = m.specular.map(rgb).unwrap_or(Rgb::ZERO);
    let ns = m.shininess.unwrap_or(0.0).max(0.0);
    let tr = m.unknown_param.get("Tr").and_then(|s| s.trim().parse::<f32>().ok()).unwrap_or(0.0);
    let transparent = m.dissolve.is_some_and(|d| d < 1.0) || tr > 0.0;
    let illum = m.illumination_model.unwrap_or(2);
    let emission = m.emissive.map(rgb).filter(|e| !e.is_black() && e.is_finite()).map(|e| {
        let c = |v: f32| v.max(0.0);
        Rgb::new(c(e.r), c(e.g), c(e.b))
    });
    let material = if (transparent && m.optical_density.is_some_and(|n| n.is_finite() && n > 0.0)) || illum == 7 {
        let eta = m.optical_density.filter(|n| n.is_finite() && *n > 0.0).unwrap_or(1.5);
        Material::Dielectric(Dielectric::new(eta, 0.0, 0.0))
    } else if matches!(illum, 3 | 5) || (ks.max_component() >= 0.9 && ns >= 100.0) {
        let alpha = (2.0 / (ns + 2.0)).sqrt();
        let r = if ks.is_black() { Rgb::ONE } else { clamp01(ks) };
        if alpha < 1e-3 {
            Material::Mirror { reflectance: r }
        } else {
            Material::Conductor(RoughConductor::from_reflectance(r, alpha, alpha))
        }
    } else {
        diffuse(kd)
    };
    (material, emission)
}

/// Axis-aligned bounds of all shapes (`None` for no vertices).
fn bounds(shapes: &[Shape]) -> Option<(Vec3, Vec3)> {
    let mut it = shapes.iter().flat_map(|s| s.mesh.positions.iter().copied());
    let first = it.next()?;
    Some(it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
}

/// A right-handed look-at camera-to-world matrix in Eclat's camera
/// convention (+z forward, +y up, +x image right), so the model is not
/// mirrored: looking down −z with +y up, image right is world +x.
pub(crate) fn look_at(eye: Vec3, target: Vec3, up: Vec3) -> Mat4 {
    let f = (target - eye).normalize();
    let r = f.cross(up).normalize();
    let u = r.cross(f);
    Mat4::from_cols(r.extend(0.0), u.extend(0.0), f.extend(0.0), Vec4::new(eye.x, eye.y, eye.z, 1.0))
}

/// Completes a scene from a mesh file: the given camera (or one framing the
/// bounding box: looking at its centre from the +z/+y diagonal, distant
/// enough to fit its bounding sphere in a 45° field of view), a default
/// two-sided emissive quad ("sky light", radiance 1, twice the box's x/z
/// footprint, above the box) when no shape emits, and the film defaults
/// (1024×768 unless the camera gives a resolution, 64 spp Sobol, path
/// tracing with max depth 5, output `stem.exr`).
#[allow(clippy::needless_update)]
pub(crate) fn finish_scene(
    path: &Path,
    mut shapes: Vec<Shape>,
    mut materials: Vec<NamedMaterial>,
    camera: Option<(CameraDesc, (u32, u32))>,
    mut warnings: Vec<String>,
) -> Scene {
    let name = one_line(&path.display().to_string());
    let (lo, hi) = bounds(&shapes).unwrap_or((Vec3::ZERO, Vec3::ZERO));
    let centre = 0.5 * (lo + hi);
    let extent = hi - lo;
    let (camera, resolution) = camera.unwrap_or_else(|| {
        let radius = (0.5 * extent.length()).max(1e-3);
        let distance = radius / (22.5f32).to_radians().sin();
        let eye = centre + Vec3::new(0.0, 1.0, 1.0).normalize() * distance;
        (CameraDesc { world_from_camera: look_at(eye, centre, Vec3::Y), fov_degrees: 45.0 }, DEFAULT_RES)
    });
    if !shapes.iter().any(|s| s.emission.is_some()) {
        let size = extent.max_element().max(1e-3);
        let hx = extent.x.max(0.05 * size);
        let hz = extent.z.max(0.05 * size);
        let y = hi.y + 0.5 * size;
        let positions = vec![
            Vec3::new(centre.x - hx, y, centre.z - hz),
            Vec3::new(centre.x + hx, y, centre.z - hz),
            Vec3::new(centre.x + hx, y, centre.z + hz),
            Vec3::new(centre.x - hx, y, centre.z + hz),
        ];
        materials.push(NamedMaterial { name: "default-light".into(), material: diffuse(Rgb::ZERO) });
        shapes.push(Shape {
            mesh: TriangleMesh { positions, normals: Vec::new(), uvs: Vec::new(), indices: vec![[0, 2, 1], [0, 3, 2]] },
            material: materials.len() - 1,
            emission: Some(AreaEmission { radiance: Rgb::ONE, two_sided: true }),
            origin: format!("{name}: default light"),
            surface: crate::scene::Surface::Mesh,
            alpha: 1.0,
            alpha_texture: None,
        });
        warnings.push(format!("{name}: no lights in file: added a default area light"));
    }
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "render".into());
    Scene {
        shapes,
        materials,
        camera,
        film: FilmSettings {
            xresolution: resolution.0,
            yresolution: resolution.1,
            filename: format!("{stem}.exr"),
            ..FilmSettings::default()
        },
        sampler: SamplerSettings { kind: SamplerKind::Sobol, spp: 64, seed: 0 },
        integrator: IntegratorSettings::default(),
        warnings,
        // Other fields (e.g. lights, being added) keep their defaults.
        ..Default::default()
    }
}
