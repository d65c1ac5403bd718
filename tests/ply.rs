//! PLY reading (`eclat::scene::ply`), pbrt `Shape "plymesh"`, and `eclat info`.

use std::io::Write;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

use eclat::math::{Vec2, Vec3};
use eclat::scene::ply::{parse_ply, read_ply};
use eclat::scene::{self, SceneError};
use proptest::prelude::*;

// ---- a small PLY writer -----------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq)]
enum Fmt {
    Ascii,
    Le,
    Be,
}

#[derive(Clone, Debug)]
enum Prop {
    Scalar(&'static str, &'static str),
    List(&'static str, &'static str, &'static str),
}

#[derive(Clone, Debug)]
enum Val {
    S(f64),
    L(Vec<f64>),
}

#[derive(Clone, Debug)]
struct El {
    name: &'static str,
    props: Vec<Prop>,
    rows: Vec<Vec<Val>>,
}

fn put(out: &mut Vec<u8>, fmt: Fmt, ty: &str, v: f64) {
    macro_rules! b {
        ($t:ty) => {{
            let x = v as $t;
            out.extend_from_slice(&if fmt == Fmt::Be { x.to_be_bytes() } else { x.to_le_bytes() })
        }};
    }
    if fmt == Fmt::Ascii {
        write!(out, "{v} ").unwrap();
        return;
    }
    match ty {
        "char" | "int8" => b!(i8),
        "uchar" | "uint8" => b!(u8),
        "short" | "int16" => b!(i16),
        "ushort" | "uint16" => b!(u16),
        "int" | "int32" => b!(i32),
        "uint" | "uint32" => b!(u32),
        "float" | "float32" => b!(f32),
        "double" | "float64" => b!(f64),
        _ => panic!("writer: bad type {ty}"),
    }
}

fn write_ply(fmt: Fmt, elements: &[El]) -> Vec<u8> {
    let f = match fmt {
        Fmt::Ascii => "ascii",
        Fmt::Le => "binary_little_endian",
        Fmt::Be => "binary_big_endian",
    };
    let mut out = format!("ply\nformat {f} 1.0\ncomment written by tests/ply.rs\n").into_bytes();
    for el in elements {
        writeln!(out, "element {} {}", el.name, el.rows.len()).unwrap();
        for p in &el.props {
            match p {
                Prop::Scalar(ty, n) => writeln!(out, "property {ty} {n}").unwrap(),
                Prop::List(ct, ty, n) => writeln!(out, "property list {ct} {ty} {n}").unwrap(),
            }
        }
    }
    out.extend_from_slice(b"end_header\n");
    for el in elements {
        for row in &el.rows {
            for (p, v) in el.props.iter().zip(row) {
                match (p, v) {
                    (Prop::Scalar(ty, _), Val::S(x)) => put(&mut out, fmt, ty, *x),
                    (Prop::List(ct, ty, _), Val::L(xs)) => {
                        put(&mut out, fmt, ct, xs.len() as f64);
                        for &x in xs {
                            put(&mut out, fmt, ty, x);
                        }
                    }
                    _ => panic!("writer: value does not match property"),
                }
            }
            if fmt == Fmt::Ascii {
                out.push(b'\n');
            }
        }
    }
    out
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// A unit cube: 8 vertices (with normals, uvs and junk properties), 6 quads.
const CUBE_QUADS: [[u32; 4]; 6] = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 4, 7, 3]];

fn cube_pos(i: usize) -> Vec3 {
    Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32)
}

