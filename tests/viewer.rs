//! glTF export, reload and the viewer server (the browser itself is tested
//! by `tests/web/run.mjs`, which `.ci/run` runs after `cargo test`).

use eclat::radiosity::glb::{display_colour, glb_bytes, read_lit_gltf};
use eclat::radiosity::interpolate::vertex_radiance;
use eclat::radiosity::lit_mesh::LitMesh;
use eclat::radiosity::{RadiosityMesh, Subdivision};
use eclat::spectrum::Rgb;
use eclat::viewer::live::LiveState;
use eclat::viewer::server::{start, ViewerContent};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::time::Duration;

fn eclat(args: &[&str], dir: &Path) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_eclat")).args(args).current_dir(dir).output().expect("run eclat");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into())
}

/// The Cornell box with a made-up smooth field (above 1 near the light).
fn cornell_lit() -> (LitMesh, RadiosityMesh) {
    let scene = eclat::scene::builtin("cornell-box").unwrap().unwrap();
    let mesh = RadiosityMesh::build(&scene, Subdivision::Elements(400)).unwrap();
    let b: Vec<Rgb> = mesh
        .elements
        .iter()
        .map(|e| {
            Rgb::new(0.1 + e.center.y.abs() * 3.0, 0.5 + 0.1 * e.center.x, 0.2)
                + mesh.patches[e.patch as usize].emission
        })
        .collect();
    let v = vertex_radiance(&mesh, &b);
    (LitMesh::from_solution(&scene, &mesh, &b, &v).unwrap(), mesh)
}

#[test]
fn glb_round_trip_keeps_vertex_colours_parts_and_camera() {
    let (lit, mesh) = cornell_lit();
    let bytes = glb_bytes(&lit).unwrap();
    assert_eq!(&bytes[0..4], b"glTF");
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize, bytes.len());
    assert_eq!(bytes.len() % 4, 0);
    // The gltf crate validates the document while parsing.
    let doc = gltf::Gltf::from_slice(&bytes).expect("valid glTF");
    let names: Vec<String> = doc.nodes().filter_map(|n| n.name().map(String::from)).collect();
    assert!(names.iter().any(|n| n.contains("light")), "{names:?}");
    assert!(names.iter().any(|n| n == "scene camera"));
    for node in doc.nodes().filter(|n| n.mesh().is_some()) {
        let prim = node.mesh().unwrap().primitives().next().unwrap();
        assert!(prim.material().unlit() && prim.get(&gltf::Semantic::Colors(0)).is_some());
    }

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.glb");
    std::fs::write(&path, &bytes).unwrap();
    let back = read_lit_gltf(&path).unwrap().expect("a baked solution");
    assert_eq!(back.positions, lit.positions);
    assert_eq!(back.radiance, lit.radiance, "vertex radiance must round-trip exactly");
    assert!(lit.radiance.iter().any(|c| c.max_component() > 1.0), "the test field must exceed COLOR_0's range");
    assert_eq!(back.triangle_radiance(), lit.triangle_radiance());
    assert_eq!(back.triangle_count(), lit.triangle_count());
    assert_eq!(back.parts.len(), lit.parts.len());
    assert_eq!(
        back.parts.iter().map(|p| p.edges.len()).sum::<usize>(),
        lit.parts.iter().map(|p| p.edges.len()).sum::<usize>()
    );
    assert_eq!(back.positions.len(), mesh.vertices.len());
    let (c0, c1) = (lit.camera.unwrap().0, back.camera.unwrap().0);
    assert!((c0.fov_degrees - c1.fov_degrees).abs() < 1e-3);
    let eye = |m: eclat::math::Mat4| m.w_axis.truncate();
    let dir_of = |m: eclat::math::Mat4| m.z_axis.truncate().normalize();
    assert!((eye(c0.world_from_camera) - eye(c1.world_from_camera)).length() < 1e-5);
    assert!(dir_of(c0.world_from_camera).dot(dir_of(c1.world_from_camera)) > 0.99999);

    // COLOR_0 keeps the hue and stays in [0, 1].
    let c = display_colour(Rgb::new(17.0, 12.0, 4.0));
    assert!((c.r - 1.0).abs() < 1e-6 && (c.g - 12.0 / 17.0).abs() < 1e-6);
    assert_eq!(display_colour(Rgb::new(0.5, 0.2, 0.1)), Rgb::new(0.5, 0.2, 0.1));
}

