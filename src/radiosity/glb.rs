//! glTF 2.0 binary (GLB) export of a [`LitMesh`], and reading it back.
//!
//! The file holds one buffer with, in order: positions, normals, linear
//! radiance (`_RADIANCE`, float RGB in W·sr⁻¹·m⁻², unbounded) and colour
//! (`COLOR_0`, float RGB: the same linear radiance, scaled down to a largest
//! channel of 1 where it is brighter, because glTF colours must lie in
//! `[0, 1]`; see [`display_colour`]) of every vertex, then per part the triangle indices, the
//! per-triangle element radiance and the element edges. Each part is a node
//! named after its scene shape, with one triangle primitive whose attribute
//! accessors are windows of the shared vertex arrays (so vertex order is the
//! solution's) and whose material is `KHR_materials_unlit` white: viewers
//! show the vertex colours as they are. The primitive's `extras` point to
//! the accessors of the flat (per-element) radiance and of the wireframe
//! edges: `{"eclat_triangle_radiance": i, "eclat_edges": j}`. The scene
//! camera is a perspective camera node.
//!
//! The container is the 12-byte header, a JSON chunk (padded with spaces)
//! and a BIN chunk (padded with zeros), each 4-byte aligned.

use super::lit_mesh::{LitMesh, LitPart};
use crate::math::{Mat4, Vec3};
use crate::spectrum::Rgb;
use serde_json::{json, Value};
use std::path::Path;

/// `bufferView.target` of vertex attributes.
const ARRAY_BUFFER: u32 = 34962;
/// `bufferView.target` of indices.
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
/// `componentType` FLOAT.
const FLOAT: u32 = 5126;
/// `componentType` UNSIGNED_INT.
const UNSIGNED_INT: u32 = 5125;

