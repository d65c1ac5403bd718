//! Radiosity display: vertex interpolation, camera images of a solution,
//! PLY export of the lit mesh and the convergence log.

use eclat::camera::PerspectiveCamera;
use eclat::geometry::TriangleMesh;
use eclat::image::{srgb_encode, RgbImage};
use eclat::material::Material;
use eclat::math::{Mat4, Vec2, Vec3};
use eclat::radiosity::display::{render_solution, render_solution_image, SolutionView};
use eclat::radiosity::export::{write_convergence_log, write_ply};
use eclat::radiosity::interpolate::vertex_radiance;
use eclat::radiosity::{ConvergenceRecord, RadiosityMesh, Subdivision};
use eclat::scene::*;
use eclat::spectrum::Rgb;

const RES: u32 = 32;

/// One square `[-1,1]²` at `z = 2` in front of a camera at the origin looking
/// down `+z` (90° field of view: the square covers the middle half of the
/// image). `facing` chooses the winding so the front faces the camera.
fn quad_scene(facing: bool, emission: Option<AreaEmission>) -> Scene {
    // (p2 - p0) × (p1 - p0) points to -z, toward the camera.
    let indices = if facing { vec![[0, 2, 1], [0, 3, 2]] } else { vec![[0, 1, 2], [0, 2, 3]] };
    let positions = vec![
        Vec3::new(-1.0, -1.0, 2.0),
        Vec3::new(1.0, -1.0, 2.0),
        Vec3::new(1.0, 1.0, 2.0),
        Vec3::new(-1.0, 1.0, 2.0),
    ];
    let mesh = TriangleMesh { positions, indices, ..Default::default() };
    Scene {
        shapes: vec![Shape {
            mesh,
            material: 0,
            emission,
            origin: "quad".into(),
            surface: eclat::scene::Surface::Mesh,
            alpha: 1.0,
            alpha_texture: None,
        }],
        materials: vec![NamedMaterial {
            name: "grey".into(),
            material: Material::Diffuse { reflectance: Rgb::splat(0.5) },
        }],
        camera: CameraDesc { world_from_camera: Mat4::IDENTITY, fov_degrees: 90.0 },
        film: FilmSettings {
            xresolution: RES,
            yresolution: RES,
            filename: "quad.exr".into(),
            crop_window: [0.0, 1.0, 0.0, 1.0],
            filter: FilterDesc::Box { radius: Vec2::splat(0.5) },
        },
        sampler: SamplerSettings { kind: SamplerKind::Sobol, spp: 16, seed: 7 },
        integrator: IntegratorSettings::default(),
        lights: vec![],
        warnings: vec![],
        textures: Default::default(),
        objects: vec![],
        instances: vec![],
    }
}

/// The synthetic linear field.
fn field(p: Vec3) -> Rgb {
    Rgb::new(1.0 + 0.4 * p.x, 1.0 + 0.3 * p.y, 0.5)
}

fn max_abs_diff(a: Rgb, b: Rgb) -> f32 {
    (a - b).to_array().iter().fold(0.0f32, |m, v| m.max(v.abs()))
}

