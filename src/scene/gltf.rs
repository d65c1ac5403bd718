//! glTF 2.0 loader (`.gltf` with external or embedded buffers, and `.glb`),
//! via the `gltf` crate.
//!
//! The default scene (else the first, else every root node) is walked with
//! the nodes' transforms (matrix or TRS). Each mesh primitive of mode
//! TRIANGLES becomes one [`Shape`] (other modes are skipped with a warning),
//! with `POSITION`, `NORMAL` and `TEXCOORD_0`, indexed or not. Materials:
//!
//! | glTF | Eclat |
//! |---|---|
//! | `KHR_materials_transmission` factor ≥ 0.5 | [`Material::Dielectric`] of `KHR_materials_ior` (default 1.5), `alpha = roughness²` |
//! | `metallicFactor` ≥ 0.5 | [`RoughConductor::from_reflectance`] of `baseColorFactor`, `alpha = roughness²` |
//! | otherwise (and primitives without material: 0.5 grey) | [`Material::Diffuse`] of `baseColorFactor` |
//! | `emissiveFactor` × `KHR_materials_emissive_strength` non-black | area emitter (two-sided when `doubleSided`) |
//! | `baseColorTexture` (TEXCOORD_0, external or buffer-view PNG/JPEG) of a diffuse material | sRGB image texture times the (average) `baseColorFactor`, sampler wrap and nearest/linear filter |
//! | other textures | ignored with a warning |
//!
//! The first perspective camera node found in the walk becomes the camera:
//! glTF cameras look down −z with +y up and +x right, Eclat's look down +z
//! with the same +x and +y, so `world_from_camera = node × diag(1, 1, −1)`
//! (a 180° turn about y would mirror the image). `yfov` is converted to the
//! field of view of the shorter image axis, and the film is
//! 1024 × round(1024 / aspectRatio) (1024×768 without an aspect ratio).
//! Everything else the file lacks is filled in by [`super::obj::finish_scene`].

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::error::one_line;
use super::obj::{clamp01, finish_scene, triangles, DEFAULT_RES};
use super::{AreaEmission, CameraDesc, NamedMaterial, Scene, SceneError, Shape};
use crate::geometry::TriangleMesh;
use crate::material::{Dielectric, Material, RoughConductor, TexturedMaterial};
use crate::math::{Mat3, Mat4, Vec2, Vec3};
use crate::spectrum::Rgb;
use crate::texture::{
    Encoding, Filter, ImageMap, NamedTexture, Param, TexImage, Texture, Textures, UvMapping, WrapMode,
};

/// Deepest node hierarchy accepted (guards against cycles).
const MAX_DEPTH: usize = 256;

/// Loads a glTF 2.0 file (`.gltf` or `.glb`).
pub fn load_gltf(path: &Path) -> Result<Scene, SceneError> {
    let name = one_line(&path.display().to_string());
    let bytes = std::fs::read(path).map_err(|e| SceneError::Io { path: name.clone(), message: e.to_string() })?;
    let err = |message: String| SceneError::Invalid { message: one_line(&format!("{name}: {message}")) };
    check_glb_header(&bytes).map_err(err)?;
    let gltf = gltf::Gltf::from_slice(&bytes).map_err(|e| match e {
        gltf::Error::Deserialize(j) => SceneError::Parse {
            file: name.clone(),
            line: j.line().max(1) as u32,
            col: j.column().max(1) as u32,
            message: one_line(&format!("invalid glTF JSON: {j}")),
        },
        other => err(format!("invalid glTF: {other}")),
    })?;
    let dir = path.parent().unwrap_or(Path::new(""));
    let doc = &gltf.document;
    for buffer in doc.buffers() {
        if let gltf::buffer::Source::Uri(uri) = buffer.source() {
            if !uri.starts_with("data:") {
                let file = dir.join(uri);
                if let Err(e) = std::fs::metadata(&file) {
                    return Err(err(format!("buffer {}: cannot open \"{uri}\": {e}", buffer.index())));
                }
            }
        }
    }
    let buffers = gltf::import_buffers(doc, Some(dir), gltf.blob.clone())
        .map_err(|e| err(format!("cannot load buffers: {e}")))?;

    let mut loader =
        Loader { name: name.clone(), buffers, warnings: Vec::new(), dir: dir.to_path_buf(), ..Default::default() };
    let roots: Vec<gltf::Node> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(scene) => scene.nodes().collect(),
        None => {
            let mut is_child = vec![false; doc.nodes().len()];
            for n in doc.nodes() {
                for c in n.children() {
                    is_child[c.index()] = true;
                }
            }
            doc.nodes().filter(|n| !is_child[n.index()]).collect()
        }
    };
    for node in roots {
        loader.node(&node, Mat4::IDENTITY, 0)?;
    }
    if loader.shapes.is_empty() {
        return Err(err("no triangles in file".into()));
    }
    if loader.textures {
        loader.warnings.push(format!(
            "{name}: textures other than baseColorTexture are not supported yet; using the material factors"
        ));
    }
    let store = std::mem::take(&mut loader.texture_store);
    let mut scene = finish_scene(path, loader.shapes, loader.materials, loader.camera, loader.warnings);
    scene.textures = store;
    Ok(scene)
}