/// Encodes `lit` as a GLB file. Errors when it is inconsistent
/// ([`LitMesh::validate`]) or larger than GLB's 4 GiB limit.
pub fn glb_bytes(lit: &LitMesh) -> Result<Vec<u8>, String> {
    lit.validate()?;
    let mut bin: Vec<u8> = Vec::new();
    let mut views: Vec<Value> = Vec::new();
    let mut view = |bin: &mut Vec<u8>, bytes: Vec<u8>, target: Option<u32>| -> usize {
        let offset = bin.len();
        let length = bytes.len();
        bin.extend_from_slice(&bytes);
        let mut v = json!({"buffer": 0, "byteOffset": offset, "byteLength": length.max(4)});
        if length < 4 {
            bin.resize(offset + 4, 0);
        }
        if let Some(t) = target {
            v["target"] = json!(t);
            if t == ARRAY_BUFFER {
                // Several parts' accessors share each vertex view.
                v["byteStride"] = json!(12);
            }
        }
        views.push(v);
        views.len() - 1
    };
    let vec3s = |v: &mut dyn Iterator<Item = [f32; 3]>| -> Vec<u8> { v.flatten().flat_map(f32::to_le_bytes).collect() };
    let positions = view(&mut bin, vec3s(&mut lit.positions.iter().map(|p| p.to_array())), Some(ARRAY_BUFFER));
    let normals = view(&mut bin, vec3s(&mut lit.normals.iter().map(|p| p.to_array())), Some(ARRAY_BUFFER));
    let radiance = view(&mut bin, vec3s(&mut lit.radiance.iter().map(|c| c.to_array())), Some(ARRAY_BUFFER));
    let colours =
        view(&mut bin, vec3s(&mut lit.radiance.iter().map(|&c| display_colour(c).to_array())), Some(ARRAY_BUFFER));
    let parts: Vec<&LitPart> = lit.parts.iter().filter(|p| !p.triangles.is_empty()).collect();
    let local = |p: &LitPart, v: &u32| (v - p.vertices.start).to_le_bytes();
    let all_indices: Vec<u8> =
        parts.iter().flat_map(|p| p.triangles.iter().flatten().flat_map(|v| local(p, v))).collect();
    let indices = view(&mut bin, all_indices, Some(ELEMENT_ARRAY_BUFFER));
    let flat =
        view(&mut bin, vec3s(&mut parts.iter().flat_map(|p| p.triangle_radiance.iter().map(|c| c.to_array()))), None);
    let all_edges: Vec<u8> = parts.iter().flat_map(|p| p.edges.iter().flatten().flat_map(|v| local(p, v))).collect();
    let edges = view(&mut bin, all_edges, None);

    let mut accessors: Vec<Value> = Vec::new();
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    let (mut index_offset, mut flat_offset, mut edge_offset) = (0usize, 0usize, 0usize);
    for p in &parts {
        let (a, b) = (p.vertices.start as usize, p.vertices.end as usize);
        let (lo, hi) = bounds(&lit.positions[a..b]);
        let mut add = |v: Value| {
            accessors.push(v);
            accessors.len() - 1
        };
        let vec3 = |view: usize, offset: usize, count: usize| json!({"bufferView": view, "byteOffset": offset, "componentType": FLOAT, "count": count, "type": "VEC3"});
        let mut pos = vec3(positions, a * 12, b - a);
        pos["min"] = json!(lo.to_array());
        pos["max"] = json!(hi.to_array());
        let pos = add(pos);
        let nrm = add(vec3(normals, a * 12, b - a));
        let col = add(vec3(colours, a * 12, b - a));
        let rad = add(vec3(radiance, a * 12, b - a));
        let n_idx = p.triangles.len() * 3;
        let idx = add(json!({"bufferView": indices, "byteOffset": index_offset * 4, "componentType": UNSIGNED_INT,
            "count": n_idx, "type": "SCALAR"}));
        index_offset += n_idx;
        let tri = add(vec3(flat, flat_offset * 12, p.triangles.len()));
        flat_offset += p.triangles.len();
        let mut extras = json!({"eclat_triangle_radiance": tri});
        if !p.edges.is_empty() {
            let e = add(json!({"bufferView": edges, "byteOffset": edge_offset * 4, "componentType": UNSIGNED_INT,
                "count": p.edges.len() * 2, "type": "SCALAR"}));
            edge_offset += p.edges.len() * 2;
            extras["eclat_edges"] = json!(e);
        }
        meshes.push(json!({"name": p.name, "primitives": [{
            "attributes": {"POSITION": pos, "NORMAL": nrm, "COLOR_0": col, "_RADIANCE": rad},
            "indices": idx, "material": 0, "mode": 4, "extras": extras}]}));
        nodes.push(json!({"name": p.name, "mesh": meshes.len() - 1}));
    }
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": concat!("Eclat ", env!("CARGO_PKG_VERSION"), " radiosity"),
            "extras": {"eclat_colour": "_RADIANCE: linear radiance (W/sr/m^2); COLOR_0: the same, scaled down where a channel exceeds 1"}},
        "extensionsUsed": ["KHR_materials_unlit"],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": views,
        "accessors": accessors,
        "materials": [{"name": "baked radiance", "doubleSided": false,
            "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0},
            "extensions": {"KHR_materials_unlit": {}}}],
        "meshes": meshes,
    });
    if let Some((cam, aspect)) = lit.camera {
        let (lo, hi) = bounds(&lit.positions);
        let diag = (hi - lo).length().max(1e-6);
        let aspect = if aspect.is_finite() && aspect > 0.0 { aspect } else { 1.0 };
        let fov = cam.fov_degrees.to_radians();
        let yfov = if aspect >= 1.0 { fov } else { 2.0 * ((fov * 0.5).tan() / aspect).atan() };
        let m = cam.world_from_camera;
        let axis = |v: Vec3| v.normalize_or_zero();
        let (x, y, z) = (axis(m.x_axis.truncate()), axis(m.y_axis.truncate()), -axis(m.z_axis.truncate()));
        // A right-handed rotation: glTF cameras look down −z.
        let x = if x.cross(y).dot(z) < 0.0 { -x } else { x };
        let t = m.w_axis.truncate();
        if x.is_finite() && y.is_finite() && z.is_finite() && t.is_finite() && x != Vec3::ZERO && y != Vec3::ZERO {
            let matrix = Mat4::from_cols(x.extend(0.0), y.extend(0.0), z.extend(0.0), t.extend(1.0));
            doc["cameras"] = json!([{"name": "scene camera", "type": "perspective",
                "perspective": {"yfov": yfov, "aspectRatio": aspect, "znear": 1e-3 * diag}}]);
            nodes.push(json!({"name": "scene camera", "camera": 0, "matrix": matrix.to_cols_array()}));
        }
    }
    doc["scene"] = json!(0);
    doc["scenes"] = json!([{"name": "radiosity solution", "nodes": (0..nodes.len()).collect::<Vec<_>>()}]);
    doc["nodes"] = json!(nodes);
    let mut text = serde_json::to_vec(&doc).map_err(|e| e.to_string())?;
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + text.len() + 8 + bin.len();
    if total > u32::MAX as usize {
        return Err(format!("{total} bytes exceed the GLB size limit (4 GiB)"));
    }
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    Ok(out)
}

