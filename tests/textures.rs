//! Textures (`Texture` directive, imagemap decoding and lookup, uv mapping)
//! and the `mix` and `interface` materials, through the pbrt reader and the
//! renderer.

mod common;
use common::mean_and_stderr;

use std::path::{Path, PathBuf};

use eclat::integrator::World;
use eclat::material::{Bsdf, Material, TexturedMaterial};
use eclat::math::{Vec2, Vec3};
use eclat::render::{render, NoProgress, RenderOptions};
use eclat::scene::{load, Scene};
use eclat::spectrum::Rgb;
use eclat::texture::{srgb_decode, SpectrumParam, TexCtx};

/// Camera 1 above a 4×4 quad (uv 0..1 over it) looking straight down with a
/// 90° field of view: the image sees exactly `uv ∈ [0.25, 0.75]²`. Uniform
/// white sky, direct lighting only, box pixel filter.
const HEADER: &str = "LookAt 0 0 1  0 0 0  0 1 0\n\
Camera \"perspective\" \"float fov\" 90\n\
Film \"rgb\" \"integer xresolution\" 96 \"integer yresolution\" 96\n\
Sampler \"independent\" \"integer pixelsamples\" 4\n\
Integrator \"path\" \"integer maxdepth\" 1\n\
PixelFilter \"box\"\n\
WorldBegin\n\
LightSource \"infinite\" \"rgb L\" [1 1 1]\n";

const QUAD: &str = "Shape \"trianglemesh\" \"point3 P\" [-2 -2 0 2 -2 0 2 2 0 -2 2 0] \
\"integer indices\" [0 1 2 0 2 3] \"point2 uv\" [0 0 1 0 1 1 0 1]\n";

fn write_scene(dir: &Path, world: &str) -> PathBuf {
    let path = dir.join("t.pbrt");
    std::fs::write(&path, format!("{HEADER}{world}")).unwrap();
    path
}

fn load_ok(dir: &Path, world: &str) -> Scene {
    let path = write_scene(dir, world);
    load(&path).unwrap_or_else(|e| panic!("{e}\n--- world:\n{world}"))
}

fn load_err(dir: &Path, world: &str) -> String {
    let path = write_scene(dir, world);
    match load(&path) {
        Ok(_) => panic!("expected an error for:\n{world}"),
        Err(e) => e.to_string(),
    }
}

/// The textured reflectance of the scene's first material.
fn reflectance(s: &Scene) -> SpectrumParam {
    match s.materials[0].material {
        Material::Textured(TexturedMaterial::Diffuse { reflectance }) => reflectance,
        ref m => panic!("not a textured diffuse material: {m:?}"),
    }
}

fn at(s: &Scene, u: f32, v: f32) -> Rgb {
    s.textures.eval(reflectance(s), &TexCtx { p: Vec3::ZERO, uv: Vec2::new(u, v) })
}

fn close(a: Rgb, b: Rgb, tol: f32) -> bool {
    (a.r - b.r).abs() <= tol && (a.g - b.g).abs() <= tol && (a.b - b.b).abs() <= tol
}

#[test]
fn checkerboard_values_and_uv_mapping() {
    let dir = tempfile::tempdir().unwrap();
    let w = format!(
        "Texture \"c\" \"spectrum\" \"checkerboard\" \"float uscale\" 4 \"float vscale\" 4 \
         \"rgb tex1\" [0.1 0.2 0.3] \"rgb tex2\" [0.9 0.8 0.7]\n\
         Material \"diffuse\" \"texture reflectance\" \"c\"\n{QUAD}"
    );
    let s = load_ok(dir.path(), &w);
    let (t1, t2) = (Rgb::new(0.1, 0.2, 0.3), Rgb::new(0.9, 0.8, 0.7));
    assert!(close(at(&s, 0.1, 0.1), t1, 1e-6));
    assert!(close(at(&s, 0.3, 0.1), t2, 1e-6));
    assert!(close(at(&s, 0.3, 0.3), t1, 1e-6));
    assert!(close(at(&s, 0.9, 0.1), t2, 1e-6));
    // udelta shifts by a cell.
    let w = w.replace("\"float uscale\" 4", "\"float uscale\" 4 \"float udelta\" 1");
    let s = load_ok(dir.path(), &w);
    assert!(close(at(&s, 0.1, 0.1), t2, 1e-6));
    // 3D: unit cells in the texture space of the Texture directive's CTM.
    let w = format!(
        "AttributeBegin\nScale 0.5 0.5 0.5\nTexture \"c3\" \"float\" \"checkerboard\" \"integer dimension\" 3 \
         \"float tex1\" 0 \"float tex2\" 1\nAttributeEnd\n\
         Material \"conductor\" \"texture roughness\" \"c3\"\n{QUAD}"
    );
    let s = load_ok(dir.path(), &w);
    let Material::Textured(TexturedMaterial::Conductor { roughness, .. }) = s.materials[0].material else {
        panic!("{:?}", s.materials[0].material)
    };
    let r = |x: f32| s.textures.eval(roughness.u, &TexCtx { p: Vec3::new(x, 0.1, 0.1), uv: Vec2::ZERO });
    assert_eq!((r(0.25), r(0.75), r(1.25)), (0.0, 1.0, 0.0));
}