fn cube(
    normals: bool,
    uv_names: Option<(&'static str, &'static str)>,
    index_ty: (&'static str, &'static str),
) -> Vec<El> {
    let mut props = vec![Prop::Scalar("float", "x"), Prop::Scalar("uchar", "red"), Prop::Scalar("double", "y")];
    props.push(Prop::List("uchar", "short", "junk"));
    props.push(Prop::Scalar("float32", "z"));
    if normals {
        props.extend([Prop::Scalar("float", "nx"), Prop::Scalar("float", "ny"), Prop::Scalar("float", "nz")]);
    }
    if let Some((u, v)) = uv_names {
        props.extend([Prop::Scalar("float", u), Prop::Scalar("float", v)]);
    }
    props.push(Prop::Scalar("int16", "confidence"));
    let rows = (0..8)
        .map(|i| {
            let p = cube_pos(i);
            let mut r = vec![Val::S(p.x as f64), Val::S(200.0), Val::S(p.y as f64), Val::L(vec![-3.0, 7.0])];
            r.push(Val::S(p.z as f64));
            if normals {
                let n = (p - Vec3::splat(0.5)).normalize();
                r.extend([Val::S(n.x as f64), Val::S(n.y as f64), Val::S(n.z as f64)]);
            }
            if uv_names.is_some() {
                r.extend([Val::S(i as f64 * 0.125), Val::S(1.0 - i as f64 * 0.125)]);
            }
            r.push(Val::S(-(i as f64)));
            r
        })
        .collect();
    let face_props = vec![Prop::List(index_ty.0, index_ty.1, "vertex_indices"), Prop::Scalar("int", "face_indices")];
    let face_rows = CUBE_QUADS
        .iter()
        .enumerate()
        .map(|(k, q)| vec![Val::L(q.iter().map(|&i| i as f64).collect()), Val::S(k as f64)])
        .collect();
    let edges = El {
        name: "edge",
        props: vec![Prop::Scalar("int", "vertex1"), Prop::Scalar("int", "vertex2")],
        rows: vec![vec![Val::S(0.0), Val::S(1.0)]],
    };
    vec![El { name: "vertex", props, rows }, El { name: "face", props: face_props, rows: face_rows }, edges]
}

fn cube_triangles() -> Vec<[u32; 3]> {
    CUBE_QUADS.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect()
}

// ---- reading ------------------------------------------------------------------

#[test]
fn reads_every_format_with_and_without_gzip() {
    let index_types = [("uchar", "int"), ("ushort", "uint"), ("uint", "ushort"), ("int", "uchar"), ("uint8", "int32")];
    for fmt in [Fmt::Ascii, Fmt::Le, Fmt::Be] {
        for (k, &it) in index_types.iter().enumerate() {
            let normals = k % 2 == 0;
            let uv = [Some(("u", "v")), Some(("s", "t")), None, Some(("texture_u", "texture_v"))][k % 4];
            let bytes = write_ply(fmt, &cube(normals, uv, it));
            for data in [bytes.clone(), gzip(&bytes)] {
                let m = parse_ply(&data, "cube.ply").unwrap_or_else(|e| panic!("{fmt:?} {it:?}: {e}"));
                assert_eq!(m.positions, (0..8).map(cube_pos).collect::<Vec<_>>(), "{fmt:?}");
                assert_eq!(m.indices, cube_triangles(), "{fmt:?} {it:?}");
                assert_eq!(m.normals.len(), if normals { 8 } else { 0 });
                if normals {
                    let n = (cube_pos(5) - Vec3::splat(0.5)).normalize();
                    assert!((m.normals[5] - n).length() < 1e-6);
                }
                assert_eq!(m.uvs.len(), if uv.is_some() { 8 } else { 0 });
                if uv.is_some() {
                    assert_eq!(m.uvs[3], Vec2::new(0.375, 0.625));
                }
                assert!(m.warnings.is_empty(), "{:?}", m.warnings);
            }
        }
    }
}

#[test]
fn fan_triangulates_ngons_with_a_warning_and_reads_doubles() {
    let vprops = vec![Prop::Scalar("double", "x"), Prop::Scalar("double", "y"), Prop::Scalar("double", "z")];
    let rows: Vec<Vec<Val>> = (0..6)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 6.0;
            vec![Val::S(a.cos()), Val::S(a.sin()), Val::S(0.25)]
        })
        .collect();
    let faces = El {
        name: "face",
        props: vec![Prop::List("uchar", "uint", "vertex_index")],
        rows: vec![vec![Val::L((0..6).map(f64::from).collect())], vec![Val::L(vec![0.0, 1.0])]],
    };
    for fmt in [Fmt::Ascii, Fmt::Le, Fmt::Be] {
        let m = parse_ply(
            &write_ply(fmt, &[El { name: "vertex", props: vprops.clone(), rows: rows.clone() }, faces.clone()]),
            "h.ply",
        )
        .unwrap();
        assert_eq!(m.indices, vec![[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]]);
        assert_eq!(m.warnings.len(), 2, "{:?}", m.warnings);
        assert!(m.warnings[0].contains("fan-triangulated"));
        assert!((m.positions[1].x - 0.5).abs() < 1e-6);
    }
}