/// Writes `lit` to `path` as GLB, atomically (see [`glb_bytes`]).
pub fn write_glb(path: &Path, lit: &LitMesh) -> Result<(), super::export::ExportError> {
    let bytes =
        glb_bytes(lit).map_err(|m| super::export::ExportError::Invalid { path: path.to_path_buf(), message: m })?;
    super::export::write_bytes(path, &bytes)
}

/// `COLOR_0` of a radiance: glTF colours lie in `[0, 1]`, so a radiance
/// whose largest channel exceeds 1 is scaled down to 1 (keeping its hue);
/// the rest is the linear radiance itself.
pub fn display_colour(c: Rgb) -> Rgb {
    let m = c.max_component();
    if m > 1.0 {
        c * (1.0 / m)
    } else {
        c
    }
}

/// Component-wise bounds (zero for no points).
fn bounds(p: &[Vec3]) -> (Vec3, Vec3) {
    if p.is_empty() {
        return (Vec3::ZERO, Vec3::ZERO);
    }
    p.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), &v| (lo.min(v), hi.max(v)))
}

/// Reads a lit mesh from a glTF file (`.glb` or `.gltf`): every triangle
/// primitive whose material is `KHR_materials_unlit` and which has
/// `COLOR_0` (Eclat's exports, and other baked-lighting files). The vertex
/// radiance is `_RADIANCE` where present, else `COLOR_0`.
///
/// Returns `Ok(None)` when the file is valid glTF but not baked lighting
/// (some triangle primitive lacks `COLOR_0` or an unlit material), so the
/// caller can load it as an ordinary scene. Errors name the file and what
/// is wrong; bad input never panics.
pub fn read_lit_gltf(path: &Path) -> Result<Option<LitMesh>, String> {
    let name = path.display().to_string();
    let (doc, buffers, _) = gltf::import(path).map_err(|e| format!("{name}: cannot read glTF: {e}"))?;
    let mut lit = LitMesh::default();
    let mut stack: Vec<(gltf::Node, Mat4, usize)> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(s) => s.nodes().map(|n| (n, Mat4::IDENTITY, 0)).collect(),
        None => return Err(format!("{name}: no scene")),
    };
    stack.reverse();
    while let Some((node, parent, depth)) = stack.pop() {
        if depth > 256 {
            return Err(format!("{name}: node hierarchy deeper than 256 (cyclic?)"));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let (None, Some(cam)) = (lit.camera, node.camera()) {
            if let gltf::camera::Projection::Perspective(p) = cam.projection() {
                let (desc, (w, h)) = crate::scene::gltf_camera(world, &p);
                lit.camera = Some((desc, w as f32 / h.max(1) as f32));
            }
        }
        if let Some(mesh) = node.mesh() {
            let label = node.name().or(mesh.name()).map(str::to_string).unwrap_or(format!("node {}", node.index()));
            for prim in mesh.primitives() {
                if prim.mode() != gltf::mesh::Mode::Triangles {
                    continue;
                }
                if prim.material().unlit() && prim.get(&gltf::Semantic::Colors(0)).is_some() {
                    read_primitive(&mut lit, &doc, &prim, &buffers, world, &label)
                        .map_err(|m| format!("{name}: {label}: {m}"))?;
                } else {
                    return Ok(None);
                }
            }
        }
        let children: Vec<_> = node.children().collect();
        for c in children.into_iter().rev() {
            stack.push((c, world, depth + 1));
        }
    }
    if lit.parts.is_empty() {
        return Ok(None);
    }
    lit.validate().map_err(|m| format!("{name}: {m}"))?;
    Ok(Some(lit))
}

