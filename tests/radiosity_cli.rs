//! End-to-end tests of `eclat radiosity` and `eclat view-factor`.

use std::path::Path;
use std::process::Command;

fn eclat(args: &[&str], dir: &Path) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_eclat")).args(args).current_dir(dir).output().expect("run eclat");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// A closed unit box of six inward-facing quads (one shape each, normals
/// given), the floor emitting.
const CLOSED_BOX: &str = r#"LookAt 0.5 0.5 0.9  0.5 0.5 0  0 1 0
Camera "perspective" "float fov" [60]
Film "rgb" "integer xresolution" [24] "integer yresolution" [24]
WorldBegin
Material "diffuse" "rgb reflectance" [0.5 0.5 0.5]
AttributeBegin
AreaLightSource "diffuse" "rgb L" [1 1 1]
Shape "bilinearmesh" "point3 P" [0 0 0  1 0 0  0 0 1  1 0 1] "normal N" [0 1 0 0 1 0 0 1 0 0 1 0]
AttributeEnd
Shape "bilinearmesh" "point3 P" [0 1 0  1 1 0  0 1 1  1 1 1] "normal N" [0 -1 0 0 -1 0 0 -1 0 0 -1 0]
Shape "bilinearmesh" "point3 P" [0 0 0  1 0 0  0 1 0  1 1 0] "normal N" [0 0 1 0 0 1 0 0 1 0 0 1]
Shape "bilinearmesh" "point3 P" [0 0 1  1 0 1  0 1 1  1 1 1] "normal N" [0 0 -1 0 0 -1 0 0 -1 0 0 -1]
Shape "bilinearmesh" "point3 P" [0 0 0  0 1 0  0 0 1  0 1 1] "normal N" [1 0 0 1 0 0 1 0 0 1 0 0]
Shape "bilinearmesh" "point3 P" [1 0 0  1 1 0  1 0 1  1 1 1] "normal N" [-1 0 0 -1 0 0 -1 0 0 -1 0 0]
"#;

#[test]
fn radiosity_writes_image_mesh_log_and_snapshots() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (code, _, err) = eclat(
        &[
            "radiosity",
            "--elements",
            "300",
            "--resolution",
            "32x32",
            "--ply",
            "lit.ply",
            "--snapshot-every",
            "50",
            "-o",
            "rad.exr",
            "-q",
        ],
        d,
    );
    assert_eq!(code, 0, "{err}");
    for f in ["rad.exr", "rad.png", "lit.ply", "rad.json", "rad-000050.png"] {
        assert!(d.join(f).exists(), "{f} missing; stderr: {err}");
    }
    assert!(err.contains("elements"), "{err}");
    let log: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("rad.json")).unwrap()).unwrap();
    let its = log["iterations"].as_array().unwrap();
    assert!(!its.is_empty());
    assert!(its.last().unwrap()["residual"].as_f64().unwrap() < 1e-3);
    let img = eclat::image::read_exr_rgb(&d.join("rad.exr")).unwrap();
    assert!(img.data.iter().all(|p| p.is_finite()));
    assert!(img.mean()[0] > 0.01, "image is black");
}

#[test]
fn every_solver_and_method_runs_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("box.pbrt"), CLOSED_BOX).unwrap();
    let mut means = Vec::new();
    for solver in ["jacobi", "gauss-seidel", "southwell", "progressive"] {
        for ff in ["analytic", "hemicube", "quadrature"] {
            let out = format!("{solver}-{ff}.exr");
            let (code, _, err) = eclat(
                &[
                    "radiosity",
                    "box.pbrt",
                    "--solver",
                    solver,
                    "--form-factor",
                    ff,
                    "--hemicube-res",
                    "64",
                    "--elements",
                    "96",
                    "--tolerance",
                    "1e-5",
                    "-o",
                    &out,
                    "-q",
                ],
                dir.path(),
            );
            assert_eq!(code, 0, "{solver}/{ff}: {err}");
            means.push(eclat::image::read_exr_rgb(&dir.path().join(&out)).unwrap().mean()[1]);
        }
    }
    let m0 = means[0];
    for m in &means {
        assert!((m - m0).abs() < 0.03 * m0, "image means differ across solvers/methods: {means:?}");
    }
}

#[test]
fn view_factor_json_of_a_closed_box() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("box.pbrt"), CLOSED_BOX).unwrap();
    let (code, out, err) = eclat(&["view-factor", "box.pbrt", "--json", "--elements", "600"], dir.path());
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("one JSON object");
    let shapes = v["shapes"].as_array().unwrap();
    assert_eq!(shapes.len(), 6);
    assert_eq!(shapes[0]["index"], 0);
    assert!((shapes[0]["area"].as_f64().unwrap() - 1.0).abs() < 1e-5);
    let m = v["matrix"].as_array().unwrap();
    // Unit cube: opposite faces 0.19982, adjacent 0.20004 (Howell C-11, C-14).
    let f01 = m[0][1].as_f64().unwrap();
    let f02 = m[0][2].as_f64().unwrap();
    assert!((f01 - 0.19982).abs() < 0.002, "floor→ceiling {f01}");
    assert!((f02 - 0.20004).abs() < 0.002, "floor→wall {f02}");
    for (i, row) in m.iter().enumerate() {
        let s: f64 = row.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).sum();
        assert!((s - 1.0).abs() < 0.005, "row {i} sums to {s}");
        assert!(row[i].as_f64().unwrap().abs() < 1e-9, "a planar face does not see itself");
    }
    // Subset and text mode.
    let (code, out, err) = eclat(&["view-factor", "box.pbrt", "--shapes", "0,1", "--elements", "200"], dir.path());
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("reciprocity"), "{out}");
}