/// The point on the plane `z = 2` seen through the centre of pixel `(x, y)`.
fn surface_point(scene: &Scene, x: u32, y: u32) -> Vec3 {
    let camera = PerspectiveCamera::new(&scene.camera, (RES, RES));
    let ray = camera.generate_ray(Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
    ray.at((2.0 - ray.o.z) / ray.d.z)
}

/// Half the footprint of a pixel on the quad (1/8 scene units per pixel).
const HALF_PIXEL: f32 = 1.0 / 16.0;

fn quad_mesh(scene: &Scene) -> RadiosityMesh {
    let mesh = RadiosityMesh::build(scene, Subdivision::MaxArea(0.25)).expect("mesh");
    assert_eq!(mesh.patches.len(), 1, "one quad patch");
    assert_eq!(mesh.len(), 16, "4 × 4 elements");
    mesh
}

#[test]
fn radiosity_vertex_interpolation_reproduces_linear_field() {
    let scene = quad_scene(true, None);
    let mesh = quad_mesh(&scene);
    let element: Vec<Rgb> = mesh.elements.iter().map(|e| field(e.center)).collect();
    let vertex = vertex_radiance(&mesh, &element);
    assert_eq!(vertex.len(), mesh.vertices.len());
    for (p, v) in mesh.vertices.iter().zip(&vertex) {
        assert!(max_abs_diff(*v, field(*p)) < 1e-5, "vertex {p}: {v:?} vs {:?}", field(*p));
    }
    let constant = vertex_radiance(&mesh, &vec![Rgb::splat(0.25); mesh.len()]);
    assert!(constant.iter().all(|v| max_abs_diff(*v, Rgb::splat(0.25)) < 1e-6));
}

#[test]
fn radiosity_gouraud_image_matches_linear_field() {
    let scene = quad_scene(true, None);
    let mesh = quad_mesh(&scene);
    let element: Vec<Rgb> = mesh.elements.iter().map(|e| field(e.center)).collect();
    let view = SolutionView::from_element_radiance(&mesh, &element);
    let film = render_solution(&scene, &view, false, 16);
    assert_eq!(film.dropped_samples(), 0);
    let img = film.resolve();
    assert_eq!((img.width, img.height), (RES, RES));
    let (mut inside, mut outside) = (0, 0);
    for y in 0..RES {
        for x in 0..RES {
            let p = surface_point(&scene, x, y);
            let m = p.x.abs().max(p.y.abs());
            let got = img.get(x, y);
            if m < 1.0 - HALF_PIXEL {
                // The field is linear across the pixel, so the pixel holds
                // its value at the mean sample position: ~ the centre.
                assert!(max_abs_diff(got, field(p)) < 2e-3, "pixel ({x}, {y}) at {p}: {got:?} vs {:?}", field(p));
                inside += 1;
            } else if m > 1.0 + HALF_PIXEL {
                assert_eq!(got, Rgb::ZERO, "pixel ({x}, {y}) misses the quad");
                outside += 1;
            }
        }
    }
    assert!(inside > 150 && outside > 500, "{inside} inside, {outside} outside");
    // The convenience wrapper resolves the same film.
    assert_eq!(render_solution_image(&scene, &view, false, 16), img);
}

#[test]
fn radiosity_flat_image_shows_element_values() {
    let scene = quad_scene(true, None);
    let mesh = quad_mesh(&scene);
    let element: Vec<Rgb> = mesh.elements.iter().map(|e| field(e.center)).collect();
    let view = SolutionView::from_element_radiance(&mesh, &element);
    let img = render_solution_image(&scene, &view, true, 4);
    let mut checked = 0;
    for y in 0..RES {
        for x in 0..RES {
            let p = surface_point(&scene, x, y);
            // Element whose square contains the whole pixel footprint.
            let owner = mesh.elements.iter().position(|e| {
                let lo = e.corners.iter().fold(Vec3::INFINITY, |a, c| a.min(*c));
                let hi = e.corners.iter().fold(Vec3::NEG_INFINITY, |a, c| a.max(*c));
                p.x - HALF_PIXEL > lo.x && p.x + HALF_PIXEL < hi.x && p.y - HALF_PIXEL > lo.y && p.y + HALF_PIXEL < hi.y
            });
            if let Some(e) = owner {
                assert!(max_abs_diff(img.get(x, y), element[e]) < 1e-6, "pixel ({x}, {y})");
                checked += 1;
            }
        }
    }
    assert!(checked >= 16 * 4, "{checked} pixels checked");
    // Flat and smooth shading differ (the field varies inside elements).
    let smooth = render_solution_image(&scene, &view, false, 4);
    assert_ne!(smooth, img);
}

#[test]
fn radiosity_back_facing_quad_renders_black() {
    let scene = quad_scene(false, None);
    let mesh = quad_mesh(&scene);
    assert!(mesh.patches[0].normal.z > 0.99, "front faces away from the camera");
    let view = SolutionView::from_element_radiance(&mesh, &vec![Rgb::ONE; mesh.len()]);
    let ray = eclat::geometry::Ray::new(Vec3::ZERO, Vec3::Z);
    assert!(view.intersect(&ray).is_some(), "the quad is hit");
    for flat in [false, true] {
        let img = render_solution_image(&scene, &view, flat, 2);
        assert!(img.data.iter().all(|p| *p == Rgb::ZERO), "back side must be black (flat = {flat})");
    }
}

#[test]
fn radiosity_two_sided_emitter_shows_its_camera_side() {
    for facing in [true, false] {
        let emission = Some(AreaEmission { radiance: Rgb::ONE, two_sided: true });
        let scene = quad_scene(facing, emission);
        let mesh = RadiosityMesh::build(&scene, Subdivision::MaxArea(0.25)).expect("mesh");
        assert_eq!(mesh.patches.len(), 2, "one patch per side");
        // Side facing the camera (normal -z) = 1, the other = 5.
        let element: Vec<Rgb> =
            mesh.elements.iter().map(|e| Rgb::splat(if e.normal.z < 0.0 { 1.0 } else { 5.0 })).collect();
        let view = SolutionView::from_element_radiance(&mesh, &element);
        for flat in [false, true] {
            let img = render_solution_image(&scene, &view, flat, 4);
            for y in 0..RES {
                for x in 0..RES {
                    let p = surface_point(&scene, x, y);
                    if p.x.abs().max(p.y.abs()) < 1.0 - HALF_PIXEL {
                        let got = img.get(x, y);
                        assert!(
                            max_abs_diff(got, Rgb::ONE) < 1e-5,
                            "facing {facing}, flat {flat}: ({x}, {y}) = {got:?}"
                        );
                    }
                }
            }
        }
    }
}

/// A parsed PLY file: header lines, then vertices and faces.
struct Ply {
    format: String,
    vertex_props: Vec<(String, String)>,
    vertices: Vec<Vec<f64>>,
    faces: Vec<Vec<i64>>,
}

/// A tiny PLY reader for the layout `write_ply` produces (float/uchar vertex
/// properties, one `list uchar int` face property).
fn read_ply(bytes: &[u8]) -> Ply {
    let end = b"end_header\n";
    let header_len = bytes.windows(end.len()).position(|w| w == end).expect("end_header") + end.len();
    let header = std::str::from_utf8(&bytes[..header_len]).expect("ASCII header");
    let mut lines = header.lines();
    assert_eq!(lines.next(), Some("ply"));
    let (mut format, mut nv, mut nf) = (String::new(), 0usize, 0usize);
    let mut vertex_props = Vec::new();
    let mut current = "";
    for line in lines {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["format", f, "1.0"] => format = f.to_string(),
            ["comment", ..] | ["end_header"] => {}
            ["element", "vertex", n] => (current, nv) = ("vertex", n.parse().unwrap()),
            ["element", "face", n] => (current, nf) = ("face", n.parse().unwrap()),
            ["property", "list", "uchar", "int", "vertex_indices"] => assert_eq!(current, "face"),
            ["property", ty, name] => {
                assert_eq!(current, "vertex");
                vertex_props.push((ty.to_string(), name.to_string()));
            }
            other => panic!("unexpected header line {other:?}"),
        }
    }
    let body = &bytes[header_len..];
    let (mut vertices, mut faces) = (Vec::with_capacity(nv), Vec::with_capacity(nf));
    if format == "ascii" {
        let text = std::str::from_utf8(body).unwrap();
        let mut rows = text.lines();
        for _ in 0..nv {
            let row: Vec<f64> = rows.next().unwrap().split(' ').map(|w| w.parse::<f32>().unwrap() as f64).collect();
            assert_eq!(row.len(), vertex_props.len());
            vertices.push(row);
        }
        for _ in 0..nf {
            let row: Vec<i64> = rows.next().unwrap().split(' ').map(|w| w.parse().unwrap()).collect();
            assert_eq!(row[0] as usize, row.len() - 1);
            faces.push(row[1..].to_vec());
        }
        assert!(rows.next().is_none(), "trailing lines");
    } else {
        assert_eq!(format, "binary_little_endian");
        let mut at = 0usize;
        let mut take = |n: usize| {
            let s = &body[at..at + n];
            at += n;
            s
        };
        for _ in 0..nv {
            let row = vertex_props
                .iter()
                .map(|(ty, _)| match ty.as_str() {
                    "float" => f32::from_le_bytes(take(4).try_into().unwrap()) as f64,
                    "uchar" => take(1)[0] as f64,
                    t => panic!("type {t}"),
                })
                .collect();
            vertices.push(row);
        }
        for _ in 0..nf {
            let n = take(1)[0] as usize;
            faces.push((0..n).map(|_| i32::from_le_bytes(take(4).try_into().unwrap()) as i64).collect());
        }
        assert_eq!(at, body.len(), "trailing bytes");
    }
    Ply { format, vertex_props, vertices, faces }
}

