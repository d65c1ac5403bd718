//! The pbrt reader through the public API: the Cornell box scenes load, each
//! class of error names the exact `file:line:col`, and no input panics.

use std::fs;
use std::path::Path;

use eclat::math::Vec3;
use eclat::scene::{load, load_str, FilterDesc, SamplerKind, Scene, SceneError};
use eclat::spectrum::Rgb;
use proptest::prelude::*;

const CORNELL: &str = include_str!("../scenes/cornell-box.pbrt");
const TRI: &str = "Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0]\n";

fn load_s(s: &str) -> Result<Scene, SceneError> {
    load_str(s, "scene.pbrt", Path::new("."))
}

fn err(s: &str) -> SceneError {
    match load_s(s) {
        Ok(_) => panic!("expected an error for:\n{s}"),
        Err(e) => e,
    }
}

/// Asserts that `s` fails with a parse error at `line:col` with `message`.
fn parse_error(s: &str, line: u32, col: u32, message: &str) {
    let e = err(s);
    assert_eq!(e, SceneError::Parse { file: "scene.pbrt".into(), line, col, message: message.into() }, "display: {e}");
    assert_eq!(e.to_string(), format!("scene.pbrt:{line}:{col}: {message}"));
}

fn check_cornell(s: &Scene) {
    assert_eq!(s.shapes.len(), 8);
    let emitters: Vec<_> = s.shapes.iter().filter_map(|sh| sh.emission).collect();
    assert_eq!(emitters.len(), 1);
    assert_eq!(emitters[0].radiance, Rgb::new(17.0, 12.0, 4.0));
    assert!(!emitters[0].two_sided);
    let eye = s.camera.world_from_camera.transform_point3(Vec3::ZERO);
    assert!(eye.abs_diff_eq(Vec3::new(0.0, 1.0, 6.8), 1e-5), "camera at {eye}");
    let forward = s.camera.world_from_camera.transform_vector3(Vec3::Z);
    assert!(forward.abs_diff_eq(Vec3::new(0.0, 0.0, -1.0), 1e-6), "looking along {forward}");
    assert_eq!(s.camera.fov_degrees, 19.5);
    assert_eq!((s.film.xresolution, s.film.yresolution), (1024, 1024));
    assert_eq!(s.integrator.max_depth, 65);
    assert_eq!(s.film.filter, FilterDesc::Triangle { radius: eclat::math::Vec2::splat(1.0) });
    assert_eq!((s.sampler.kind, s.sampler.spp), (SamplerKind::Sobol, 64));
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    // The light faces down into the box (its normals point -y).
    let light = s.shapes.iter().find(|sh| sh.emission.is_some()).unwrap();
    assert!(light.mesh.normals.iter().all(|n| n.y < -0.99));
}

#[test]
fn repo_cornell_box_loads() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell-box.pbrt");
    check_cornell(&load(Path::new(path)).unwrap());
}

#[test]
fn shared_cornell_box_loads_unchanged() {
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/scenes/cornell-box/scene-v4.pbrt"));
    if !path.exists() {
        eprintln!("skipping: {} not found", path.display());
        return;
    }
    check_cornell(&load(path).unwrap());
}

#[test]
fn unterminated_string() {
    parse_error("WorldBegin\nShape \"trianglemesh\n", 2, 7, "unterminated string");
    parse_error("Film \"rgb", 1, 6, "unterminated string");
}

#[test]
fn stray_tokens() {
    parse_error("WorldBegin\n  ]\n", 2, 3, "unexpected \"]\": expected a directive");
    parse_error("Translate 1 2 3 4\n", 1, 17, "unexpected number 4: expected a directive");
    parse_error("\"float fov\" 30\n", 1, 1, "unexpected string \"float fov\": expected a directive");
    parse_error("Translate 1 x 3\n", 1, 13, "expected a number after Translate, found \"x\"");
    parse_error("Shape [\n", 1, 7, "expected a quoted string after Shape, found \"[\"");
    parse_error("Transform 1 0\n", 1, 11, "expected \"[\" and 16 numbers in Transform, found \"1\"");
}

#[test]
fn unknown_directive() {
    parse_error("WorldBegin\n\n   Sphere \"x\"\n", 3, 4, "unknown directive \"Sphere\"");
}

#[test]
fn missing_include_file() {
    let dir = tempfile::tempdir().unwrap();
    let src = "WorldBegin\n\n  Include \"x.pbrt\"\n";
    let e = load_str(src, "scene.pbrt", dir.path()).unwrap_err();
    assert_eq!(
        e,
        SceneError::Io {
            path: "scene.pbrt:3:3".into(),
            message: "cannot open included file \"x.pbrt\": No such file or directory".into()
        }
    );
    assert_eq!(e.to_string(), "scene.pbrt:3:3: cannot open included file \"x.pbrt\": No such file or directory");
    // Inside an included file, the location is in that file.
    fs::write(dir.path().join("a.pbrt"), "# a\nInclude \"b.pbrt\"\n").unwrap();
    let e = load_str("Include \"a.pbrt\"\n", "scene.pbrt", dir.path()).unwrap_err().to_string();
    let a = dir.path().join("a.pbrt").display().to_string();
    assert_eq!(e, format!("{a}:2:1: cannot open included file \"b.pbrt\": No such file or directory"));
}

