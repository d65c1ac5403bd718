//! End-to-end tests of the `eclat` binary: outputs, exit codes, error lines.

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

fn write(dir: &Path, name: &str, text: &str) -> String {
    std::fs::write(dir.join(name), text).unwrap();
    name.to_string()
}

const MINI: &str = r#"LookAt 0 0 5  0 0 0  0 1 0
Camera "perspective" "float fov" [40]
Film "rgb" "integer xresolution" [16] "integer yresolution" [16] "string filename" "mini.exr"
Sampler "independent" "integer pixelsamples" [4]
WorldBegin
AttributeBegin
  AreaLightSource "diffuse" "rgb L" [4 4 4]
  Shape "trianglemesh" "point3 P" [-1 -1 0  1 -1 0  1 1 0  -1 1 0] "integer indices" [0 1 2 0 2 3]
AttributeEnd
"#;

#[test]
fn renders_builtin_cornell_box_to_exr_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = eclat(&["render", "--resolution", "32x32", "--spp", "4", "-q"], dir.path());
    assert_eq!(code, 0, "{err}");
    assert!(dir.path().join("cornell-box.exr").exists() && dir.path().join("cornell-box.png").exists());
    assert!(err.contains("samples/s") && err.contains("rays/s"), "summary line missing: {err}");
    assert!(!dir.path().join("cornell-box.exr.tmp").exists());
}

#[test]
fn indexed_bvh_leaves_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let args = |layout: &'static str, out: &'static str| {
        ["render", "--resolution", "24x24", "--spp", "2", "-q", "--bvh", layout, "-o", out]
    };
    let (code, _, err) = eclat(&args("indexed", "i.pfm"), dir.path());
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("indexed leaves") && err.contains("BVH"), "summary line: {err}");
    let (code, _, err) = eclat(&args("vertices", "v.pfm"), dir.path());
    assert_eq!(code, 0, "{err}");
    let read = |f: &str| std::fs::read(dir.path().join(f)).unwrap();
    assert!(read("i.pfm") == read("v.pfm"), "the same image in both layouts");
    let (code, _, err) = eclat(&args("octree", "o.pfm"), dir.path());
    assert_eq!(code, 2, "bad --bvh value is a usage error: {err}");
    assert!(err.contains("vertices") && err.contains("indexed"), "names the choices: {err}");
}

#[test]
fn renders_a_scene_file_with_overrides_and_layers() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "mini.pbrt", MINI);
    let (code, _, err) = eclat(
        &[
            "render",
            &f,
            "--spp",
            "2",
            "--integrator",
            "direct",
            "--sampler",
            "sobol",
            "--neumann",
            "2",
            "-o",
            "out.exr",
            "--threads",
            "1",
        ],
        dir.path(),
    );
    assert_eq!(code, 0, "{err}");
    let img = eclat::image::read_exr_rgb(&dir.path().join("out.exr")).unwrap();
    assert_eq!((img.width, img.height), (16, 16));
    // The emitter faces the camera and fills the middle of the frame.
    assert!((img.get(8, 8).r - 4.0).abs() < 1e-3, "centre pixel {:?}", img.get(8, 8));
}

#[test]
fn partial_renders_merge_on_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let common = ["--resolution", "24x24", "--spp", "6", "-q"];
    let run = |extra: &[&str]| {
        let mut a = vec!["render"];
        a.extend_from_slice(&common);
        a.extend_from_slice(extra);
        let (code, _, err) = eclat(&a, d);
        assert_eq!(code, 0, "{err}");
    };
    run(&["-o", "full.exr"]);
    run(&["--crop", "0,1,0,0.5", "-o", "top.exr"]);
    run(&["--crop", "0,1,0.5,1", "--sample-range", "0..2", "-o", "b1.exr"]);
    run(&["--crop", "0,1,0.5,1", "--sample-range", "2..6", "-o", "b2.exr"]);
    let (code, _, err) = eclat(&["merge", "top.exr", "b1.exr", "b2.exr", "-o", "merged.exr"], d);
    assert_eq!(code, 0, "{err}");
    let a = eclat::image::read_exr_rgb(&d.join("full.exr")).unwrap();
    let b = eclat::image::read_exr_rgb(&d.join("merged.exr")).unwrap();
    assert_eq!((a.width, a.height), (b.width, b.height));
    for (p, q) in a.data.iter().zip(&b.data) {
        for c in 0..3 {
            let (x, y) = (p.to_array()[c], q.to_array()[c]);
            assert!((x - y).abs() <= 1e-6 * x.abs().max(1e-6), "{x} vs {y}");
        }
    }
}