#[test]
fn radiosity_ply_round_trips_ascii_and_binary() {
    let scene = quad_scene(true, None);
    let mesh = quad_mesh(&scene);
    let element: Vec<Rgb> = mesh.elements.iter().map(|e| field(e.center)).collect();
    let vertex = vertex_radiance(&mesh, &element);
    let dir = tempfile::tempdir().unwrap();
    for binary in [false, true] {
        let path = dir.path().join(if binary { "lit-bin.ply" } else { "lit.ply" });
        write_ply(&path, &mesh, &vertex, binary).expect("write ply");
        assert!(!path.with_extension("ply.tmp").exists());
        let ply = read_ply(&std::fs::read(&path).unwrap());
        assert_eq!(ply.format, if binary { "binary_little_endian" } else { "ascii" });
        let names: Vec<&str> = ply.vertex_props.iter().map(|(_, n)| n.as_str()).collect();
        assert_eq!(
            names,
            ["x", "y", "z", "nx", "ny", "nz", "radiance_r", "radiance_g", "radiance_b", "red", "green", "blue"]
        );
        assert_eq!(ply.vertices.len(), mesh.vertices.len());
        assert_eq!(ply.faces.len(), mesh.len());
        for (k, row) in ply.vertices.iter().enumerate() {
            let (p, n, l) = (mesh.vertices[k], mesh.patches[0].normal, vertex[k]);
            let expect = [p.x, p.y, p.z, n.x, n.y, n.z, l.r, l.g, l.b];
            for (got, want) in row[..9].iter().zip(expect) {
                assert_eq!(*got, want as f64, "vertex {k} (binary {binary})");
            }
            for (c, lin) in row[9..].iter().zip(l.to_array()) {
                assert_eq!(*c, (srgb_encode(lin) * 255.0 + 0.5).floor() as f64, "vertex {k} colour");
            }
        }
        for (face, e) in ply.faces.iter().zip(&mesh.elements) {
            let want: Vec<i64> = e.vertex_ids[..e.n_corners as usize].iter().map(|&v| v as i64).collect();
            assert_eq!(face, &want);
        }
    }
    // Mismatched vertex values are an error naming the file, which is not created.
    let bad = dir.path().join("bad.ply");
    let err = write_ply(&bad, &mesh, &vertex[1..], false).unwrap_err();
    assert!(err.to_string().contains("bad.ply"), "{err}");
    assert!(!bad.exists());
}

