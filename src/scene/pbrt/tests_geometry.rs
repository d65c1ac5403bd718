//! Loader tests: transforms, orientation and meshes, against hand-computed values.

use std::path::Path;

use crate::math::{Mat4, Vec2, Vec3};
use crate::scene::{load_str, Scene, SceneError, Shape};

fn load_t(s: &str) -> Result<Scene, SceneError> {
    load_str(s, "g.pbrt", Path::new("."))
}

fn ok(s: &str) -> Scene {
    load_t(s).unwrap_or_else(|e| panic!("unexpected error: {e}\n--- source:\n{s}"))
}

fn err(s: &str) -> String {
    match load_t(s) {
        Ok(_) => panic!("expected an error for:\n{s}"),
        Err(e) => e.to_string(),
    }
}

/// A unit right triangle with corners (1,0,0), (0,1,0), (0,0,1), after `prefix`.
fn tri_after(prefix: &str) -> Scene {
    ok(&format!("WorldBegin\n{prefix}\nShape \"trianglemesh\" \"point3 P\" [1 0 0 0 1 0 0 0 1]\n"))
}

fn corners(s: &Shape) -> Vec<Vec3> {
    s.mesh.positions.clone()
}

fn assert_points(got: &[Vec3], want: &[[f32; 3]]) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert!(g.abs_diff_eq(Vec3::from(*w), 1e-5), "got {got:?}, want {want:?}");
    }
}

/// The geometric normal `(b - a) × (c - a)` of triangle 0, normalised.
fn front(s: &Shape) -> Vec3 {
    let [a, b, c] = s.mesh.triangle(0);
    (b - a).cross(c - a).normalize()
}