/// Rejects GLB headers that the `gltf` crate would mis-handle (a declared
/// length shorter than the header itself, or longer than the file).
fn check_glb_header(bytes: &[u8]) -> Result<(), String> {
    if !bytes.starts_with(b"glTF") {
        return Ok(());
    }
    if bytes.len() < 20 {
        return Err(format!("truncated GLB: {} bytes, shorter than its headers", bytes.len()));
    }
    let word = |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]) as usize;
    let (version, length) = (word(4), word(8));
    if version != 2 {
        return Err(format!("GLB version {version} is not supported (only 2)"));
    }
    if length < 20 || length > bytes.len() {
        return Err(format!("truncated GLB: header says {length} bytes, file has {}", bytes.len()));
    }
    Ok(())
}

/// State of one glTF load.
#[derive(Default)]
struct Loader {
    name: String,
    buffers: Vec<gltf::buffer::Data>,
    shapes: Vec<Shape>,
    materials: Vec<NamedMaterial>,
    /// Scene material index of each glTF material, once converted.
    material_map: Vec<Option<(usize, Option<AreaEmission>)>>,
    default_material: Option<usize>,
    camera: Option<(CameraDesc, (u32, u32))>,
    textures: bool,
    warnings: Vec<String>,
    /// Directory of the file (external image URIs are relative to it).
    dir: PathBuf,
    /// Base colour textures.
    texture_store: Textures,
    /// Decoded images by glTF image index (`None`: failed, warned once).
    images: HashMap<usize, Option<Arc<TexImage>>>,
}

impl Loader {
    fn error(&self, message: String) -> SceneError {
        SceneError::Invalid { message: one_line(&format!("{}: {message}", self.name)) }
    }