/// A 2×2 PNG: red, green (top row), blue, grey 128 (bottom row).
fn write_png(path: &Path) {
    let mut img = image::RgbImage::new(2, 2);
    img.put_pixel(0, 0, image::Rgb([255, 0, 0]));
    img.put_pixel(1, 0, image::Rgb([0, 255, 0]));
    img.put_pixel(0, 1, image::Rgb([0, 0, 255]));
    img.put_pixel(1, 1, image::Rgb([128, 128, 128]));
    img.save(path).unwrap();
}

fn imagemap(extra: &str) -> String {
    format!(
        "Texture \"img\" \"spectrum\" \"imagemap\" \"string filename\" \"tex/a.png\" {extra}\n\
         Material \"diffuse\" \"texture reflectance\" \"img\"\n{QUAD}"
    )
}

#[test]
fn png_imagemap_lookups() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("tex")).unwrap();
    write_png(&dir.path().join("tex/a.png"));
    let grey = srgb_decode(128.0 / 255.0);
    assert!((grey - 0.215_861).abs() < 1e-5);
    let (red, green, blue) = (Rgb::new(1.0, 0.0, 0.0), Rgb::new(0.0, 1.0, 0.0), Rgb::new(0.0, 0.0, 1.0));
    for filter in ["point", "bilinear"] {
        let s = load_ok(dir.path(), &imagemap(&format!("\"string filter\" \"{filter}\"")));
        // Texel centres; row 0 of the image is at v = 1 (pbrt flips t).
        assert!(close(at(&s, 0.25, 0.75), red, 1e-6), "{filter}");
        assert!(close(at(&s, 0.75, 0.75), green, 1e-6), "{filter}");
        assert!(close(at(&s, 0.25, 0.25), blue, 1e-6), "{filter}");
        assert!(close(at(&s, 0.75, 0.25), Rgb::splat(grey), 1e-6), "{filter}: {:?}", at(&s, 0.75, 0.25));
    }
    // Bilinear half-way between red and green; point snaps.
    let s = load_ok(dir.path(), &imagemap(""));
    assert!(close(at(&s, 0.5, 0.75), Rgb::new(0.5, 0.5, 0.0), 1e-6));
    let s = load_ok(dir.path(), &imagemap("\"string filter\" \"point\""));
    assert!(close(at(&s, 0.45, 0.75), red, 1e-6) && close(at(&s, 0.55, 0.75), green, 1e-6));
    // Encodings of the 8-bit grey texel.
    let s = load_ok(dir.path(), &imagemap("\"string encoding\" \"linear\""));
    assert!(close(at(&s, 0.75, 0.25), Rgb::splat(128.0 / 255.0), 1e-6));
    let s = load_ok(dir.path(), &imagemap("\"string encoding\" \"gamma 2.2\""));
    assert!(close(at(&s, 0.75, 0.25), Rgb::splat((128.0f32 / 255.0).powf(2.2)), 1e-5));
    // uscale / udelta.
    let s = load_ok(dir.path(), &imagemap("\"float uscale\" 2"));
    assert!(close(at(&s, 0.125, 0.75), red, 1e-6) && close(at(&s, 0.375, 0.75), green, 1e-6));
    let s = load_ok(dir.path(), &imagemap("\"float udelta\" 0.5"));
    assert!(close(at(&s, 0.25, 0.75), green, 1e-6));
    // Wrap modes just right of the image.
    let right =
        |extra: &str| at(&load_ok(dir.path(), &imagemap(&format!("\"string filter\" \"point\" {extra}"))), 1.2, 0.75);
    assert!(close(right(""), red, 1e-6));
    assert!(close(right("\"string wrap\" \"clamp\""), green, 1e-6));
    assert!(close(right("\"string wrap\" \"black\""), Rgb::ZERO, 1e-6));
    // scale and invert.
    let s = load_ok(dir.path(), &imagemap("\"float scale\" 0.5 \"bool invert\" true"));
    assert!(close(at(&s, 0.25, 0.75), Rgb::new(0.5, 1.0, 1.0), 1e-6));
    // Two textures of the same file share one image.
    let w = format!(
        "{}Texture \"img2\" \"float\" \"imagemap\" \"string filename\" \"tex/a.png\"\n\
         Material \"diffuse\" \"texture reflectance\" \"img\"\n{QUAD}",
        imagemap("")
    );
    let s = load_ok(dir.path(), &w);
    assert_eq!((s.textures.len(), s.textures.images().len()), (2, 1));
    // A float texture reads the first channel.
    assert_eq!(s.textures.float[0].texture.class_name(), "imagemap");
    let f = s.textures.eval(eclat::texture::Param::<f32>::Tex(0), &TexCtx { p: Vec3::ZERO, uv: Vec2::new(0.25, 0.75) });
    assert!((f - 1.0).abs() < 1e-6);
}