fn assert_bad_input(scene: &str, expect_in_message: &str) {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "bad.pbrt", scene);
    let (code, out, err) = eclat(&["render", &f, "-q"], dir.path());
    assert_eq!(code, 2, "exit code for {expect_in_message}: stderr {err}");
    assert!(out.is_empty());
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(lines.len(), 1, "one error line expected: {err}");
    assert!(lines[0].contains(expect_in_message), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!dir.path().join("mini.exr").exists());
}

#[test]
fn bad_input_gives_one_located_line_and_exit_2() {
    assert_bad_input("WorldBegin\nShape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 \n", "bad.pbrt:");
    assert_bad_input("Frobnicate 3\n", "bad.pbrt:1:1");
    assert_bad_input("WorldBegin\nInclude \"nope.pbrt\"\n", "nope.pbrt");
    assert_bad_input("Camera \"perspective\" \"float fov\" [\"wide\"]\nWorldBegin\n", "bad.pbrt:1:");
    assert_bad_input("Camera \"perspective\" \"float fov\" [nan]\nWorldBegin\n", "bad.pbrt:1:");
    assert_bad_input("WorldBegin\n", "no shapes");
}

#[test]
fn missing_scene_and_bad_flags_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = eclat(&["render", "does-not-exist.pbrt"], dir.path());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("does-not-exist.pbrt"));
    let (code, _, _) = eclat(&["render", "--resolution", "12", "-q"], dir.path());
    assert_eq!(code, 2);
    let (code, _, _) = eclat(&["render", "--spp", "many"], dir.path());
    assert_eq!(code, 2);
    let (code, _, err) = eclat(&["merge", "nothing.exr", "-o", "x.exr"], dir.path());
    assert_eq!(code, 2, "{err}");
}

#[test]
fn info_and_radiosity_handle_instances_and_spheres() {
    let dir = tempfile::tempdir().unwrap();
    let scene = format!(
        "{MINI}ObjectBegin \"quad\"\nShape \"trianglemesh\" \"point3 P\" [-1 -1 -2  1 -1 -2  1 1 -2] \"integer indices\" [0 1 2]\nObjectEnd\n\
         ObjectInstance \"quad\"\nTranslate 0.5 0 0\nObjectInstance \"quad\"\nShape \"sphere\" \"float radius\" 0.2\n"
    );
    let f = write(dir.path(), "inst.pbrt", &scene);
    let (code, out, err) = eclat(&["info", &f, "--json"], dir.path());
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["instances"], 2);
    assert_eq!(v["objects"][0]["name"], "quad");
    assert_eq!(v["object_triangles"], 1);
    assert_eq!(v["instanced_triangles"], 2);
    assert_eq!(v["per_shape"][1]["surface"], "sphere");
    let (code, out, err) = eclat(&["info", &f], dir.path());
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("instances: 2 (2 instanced triangles)"), "{out}");
    // Radiosity meshes the flattened scene (instances and the sphere's tessellation).
    let (code, _, err) = eclat(&["radiosity", &f, "--elements", "200", "-q", "-o", "r.exr"], dir.path());
    assert_eq!(code, 0, "{err}");
    assert!(dir.path().join("r.exr").exists());
}

/// Where Russian roulette starts: the scene's `rrdepth`, overridden by
/// `--rr-depth`, shown by `info` and the summary line; a negative value is
/// a usage error.
#[test]
fn roulette_depth_from_the_scene_and_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let scene = MINI.replace("WorldBegin", "Integrator \"path\" \"integer rrdepth\" [2]\nWorldBegin");
    let f = write(dir.path(), "rr.pbrt", &scene);
    let (code, out, err) = eclat(&["info", &f, "--json"], dir.path());
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["integrator"]["rr_depth"], 2);
    let (code, _, err) = eclat(&["render", &f, "--spp", "1", "-q", "-o", "a.pfm"], dir.path());
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("rrdepth 2"), "summary line: {err}");
    let (code, _, err) = eclat(&["render", &f, "--spp", "1", "-q", "--rr-depth", "0", "-o", "b.pfm"], dir.path());
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("rrdepth 0"), "summary line: {err}");
    let (code, _, err) = eclat(&["render", &f, "--rr-depth=-1", "-o", "c.pfm"], dir.path());
    assert_eq!(code, 2, "negative --rr-depth is a usage error: {err}");
}