    /// Visits `node` (world transform `parent × local`) and its children.
    fn node(&mut self, node: &gltf::Node, parent: Mat4, depth: usize) -> Result<(), SceneError> {
        if depth > MAX_DEPTH {
            return Err(self.error(format!("node hierarchy deeper than {MAX_DEPTH} (cyclic?)")));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if !world.is_finite() {
            return Err(self.error(format!("node {}: transform is not finite", node.index())));
        }
        if self.camera.is_none() {
            if let Some(cam) = node.camera() {
                match cam.projection() {
                    gltf::camera::Projection::Perspective(p) => self.camera = Some(camera(world, &p)),
                    gltf::camera::Projection::Orthographic(_) => self.warnings.push(format!(
                        "{}: camera {}: orthographic cameras are not supported; skipped",
                        self.name,
                        cam.index()
                    )),
                }
            }
        }
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                self.primitive(&mesh, &prim, world)?;
            }
        }
        for child in node.children() {
            self.node(&child, world, depth + 1)?;
        }
        Ok(())
    }

    /// Converts one primitive to a world-space shape.
    fn primitive(&mut self, mesh: &gltf::Mesh, prim: &gltf::Primitive, world: Mat4) -> Result<(), SceneError> {
        let label = match mesh.name() {
            Some(n) => format!("{}: mesh {} (\"{}\") primitive {}", self.name, mesh.index(), n, prim.index()),
            None => format!("{}: mesh {} primitive {}", self.name, mesh.index(), prim.index()),
        };
        let label = one_line(&label);
        if prim.mode() != gltf::mesh::Mode::Triangles {
            self.warnings.push(format!("{label}: mode {:?} is not supported (only triangles); skipped", prim.mode()));
            return Ok(());
        }
        let buffers = &self.buffers;
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
        let bad =
            |what: &str| SceneError::Invalid { message: format!("{label}: {what} accessor lies outside its buffer") };
        let positions: Vec<Vec3> = match prim.get(&gltf::Semantic::Positions) {
            None => {
                self.warnings.push(format!("{label}: no POSITION attribute; skipped"));
                return Ok(());
            }
            Some(_) => reader.read_positions().ok_or_else(|| bad("POSITION"))?.map(Vec3::from).collect(),
        };
        let n = positions.len();
        let mut normals: Vec<Vec3> = match prim.get(&gltf::Semantic::Normals) {
            Some(_) => reader.read_normals().ok_or_else(|| bad("NORMAL"))?.map(Vec3::from).collect(),
            None => Vec::new(),
        };
        let mut uvs: Vec<Vec2> = match prim.get(&gltf::Semantic::TexCoords(0)) {
            Some(_) => reader.read_tex_coords(0).ok_or_else(|| bad("TEXCOORD_0"))?.into_f32().map(Vec2::from).collect(),
            None => Vec::new(),
        };
        let indices: Vec<u32> = match prim.indices() {
            Some(_) => reader.read_indices().ok_or_else(|| bad("indices"))?.into_u32().collect(),
            None => (0..n as u32).collect(),
        };
        let leftover = indices.len() % 3;
        if leftover != 0 {
            self.warnings.push(format!("{label}: index count {} is not a multiple of 3", indices.len()));
        }
        let world_positions: Vec<Vec3> = positions.iter().map(|&p| world.transform_point3(p)).collect();
        if world_positions.iter().any(|p| !p.is_finite()) {
            return Err(SceneError::Invalid { message: format!("{label}: vertex positions are not finite") });
        }
        if normals.len() == n {
            let m = Mat3::from_mat4(world).inverse().transpose();
            normals = normals.iter().map(|&v| (m * v).normalize_or_zero()).collect();
        }
        if normals.len() != n || normals.contains(&Vec3::ZERO) {
            if !normals.is_empty() {
                self.warnings.push(format!("{label}: bad or zero-length normals; the mesh's normals are dropped"));
            }
            normals.clear();
        }
        if uvs.len() != n {
            uvs.clear();
        }
        // A mirroring transform reverses the winding; without shading normals
        // the winding decides the front, so restore it.
        let flip = normals.is_empty() && world.determinant() < 0.0;
        let tris = indices.chunks_exact(3).map(|t| if flip { [t[0], t[2], t[1]] } else { [t[0], t[1], t[2]] });
        let tris = triangles(&world_positions, tris, &label, &mut self.warnings)?;
        if tris.is_empty() {
            return Ok(());
        }
        let (material, emission) = self.material(prim.material());
        self.shapes.push(Shape {
            mesh: TriangleMesh { positions: world_positions, normals, uvs, indices: tris },
            material,
            emission,
            origin: label,
            surface: crate::scene::Surface::Mesh,
            alpha: 1.0,
            alpha_texture: None,
        });
        Ok(())
    }

    /// The scene material (and emission) of a glTF material, converted once.
    fn material(&mut self, m: gltf::Material) -> (usize, Option<AreaEmission>) {
        let Some(index) = m.index() else {
            let i = *self.default_material.get_or_insert_with(|| {
                self.materials.push(NamedMaterial {
                    name: "default".into(),
                    material: Material::Diffuse { reflectance: Rgb::splat(0.5) },
                });
                self.materials.len() - 1
            });
            return (i, None);
        };
        if self.material_map.len() <= index {
            self.material_map.resize(index + 1, None);
        }
        if let Some(done) = self.material_map[index] {
            return done;
        }
        let pbr = m.pbr_metallic_roughness();
        let [r, g, b, _] = pbr.base_color_factor();
        let base = clamp01(Rgb::new(r, g, b));
        let transmission = m.transmission().map(|t| t.transmission_factor()).unwrap_or(0.0);
        let diffuse = transmission < 0.5 && pbr.metallic_factor() < 0.5;
        let base_tex = match pbr.base_color_texture() {
            Some(info) if diffuse => self.base_color_texture(&info, base),
            _ => None,
        };
        self.textures |= (pbr.base_color_texture().is_some() && base_tex.is_none())
            || pbr.metallic_roughness_texture().is_some()
            || m.normal_texture().is_some()
            || m.occlusion_texture().is_some()
            || m.emissive_texture().is_some();
        let roughness = pbr.roughness_factor().clamp(0.0, 1.0);
        let alpha = roughness * roughness;
        let material = if let Some(t) = base_tex {
            Material::Textured(TexturedMaterial::Diffuse { reflectance: Param::Tex(t) })
        } else if transmission >= 0.5 {
            let eta = m.ior().filter(|n| n.is_finite() && *n > 0.0).unwrap_or(1.5);
            Material::Dielectric(Dielectric::new(eta, alpha, alpha))
        } else if pbr.metallic_factor() >= 0.5 {
            Material::Conductor(RoughConductor::from_reflectance(base, alpha, alpha))
        } else {
            Material::Diffuse { reflectance: base }
        };
        let strength = m.emissive_strength().unwrap_or(1.0);
        let e = m.emissive_factor().map(|v| (v * strength).max(0.0));
        let e = Rgb::new(e[0], e[1], e[2]);
        let emission =
            (!e.is_black() && e.is_finite()).then_some(AreaEmission { radiance: e, two_sided: m.double_sided() });
        let name = m.name().map(str::to_string).unwrap_or_else(|| format!("material#{index}"));
        self.materials.push(NamedMaterial { name, material });
        let done = (self.materials.len() - 1, emission);
        self.material_map[index] = Some(done);
        done
    }
}

