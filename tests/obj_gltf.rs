//! Wavefront OBJ + MTL and glTF 2.0 / GLB loading through `scene::load`.

use eclat::camera::PerspectiveCamera;
use eclat::material::Material;
use eclat::math::{Vec2, Vec3};
use eclat::scene::{self, Scene};
use eclat::spectrum::Rgb;
use std::path::{Path, PathBuf};

fn write(dir: &Path, name: &str, data: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, data).unwrap();
    p
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).length() < 1e-4
}

fn rgb_close(a: Rgb, b: Rgb) -> bool {
    (a.r - b.r).abs() < 1e-5 && (a.g - b.g).abs() < 1e-5 && (a.b - b.b).abs() < 1e-5
}

const OBJ: &str = "\
mtllib scene.mtl
v 0 0 0
v 1 0 0
v 1 0 1
v 0 0 1
v 0 2 0
v 1 2 0
v 1 2 1
v 0 2 1
vn 0 1 0
vt 0 0
o floor
usemtl white
f 1 4 3 2
o lamp
usemtl light
f 5 6 7 8
";

const MTL: &str = "\
newmtl white
Kd 0.25 1.5 0.5
newmtl light
Kd 0 0 0
Ke 4 5 6
";

#[test]
fn obj_quads_with_kd_and_ke() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "scene.mtl", MTL);
    let path = write(dir.path(), "scene.obj", OBJ);
    let s = scene::load(&path).unwrap();
    assert_eq!(s.shapes.len(), 2, "{:?}", s.shapes.iter().map(|s| &s.origin).collect::<Vec<_>>());
    assert_eq!(s.triangle_count(), 4);
    let floor = &s.shapes[0];
    assert!(floor.origin.contains("floor"));
    assert_eq!(floor.mesh.len(), 2);
    assert!(floor.emission.is_none());
    match s.materials[floor.material].material {
        Material::Diffuse { reflectance } => assert!(rgb_close(reflectance, Rgb::new(0.25, 1.0, 0.5))),
        m => panic!("expected diffuse, got {m:?}"),
    }
    let lamp = &s.shapes[1];
    let e = lamp.emission.expect("Ke makes an emitter");
    assert!(rgb_close(e.radiance, Rgb::new(4.0, 5.0, 6.0)));
    assert!(!e.two_sided);
    // Positions are in world space as written.
    assert!(lamp.mesh.positions.iter().all(|p| p.y == 2.0));
    // An emitter in the file: no default light.
    assert!(!s.warnings.iter().any(|w| w.contains("no lights")), "{:?}", s.warnings);
    // Film defaults.
    assert_eq!((s.film.xresolution, s.film.yresolution), (1024, 768));
    assert_eq!(s.sampler.spp, 64);
    assert_eq!(s.integrator.max_depth, 5);
    assert_eq!(s.film.filename, "scene.exr");
}

#[test]
fn obj_mirror_glass_textures_and_missing_mtl() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "m.mtl",
        "newmtl mirror\nKs 1 1 1\nNs 1000\nillum 3\nnewmtl glass\nNi 1.33\nd 0.2\nnewmtl rough\nKs 0.95 0.9 0.9\nNs 100\nnewmtl tex\nKd 0.3 0.3 0.3\nmap_Kd wood.png\n",
    );
    let mut obj = String::from("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\n");
    for m in ["mirror", "glass", "rough", "tex"] {
        obj += &format!("o {m}\nusemtl {m}\nf 1 2 3\n");
    }
    let s = scene::load(&write(dir.path(), "m.obj", obj)).unwrap();
    let mats: Vec<_> =
        s.shapes.iter().filter(|s| s.emission.is_none()).map(|x| s.materials[x.material].material).collect();
    assert_eq!(mats.len(), 4);
    assert!(matches!(mats[0], Material::Conductor(_) | Material::Mirror { .. }), "{:?}", mats[0]);
    match mats[1] {
        Material::Dielectric(d) => assert!((d.eta - 1.33).abs() < 1e-6),
        m => panic!("expected dielectric, got {m:?}"),
    }
    match mats[2] {
        Material::Conductor(c) => {
            let alpha = (2.0f32 / 102.0).sqrt();
            assert!((c.distrib.alpha_x - alpha).abs() < 1e-5, "{c:?}");
        }
        m => panic!("expected rough conductor, got {m:?}"),
    }
    assert!(matches!(mats[3], Material::Diffuse { reflectance } if rgb_close(reflectance, Rgb::splat(0.3))));
    assert!(s.warnings.iter().any(|w| w.contains("textures are not supported yet; using Kd")), "{:?}", s.warnings);
    assert!(s.warnings.iter().any(|w| w.contains("no lights in file: added a default area light")));
    // The default light is a two-sided emitter above the box.
    let light = s.shapes.iter().find(|s| s.emission.is_some()).unwrap();
    assert!(light.emission.unwrap().two_sided);
    assert!(light.mesh.positions.iter().all(|p| p.y > 1.0));

    // Missing MTL: warning, default diffuse 0.5.
    let s =
        scene::load(&write(dir.path(), "n.obj", "mtllib nothere.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")).unwrap();
    assert!(s.warnings.iter().any(|w| w.contains("nothere.mtl")), "{:?}", s.warnings);
    assert!(
        matches!(s.materials[s.shapes[0].material].material, Material::Diffuse { reflectance } if reflectance == Rgb::splat(0.5))
    );
}