#[test]
fn solve_export_render_reproduces_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let res = ["--resolution", "128x128", "--spp", "8"];
    let mut args = vec![
        "radiosity",
        "--elements",
        "300",
        "--glb",
        "s.glb",
        "--ply",
        "s.ply",
        "--html",
        "html",
        "-o",
        "a.exr",
        "-q",
    ];
    args.extend(res);
    let (code, err) = eclat(&args, d);
    assert_eq!(code, 0, "{err}");
    let mut args = vec!["render", "s.glb", "-o", "b.exr", "-q"];
    args.extend(res);
    let (code, err) = eclat(&args, d);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("baked radiosity solution"), "{err}");
    let a = eclat::image::read_exr_rgb(&d.join("a.exr")).unwrap();
    let b = eclat::image::read_exr_rgb(&d.join("b.exr")).unwrap();
    // Quads are interpolated bilinearly in the radiosity image and as two
    // triangles in the glTF, and rays grazing the light's outline can fall
    // either way: close, not identical (the vertex values themselves
    // round-trip exactly, above).
    let (ma, mb) = (a.mean(), b.mean());
    for (x, y) in mb.into_iter().zip(ma) {
        assert!((x / y - 1.0).abs() < 0.005, "means {mb:?} vs {ma:?}");
    }
    let close = a
        .data
        .iter()
        .zip(&b.data)
        .filter(|(p, q)| p.to_array().iter().zip(q.to_array()).all(|(x, y)| (x - y).abs() <= 0.05 * x.abs() + 0.005))
        .count();
    assert!(close as f64 >= 0.97 * a.data.len() as f64, "{close} of {} pixels within 5 %", a.data.len());
    for f in ["index.html", "viewer.js", "three.min.js", "three.LICENSE", "config.js", "solution.js", "solution.glb"] {
        assert!(d.join("html").join(f).is_file(), "{f}");
    }
    assert_eq!(std::fs::read(d.join("html/solution.glb")).unwrap(), std::fs::read(d.join("s.glb")).unwrap());

    let (code, err) = eclat(&["export", "s.glb", "--glb", "t.glb", "--ply", "t.ply", "--html", "html2"], d);
    assert_eq!(code, 0, "{err}");
    let t = read_lit_gltf(&d.join("t.glb")).unwrap().unwrap();
    let s = read_lit_gltf(&d.join("s.glb")).unwrap().unwrap();
    assert_eq!(t.radiance, s.radiance);
    assert!(std::fs::read(d.join("t.ply")).unwrap().starts_with(b"ply\n"));
    // The PLY written by the solver converts too, with the same vertex radiance.
    let (code, err) = eclat(&["export", "s.ply", "--glb", "p.glb"], d);
    assert_eq!(code, 0, "{err}");
    let p = read_lit_gltf(&d.join("p.glb")).unwrap().unwrap();
    assert_eq!(p.radiance, s.radiance);
    assert_eq!(p.positions, s.positions);
    assert_eq!(p.triangle_count(), s.triangle_count());
    std::fs::write(d.join("plain.ply"), "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
    let (code, err) = eclat(&["export", "plain.ply", "--glb", "q.glb"], d);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("plain.ply") && err.contains("radiance"), "{err}");
}

#[test]
fn bad_solutions_are_input_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (code, err) = eclat(&["export", "missing.glb", "--glb", "x.glb"], d);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("missing.glb"), "{err}");
    std::fs::write(d.join("junk.glb"), b"glTF\x02\0\0\0\x40\0\0\0garbage").unwrap();
    let (code, err) = eclat(&["export", "junk.glb", "--html", "h"], d);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("junk.glb") && !err.contains("panicked"), "{err}");
    let (code, err) = eclat(&["view", "junk.glb", "--port", "0"], d);
    assert_eq!(code, 2, "{err}");
    let (code, err) = eclat(&["export", "junk.glb"], d);
    assert_eq!(code, 2, "{err}");
    let (code, err) =
        eclat(&["radiosity", "--elements", "50", "--serve", "--bind", "not-an-address", "--no-image", "-q"], d);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("not-an-address"), "{err}");
}