/// Appends one baked primitive (vertices transformed by `world`).
fn read_primitive(
    lit: &mut LitMesh,
    doc: &gltf::Document,
    prim: &gltf::Primitive,
    buffers: &[gltf::buffer::Data],
    world: Mat4,
    label: &str,
) -> Result<(), String> {
    let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
    let positions: Vec<Vec3> = reader.read_positions().ok_or("no POSITION")?.map(Vec3::from).collect();
    let n = positions.len();
    let exact = prim.get(&gltf::Semantic::Extras("RADIANCE".into())).and_then(|acc| read_vec3(&acc, buffers));
    let colours: Vec<Rgb> = match exact {
        Some(c) => c,
        None => reader
            .read_colors(0)
            .ok_or("unreadable COLOR_0")?
            .into_rgb_f32()
            .map(|c| Rgb::new(c[0], c[1], c[2]))
            .collect(),
    };
    let normals: Vec<Vec3> = match reader.read_normals() {
        Some(it) => it.map(Vec3::from).collect(),
        None => vec![Vec3::Z; n],
    };
    if colours.len() != n || normals.len() != n {
        return Err(format!("{n} positions, {} colours, {} normals", colours.len(), normals.len()));
    }
    let indices: Vec<u32> = match reader.read_indices() {
        Some(it) => it.into_u32().collect(),
        None => (0..n as u32).collect(),
    };
    if let Some(bad) = indices.iter().find(|&&i| i as usize >= n) {
        return Err(format!("index {bad} out of range ({n} vertices)"));
    }
    let base = lit.positions.len() as u32;
    let nm = crate::math::Mat3::from_mat4(world).inverse().transpose();
    lit.positions.extend(positions.iter().map(|&p| world.transform_point3(p)));
    lit.normals.extend(normals.iter().map(|&v| (nm * v).normalize_or(Vec3::Z)));
    lit.radiance.extend(colours.iter().copied());
    if lit.positions.iter().any(|p| !p.is_finite()) {
        return Err("vertex positions are not finite".into());
    }
    let triangles: Vec<[u32; 3]> = indices.chunks_exact(3).map(|t| [t[0] + base, t[1] + base, t[2] + base]).collect();
    let extra = extras(prim);
    let accessor = |key: &str| extra.get(key).and_then(Value::as_u64).and_then(|i| doc.accessors().nth(i as usize));
    let triangle_radiance = match accessor("eclat_triangle_radiance") {
        Some(acc) => read_vec3(&acc, buffers).filter(|v| v.len() == triangles.len()),
        None => None,
    }
    .unwrap_or_else(|| {
        let c = &lit.radiance;
        triangles.iter().map(|t| (c[t[0] as usize] + c[t[1] as usize] + c[t[2] as usize]) / 3.0).collect()
    });
    let edges: Vec<[u32; 2]> = match accessor("eclat_edges").and_then(|acc| read_u32(&acc, buffers)) {
        Some(e) if e.iter().all(|&i| (i as usize) < n) => {
            e.chunks_exact(2).map(|p| [p[0] + base, p[1] + base]).collect()
        }
        _ => triangles.iter().flat_map(|t| [[t[0], t[1]], [t[1], t[2]], [t[2], t[0]]]).collect(),
    };
    lit.parts.push(LitPart {
        name: label.to_string(),
        vertices: base..base + n as u32,
        triangles,
        triangle_radiance,
        edges,
    });
    Ok(())
}

/// The primitive's `extras` object (empty when absent or not an object).
fn extras(prim: &gltf::Primitive) -> serde_json::Map<String, Value> {
    prim.extras()
        .as_ref()
        .and_then(|raw| serde_json::from_str::<Value>(raw.get()).ok())
        .and_then(|v| v.as_object().cloned())
        .unwrap_or_default()
}

/// Bytes of a tightly packed accessor (no sparse storage), if in range.
fn accessor_bytes<'b>(acc: &gltf::Accessor, buffers: &'b [gltf::buffer::Data], size: usize) -> Option<&'b [u8]> {
    let view = acc.view()?;
    if acc.sparse().is_some() || view.stride().is_some_and(|s| s != size) {
        return None;
    }
    let data = buffers.get(view.buffer().index())?;
    let start = view.offset().checked_add(acc.offset())?;
    let len = acc.count().checked_mul(size)?;
    data.0.get(start..start.checked_add(len)?)
}

/// A FLOAT VEC3 accessor's values.
fn read_vec3(acc: &gltf::Accessor, buffers: &[gltf::buffer::Data]) -> Option<Vec<Rgb>> {
    if acc.data_type() != gltf::accessor::DataType::F32 || acc.dimensions() != gltf::accessor::Dimensions::Vec3 {
        return None;
    }
    let bytes = accessor_bytes(acc, buffers, 12)?;
    let f = |c: &[u8]| f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
    Some(bytes.chunks_exact(12).map(|c| Rgb::new(f(&c[0..4]), f(&c[4..8]), f(&c[8..12]))).collect())
}

/// An UNSIGNED_INT SCALAR accessor's values.
fn read_u32(acc: &gltf::Accessor, buffers: &[gltf::buffer::Data]) -> Option<Vec<u32>> {
    if acc.data_type() != gltf::accessor::DataType::U32 || acc.dimensions() != gltf::accessor::Dimensions::Scalar {
        return None;
    }
    let bytes = accessor_bytes(acc, buffers, 4)?;
    Some(bytes.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
}