#[test]
fn radiosity_convergence_log_json_parses() {
    let log: Vec<ConvergenceRecord> = (1..=3)
        .map(|i| ConvergenceRecord { iteration: i, residual: 0.5f64.powi(i as i32), time: 0.01 * i as f64 })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("convergence.json");
    let meta = serde_json::json!({ "scene": "quad", "solver": "progressive", "elements": 16 });
    write_convergence_log(&path, &log, meta.clone()).expect("write log");
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).expect("valid JSON");
    assert_eq!(doc["meta"], meta);
    let its = doc["iterations"].as_array().expect("iterations array");
    assert_eq!(its.len(), 3);
    for (it, rec) in its.iter().zip(&log) {
        assert_eq!(it["iteration"].as_u64(), Some(rec.iteration as u64));
        assert_eq!(it["residual"].as_f64(), Some(rec.residual));
        assert_eq!(it["time"].as_f64(), Some(rec.time));
    }
    write_convergence_log(&path, &[], serde_json::Value::Null).expect("empty log");
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(doc["iterations"].as_array().map(Vec::len), Some(0));
}

fn coverage(img: &RgbImage) -> f64 {
    img.data.iter().filter(|p| !p.is_black()).count() as f64 / img.len() as f64
}

#[test]
fn radiosity_cornell_box_solution_image() {
    let mut scene = builtin("cornell-box").expect("built in").expect("loads");
    let res = 40;
    scene.film.xresolution = res;
    scene.film.yresolution = res;
    let mesh = RadiosityMesh::build(&scene, Subdivision::Elements(1500)).expect("mesh");
    assert!(mesh.len() >= 1000, "{} elements", mesh.len());
    // Synthetic field: the element normal's absolute components.
    let element: Vec<Rgb> =
        mesh.elements.iter().map(|e| Rgb::new(e.normal.x.abs(), e.normal.y.abs(), e.normal.z.abs())).collect();
    let vertex = vertex_radiance(&mesh, &element);
    assert!(vertex.iter().all(|v| v.is_finite() && v.r >= 0.0 && v.g >= 0.0 && v.b >= 0.0));
    let view = SolutionView::new(&mesh, &element, &vertex);
    // Fraction of pixel-centre rays that see the front of an element: the
    // camera looks into the open box, so every ray hits something, but
    // elements are one-sided and show black from behind. (With the scene's
    // current orientation, the back and side walls face away from the camera.)
    let camera = PerspectiveCamera::new(&scene.camera, (res, res));
    let mut hits = 0;
    let mut front = 0;
    for y in 0..res {
        for x in 0..res {
            let ray = camera.generate_ray(Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            if let Some(hit) = view.intersect(&ray) {
                hits += 1;
                let e = view.element_of(&hit).expect("element");
                front += (ray.d.dot(mesh.elements[e].normal) < 0.0) as usize;
            }
        }
    }
    let n = (res * res) as f64;
    assert!(hits as f64 / n > 0.98, "{hits} of {n} rays hit the box");
    let front = front as f64 / n;
    assert!(front > 0.4, "front-facing fraction {front}");
    for flat in [false, true] {
        let film = render_solution(&scene, &view, flat, 2);
        assert_eq!(film.dropped_samples(), 0);
        let img = film.resolve();
        assert!(img.data.iter().all(Rgb::is_finite), "no NaN (flat = {flat})");
        let c = coverage(&img);
        assert!((c - front).abs() < 0.05, "coverage {c} vs front-facing {front} (flat = {flat})");
        // Per element one channel is ~1 (|n| is a unit vector), so covered
        // pixels are bright, except where they straddle a silhouette.
        let bright = img.data.iter().filter(|p| p.max_component() > 0.5).count() as f64 / img.len() as f64;
        assert!(bright > 0.75 * front, "bright {bright} vs front {front} (flat = {flat})");
        assert!(img.data.iter().all(|p| p.max_component() <= 1.0 + 1e-4), "within the field's range");
        // Rendering is deterministic.
        assert_eq!(render_solution_image(&scene, &view, flat, 2), img);
    }
}