/// Status code of a raw request line sent to `addr`.
fn status_of(addr: std::net::SocketAddr, request_line: &str) -> u16 {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(s, "{request_line}\r\nHost: x\r\nConnection: close\r\n\r\n").unwrap();
    let mut bytes = Vec::new();
    let _ = s.read_to_end(&mut bytes);
    let text = String::from_utf8_lossy(&bytes[..bytes.len().min(64)]).into_owned();
    text.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0)
}

#[test]
fn server_serves_its_files_only_and_streams_updates() {
    let (lit, _) = cornell_lit();
    let glb = Arc::new(glb_bytes(&lit).unwrap());
    let live = Arc::new(LiveState::new("progressive", 10, &lit.radiance, &lit.triangle_radiance()));
    let server = start("127.0.0.1:0", ViewerContent { glb: glb.clone(), live: Some(live.clone()) }).unwrap();
    let addr = server.addr;
    assert!(addr.ip().is_loopback());
    for ok in
        ["GET / HTTP/1.1", "GET /solution.glb HTTP/1.1", "GET /three.min.js HTTP/1.1", "GET /colors.bin?gen=1 HTTP/1.1"]
    {
        assert_eq!(status_of(addr, ok), 200, "{ok}");
    }
    for bad in [
        "GET /../Cargo.toml HTTP/1.1",
        "GET /%2e%2e/%2e%2e/etc/passwd HTTP/1.1",
        "GET /..%2f..%2fCargo.toml HTTP/1.1",
        "GET /solution.glb/../../Cargo.toml HTTP/1.1",
        "GET /web/viewer.js HTTP/1.1",
        "GET /src/lib.rs HTTP/1.1",
    ] {
        assert_eq!(status_of(addr, bad), 404, "{bad}");
    }
    assert_eq!(status_of(addr, "POST / HTTP/1.1"), 405);

    // Server-Sent Events: the current state at once, then each update.
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(s, "GET /events HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    let mut r = BufReader::new(s);
    let mut next_data = || loop {
        let mut line = String::new();
        assert!(r.read_line(&mut line).unwrap() > 0, "stream ended");
        if let Some(json) = line.strip_prefix("data: ") {
            return serde_json::from_str::<serde_json::Value>(json).unwrap();
        }
    };
    assert_eq!(next_data()["generation"], 0);
    live.publish(7, Some(0.25), 1.5, false, &lit.radiance, &lit.triangle_radiance());
    let m = next_data();
    assert_eq!(
        (m["generation"].as_u64(), m["iteration"].as_u64(), m["done"].as_bool()),
        (Some(1), Some(7), Some(false))
    );
    assert_eq!(m["unshot"].as_f64(), Some(0.25));

    // A static server has no live routes.
    let server2 = start("127.0.0.1:0", ViewerContent { glb, live: None }).unwrap();
    assert_eq!(status_of(server2.addr, "GET /events HTTP/1.1"), 404);
    assert_eq!(status_of(server2.addr, "GET /index.html HTTP/1.1"), 200);
}

#[test]
fn view_solves_a_scene_and_serves_it_live() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_eclat"))
        .args(["view", "cornell-box", "--elements", "100", "--port", "0"])
        .current_dir(dir.path())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut url = None;
    let mut line = String::new();
    while err.read_line(&mut line).unwrap_or(0) > 0 {
        if let Some(rest) = line.split("serving http://").nth(1) {
            url = rest.split('/').next().map(str::to_string);
        }
        if line.contains("solve finished") {
            break;
        }
        line.clear();
    }
    let addr: std::net::SocketAddr = url.expect("a served URL").parse().unwrap();
    assert!(addr.ip().is_loopback());
    let status = |path: &str| status_of(addr, &format!("GET {path} HTTP/1.1"));
    assert_eq!(status("/status.json"), 200);
    assert_eq!(status("/solution.glb"), 200);
    let _ = child.kill();
    let _ = child.wait();
    // Nothing but the viewer: no image or log files.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}