#[test]
fn exr_and_pfm_imagemaps_are_linear() {
    let dir = tempfile::tempdir().unwrap();
    let texel = |x: u32, y: u32| Rgb::new(2.5 * (x + 1) as f32, 0.25 * (y + 1) as f32, 0.125);
    let img = eclat::image::RgbImage::from_fn(2, 2, texel);
    eclat::image::write_exr(&dir.path().join("a.exr"), &img, &[], (0, 0), (2, 2)).unwrap();
    eclat::image::write_pfm(&dir.path().join("a.pfm"), &img).unwrap();
    for file in ["a.exr", "a.pfm"] {
        let w = format!(
            "Texture \"t\" \"spectrum\" \"imagemap\" \"string filename\" \"{file}\" \"string filter\" \"point\"\n\
             Material \"diffuse\" \"texture reflectance\" \"t\"\n{QUAD}"
        );
        let s = load_ok(dir.path(), &w);
        let Material::Textured(TexturedMaterial::Diffuse { reflectance }) = s.materials[0].material else { panic!() };
        let look = |u: f32, v: f32| s.textures.eval(reflectance, &TexCtx { p: Vec3::ZERO, uv: Vec2::new(u, v) });
        // The texture itself is not clamped (the diffuse BSDF clamps to [0,1]).
        assert!(close(look(0.25, 0.75), texel(0, 0), 1e-6), "{file}: {:?}", look(0.25, 0.75));
        assert!(close(look(0.75, 0.25), texel(1, 1), 1e-6), "{file}: {:?}", look(0.75, 0.25));
    }
}

