//! Object instancing and the alpha hook, checked by rendering: an instanced
//! scene renders like its hand-flattened equivalent, `Scene::flatten_instances`
//! gives the same image, and alpha-0 shapes are invisible.

use eclat::image::RgbImage;
use eclat::render::{render, NoProgress, RenderOptions};
use eclat::scene::{load_str, Scene};
use std::path::Path;

const HEADER: &str = "LookAt 0 -6 3  0 0 0.5  0 0 1\nCamera \"perspective\" \"float fov\" 45\n\
    Film \"rgb\" \"integer xresolution\" 40 \"integer yresolution\" 32\n\
    Sampler \"independent\" \"integer pixelsamples\" 8\nIntegrator \"path\" \"integer maxdepth\" 3\nWorldBegin\n\
    AttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [4 4 4]\nTranslate 0 0 5\nReverseOrientation\n\
    Shape \"disk\" \"float radius\" 1.5\nAttributeEnd\n\
    Shape \"trianglemesh\" \"point3 P\" [-5 -5 0 5 -5 0 5 5 0 -5 5 0] \"integer indices\" [0 1 2 0 2 3]\n";

/// A tetrahedron and a small sphere, placed by the CTM.
const OBJECT_BODY: &str =
    "Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0 0 0 1] \"integer indices\" [0 2 1 0 1 3 0 3 2 1 2 3]\n\
    AttributeBegin\nTranslate 0.3 0.3 1.2\nShape \"sphere\" \"float radius\" 0.3\nAttributeEnd\n";

/// Instance placements.
const PLACEMENTS: [&str; 3] =
    ["Translate -1.5 0 0", "Translate 1 0.5 0\nRotate 40 0 0 1\nScale 1.2 0.8 1", "Translate 0 1.5 0\nScale -1 1 0.7"];

fn load(s: &str) -> Scene {
    load_str(s, "i.pbrt", Path::new(".")).unwrap_or_else(|e| panic!("{e}"))
}

fn image(scene: &Scene) -> RgbImage {
    render(scene, &RenderOptions::full(scene), &NoProgress).0.resolve()
}

fn instanced() -> String {
    let mut s = format!(
        "{HEADER}AttributeBegin\nTranslate 0 0 0.01\nObjectBegin \"thing\"\n{OBJECT_BODY}ObjectEnd\nAttributeEnd\n"
    );
    for p in PLACEMENTS {
        s += &format!("AttributeBegin\n{p}\nObjectInstance \"thing\"\nAttributeEnd\n");
    }
    s
}

fn hand_flattened() -> String {
    let mut s = HEADER.to_string();
    for p in PLACEMENTS {
        // Instance CTM first, then the CTM the object was defined under.
        s += &format!("AttributeBegin\n{p}\nTranslate 0 0 0.01\n{OBJECT_BODY}AttributeEnd\n");
    }
    s
}

/// Fraction of pixels whose values differ by more than `rel` (relative to the image mean).
fn differing(a: &RgbImage, b: &RgbImage, rel: f32) -> (f32, f32, f32) {
    let mean = |i: &RgbImage| i.data.iter().map(|p| p.average()).sum::<f32>() / i.data.len() as f32;
    let (ma, mb) = (mean(a), mean(b));
    let n = a.data.iter().zip(&b.data).filter(|(x, y)| (x.average() - y.average()).abs() > rel * ma).count();
    (n as f32 / a.data.len() as f32, ma, mb)
}

#[test]
fn instanced_scene_renders_like_its_flattened_copy() {
    let inst = load(&instanced());
    assert_eq!((inst.objects.len(), inst.instances.len()), (1, 3));
    let flat = load(&hand_flattened());
    let per_object: usize = inst.objects[0].shapes.iter().map(|s| s.mesh.len()).sum();
    assert_eq!(inst.instanced_triangle_count(), 3 * per_object);
    let a = image(&inst);
    let b = image(&flat);
    let c = image(&inst.flatten_instances());
    // Same rays hit the same geometry up to float rounding of the
    // instance transform: only rare edge samples may differ.
    let (frac, ma, mb) = differing(&a, &b, 1e-3);
    let identical = a.data.iter().zip(&b.data).filter(|(x, y)| x == y).count();
    eprintln!("instanced vs hand-flattened: {identical}/{} pixels bit-identical, {frac} differ by > 1e-3 of the mean; means {ma} vs {mb}", a.data.len());
    assert!(ma > 0.01, "the image is lit");
    assert!(frac <= 0.02, "{frac} of pixels differ (means {ma} vs {mb})");
    assert!((ma - mb).abs() <= 2e-3 * ma, "means {ma} vs {mb}");
    let (frac, _, _) = differing(&b, &c, 1e-3);
    assert!(frac <= 0.02, "flatten_instances: {frac} of pixels differ");
    // Removing the instances changes the image (the test can fail).
    let empty = load(&format!("{HEADER}ObjectBegin \"thing\"\n{OBJECT_BODY}ObjectEnd\n"));
    let (frac, _, _) = differing(&a, &image(&empty), 1e-2);
    assert!(frac > 0.05, "instances are visible");
}