#[test]
fn obj_default_camera_frames_the_box_without_mirroring() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene::load(&write(dir.path(), "c.obj", "v -1 -1 0\nv 3 -1 0\nv 3 1 0\nv -1 1 0\nf 1 2 3 4\n")).unwrap();
    let cam = PerspectiveCamera::new(&s.camera, (1024, 768));
    let centre = cam.generate_ray(Vec2::new(512.0, 384.0));
    let to_centre = (Vec3::new(1.0, 0.0, 0.0) - centre.o).normalize();
    assert!(close(centre.d, to_centre), "{:?} vs {to_centre:?}", centre.d);
    assert!(centre.o.z > 0.0 && centre.o.y > 0.0);
    // Image right is world +x (viewed from +z).
    assert!(cam.generate_ray(Vec2::new(1000.0, 384.0)).d.x > centre.d.x);
    assert_eq!(s.camera.fov_degrees, 45.0);
}

#[test]
fn obj_malformed_files_are_located_errors() {
    let dir = tempfile::tempdir().unwrap();
    let bad_index = write(dir.path(), "bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n");
    let e = scene::load(&bad_index).unwrap_err().to_string();
    assert!(e.contains("bad.obj:5:"), "{e}");
    assert!(e.contains("out of bounds"), "{e}");
    let bad_number = write(dir.path(), "num.obj", "v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n");
    let e = scene::load(&bad_number).unwrap_err().to_string();
    assert!(e.contains("num.obj:2:"), "{e}");
    let e = scene::load(&dir.path().join("absent.obj")).unwrap_err().to_string();
    assert!(e.contains("absent.obj"), "{e}");
    write(dir.path(), "broken.mtl", "newmtl a\nKd 1 zz 0\n");
    let e =
        scene::load(&write(dir.path(), "usesbroken.obj", "mtllib broken.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"))
            .unwrap_err()
            .to_string();
    assert!(e.contains("broken.mtl:2:"), "{e}");
    let empty = write(dir.path(), "empty.obj", "# nothing\n");
    assert!(scene::load(&empty).unwrap_err().to_string().contains("empty.obj"));
}

/// Geometry buffer: a unit quad in z = 0 (4 positions, 6 u16 indices; 60 bytes).
fn quad_bin(bad_index: bool) -> Vec<u8> {
    let mut b = Vec::new();
    for p in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]] {
        for v in p {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    let last = if bad_index { 7u16 } else { 3 };
    for i in [0u16, 1, 2, 0, 2, last] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    b
}

/// glTF JSON with one quad mesh (node translated and scaled), an emissive
/// material and a perspective camera at z = 10; `buffer` is the buffer entry.
fn gltf_json(buffer: &str, aspect: f32) -> String {
    format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "extensionsUsed": ["KHR_materials_emissive_strength"],
  "scene": 0,
  "scenes": [{{"nodes": [0, 1]}}],
  "nodes": [
    {{"mesh": 0, "translation": [1, 2, 3], "scale": [2, 2, 2]}},
    {{"camera": 0, "translation": [0, 0, 10]}}
  ],
  "cameras": [{{"type": "perspective", "perspective": {{"yfov": 0.8, "aspectRatio": {aspect}, "znear": 0.1}}}}],
  "meshes": [{{"name": "quad", "primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1, "material": 0}}]}}],
  "materials": [{{
    "name": "glow",
    "pbrMetallicRoughness": {{"baseColorFactor": [0.8, 0.2, 0.1, 1.0], "metallicFactor": 0.0}},
    "emissiveFactor": [1.0, 2.0, 3.0],
    "extensions": {{"KHR_materials_emissive_strength": {{"emissiveStrength": 2.0}}}}
  }}],
  "buffers": [{buffer}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 48}},
    {{"buffer": 0, "byteOffset": 48, "byteLength": 12}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}},
    {{"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}}
  ]
}}"#
    )
}

fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    j.resize(j.len().div_ceil(4) * 4, b' ');
    let mut b = bin.to_vec();
    b.resize(b.len().div_ceil(4) * 4, 0);
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

fn check_gltf_scene(s: &Scene) {
    assert_eq!(s.shapes.len(), 1);
    let shape = &s.shapes[0];
    assert_eq!(shape.mesh.len(), 2);
    let expect =
        [Vec3::new(1.0, 2.0, 3.0), Vec3::new(3.0, 2.0, 3.0), Vec3::new(3.0, 4.0, 3.0), Vec3::new(1.0, 4.0, 3.0)];
    for (p, q) in shape.mesh.positions.iter().zip(expect) {
        assert!(close(*p, q), "{p:?} vs {q:?}");
    }
    // Counter-clockwise seen from +z: the front faces the camera.
    let [a, b, c] = shape.mesh.triangle(0);
    assert!((b - a).cross(c - a).z > 0.0);
    let named = &s.materials[shape.material];
    assert_eq!(named.name, "glow");
    match named.material {
        Material::Diffuse { reflectance } => assert!(rgb_close(reflectance, Rgb::new(0.8, 0.2, 0.1))),
        m => panic!("expected diffuse, got {m:?}"),
    }
    let e = shape.emission.expect("emissive material");
    assert!(rgb_close(e.radiance, Rgb::new(2.0, 4.0, 6.0)), "{:?}", e.radiance);
    assert!(!s.warnings.iter().any(|w| w.contains("no lights")), "{:?}", s.warnings);
    // Camera: at z = 10 looking down -z, yfov 0.8 rad, aspect 1.5.
    assert_eq!((s.film.xresolution, s.film.yresolution), (1024, 683));
    assert!((s.camera.fov_degrees - 0.8f32.to_degrees()).abs() < 1e-4);
    let cam = PerspectiveCamera::new(&s.camera, (1024, 683));
    let centre = cam.generate_ray(Vec2::new(512.0, 341.5));
    assert!(close(centre.o, Vec3::new(0.0, 0.0, 10.0)));
    assert!(close(centre.d, Vec3::new(0.0, 0.0, -1.0)), "{:?}", centre.d);
    // Image right is the camera node's +x, image top its +y.
    assert!(cam.generate_ray(Vec2::new(1000.0, 341.5)).d.x > 0.1);
    assert!(cam.generate_ray(Vec2::new(512.0, 0.0)).d.y > 0.1);
    let top = cam.generate_ray(Vec2::new(512.0, 0.0)).d;
    assert!(((top.y / -top.z) - (0.4f32).tan()).abs() < 1e-4);
}