#[test]
fn texture_errors_are_located() {
    let dir = tempfile::tempdir().unwrap();
    let e = load_err(dir.path(), &imagemap(""));
    assert!(
        e.starts_with(&format!("{}:9:37: cannot read image \"tex/a.png\"", dir.path().join("t.pbrt").display())),
        "{e}"
    );
    let e = load_err(dir.path(), &format!("Material \"diffuse\" \"texture reflectance\" \"nope\"\n{QUAD}"));
    assert!(e.ends_with("t.pbrt:9:20: unknown spectrum texture \"nope\" for parameter \"reflectance\""), "{e}");
    let w = "Texture \"f\" \"float\" \"constant\" \"float value\" 0.5\nMaterial \"diffuse\" \"texture reflectance\" \"f\"\n";
    assert!(load_err(dir.path(), w)
        .contains("t.pbrt:10:20: texture \"f\" for parameter \"reflectance\" is a float texture"));
    let w = "Texture \"c\" \"spectrum\" \"checkerboard\" \"string mapping\" \"spherical\"\n";
    assert!(load_err(dir.path(), w)
        .ends_with("t.pbrt:9:39: texture mapping \"spherical\" is not supported yet (only \"uv\")"));
    let w = "Texture \"c\" \"spectrum\" \"fbm\"\n";
    assert!(load_err(dir.path(), w).ends_with("t.pbrt:9:1: texture class \"fbm\" is not supported yet"));
    let w = "Texture \"c\" \"spectrum\" \"constant\"\nAttributeBegin\nTexture \"c\" \"spectrum\" \"constant\"\nAttributeEnd\n";
    assert!(load_err(dir.path(), w).ends_with("t.pbrt:11:1: redefining spectrum texture \"c\""));
    let w = "Texture \"c\" \"spectrum\" \"checkerboard\" \"integer dimension\" 4\n";
    assert!(load_err(dir.path(), w).contains("\"dimension\" must be 2 or 3"));
    std::fs::write(dir.path().join("bad.png"), b"not a png").unwrap();
    let w = "Texture \"c\" \"spectrum\" \"imagemap\" \"string filename\" \"bad.png\"\n";
    assert!(load_err(dir.path(), w).contains("cannot read image \"bad.png\""));
    let w = "Texture \"c\" \"spectrum\" \"imagemap\" \"string filename\" \"a.hdr\"\n";
    assert!(load_err(dir.path(), w).contains("unsupported image format"));
    // Named textures are global (pbrt-v4): defined inside an attribute block,
    // usable after it.
    let w = format!(
        "AttributeBegin\nTexture \"c\" \"spectrum\" \"constant\" \"rgb value\" [0.2 0.2 0.2]\nAttributeEnd\n\
         Material \"diffuse\" \"texture reflectance\" \"c\"\n{QUAD}"
    );
    assert!(close(at(&load_ok(dir.path(), &w), 0.5, 0.5), Rgb::splat(0.2), 1e-6));
}

/// Renders and returns per-pixel green values.
fn render_green(scene: &Scene) -> Vec<f64> {
    let (film, _) = render(scene, &RenderOptions::full(scene), &NoProgress);
    film.resolve().data.iter().map(|p| p.g as f64).collect()
}

/// Under a uniform white sky (radiance 1) a diffuse plane of reflectance ρ
/// has radiance ρ: the image mean is the texture's mean over the view. The
/// standard error from the pixel spread also counts the texture's own
/// variation, so it is conservative.
#[test]
fn textured_quad_renders_its_mean_albedo() {
    let dir = tempfile::tempdir().unwrap();
    // 4×4 cells of 0.2 / 0.8 exactly fill the view: mean 0.5.
    let w = format!(
        "Texture \"c\" \"spectrum\" \"checkerboard\" \"float uscale\" 8 \"float vscale\" 8 \
         \"rgb tex1\" [0.2 0.2 0.2] \"rgb tex2\" [0.8 0.8 0.8]\n\
         Material \"diffuse\" \"texture reflectance\" \"c\"\n{QUAD}"
    );
    let v = render_green(&load_ok(dir.path(), &w));
    let (mean, se) = mean_and_stderr(&v);
    eprintln!("checkerboard quad: {mean:.4} ± {se:.4}");
    assert!((mean - 0.5).abs() < 5.0 * se + 1e-3, "mean {mean} ± {se}, expected 0.5");
    // The test can fail: a 10 % darker expectation is rejected.
    assert!((mean - 0.45).abs() > 5.0 * se + 1e-3);
    // A bilinear 2×2 image seen over uv [0.25, 0.75]², between its texel
    // centres: the mean of its four texels.
    std::fs::create_dir(dir.path().join("tex")).unwrap();
    write_png(&dir.path().join("tex/a.png"));
    let v = render_green(&load_ok(dir.path(), &imagemap("")));
    let (mean, se) = mean_and_stderr(&v);
    let expected = (1.0 + srgb_decode(128.0 / 255.0) as f64) / 4.0;
    eprintln!("image quad: {mean:.4} ± {se:.4} (expected {expected:.4})");
    assert!((mean - expected).abs() < 5.0 * se + 1e-3, "mean {mean} ± {se}, expected {expected}");
}