#[test]
fn wrong_parameter_type() {
    parse_error(
        "Camera \"perspective\" \"float fov\" [\"abc\"]\n",
        1,
        35,
        "expected a number for float parameter \"fov\"",
    );
    parse_error(
        "Camera \"perspective\" \"integer fov\" 30\n",
        1,
        22,
        "parameter \"fov\" has type integer; expected float",
    );
    parse_error("Film \"rgb\" \"colour c\" 1\n", 1, 12, "unknown parameter type \"colour\" for parameter \"c\"");
    parse_error(
        "Film \"rgb\" \"integer xresolution\" 1.5\n",
        1,
        34,
        "expected an integer for integer parameter \"xresolution\"",
    );
}

#[test]
fn nan_in_a_parameter() {
    parse_error("Camera \"perspective\" \"float fov\" [ nan ]\n", 1, 36, "parameter \"fov\" is not finite");
    parse_error(
        "WorldBegin\nShape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1e40 0]\n",
        2,
        48,
        "parameter \"P\" is not finite",
    );
    parse_error("Translate 0 inf 0\n", 1, 13, "argument of Translate is not finite");
}

#[test]
fn wrong_value_count() {
    let src = "WorldBegin\nAreaLightSource \"diffuse\"\n    \"rgb L\" [ 17 12 ]\n";
    parse_error(src, 3, 5, "rgb parameter \"L\" needs 3 values, got 2");
    parse_error(
        "Camera \"perspective\" \"float fov\" [30 40]\n",
        1,
        22,
        "float parameter \"fov\" needs exactly 1 value, got 2",
    );
    parse_error("Camera \"perspective\" \"float fov\" []\n", 1, 22, "parameter \"fov\" has no values");
    parse_error("Transform [1 0 0 0 0 1 0 0 0 0 1 0 0 0 0]\n", 1, 41, "expected a number after Transform, found \"]\"");
}

#[test]
fn index_out_of_range() {
    let src = "WorldBegin\nShape \"trianglemesh\"\n  \"point3 P\" [0 0 0 1 0 0 0 1 0]\n  \"integer indices\" [0 1 3]\n";
    parse_error(src, 4, 3, "vertex index 3 in \"indices\" is out of range (3 vertices in \"P\")");
}

#[test]
fn empty_scene() {
    let e = err("WorldBegin\n");
    assert_eq!(e, SceneError::Invalid { message: "scene has no shapes".into() });
    assert_eq!(e.to_string(), "scene has no shapes");
    parse_error("", 1, 1, "end of file before WorldBegin");
}

#[test]
fn unbalanced_attribute_end() {
    parse_error(
        &format!("WorldBegin\nAttributeBegin\n{TRI}AttributeEnd\nAttributeEnd\n"),
        5,
        1,
        "AttributeEnd without matching AttributeBegin",
    );
    parse_error(&format!("WorldBegin\n  AttributeBegin\n{TRI}"), 2, 3, "AttributeBegin without matching AttributeEnd");
}

#[test]
fn unknown_named_material() {
    parse_error(&format!("WorldBegin\n NamedMaterial \"Flor\"\n{TRI}"), 2, 2, "unknown named material \"Flor\"");
}

#[test]
fn warnings_have_locations() {
    let s = load_s(&format!("Camera \"perspective\" \"float fob\" 1\nWorldBegin\n{TRI}")).unwrap();
    assert_eq!(
        s.warnings,
        [
            "scene.pbrt:1:22: unused parameter \"float fob\"",
            "scene.pbrt: scene has no light sources; the image will be black"
        ]
    );
}

#[test]
fn every_truncation_of_the_cornell_box_is_handled() {
    for end in 0..=CORNELL.len() {
        if let Some(prefix) = CORNELL.get(..end) {
            if let Err(e) = load_s(prefix) {
                assert!(!e.to_string().contains('\n'));
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        if let Err(e) = load_str(&text, "r.pbrt", Path::new("/nonexistent-eclat-dir")) {
            prop_assert!(!e.to_string().contains('\n'));
        }
    }

    #[test]
    fn mutated_cornell_box_never_panics(at in 0usize..7000, len in 0usize..40, junk in "[\\[\\]\"#a-zA-Z0-9 .+\\-\n]{0,12}") {
        let at = at.min(CORNELL.len());
        let end = (at + len).min(CORNELL.len());
        let text = format!("{}{}{}", &CORNELL[..at], junk, &CORNELL[end..]);
        if let Err(e) = load_str(&text, "m.pbrt", Path::new("/nonexistent-eclat-dir")) {
            prop_assert!(!e.to_string().contains('\n'));
        }
    }
}