#[test]
fn translate_scale_rotate_compose_like_pbrt() {
    // ctm = T * S * R: R applies first.
    let s = tri_after("Translate 1 2 3\nScale 2 2 2\nRotate 90 0 0 1");
    assert_points(&corners(&s.shapes[0]), &[[1.0, 4.0, 3.0], [-1.0, 2.0, 3.0], [1.0, 2.0, 5.0]]);
    // 90° about x: y -> z, z -> -y.
    let s = tri_after("Rotate 90 1 0 0");
    assert_points(&corners(&s.shapes[0]), &[[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]);
    let s = tri_after("Translate 5 5 5\nIdentity");
    assert_points(&corners(&s.shapes[0]), &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
}

#[test]
fn transform_numbers_are_column_major() {
    // Columns: x -> (0,1,0), y -> (-1,0,0), z -> z, translation (5,6,7).
    let s = tri_after("Translate 9 9 9\nTransform [0 1 0 0  -1 0 0 0  0 0 1 0  5 6 7 1]");
    assert_points(&corners(&s.shapes[0]), &[[5.0, 7.0, 7.0], [4.0, 6.0, 7.0], [5.0, 6.0, 8.0]]);
}

#[test]
fn concat_transform_post_multiplies() {
    // ctm = T(1,0,0) * M where M = scale 2 then translate z by 1.
    let s = tri_after("Translate 1 0 0\nConcatTransform [2 0 0 0 0 2 0 0 0 0 2 0 0 0 1 1]");
    assert_points(&corners(&s.shapes[0]), &[[3.0, 0.0, 1.0], [1.0, 2.0, 1.0], [1.0, 0.0, 3.0]]);
}

#[test]
fn look_at_camera_matches_pbrt() {
    let s = ok("LookAt 0 0 5  0 0 0  0 1 0\nCamera \"perspective\" \"float fov\" 30\nWorldBegin\n\
                Shape \"trianglemesh\" \"point3 P\" [1 0 0 0 1 0 0 0 1]\n");
    // pbrt camera space is left-handed: +x = up × dir = -x in world here.
    let want = Mat4::from_cols_array(&[-1., 0., 0., 0., 0., 1., 0., 0., 0., 0., -1., 0., 0., 0., 5., 1.]);
    assert!(s.camera.world_from_camera.abs_diff_eq(want, 1e-6), "{:?}", s.camera.world_from_camera);
    assert_eq!(s.camera.fov_degrees, 30.0);
    let e = err("LookAt 0 0 5  0 0 0  0 0 1\nWorldBegin\n");
    assert_eq!(e, "g.pbrt:1:1: LookAt \"up\" vector is parallel to the viewing direction");
}

#[test]
fn coordinate_systems() {
    // "camera" is the camera-to-world transform.
    let s = ok("LookAt 0 0 5  0 0 0  0 1 0\nCamera \"perspective\"\nWorldBegin\nCoordSysTransform \"camera\"\n\
                Shape \"trianglemesh\" \"point3 P\" [1 0 0 0 1 0 0 0 1]\n");
    assert_points(&corners(&s.shapes[0]), &[[-1.0, 0.0, 5.0], [0.0, 1.0, 5.0], [0.0, 0.0, 4.0]]);
    let s = tri_after("Translate 1 0 0\nCoordinateSystem \"a\"\nTranslate 0 1 0\nCoordSysTransform \"a\"");
    assert_points(&corners(&s.shapes[0]), &[[2.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 0.0, 1.0]]);
    let s = tri_after("Translate 1 0 0\nCoordSysTransform \"world\"");
    assert_points(&corners(&s.shapes[0]), &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    let s = tri_after("CoordSysTransform \"nowhere\"");
    assert!(s
        .warnings
        .iter()
        .any(|w| w == "g.pbrt:2:1: unknown coordinate system \"nowhere\"; CoordSysTransform ignored"));
}

#[test]
fn world_begin_resets_the_ctm_and_attributes_restore_it() {
    let s = ok("Translate 4 4 4\nWorldBegin\nAttributeBegin\nTranslate 1 0 0\nAttributeEnd\n\
                Shape \"trianglemesh\" \"point3 P\" [1 0 0 0 1 0 0 0 1]\n");
    assert_points(&corners(&s.shapes[0]), &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
}

#[test]
fn reverse_orientation_flips_winding_without_normals() {
    let plain = tri_after("");
    assert_eq!(plain.shapes[0].mesh.indices, vec![[0, 1, 2]]);
    let rev = tri_after("ReverseOrientation");
    assert_eq!(rev.shapes[0].mesh.indices, vec![[0, 2, 1]]);
    assert!(front(&rev.shapes[0]).abs_diff_eq(-front(&plain.shapes[0]), 1e-6));
    // Twice is a no-op; AttributeEnd restores it.
    assert_eq!(tri_after("ReverseOrientation\nReverseOrientation").shapes[0].mesh.indices, vec![[0, 1, 2]]);
    let s = tri_after("AttributeBegin\nReverseOrientation\nAttributeEnd");
    assert_eq!(s.shapes[0].mesh.indices, vec![[0, 1, 2]]);
}

#[test]
fn reverse_orientation_negates_normals() {
    let src = |prefix: &str| {
        format!(
            "WorldBegin\n{prefix}\nShape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0] \"normal N\" [0 0 1 0 0 1 0 0 1]\n"
        )
    };
    let s = ok(&src("ReverseOrientation"));
    assert_eq!(s.shapes[0].mesh.indices, vec![[0, 1, 2]]);
    assert_eq!(s.shapes[0].mesh.normals, vec![-Vec3::Z; 3]);
    // A mirroring transform keeps normals consistent (inverse transpose), no flip.
    let s = ok(&src("Scale 1 1 -1"));
    assert_eq!(s.shapes[0].mesh.normals, vec![-Vec3::Z; 3]);
    assert_eq!(s.shapes[0].mesh.indices, vec![[0, 1, 2]]);
}

#[test]
fn handedness_swap_flips_winding() {
    // Object-space front is +z for P (0,0,0) (1,0,0) (0,1,0).
    let src = |prefix: &str| format!("WorldBegin\n{prefix}\nShape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0]\n");
    let s = ok(&src("Scale -1 1 1"));
    assert_eq!(s.shapes[0].mesh.indices, vec![[0, 2, 1]]);
    assert!(front(&s.shapes[0]).abs_diff_eq(Vec3::Z, 1e-6));
    let s = ok(&src("Transform [-1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1]"));
    assert_eq!(s.shapes[0].mesh.indices, vec![[0, 2, 1]]);
    // Both cancel.
    let s = ok(&src("Scale -1 1 1\nReverseOrientation"));
    assert_eq!(s.shapes[0].mesh.indices, vec![[0, 1, 2]]);
    assert!(front(&s.shapes[0]).abs_diff_eq(-Vec3::Z, 1e-6));
    // A rotation keeps handedness.
    assert_eq!(ok(&src("Rotate 180 0 1 0")).shapes[0].mesh.indices, vec![[0, 1, 2]]);
}

#[test]
fn normals_use_the_inverse_transpose() {
    let s = ok("WorldBegin\nScale 2 1 1\nShape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0] \
                \"normal N\" [1 1 0 1 1 0 1 1 0] \"point2 uv\" [0 0 1 0 0 1]\n");
    let want = Vec3::new(0.5, 1.0, 0.0).normalize();
    for n in &s.shapes[0].mesh.normals {
        assert!(n.abs_diff_eq(want, 1e-6), "{n}");
    }
    assert_eq!(s.shapes[0].mesh.uvs, vec![Vec2::ZERO, Vec2::X, Vec2::Y]);
}

#[test]
fn bilinear_patches_split_keeping_pbrt_orientation() {
    // p00 p10 p01 p11; pbrt's normal (p10 - p00) × (p01 - p00) = +z.
    let s = ok("WorldBegin\nShape \"bilinearmesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0 1 1 0]\n");
    let m = &s.shapes[0].mesh;
    assert_eq!(m.indices, vec![[0, 1, 3], [0, 3, 2]]);
    for i in 0..2 {
        let [a, b, c] = m.triangle(i);
        assert!((b - a).cross(c - a).normalize().abs_diff_eq(Vec3::Z, 1e-6));
    }
    assert!((m.area() - 1.0).abs() < 1e-6);
    assert!(!s.warnings.iter().any(|w| w.contains("non-planar")));
    let s =
        ok("WorldBegin\nShape \"bilinearmesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0 1 1 1] \"integer indices\" [0 1 2 3]\n");
    assert!(s.warnings.iter().any(|w| w.starts_with("g.pbrt:2:1: bilinearmesh has 1 non-planar patch(es)")));
    let s = ok("WorldBegin\nReverseOrientation\nShape \"bilinearmesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0 1 1 0]\n");
    assert_eq!(s.shapes[0].mesh.indices, vec![[0, 3, 1], [0, 2, 3]]);
    assert_eq!(
        err("WorldBegin\nShape \"bilinearmesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0 1 1 0] \"integer indices\" [0 1 2]\n"),
        "g.pbrt:2:59: \"indices\" has 3 values, not a multiple of 4"
    );
}

#[test]
fn degenerate_and_empty_meshes() {
    let s = ok("WorldBegin\nShape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0 2 0 0] \"integer indices\" [0 1 2 0 1 3 1 1 2]\n\
                Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0]\n");
    assert_eq!(s.shapes[0].mesh.indices, vec![[0, 1, 2]]);
    assert!(s.warnings.iter().any(|w| w == "g.pbrt:2:1: trianglemesh: dropped 2 degenerate (zero-area) triangle(s)"));
    let s = ok("WorldBegin\nShape \"trianglemesh\" \"point3 P\" [] \"integer indices\" []\n\
                Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 2 0 0]\n\
                Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0]\n");
    assert_eq!(s.shapes.len(), 1);
    assert_eq!(s.shapes[0].origin, "g.pbrt:4:1");
    assert!(s.warnings.iter().any(|w| w == "g.pbrt:2:1: trianglemesh has no vertices (\"P\"); skipped"));
    assert!(s.warnings.iter().any(|w| w == "g.pbrt:3:1: trianglemesh has no triangles left; skipped"));
}

#[test]
fn mesh_validation_errors() {
    let w = |shape: &str| err(&format!("WorldBegin\n{shape}\n"));
    assert_eq!(
        w("Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0 1 1 0]"),
        "g.pbrt:2:1: trianglemesh needs \"indices\" unless it has exactly 3 vertices (4 given)"
    );
    assert_eq!(
        w("Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0] \"integer indices\" [0 1 -1]"),
        "g.pbrt:2:53: vertex index -1 in \"indices\" is out of range (3 vertices in \"P\")"
    );
    assert_eq!(
        w("Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0] \"integer indices\" [0 1 2 0]"),
        "g.pbrt:2:53: \"indices\" has 4 values, not a multiple of 3"
    );
    assert_eq!(
        w("Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0] \"normal N\" [0 0 1]"),
        "g.pbrt:2:53: \"N\" has 1 normals but \"P\" has 3 vertices"
    );
    assert_eq!(
        w("Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0] \"point2 uv\" [0 0 1 1]"),
        "g.pbrt:2:53: \"uv\" has 2 values but \"P\" has 3 vertices"
    );
    assert_eq!(
        w("Shape \"trianglemesh\" \"float P\" [0 0 0]"),
        "g.pbrt:2:22: parameter \"P\" has type float; expected point3"
    );
    assert!(w("Shape \"loopsubdiv\"").starts_with("g.pbrt:2:1: shape \"loopsubdiv\" is not supported"));
    assert!(w("Shape \"curve\"").starts_with("g.pbrt:2:1: shape \"curve\" is not supported"));
    assert_eq!(w("Shape \"teapot\""), "g.pbrt:2:1: unknown shape \"teapot\"");
    assert_eq!(w("Rotate 30 0 0 0"), "g.pbrt:2:1: Rotate axis must be a nonzero vector");
}

#[test]
fn animated_transforms_warn() {
    let s = tri_after("ActiveTransform EndTime\nTranslate 1 0 0\nActiveTransform All");
    assert_points(&corners(&s.shapes[0]), &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    assert!(s.warnings.iter().any(|w| w.contains("animated transforms are not supported")));
}

// ---- analytic shapes, alpha and instancing -----------------------------------

use crate::geometry::QuadricKind;
use crate::scene::Surface;

fn quadric(s: &Shape) -> &crate::geometry::Quadric {
    match &s.surface {
        Surface::Analytic(q) => q,
        Surface::Mesh => panic!("expected an analytic shape"),
    }
}

#[test]
fn sphere_parameters_follow_pbrt() {
    let s = ok("WorldBegin\nTranslate 1 2 3\nShape \"sphere\" \"float radius\" 2 \"float zmin\" 5 \"float zmax\" -1 \"float phimax\" 90\n");
    let q = quadric(&s.shapes[0]);
    let QuadricKind::Sphere { radius, z_min, z_max, phi_max, .. } = q.kind else { panic!("not a sphere") };
    // zmin/zmax are sorted and clamped to [-r, r]; phimax is in degrees.
    assert_eq!((radius, z_min, z_max), (2.0, -1.0, 2.0));
    assert!((phi_max - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert!(!q.flip_normal);
    assert_eq!(q.world_from_object.transform_point3(glam::DVec3::ZERO), glam::DVec3::new(1.0, 2.0, 3.0));
    // The tessellation faces outward and lies on the sphere.
    let m = &s.shapes[0].mesh;
    assert!(!m.is_empty());
    for i in 0..m.len() {
        let [a, b, c] = m.triangle(i);
        let centroid = (a + b + c) / 3.0 - Vec3::new(1.0, 2.0, 3.0);
        assert!((b - a).cross(c - a).dot(centroid) > 0.0, "triangle {i} faces inward");
    }
    for p in &m.positions {
        assert!(((*p - Vec3::new(1.0, 2.0, 3.0)).length() - 2.0).abs() < 1e-5);
    }
    let d = ok("WorldBegin\nReverseOrientation\nShape \"disk\" \"float innerradius\" 0.5 \"float height\" 2\n");
    let q = quadric(&d.shapes[0]);
    assert_eq!(q.kind, QuadricKind::disk(2.0, 1.0, 0.5, 360.0));
    assert!(q.flip_normal, "ReverseOrientation flips the disk's front");
    let (n, _) = d.shapes[0].mesh.front_normal(0);
    assert!(n.z < -0.99, "tessellation follows the flipped front: {n}");
    let m = ok("WorldBegin\nScale 1 1 -1\nShape \"cylinder\"\n");
    assert!(quadric(&m.shapes[0]).flip_normal, "a handedness-swapping transform flips the normal (pbrt)");
}

#[test]
fn analytic_shape_errors_are_located() {
    let w = |s: &str| err(&format!("WorldBegin\n{s}\n"));
    assert_eq!(
        w("Shape \"sphere\" \"float radius\" -1"),
        "g.pbrt:2:16: sphere \"radius\" must be a positive finite number (got -1)"
    );
    assert_eq!(
        w("Shape \"disk\" \"float radius\" 1 \"float innerradius\" 2"),
        "g.pbrt:2:31: disk \"innerradius\" must be in [0, radius = 1) (got 2)"
    );
    assert_eq!(w("Scale 1 0 1\nShape \"sphere\""), "g.pbrt:3:1: the sphere's transform is singular or not finite");
    let s = ok("WorldBegin\nShape \"sphere\" \"float zmin\" 0.5 \"float zmax\" 0.5\nShape \"sphere\"\n");
    assert_eq!(s.shapes.len(), 1);
    assert!(s.warnings.iter().any(|w| w.contains("g.pbrt:2:1: sphere has zero area")), "{:?}", s.warnings);
}

#[test]
fn alpha_is_read() {
    let s = ok("WorldBegin\nShape \"sphere\" \"float alpha\" 0\nShape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0] \"float alpha\" 0.25\n");
    assert_eq!((s.shapes[0].alpha, s.shapes[1].alpha), (0.0, 0.25));
    assert!(!s.shapes[0].is_opaque());
    let s = ok("WorldBegin\nTexture \"a\" \"float\" \"constant\" \"float value\" 0.5\n\
                Shape \"sphere\" \"texture alpha\" \"a\"\n");
    assert_eq!((s.shapes[0].alpha, s.shapes[0].alpha_texture), (1.0, Some(0)));
    assert!(!s.shapes[0].is_opaque());
    assert!(err("WorldBegin\nShape \"sphere\" \"texture alpha\" \"nope\"\n").contains("g.pbrt:2:"));
}

#[test]
fn instances_use_the_object_space_of_object_begin() {
    let s = ok("WorldBegin\n\
         AttributeBegin\nTranslate 0 0 5\nObjectBegin \"tri\"\n\
         AreaLightSource \"diffuse\"\n\
         Shape \"trianglemesh\" \"point3 P\" [1 0 0 0 1 0 0 0 1]\n\
         ObjectEnd\nAttributeEnd\n\
         Translate 10 0 0\nObjectInstance \"tri\"\n\
         Scale 2 2 2\nObjectInstance \"tri\"\n\
         Shape \"sphere\"\n");
    assert_eq!(s.objects.len(), 1);
    assert_eq!(s.objects[0].name, "tri");
    // The object's shape carries the CTM at definition time.
    assert_points(&corners(&s.objects[0].shapes[0]), &[[1.0, 0.0, 5.0], [0.0, 1.0, 5.0], [0.0, 0.0, 6.0]]);
    assert!(s.objects[0].shapes[0].emission.is_none(), "area lights in instances are ignored");
    assert!(s.warnings.iter().any(|w| w.contains("area lights are not supported in object instances")));
    assert_eq!(s.instances.len(), 2);
    assert_eq!(s.instances[0].world_from_object, Mat4::from_translation(Vec3::new(10.0, 0.0, 0.0)));
    assert_eq!(s.instanced_triangle_count(), 2);
    let flat = s.flatten_instances();
    assert!(flat.objects.is_empty() && flat.instances.is_empty());
    assert_eq!(flat.shapes.len(), 3);
    assert_points(&corners(&flat.shapes[2]), &[[12.0, 0.0, 10.0], [10.0, 2.0, 10.0], [10.0, 0.0, 12.0]]);
    // Object redefinition and unbalanced blocks are located.
    assert_eq!(
        err("WorldBegin\nObjectBegin \"a\"\nObjectEnd\nObjectBegin \"a\"\nObjectEnd\n"),
        "g.pbrt:4:1: object \"a\" is already defined (at g.pbrt:2:1)"
    );
    assert_eq!(err("WorldBegin\nObjectBegin \"a\"\n"), "g.pbrt:2:1: ObjectBegin without matching ObjectEnd");
    assert_eq!(err("WorldBegin\nObjectEnd\n"), "g.pbrt:2:1: ObjectEnd without matching ObjectBegin");
}