#[test]
fn interface_surfaces_are_invisible() {
    let dir = tempfile::tempdir().unwrap();
    let base = format!("Material \"diffuse\" \"rgb reflectance\" [0.6 0.6 0.6]\n{QUAD}");
    let veil = "AttributeBegin\nMaterial \"interface\"\nTranslate 0 0 0.5\n\
                Shape \"trianglemesh\" \"point3 P\" [-3 -3 0 3 -3 0 3 3 0 -3 3 0] \"integer indices\" [0 1 2 0 2 3]\n\
                AttributeEnd\n";
    let plain = render_green(&load_ok(dir.path(), &base));
    let veiled_scene = load_ok(dir.path(), &format!("{veil}{base}"));
    assert_eq!(veiled_scene.materials[0].material.type_name(), "interface");
    let veiled = render_green(&veiled_scene);
    let (a, _) = mean_and_stderr(&plain);
    let (b, se) = mean_and_stderr(&veiled);
    assert!((a - 0.6).abs() < 5.0 * se + 1e-3, "{a}");
    // Same sample streams, same paths: equal up to ray-offset round-off.
    let worst = plain.iter().zip(&veiled).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-3, "max pixel difference {worst} (means {a} vs {b})");
    // An opaque black veil would hide the quad entirely: the test can fail.
    let black = veil.replace("Material \"interface\"", "Material \"diffuse\" \"rgb reflectance\" [0 0 0]");
    let (c, _) = mean_and_stderr(&render_green(&load_ok(dir.path(), &format!("{black}{base}"))));
    assert!(c < 0.01, "{c}");
}

/// Fraction of hits on the quad whose BSDF is the diffuse of reflectance `g`.
fn fractions(scene: &Scene, values: &[f32], n: usize) -> Vec<f64> {
    let world = World::new(scene);
    let mut counts = vec![0usize; values.len()];
    for i in 0..n {
        // A grid of points, seen from varying directions.
        let (x, y) = ((i % 300) as f32 / 300.0 * 3.0 - 1.5, (i / 300) as f32 / (n / 300) as f32 * 3.0 - 1.5);
        let o = Vec3::new(x + 0.1 * (i % 7) as f32, y, 1.0);
        let ray = eclat::geometry::Ray::new(o, (Vec3::new(x, y, 0.0) - o).normalize());
        let hit = world.intersect(&ray, f32::INFINITY).expect("hit");
        match world.bsdf(&hit, -ray.d) {
            Bsdf::Diffuse { reflectance } => {
                let k = values.iter().position(|&v| (v - reflectance.g).abs() < 1e-6).expect("known material");
                counts[k] += 1;
            }
            b => panic!("unexpected {b:?}"),
        }
    }
    counts.iter().map(|&c| c as f64 / n as f64).collect()
}