fn err_of(bytes: &[u8]) -> String {
    match parse_ply(bytes, "models/x.ply") {
        Ok(m) => panic!("expected an error, got {} triangles", m.indices.len()),
        Err(e) => {
            assert!(matches!(e, SceneError::Io { .. }));
            e.to_string()
        }
    }
}

#[test]
fn malformed_files_are_errors_naming_the_file_and_problem() {
    let good = write_ply(Fmt::Le, &cube(true, None, ("uchar", "int")));
    let body = good.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    // Truncated in the vertex data and in the faces.
    let e = err_of(&good[..body + 10]);
    assert!(e.starts_with("models/x.ply: unexpected end of file in vertex 0"), "{e}");
    let e = err_of(&good[..good.len() - 30]);
    assert!(e.contains("unexpected end of file in face") || e.contains("in edge"), "{e}");
    // Truncated header.
    assert!(err_of(&good[..body - 11]).contains("no \"end_header\""));
    // Not a PLY at all, bad format, bad version.
    assert!(err_of(b"OFF\n3 1 0\n").contains("not a PLY file"));
    assert_eq!(err_of(b"ply\nformat binary_foo 1.0\nend_header\n"), "models/x.ply: unsupported format \"binary_foo\"");
    assert!(err_of(b"ply\nformat ascii 2.0\nend_header\n").contains("version"));
    assert!(err_of(b"ply\nelement vertex 0\nend_header\n").contains("no \"format\""));
    // Unknown property type.
    let e = err_of(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n0\n");
    assert!(e.contains("unknown property type \"float128\""), "{e}");
    // Index out of range.
    let mut c = cube(false, None, ("uchar", "int"));
    c[1].rows[3][0] = Val::L(vec![0.0, 1.0, 12.0]);
    let e = err_of(&write_ply(Fmt::Be, &c));
    assert_eq!(e, "models/x.ply: vertex index 12 out of range (8 vertices) in face 3");
    c[1].rows[3][0] = Val::L(vec![0.0, 1.0, -1.0]);
    assert!(err_of(&write_ply(Fmt::Ascii, &c)).contains("vertex index -1 out of range"));
    // vertex_indices not a list, or missing; missing coordinates.
    let e = err_of(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty int vertex_indices\nend_header\n0 0 0\n0\n");
    assert!(e.contains("is not a list"), "{e}");
    let e = err_of(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int corners\nend_header\n0 0 0\n3 0 0 0\n");
    assert!(e.contains("no \"vertex_indices\""), "{e}");
    let e = err_of(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n");
    assert!(e.contains("x, y, z"), "{e}");
    let e = err_of(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 zero 0\n");
    assert!(e.contains("bad number \"zero\""), "{e}");
    // A float list count and a lying element count.
    assert!(err_of(b"ply\nformat ascii 1.0\nelement face 1\nproperty list float int vertex_indices\nend_header\n")
        .contains("floating-point count"));
    let e = err_of(b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0");
    assert!(e.contains("unexpected end of file in vertex 0"), "{e}");
    // Corrupt gzip.
    let mut gz = gzip(&good);
    gz.truncate(gz.len() / 2);
    assert!(err_of(&gz).contains("gzip"));
    // Missing file.
    let e = read_ply(Path::new("/nonexistent/m.ply")).unwrap_err().to_string();
    assert_eq!(e, "/nonexistent/m.ply: No such file or directory");
}

#[test]
fn every_truncation_of_valid_files_is_handled() {
    for fmt in [Fmt::Ascii, Fmt::Le, Fmt::Be] {
        let good = write_ply(fmt, &cube(true, Some(("u", "v")), ("ushort", "int")));
        for n in 0..good.len() {
            let _ = parse_ply(&good[..n], "t.ply");
        }
    }
}

proptest! {
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400), kind in 0usize..4) {
        let prefix: &[u8] = match kind {
            0 => b"",
            1 => b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n",
            2 => b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n",
            _ => b"ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty double x\nproperty float y\nproperty float z\nproperty list int uchar junk\nelement face 1\nproperty list uint ushort vertex_indices\nend_header\n",
        };
        let data = [prefix, &bytes].concat();
        let _ = parse_ply(&data, "r.ply");
        let _ = parse_ply(&gzip(&data), "r.ply");
    }

    #[test]
    fn random_binary_cubes_round_trip(seed in any::<u64>()) {
        let fmt = [Fmt::Le, Fmt::Be, Fmt::Ascii][(seed % 3) as usize];
        let m = parse_ply(&write_ply(fmt, &cube(seed % 2 == 0, None, ("uchar", "uint"))), "c.ply").unwrap();
        prop_assert_eq!(m.indices.len(), 12);
    }
}

fn veach_models() -> Option<std::path::PathBuf> {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/scenes/veach-bidir/models"));
    dir.is_dir().then(|| dir.to_path_buf())
}

#[test]
fn loads_the_veach_bidir_meshes() {
    let Some(dir) = veach_models() else {
        eprintln!("skipped: ../shared/scenes/veach-bidir absent");
        return;
    };
    let mut files = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("ply") {
            continue;
        }
        let m = read_ply(&path).unwrap_or_else(|e| panic!("{e}"));
        assert!(!m.indices.is_empty(), "{}", path.display());
        assert!(m.positions.iter().all(|p| p.is_finite()));
        files += 1;
    }
    assert!(files > 0);
}

#[test]
fn veach_bidir_scene_loads_or_names_its_unsupported_material() {
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/scenes/veach-bidir/scene-v4.pbrt"));
    if !path.exists() {
        return;
    }
    match scene::load(path) {
        // Once glass and rough conductors are supported, the whole scene loads.
        Ok(s) => assert!(s.shapes.len() >= 12 && s.triangle_count() > 10_000),
        Err(e) => {
            let e = e.to_string();
            // Either the glass or the rough conductor is named, at its directive.
            assert!(e.contains("scene-v4.pbrt:") && (e.contains("dielectric") || e.contains("conductor")), "{e}");
            assert!(!e.contains("plymesh") && !e.contains("PLY"), "{e}");
        }
    }
}

#[test]
fn parses_a_million_triangle_binary_ply_quickly() {
    // A 709x709-vertex grid: 2 * 708 * 708 ≈ 1.0M triangles.
    let n = 709usize;
    let mut data = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\nproperty float u\nproperty float v\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        n * n,
        2 * (n - 1) * (n - 1)
    )
    .into_bytes();
    for j in 0..n {
        for i in 0..n {
            for v in [i as f32, j as f32, 0.0, 0.0, 0.0, 1.0, i as f32 / n as f32, j as f32 / n as f32] {
                data.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = (j * n + i) as i32;
            for t in [[a, a + 1, a + n as i32 + 1], [a, a + n as i32 + 1, a + n as i32]] {
                data.push(3);
                t.iter().for_each(|x| data.extend_from_slice(&x.to_le_bytes()));
            }
        }
    }
    let t = Instant::now();
    let m = parse_ply(&data, "grid.ply").unwrap();
    let secs = t.elapsed().as_secs_f64();
    eprintln!("parsed {} triangles ({} MB) in {secs:.3} s", m.indices.len(), data.len() / 1_000_000);
    assert_eq!(m.indices.len(), 2 * (n - 1) * (n - 1));
    assert!(m.indices.len() > 1_000_000);
    assert!(secs < 5.0, "too slow: {secs} s");
}

// ---- pbrt plymesh -----------------------------------------------------------------

const HEAD: &str = "LookAt 0 0 5  0 0 0  0 1 0\nCamera \"perspective\" \"float fov\" [40]\n\
                    Film \"rgb\" \"integer xresolution\" [16] \"integer yresolution\" [16]\nWorldBegin\n";

fn scene_dir(ply: &[u8]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("models")).unwrap();
    std::fs::write(dir.path().join("models/cube.ply"), ply).unwrap();
    dir
}

#[test]
fn plymesh_is_transformed_like_a_trianglemesh() {
    let dir = scene_dir(&gzip(&write_ply(Fmt::Be, &cube(true, Some(("u", "v")), ("uchar", "int")))));
    let src = format!(
        "{HEAD}AttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [1 1 1]\nTranslate 10 0 0\nScale 2 2 2\n\
         Shape \"plymesh\" \"string filename\" \"models/cube.ply\" \"float displacement\" 0.1\nAttributeEnd\n"
    );
    let path = dir.path().join("scene.pbrt");
    std::fs::write(&path, src).unwrap();
    let s = scene::load(&path).unwrap();
    assert_eq!(s.shapes.len(), 1);
    let m = &s.shapes[0].mesh;
    assert_eq!(m.len(), 12);
    assert_eq!(m.positions[7], Vec3::new(12.0, 2.0, 2.0));
    assert_eq!(m.positions[0], Vec3::new(10.0, 0.0, 0.0));
    assert!((m.normals[7] - Vec3::ONE.normalize()).length() < 1e-6);
    assert_eq!(m.uvs.len(), 8);
    assert!(s.warnings.iter().any(|w| w.contains("scene.pbrt:9:") && w.contains("displacement")), "{:?}", s.warnings);
    // The same file through Include from a subdirectory resolves against that file's directory.
    std::fs::write(
        dir.path().join("models/part.pbrt"),
        "ReverseOrientation\nShape \"plymesh\" \"string filename\" \"cube.ply\"\n",
    )
    .unwrap();
    std::fs::write(&path, format!("{HEAD}Include \"models/part.pbrt\"\n")).unwrap();
    let s = scene::load(&path).unwrap();
    assert_eq!(s.shapes[0].mesh.len(), 12);
    // ReverseOrientation negates shading normals, as for trianglemesh.
    assert!((s.shapes[0].mesh.normals[7] + Vec3::ONE.normalize()).length() < 1e-6);
}

#[test]
fn plymesh_without_normals_flips_winding_under_reverse_orientation() {
    let dir = scene_dir(&write_ply(Fmt::Ascii, &cube(false, None, ("uchar", "int"))));
    let path = dir.path().join("scene.pbrt");
    let shape = "Shape \"plymesh\" \"string filename\" \"models/cube.ply\"\n";
    std::fs::write(&path, format!("{HEAD}{shape}ReverseOrientation\n{shape}")).unwrap();
    let s = scene::load(&path).unwrap();
    let (a, b) = (&s.shapes[0].mesh, &s.shapes[1].mesh);
    let t = a.indices[0];
    assert_eq!(b.indices[0], [t[0], t[2], t[1]]);
    assert!(a.normals.is_empty());
}

#[test]
fn plymesh_errors_point_at_the_shape() {
    let mut bad = cube(false, None, ("uchar", "int"));
    bad[1].rows[3][0] = Val::L(vec![0.0, 1.0, 12.0]);
    let dir = scene_dir(&write_ply(Fmt::Le, &bad));
    let path = dir.path().join("scene.pbrt");
    let name = path.display().to_string();
    std::fs::write(&path, format!("{HEAD}\n    Shape \"plymesh\" \"string filename\" \"models/m.ply\"\n")).unwrap();
    let e = scene::load(&path).unwrap_err().to_string();
    assert_eq!(e, format!("{name}:6:5: cannot read PLY \"models/m.ply\": No such file or directory"));
    std::fs::write(&path, format!("{HEAD}Shape \"plymesh\" \"string filename\" \"models/cube.ply\"\n")).unwrap();
    let e = scene::load(&path).unwrap_err().to_string();
    assert_eq!(
        e,
        format!("{name}:5:1: cannot read PLY \"models/cube.ply\": vertex index 12 out of range (8 vertices) in face 3")
    );
    std::fs::write(&path, format!("{HEAD}Shape \"plymesh\"\n")).unwrap();
    let e = scene::load(&path).unwrap_err().to_string();
    assert!(e.contains(":5:1: plymesh needs a \"string filename\""), "{e}");
}

// ---- eclat info -------------------------------------------------------------------

fn eclat(args: &[&str], dir: &Path) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_eclat")).args(args).current_dir(dir).output().expect("run eclat");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn info_describes_the_builtin_cornell_box() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = eclat(&["info", "cornell-box"], dir.path());
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("shapes: 8 (36 triangles)"), "{out}");
    assert!(out.contains("area lights: 1"), "{out}");
    assert!(out.contains("cornell-box.pbrt:148:5"), "{out}");
    let (code, out, err) = eclat(&["info", "cornell-box", "--json"], dir.path());
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["shapes"], 8);
    assert_eq!(v["triangles"], 36);
    assert_eq!(v["per_shape"].as_array().unwrap().len(), 8);
    assert_eq!(v["materials_by_type"]["diffuse"], 8);
    assert_eq!(v["area_lights"]["count"], 1);
    assert!(v["area_lights"]["total_power"].as_f64().unwrap() > 0.0);
    assert_eq!(v["film"]["xresolution"], 1024);
    assert!(v["mesh_memory_bytes"].as_u64().unwrap() > 0);
    let (code, _, err) = eclat(&["info", "no-such-scene"], dir.path());
    assert_eq!(code, 2, "{err}");
}