impl Loader {
    /// Adds `baseColorTexture` as a spectrum texture (times the factor's
    /// average); `None`, with a warning, when it cannot be used.
    fn base_color_texture(&mut self, info: &gltf::texture::Info, factor: Rgb) -> Option<u32> {
        let name = self.name.clone();
        if info.tex_coord() != 0 {
            self.warnings.push(format!(
                "{name}: baseColorTexture uses TEXCOORD_{}; only TEXCOORD_0 is supported",
                info.tex_coord()
            ));
            return None;
        }
        let tex = info.texture();
        let source = tex.source();
        let index = source.index();
        if !self.images.contains_key(&index) {
            let decoded = self.decode_image(&source);
            if let Err(e) = &decoded {
                self.warnings.push(format!("{name}: image {index}: {e}; using baseColorFactor"));
            }
            self.images.insert(index, decoded.ok().map(Arc::new));
        }
        let image = self.images.get(&index).cloned().flatten()?;
        let sampler = tex.sampler();
        let wrap = match sampler.wrap_s() {
            gltf::texture::WrappingMode::ClampToEdge => WrapMode::Clamp,
            _ => WrapMode::Repeat,
        };
        let filter = match sampler.mag_filter() {
            Some(gltf::texture::MagFilter::Nearest) => Filter::Point,
            _ => Filter::Bilinear,
        };
        if (factor.r - factor.g).abs() > 1e-6 || (factor.g - factor.b).abs() > 1e-6 {
            self.warnings
                .push(format!("{name}: a coloured baseColorFactor with a baseColorTexture is applied as its average"));
        }
        // glTF puts image row 0 at v = 0; pbrt-style lookups at v = 1: flip v.
        let mapping = UvMapping { su: 1.0, sv: -1.0, du: 0.0, dv: 1.0 };
        let map = ImageMap { mapping, image, filter, wrap, scale: factor.average(), invert: false };
        self.texture_store
            .spectrum
            .push(NamedTexture { name: format!("baseColor#{index}"), texture: Texture::Image(map) });
        Some(self.texture_store.spectrum.len() as u32 - 1)
    }

    /// Decodes a glTF image (external file or buffer view; data URIs are not supported).
    fn decode_image(&self, image: &gltf::Image) -> Result<TexImage, String> {
        match image.source() {
            gltf::image::Source::View { view, .. } => {
                let buffer = self.buffers.get(view.buffer().index()).ok_or("buffer out of range")?;
                let bytes =
                    buffer.get(view.offset()..view.offset() + view.length()).ok_or("buffer view out of range")?;
                TexImage::decode(bytes, Encoding::Srgb, &format!("{}#image{}", self.name, image.index()))
            }
            gltf::image::Source::Uri { uri, .. } if uri.starts_with("data:") => {
                Err("data-URI images are not supported yet".into())
            }
            gltf::image::Source::Uri { uri, .. } => TexImage::read(&self.dir.join(uri), Encoding::Srgb),
        }
    }
}

/// Converts a glTF perspective camera at node transform `world` into an
/// Eclat camera and the film resolution its aspect ratio implies.
pub fn gltf_camera(world: Mat4, p: &gltf::camera::Perspective) -> (CameraDesc, (u32, u32)) {
    camera(world, p)
}

/// Converts a glTF perspective camera at node transform `world`.
fn camera(world: Mat4, p: &gltf::camera::Perspective) -> (CameraDesc, (u32, u32)) {
    let aspect = p.aspect_ratio().filter(|a| a.is_finite() && *a > 0.0);
    let resolution = match aspect {
        Some(a) => (DEFAULT_RES.0, ((DEFAULT_RES.0 as f32 / a).round() as u32).clamp(1, 65536)),
        None => DEFAULT_RES,
    };
    let film_aspect = resolution.0 as f32 / resolution.1 as f32;
    let yfov = if p.yfov().is_finite() && p.yfov() > 0.0 { p.yfov() } else { 45f32.to_radians() };
    // `fov_degrees` spans the shorter axis: the vertical one unless the image is taller than wide.
    let fov = if film_aspect >= 1.0 { yfov } else { 2.0 * ((yfov * 0.5).tan() * film_aspect).atan() };
    // Drop any scale in the node transform: only its rotation and position matter.
    let axis = |v: Vec3| v.normalize_or_zero().extend(0.0);
    let x = axis(world.x_axis.truncate());
    let y = axis(world.y_axis.truncate());
    let z = axis(world.z_axis.truncate());
    let world_from_camera = Mat4::from_cols(x, y, -z, world.w_axis);
    (CameraDesc { world_from_camera, fov_degrees: fov.to_degrees() }, resolution)
}