#[test]
fn mix_chooses_by_amount() {
    let dir = tempfile::tempdir().unwrap();
    let named = "MakeNamedMaterial \"a\" \"string type\" \"diffuse\" \"rgb reflectance\" [0.1 0.1 0.1]\n\
                 MakeNamedMaterial \"b\" \"string type\" \"diffuse\" \"rgb reflectance\" [0.5 0.5 0.5]\n\
                 MakeNamedMaterial \"c\" \"string type\" \"diffuse\" \"rgb reflectance\" [0.9 0.9 0.9]\n";
    let n = 60_000;
    let check = |got: f64, p: f64, what: &str| {
        let sigma = (p * (1.0 - p) / n as f64).sqrt();
        assert!((got - p).abs() < 5.0 * sigma, "{what}: fraction {got}, expected {p} ± {sigma}");
    };
    let w = format!("{named}Material \"mix\" \"string materials\" [\"a\" \"b\"] \"float amount\" 0.3\n{QUAD}");
    let s = load_ok(dir.path(), &w);
    let f = fractions(&s, &[0.1, 0.5, 0.9], n);
    check(f[0], 0.7, "a");
    check(f[1], 0.3, "b");
    // The same point and direction always choose the same material.
    let world = World::new(&s);
    let ray = eclat::geometry::Ray::new(Vec3::new(0.1, 0.2, 1.0), -Vec3::Z);
    let hit = world.intersect(&ray, f32::INFINITY).unwrap();
    let first = format!("{:?}", world.bsdf(&hit, Vec3::Z));
    assert!((0..10).all(|_| format!("{:?}", world.bsdf(&hit, Vec3::Z)) == first));
    // Nested: (a 70 % / b 30 %) half of the time, c the other half.
    let w = format!(
        "{named}MakeNamedMaterial \"ab\" \"string type\" \"mix\" \"string materials\" [\"a\" \"b\"] \"float amount\" 0.3\n\
         Material \"mix\" \"string materials\" [\"ab\" \"c\"]\n{QUAD}"
    );
    let f = fractions(&load_ok(dir.path(), &w), &[0.1, 0.5, 0.9], n);
    check(f[0], 0.35, "nested a");
    check(f[1], 0.15, "nested b");
    check(f[2], 0.5, "nested c");
    // Errors.
    let w = "Material \"mix\" \"string materials\" [\"a\"]\n";
    assert!(load_err(dir.path(), w).ends_with("t.pbrt:9:16: \"materials\" needs exactly 2 material names, got 1"));
    let w = format!("Material \"mix\" \"string materials\" [\"a\" \"zz\"]\n{QUAD}");
    assert!(load_err(dir.path(), &format!("{named}{w}")).ends_with("t.pbrt:12:1: unknown named material \"zz\" in mix"));
    let w = format!(
        "MakeNamedMaterial \"x\" \"string type\" \"mix\" \"string materials\" [\"x\" \"x\"]\nNamedMaterial \"x\"\n{QUAD}"
    );
    assert!(load_err(dir.path(), &w).contains("refers to itself"));
}

/// A coated diffuse plane under a white sky, rendered with light sampling
/// and BSDF sampling combined by MIS (with the layered model's approximate
/// pdf on both sides), has radiance equal to its directional albedo, which
/// we estimate independently from the BSDF's own samples.
#[test]
fn coated_diffuse_under_white_sky() {
    use eclat::material::{Dielectric, LayerBase, Layered};
    let dir = tempfile::tempdir().unwrap();
    for (alpha, roughness) in [(0.0f32, 0.0f32), (0.3, 0.09)] {
        let w = format!(
            "Material \"coateddiffuse\" \"rgb reflectance\" [1 1 1] \"float thickness\" 0.00001 \
             \"integer maxdepth\" 100 \"float roughness\" {roughness}\n{QUAD}"
        );
        let s = load_ok(dir.path(), &w);
        assert_eq!(s.materials[0].material.type_name(), "coateddiffuse");
        let (mean, se) = mean_and_stderr(&render_green(&s));
        // The BSDF's albedo averaged over the view's directions (uniform on
        // the image plane at distance 1: wo = normalize(x, y, 1)).
        let b = Layered {
            coat: Dielectric::new(1.5, alpha, alpha),
            base: LayerBase::Diffuse(Rgb::ONE),
            thickness: 1e-5,
            albedo: Rgb::ZERO,
            g: 0.0,
            max_depth: 100,
            n_samples: 1,
        };
        let mut state = 12345u64;
        let mut rnd = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let (n, mut sum, mut sum2) = (100_000, 0.0f64, 0.0f64);
        for _ in 0..n {
            let wo = Vec3::new(2.0 * rnd() - 1.0, 2.0 * rnd() - 1.0, 1.0).normalize();
            let v = b.sample(wo, rnd(), Vec2::new(rnd(), rnd())).map_or(0.0, |s| s.weight.g as f64);
            sum += v;
            sum2 += v * v;
        }
        let expected = sum / n as f64;
        let se_e = ((sum2 / n as f64 - expected * expected).max(0.0) / n as f64).sqrt();
        eprintln!("coated α={alpha} under white sky: render {mean:.4} ± {se:.4}, albedo {expected:.4} ± {se_e:.4}");
        let tol = 5.0 * (se * se + se_e * se_e).sqrt() + 2e-3;
        assert!((mean - expected).abs() < tol, "α={alpha}: render {mean} vs albedo {expected} (tol {tol})");
    }
}