#[test]
fn alpha_zero_shapes_are_invisible() {
    let base = load(HEADER);
    let with = load(&format!(
        "{HEADER}Shape \"sphere\" \"float radius\" 0.8 \"float alpha\" 0\n\
         Shape \"trianglemesh\" \"point3 P\" [-2 -1 0.5 2 -1 0.5 0 -1 2.5] \"float alpha\" 0\n"
    ));
    let (a, b) = (image(&base), image(&with));
    assert!(a.data == b.data, "alpha-0 shapes must not change the image at all");
    // The same shapes opaque do change it.
    let opaque = load(&format!("{HEADER}Shape \"sphere\" \"float radius\" 0.8\n"));
    assert!(differing(&a, &image(&opaque), 1e-2).0 > 0.05);
}

#[test]
fn fractional_alpha_blocks_a_fraction_of_rays() {
    // A large occluder between the light and the floor, seen from below the
    // light's side: the floor's irradiance scales with 1 - alpha.
    let occluder = |alpha: f32| {
        format!("{HEADER}Shape \"trianglemesh\" \"point3 P\" [-9 -9 4 9 -9 4 9 9 4 -9 9 4] \"integer indices\" [0 1 2 0 2 3] \"float alpha\" {alpha}\n")
    };
    let mean = |s: &str| {
        let mut sc = load(s);
        sc.sampler.spp = 32;
        sc.integrator.max_depth = 1;
        let img = image(&sc);
        img.data.iter().map(|p| p.average() as f64).sum::<f64>() / img.data.len() as f64
    };
    let clear = mean(&occluder(0.0));
    let half = mean(&occluder(0.5));
    let full = mean(&occluder(1.0));
    assert!(full < 0.2 * clear, "opaque occluder blocks the light: {full} vs {clear}");
    let want = 0.5 * (clear + full);
    assert!((half - want).abs() < 0.12 * want, "alpha 0.5: {half}, want about {want}");
}

#[test]
fn example_scene_loads_cleanly() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/shapes-instances.pbrt");
    let s = eclat::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert_eq!((s.objects.len(), s.instances.len()), (1, 9));
    let world = eclat::integrator::World::new(&s);
    assert_eq!(world.lights.len(), 2, "sphere and disk lights");
}

/// Indexed BVH leaves (`--bvh indexed`) give the very same image as the
/// default layout, on a scene with several meshes, instances and a cut-out
/// (alpha) mesh, and hold less memory.
#[test]
fn indexed_leaves_render_the_same_image() {
    use eclat::accel::LeafLayout;
    let scene = load(&format!(
        "{}Shape \"trianglemesh\" \"point3 P\" [-2 -1 0.5 2 -1 0.5 0 -1 2.5] \"float alpha\" 0.5\n",
        instanced()
    ));
    let run = |layout| {
        let opts = RenderOptions { leaf_layout: layout, ..RenderOptions::full(&scene) };
        let (film, stats) = render(&scene, &opts, &NoProgress);
        (film.resolve(), stats.accel_bytes)
    };
    let ((a, bytes_a), (b, bytes_b)) = (run(LeafLayout::Vertices), run(LeafLayout::Indexed));
    assert!(a.data == b.data, "the leaf layout must not change the image");
    assert!(bytes_a > 0 && bytes_b > 0);
    // Even on these few triangles the indexed blocks (64 bytes instead of
    // 160) outweigh the copy of the vertices (16 bytes each).
    assert!(bytes_b < bytes_a, "{bytes_b} bytes against {bytes_a}");
}