#[test]
fn radiosity_bad_input_is_reported_not_panicked() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // No emitter: runs, warns, black image without NaN.
    std::fs::write(d.join("dark.pbrt"), CLOSED_BOX.replace("AreaLightSource \"diffuse\" \"rgb L\" [1 1 1]", ""))
        .unwrap();
    let (code, _, err) = eclat(&["radiosity", "dark.pbrt", "--elements", "50", "-o", "dark.exr", "-q"], d);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("no light") || err.contains("no emitters"), "{err}");
    let img = eclat::image::read_exr_rgb(&d.join("dark.exr")).unwrap();
    assert!(img.data.iter().all(|p| p.is_finite() && p.is_black()));
    // Zero-area and degenerate triangles: dropped with a warning.
    let degenerate = CLOSED_BOX.to_string()
        + "Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 1 1 2 2 2] \"integer indices\" [0 1 2]\n";
    std::fs::write(d.join("deg.pbrt"), degenerate).unwrap();
    let (code, _, err) = eclat(&["radiosity", "deg.pbrt", "--elements", "50", "-o", "deg.exr", "-q"], d);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("warning"), "{err}");
    // Non-planar bilinear quad: split into triangles, reported.
    let warped = CLOSED_BOX.to_string()
        + "Shape \"bilinearmesh\" \"point3 P\" [0.2 0.2 0.2  0.8 0.2 0.2  0.2 0.2 0.8  0.8 0.6 0.8]\n";
    std::fs::write(d.join("warp.pbrt"), warped).unwrap();
    let (code, _, err) = eclat(&["radiosity", "warp.pbrt", "--elements", "80", "-o", "warp.exr", "-q"], d);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("panicked"));
    // Bad flags and bad shapes: exit 2 with one error line.
    for args in [
        vec!["radiosity", "--elements", "0"],
        vec!["radiosity", "--max-element-area", "-1"],
        vec!["radiosity", "--tolerance", "0"],
        vec!["radiosity", "--solver", "magic"],
        vec!["view-factor", "deg.pbrt", "--shapes", "99"],
    ] {
        let (code, _, err) = eclat(&args, d);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// `--method hierarchical`: the same outputs as the classical path (image,
/// PLY, JSON log with one record per refinement pass, snapshots per pass),
/// and its own bad input reported with exit code 2.
#[test]
fn hierarchical_radiosity_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("box.pbrt"), CLOSED_BOX).unwrap();
    let (code, _, err) = eclat(
        &[
            "radiosity",
            "box.pbrt",
            "--method",
            "hierarchical",
            "--bf-epsilon",
            "0.05",
            "--min-area",
            "0.001",
            "-o",
            "h.exr",
            "--ply",
            "h.ply",
            "--snapshot-every",
            "2",
            "-q",
        ],
        d,
    );
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("solve (hierarchical)") && err.contains("links"), "{err}");
    for f in ["h.exr", "h.png", "h.ply", "h.json", "h-pass000.png"] {
        assert!(d.join(f).exists(), "{f} missing; stderr: {err}");
    }
    let log: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("h.json")).unwrap()).unwrap();
    assert_eq!(log["meta"]["method"], "hierarchical");
    let passes = log["passes"].as_array().expect("passes");
    assert!(passes.len() >= 2, "{log}");
    assert!(passes.last().unwrap()["leaves"].as_u64().unwrap() > 6, "{log}");
    // The closed box's radiance is positive everywhere: the image is not black.
    let img = eclat::image::read_exr_rgb(&d.join("h.exr")).unwrap();
    assert!(img.mean()[0] > 0.05, "{:?}", img.mean());
    // With clustering: the same outputs, the log says how many clusters.
    let (code, _, err) = eclat(
        &[
            "radiosity",
            "box.pbrt",
            "--method",
            "hierarchical",
            "--clustering",
            "--min-area",
            "0.001",
            "-o",
            "c.exr",
            "-q",
        ],
        d,
    );
    assert_eq!(code, 0, "{err}");
    let log: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("c.json")).unwrap()).unwrap();
    assert_eq!(log["meta"]["clustering"], true);
    assert!(log["meta"]["clusters"].as_u64().unwrap() >= 1, "{log}");
    assert!(log["passes"][0]["links"] == 1, "one root self-link: {log}");
    let img = eclat::image::read_exr_rgb(&d.join("c.exr")).unwrap();
    assert!(img.mean()[0] > 0.05, "{:?}", img.mean());
    for (flag, arg) in [("--bf-epsilon", "--bf-epsilon=0"), ("--min-area", "--min-area=-1")] {
        let (code, _, err) = eclat(&["radiosity", "box.pbrt", "--method", "hierarchical", arg, "-q"], d);
        assert_eq!(code, 2, "{arg}: {err}");
        assert!(err.contains(flag), "{err}");
    }
}