/// glTF `baseColorTexture` becomes an sRGB image texture with glTF's uv
/// convention (image row 0 at v = 0).
#[test]
fn gltf_base_color_texture() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("albedo.png"));
    // Quad positions, uvs (image-space: row 0 at v = 0) and indices.
    let mut bin = Vec::new();
    for p in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]] {
        p.iter().for_each(|v| bin.extend_from_slice(&v.to_le_bytes()));
    }
    for uv in [[0.0f32, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]] {
        uv.iter().for_each(|v| bin.extend_from_slice(&v.to_le_bytes()));
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    std::fs::write(dir.path().join("q.bin"), &bin).unwrap();
    let json = r#"{
  "asset": {"version": "2.0"},
  "scenes": [{"nodes": [0]}],
  "nodes": [{"mesh": 0}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
  "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "baseColorFactor": [0.5, 0.5, 0.5, 1], "metallicFactor": 0}}],
  "textures": [{"source": 0, "sampler": 0}],
  "samplers": [{"magFilter": 9728}],
  "images": [{"uri": "albedo.png"}],
  "buffers": [{"uri": "q.bin", "byteLength": 92}],
  "bufferViews": [
    {"buffer": 0, "byteOffset": 0, "byteLength": 48},
    {"buffer": 0, "byteOffset": 48, "byteLength": 32},
    {"buffer": 0, "byteOffset": 80, "byteLength": 12}
  ],
  "accessors": [
    {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
    {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
    {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}
  ]
}"#;
    let path = dir.path().join("q.gltf");
    std::fs::write(&path, json).unwrap();
    let s = load(&path).unwrap();
    assert!(!s.warnings.iter().any(|w| w.contains("textures")), "{:?}", s.warnings);
    // Image row 0 (red, green) is at glTF v = 0; the factor 0.5 scales it.
    let (red, blue) = (at(&s, 0.25, 0.25), at(&s, 0.25, 0.75));
    assert!(close(red, Rgb::new(0.5, 0.0, 0.0), 1e-6), "{red:?}");
    assert!(close(blue, Rgb::new(0.0, 0.0, 0.5), 1e-6), "{blue:?}");
    assert_eq!(s.textures.images().len(), 1);
    // A missing image falls back to the factor, with a warning.
    std::fs::remove_file(dir.path().join("albedo.png")).unwrap();
    let s = load(&path).unwrap();
    assert!(matches!(s.materials[0].material, Material::Diffuse { .. }));
    assert!(s.warnings.iter().any(|w| w.contains("image 0")), "{:?}", s.warnings);
}

#[test]
fn tga_and_jpeg_imagemaps() {
    let dir = tempfile::tempdir().unwrap();
    let mut img = image::RgbImage::new(4, 4);
    for (x, y, p) in img.enumerate_pixels_mut() {
        *p = if y < 2 { image::Rgb([200, 100, 50]) } else { image::Rgb([10, 20, 30 + x as u8]) };
    }
    img.save(dir.path().join("a.tga")).unwrap();
    // A flat grey JPEG decodes (nearly) exactly.
    image::RgbImage::from_pixel(8, 8, image::Rgb([128, 128, 128])).save(dir.path().join("g.jpg")).unwrap();
    let w = |file: &str| {
        format!(
            "Texture \"t\" \"spectrum\" \"imagemap\" \"string filename\" \"{file}\" \"string filter\" \"point\"\n\
             Material \"diffuse\" \"texture reflectance\" \"t\"\n{QUAD}"
        )
    };
    let s = load_ok(dir.path(), &w("a.tga"));
    let d = |v: u8| srgb_decode(v as f32 / 255.0);
    // Top rows (v near 1) and bottom rows (v near 0).
    assert!(close(at(&s, 0.1, 0.9), Rgb::new(d(200), d(100), d(50)), 1e-6), "{:?}", at(&s, 0.1, 0.9));
    assert!(close(at(&s, 0.9, 0.1), Rgb::new(d(10), d(20), d(33)), 1e-6), "{:?}", at(&s, 0.9, 0.1));
    let s = load_ok(dir.path(), &w("g.jpg"));
    assert!(close(at(&s, 0.5, 0.5), Rgb::splat(d(128)), 0.01), "{:?}", at(&s, 0.5, 0.5));
    // Grey (one channel) and 16-bit PNGs.
    image::GrayImage::from_pixel(2, 2, image::Luma([64])).save(dir.path().join("l.png")).unwrap();
    let s = load_ok(dir.path(), &w("l.png"));
    assert!(close(at(&s, 0.5, 0.5), Rgb::splat(d(64)), 1e-6));
    let deep: image::ImageBuffer<image::Rgb<u16>, Vec<u16>> =
        image::ImageBuffer::from_pixel(2, 2, image::Rgb([65535, 32768, 0]));
    deep.save(dir.path().join("d.png")).unwrap();
    let s = load_ok(dir.path(), &w("d.png"));
    let want = Rgb::new(1.0, srgb_decode(32768.0 / 65535.0), 0.0);
    assert!(close(at(&s, 0.5, 0.5), want, 1e-6), "{:?}", at(&s, 0.5, 0.5));
}

/// `texture alpha` cut-outs: a black veil that exactly fills the view, with
/// a 4×4 checkerboard opacity (0 / 1), in front of the grey quad. Half the
/// image sees through (0.6), half is black: mean 0.3. A constant 0.5
/// opacity texture is stochastic transparency with the same mean. (The
/// quad emits 0.6 itself, so the veil's shadow does not matter.)
#[test]
fn alpha_texture_cuts_out() {
    let dir = tempfile::tempdir().unwrap();
    let base = format!(
        "AttributeBegin\nMaterial \"diffuse\" \"rgb reflectance\" [0 0 0]\n\
         AreaLightSource \"diffuse\" \"rgb L\" [0.6 0.6 0.6]\n{QUAD}AttributeEnd\n"
    );
    let veil = |tex: &str| {
        format!(
            "{tex}AttributeBegin\nMaterial \"diffuse\" \"rgb reflectance\" [0 0 0]\n\
             Shape \"trianglemesh\" \"point3 P\" [-0.5 -0.5 0.5 0.5 -0.5 0.5 0.5 0.5 0.5 -0.5 0.5 0.5] \
             \"integer indices\" [0 1 2 0 2 3] \"point2 uv\" [0 0 1 0 1 1 0 1] \"texture alpha\" \"a\"\n\
             AttributeEnd\n{base}"
        )
    };
    let checks = "Texture \"a\" \"float\" \"checkerboard\" \"float uscale\" 4 \"float vscale\" 4 \
                  \"float tex1\" 0 \"float tex2\" 1\n";
    let scene = load_ok(dir.path(), &veil(checks));
    assert!(scene.shapes[0].alpha_texture.is_some(), "the veil has an alpha texture");
    assert!(!scene.warnings.iter().any(|w| w.contains("alpha")), "{:?}", scene.warnings);
    let v = render_green(&scene);
    let (mean, se) = mean_and_stderr(&v);
    eprintln!("checkerboard cut-out: {mean:.4} ± {se:.4}");
    assert!((mean - 0.3).abs() < 5.0 * se + 2e-3, "mean {mean} ± {se}, expected 0.3");
    // Pixels inside a cell are either fully open or fully covered.
    let mixed = v.iter().filter(|&&x| x > 0.05 && x < 0.55).count();
    assert!(mixed < v.len() / 8, "{mixed} of {} pixels neither open nor covered", v.len());
    let half = "Texture \"a\" \"float\" \"constant\" \"float value\" 0.5\n";
    let (m2, se2) = mean_and_stderr(&render_green(&load_ok(dir.path(), &veil(half))));
    eprintln!("constant 0.5 alpha texture: {m2:.4} ± {se2:.4}");
    assert!((m2 - 0.3).abs() < 5.0 * se2 + 2e-3, "mean {m2} ± {se2}, expected 0.3");
    // Without the cut-out the veil hides everything: the test can fail.
    let opaque = veil("Texture \"a\" \"float\" \"constant\" \"float value\" 1\n");
    let (m3, _) = mean_and_stderr(&render_green(&load_ok(dir.path(), &opaque)));
    assert!(m3 < 0.01, "{m3}");
}