#[test]
fn gltf_with_external_buffer() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "quad.bin", quad_bin(false));
    let path = write(dir.path(), "quad.gltf", gltf_json(r#"{"uri": "quad.bin", "byteLength": 60}"#, 1.5));
    let s = scene::load(&path).unwrap();
    check_gltf_scene(&s);
    assert_eq!(s.film.filename, "quad.exr");
}

#[test]
fn glb_with_bin_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "quad.glb", glb(&gltf_json(r#"{"byteLength": 60}"#, 1.5), &quad_bin(false)));
    check_gltf_scene(&scene::load(&path).unwrap());
}

#[test]
fn gltf_tall_camera_converts_fov_to_the_shorter_axis() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "quad.bin", quad_bin(false));
    let s = scene::load(&write(dir.path(), "tall.gltf", gltf_json(r#"{"uri": "quad.bin", "byteLength": 60}"#, 0.5)))
        .unwrap();
    assert_eq!((s.film.xresolution, s.film.yresolution), (1024, 2048));
    let expect = 2.0 * ((0.4f32).tan() * 0.5).atan();
    assert!((s.camera.fov_degrees - expect.to_degrees()).abs() < 1e-4, "{}", s.camera.fov_degrees);
}

#[test]
fn gltf_malformed_files_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let good = glb(&gltf_json(r#"{"byteLength": 60}"#, 1.5), &quad_bin(false));
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("truncated.glb", good[..good.len() / 2].to_vec()),
        ("tiny.glb", good[..10].to_vec()),
        ("zerolen.glb", [&b"glTF"[..], &2u32.to_le_bytes(), &0u32.to_le_bytes(), &[0u8; 16]].concat()),
        ("badjson.gltf", b"{ \"asset\": { \"version\": \"2.0\" }, oops }".to_vec()),
        ("index.glb", glb(&gltf_json(r#"{"byteLength": 60}"#, 1.5), &quad_bin(true))),
        ("missing.gltf", gltf_json(r#"{"uri": "nowhere.bin", "byteLength": 60}"#, 1.5).into_bytes()),
        ("short.gltf", gltf_json(r#"{"uri": "short.bin", "byteLength": 60}"#, 1.5).into_bytes()),
    ];
    write(dir.path(), "short.bin", &quad_bin(false)[..20]);
    for (name, bytes) in cases {
        let path = write(dir.path(), name, bytes);
        let e = scene::load(&path).expect_err(name).to_string();
        assert!(e.contains(name), "{name}: {e}");
        assert!(!e.contains('\n'), "{name}: {e}");
    }
    let e = scene::load(&dir.path().join("missing.gltf")).unwrap_err().to_string();
    assert!(e.contains("nowhere.bin"), "{e}");
    let e = scene::load(&dir.path().join("badjson.gltf")).unwrap_err().to_string();
    assert!(e.contains("badjson.gltf:1:"), "{e}");
}

#[test]
fn cli_renders_a_glb() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "model.glb", glb(&gltf_json(r#"{"byteLength": 60}"#, 1.5), &quad_bin(false)));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_eclat"))
        .current_dir(dir.path())
        .args(["render", "model.glb", "--spp", "2", "--resolution", "32x24", "-q", "--threads", "1"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let exr = dir.path().join("model.exr");
    assert!(exr.exists());
    assert!(std::fs::metadata(exr).unwrap().len() > 0);
}

/// Standard base64 with padding (enough for a data URI).
fn base64(data: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in data.chunks(3) {
        let n =
            (u32::from(c[0]) << 16) | (u32::from(*c.get(1).unwrap_or(&0)) << 8) | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[test]
fn gltf_with_embedded_base64_buffer() {
    let dir = tempfile::tempdir().unwrap();
    let uri = format!("data:application/octet-stream;base64,{}", base64(&quad_bin(false)));
    let buffer = format!(r#"{{"uri": "{uri}", "byteLength": 60}}"#);
    let s = scene::load(&write(dir.path(), "embedded.gltf", gltf_json(&buffer, 1.5))).unwrap();
    check_gltf_scene(&s);
}

#[test]
fn glb_every_truncation_and_corruption_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let good = glb(&gltf_json(r#"{"byteLength": 60}"#, 1.5), &quad_bin(false));
    let path = dir.path().join("cut.glb");
    for n in 0..good.len() {
        std::fs::write(&path, &good[..n]).unwrap();
        let e = scene::load(&path).expect_err("truncated file loads").to_string();
        assert!(e.contains("cut.glb"), "{n}: {e}");
    }
    // Corrupt single bytes of the headers and the binary chunk: never a panic.
    for i in (0..20).chain(good.len() - 68..good.len()) {
        let mut bad = good.clone();
        bad[i] ^= 0xa5;
        std::fs::write(&path, &bad).unwrap();
        if let Err(e) = scene::load(&path) {
            assert!(e.to_string().contains("cut.glb"), "{i}: {e}");
        }
    }
}

#[test]
fn obj_garbage_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("junk.obj");
    let base = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n";
    for tail in [
        "f 1\n",
        "f\n",
        "f 1 2\n",
        "f 0 1 2\n",
        "f -5 1 2\n",
        "f 1/9 2/1 3/1\n",
        "f 1//7 2//1 3//1\n",
        "v 1\nf 1 2 3\n",
        "vt\n",
        "f a b c\n",
        "usemtl\nf 1 2 3\n",
        "mtllib\nf 1 2 3\n",
        "o\ng\nf 1 2 3\n",
        "f 1 1 1\n",
        "v nan 0 0\nf 4 2 3\n",
        "\u{0}\u{1}\u{2}\n",
    ] {
        std::fs::write(&path, format!("{base}{tail}")).unwrap();
        match scene::load(&path) {
            Ok(s) => assert!(s.triangle_count() > 0, "{tail:?}"),
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains("junk.obj") && !e.contains('\n'), "{tail:?}: {e}");
            }
        }
    }
}

#[test]
fn unknown_extension_falls_back_to_pbrt() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "scene.txt",
        "WorldBegin\nShape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0] \"integer indices\" [0 1 2]\n",
    );
    let s = scene::load(&path).unwrap();
    assert_eq!(s.triangle_count(), 1);
    let e = scene::load(&write(dir.path(), "x.dat", "v 0 0 0\n")).unwrap_err().to_string();
    assert!(e.contains("x.dat"), "{e}");
}