#[test]
fn info_on_a_plymesh_scene() {
    let dir = scene_dir(&write_ply(Fmt::Le, &cube(true, None, ("uchar", "int"))));
    let src = format!(
        "{HEAD}AttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [2 2 2]\n\
         Shape \"plymesh\" \"string filename\" \"models/cube.ply\" \"float displacement\" 1\nAttributeEnd\n"
    );
    std::fs::write(dir.path().join("scene.pbrt"), src).unwrap();
    let (code, out, err) = eclat(&["info", "scene.pbrt", "--json"], dir.path());
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["triangles"], 12);
    assert_eq!(v["per_shape"][0]["origin"], "scene.pbrt:7:1");
    assert_eq!(v["area_lights"]["count"], 1);
    let p = v["area_lights"]["total_power"].as_f64().unwrap();
    assert!(p > 0.0 && p.is_finite(), "{p}");
    assert!(v["warnings"].as_array().unwrap().iter().any(|w| w.as_str().unwrap().contains("displacement")));
    let (code, out, _) = eclat(&["info", "scene.pbrt"], dir.path());
    assert_eq!(code, 0);
    assert!(out.contains("shapes: 1 (12 triangles)") && out.contains("displacement"), "{out}");
    std::fs::write(dir.path().join("models/cube.ply"), b"ply\nformat ascii 1.0\n").unwrap();
    let (code, _, err) = eclat(&["info", "scene.pbrt"], dir.path());
    assert_eq!(code, 2);
    assert!(err.contains("scene.pbrt:7:1: cannot read PLY \"models/cube.ply\""), "{err}");
}

#[test]
fn veach_bidir_geometry_loads_with_its_materials_made_diffuse() {
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/scenes/veach-bidir/scene-v4.pbrt"));
    let Ok(src) = std::fs::read_to_string(path) else {
        return;
    };
    let src = src.replace("[ \"dielectric\" ]", "[ \"diffuse\" ]").replace("[ \"conductor\" ]", "[ \"diffuse\" ]");
    let s =
        scene::load_str(&src, &path.display().to_string(), path.parent().unwrap()).unwrap_or_else(|e| panic!("{e}"));
    let plys = src.matches("\"plymesh\"").count();
    assert!(plys > 5 && s.shapes.len() >= plys, "{} shapes, {plys} plymesh", s.shapes.len());
    assert!(s.triangle_count() > 10_000, "{}", s.triangle_count());
    assert!(s.shapes.iter().any(|sh| sh.emission.is_some()));
    assert!(s.shapes.iter().all(|sh| sh.mesh.positions.iter().all(|p| p.is_finite())));
}
