//! Point, spot, distant and infinite (environment) lights: analytic
//! radiance of a diffuse plane, furnace-style checks under a constant
//! environment, importance sampling of an environment image against
//! numerical integration, pbrt parsing and determinism.

mod common;
use common::*;
use eclat::film::Film;
use eclat::geometry::TriangleMesh;
use eclat::light::{EnvMapping, EnvironmentMap, LightDesc};
use eclat::material::Material;
use eclat::math::{Mat4, Vec2, Vec3};
use eclat::render::{render, NoProgress, RenderOptions};
use eclat::scene::*;
use eclat::spectrum::Rgb;
use std::f64::consts::PI;
use std::path::Path;

const RHO: f32 = 0.6;

/// pbrt's `LookAt` (up +y) as a camera-to-world matrix.
fn look_at(eye: Vec3, target: Vec3) -> Mat4 {
    let dir = (target - eye).normalize();
    let right = Vec3::Y.cross(dir).normalize();
    let up = dir.cross(right);
    Mat4::from_cols(right.extend(0.0), up.extend(0.0), dir.extend(0.0), eye.extend(1.0))
}

/// A diffuse square of half-size `half` at z = 0 facing +z, seen by a camera at
/// `eye` looking at `target` with a narrow field of view.
fn plane_scene(eye: Vec3, target: Vec3, res: u32, spp: u32, lights: Vec<LightDesc>) -> Scene {
    let half = 50.0;
    let mesh = TriangleMesh {
        positions: vec![
            Vec3::new(-half, -half, 0.0),
            Vec3::new(half, -half, 0.0),
            Vec3::new(half, half, 0.0),
            Vec3::new(-half, half, 0.0),
        ],
        indices: vec![[0, 1, 2], [0, 2, 3]],
        ..Default::default()
    };
    Scene {
        shapes: vec![Shape {
            mesh,
            material: 0,
            emission: None,
            origin: "plane".into(),
            surface: eclat::scene::Surface::Mesh,
            alpha: 1.0,
            alpha_texture: None,
        }],
        materials: vec![NamedMaterial {
            name: "plane".into(),
            material: Material::Diffuse { reflectance: Rgb::splat(RHO) },
        }],
        camera: CameraDesc { world_from_camera: look_at(eye, target), fov_degrees: 2.0 },
        film: FilmSettings {
            xresolution: res,
            yresolution: res,
            filename: "lights.exr".into(),
            crop_window: [0.0, 1.0, 0.0, 1.0],
            filter: FilterDesc::Box { radius: Vec2::splat(0.5) },
        },
        sampler: SamplerSettings { kind: SamplerKind::Independent, spp, seed: 3 },
        lights,
        ..Scene::default()
    }
}

fn looking_down_at(x: f32, res: u32, spp: u32, lights: Vec<LightDesc>) -> Scene {
    plane_scene(Vec3::new(x, 0.0, 1.0), Vec3::new(x, 0.0, 0.0), res, spp, lights)
}

fn render_scene(scene: &Scene) -> Film {
    render(scene, &RenderOptions::full(scene), &NoProgress).0
}

fn channel(img: &eclat::image::RgbImage, c: usize) -> Vec<f64> {
    img.data.iter().map(|p| p.to_array()[c] as f64).collect()
}

fn constant_env(l: Rgb) -> LightDesc {
    LightDesc::Infinite { radiance: l, image: None, world_from_light: Mat4::IDENTITY }
}

#[test]
fn camera_sees_constant_environment_exactly() {
    let l = Rgb::new(0.3, 0.5, 0.7);
    for kind in [IntegratorKind::Path, IntegratorKind::Direct] {
        let mut scene = Scene { lights: vec![constant_env(l)], ..Scene::default() };
        scene.film.xresolution = 8;
        scene.film.yresolution = 8;
        scene.sampler.spp = 4;
        scene.integrator.kind = kind;
        for p in &render_scene(&scene).resolve().data {
            assert!((p.r - l.r).abs() < 1e-6 && (p.g - l.g).abs() < 1e-6 && (p.b - l.b).abs() < 1e-6, "{p:?}");
        }
    }
}

#[test]
fn diffuse_plane_under_constant_environment_reflects_rho_l() {
    let l = 2.0f32;
    for kind in [IntegratorKind::Path, IntegratorKind::Direct] {
        let mut scene = looking_down_at(0.0, 16, 16, vec![constant_env(Rgb::splat(l))]);
        scene.integrator.kind = kind;
        let img = render_scene(&scene).resolve();
        let (mean, se) = mean_and_stderr(&channel(&img, 0));
        let expected = (RHO * l) as f64;
        assert!((mean - expected).abs() <= 5.0 * se + 1e-5, "{kind:?}: mean {mean} expected {expected} (se {se})");
    }
}

/// A lat-long map: dim sky with a small very bright patch in the upper
/// hemisphere (and a bright patch below the horizon the plane must not see).
fn sun_map() -> EnvironmentMap {
    let (w, h) = (64u32, 32u32);
    let mut data = vec![Rgb::splat(0.1); (w * h) as usize];
    for y in 5..8u32 {
        for x in 10..14u32 {
            data[(y * w + x) as usize] = Rgb::new(100.0, 50.0, 25.0);
        }
    }
    data[(24 * w + 40) as usize] = Rgb::splat(500.0);
    EnvironmentMap { width: w, height: h, data, mapping: EnvMapping::LatLong }
}

/// `∫ L(ω) cosθ dω` over the upper hemisphere (z > 0) of a lat-long map,
/// exact for its piecewise-constant pixels.
fn irradiance_of(map: &EnvironmentMap, c: usize) -> f64 {
    let (w, h) = (map.width as usize, map.height as usize);
    let dphi = 2.0 * PI / w as f64;
    let mut e = 0.0;
    for y in 0..h {
        let (t0, t1) = (y as f64 / h as f64 * PI, (y + 1) as f64 / h as f64 * PI);
        if t1 > PI / 2.0 + 1e-9 {
            break;
        }
        let band = dphi * (t1.sin().powi(2) - t0.sin().powi(2)) / 2.0;
        for x in 0..w {
            e += map.data[y * w + x].to_array()[c] as f64 * band;
        }
    }
    e
}

#[test]
fn importance_sampled_environment_matches_integration_with_lower_variance() {
    let map = sun_map();
    let spp = 16u32;
    let light = LightDesc::Infinite { radiance: Rgb::ONE, image: Some(map.clone()), world_from_light: Mat4::IDENTITY };
    for kind in [IntegratorKind::Direct, IntegratorKind::Path] {
        let mut scene = looking_down_at(0.0, 16, spp, vec![light.clone()]);
        scene.integrator.kind = kind;
        let img = render_scene(&scene).resolve();
        for c in 0..3 {
            let expected = RHO as f64 / PI * irradiance_of(&map, c);
            let v = channel(&img, c);
            let (mean, se) = mean_and_stderr(&v);
            assert!(
                (mean - expected).abs() <= 5.0 * se + 1e-4 * expected,
                "{kind:?} channel {c}: mean {mean} expected {expected} (se {se})"
            );
            // The same estimate by uniform sphere sampling, 2·spp directions a pixel
            // (the renderer traces one light and one BSDF direction a sample).
            let mut rng = 0x9e3779b97f4a7c15u64;
            let mut next = || {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                (rng >> 40) as f32 / (1u64 << 24) as f32
            };
            let uniform: Vec<f64> = (0..v.len())
                .map(|_| {
                    let n = 2 * spp;
                    let mut sum = 0.0;
                    for _ in 0..n {
                        let z = 1.0 - 2.0 * next();
                        let phi = 2.0 * std::f32::consts::PI * next();
                        let r = (1.0 - z * z).max(0.0).sqrt();
                        if z > 0.0 {
                            let d = Vec3::new(r * phi.cos(), r * phi.sin(), z);
                            let le = map.lookup(eclat::light::sphere_to_lat_long(d)).to_array()[c] as f64;
                            sum += RHO as f64 / PI * le * z as f64 * 4.0 * PI;
                        }
                    }
                    sum / n as f64
                })
                .collect();
            let (_, use_) = mean_and_stderr(&uniform);
            assert!(se < 0.5 * use_, "{kind:?}: importance sampling se {se} not below uniform se {use_}");
        }
    }
}

#[test]
fn point_light_over_diffuse_plane_is_exact() {
    let intensity = 5.0f32;
    for (lx, h) in [(0.0f32, 2.0f32), (1.5, 2.0), (-3.0, 1.0)] {
        let light = LightDesc::Point { position: Vec3::new(lx, 0.0, h), intensity: Rgb::splat(intensity) };
        let scene = looking_down_at(0.0, 5, 4, vec![light]);
        let img = render_scene(&scene).resolve();
        let r2 = (lx * lx + h * h) as f64;
        let cos = h as f64 / r2.sqrt();
        let expected = RHO as f64 / PI * intensity as f64 * cos / r2;
        let p = img.get(2, 2).r as f64;
        assert!((p - expected).abs() < 2e-3 * expected, "light at x={lx} h={h}: {p} expected {expected}");
    }
}

fn spot(cone: f32, delta: f32) -> LightDesc {
    LightDesc::Spot {
        position: Vec3::new(0.0, 0.0, 2.0),
        direction: -Vec3::Z,
        intensity: Rgb::splat(8.0),
        cos_falloff_start: (cone - delta).to_radians().cos(),
        cos_total_width: cone.to_radians().cos(),
    }
}

#[test]
fn spot_light_is_full_inside_and_dark_outside_its_cone() {
    // On the axis: like a point light.
    let img = render_scene(&looking_down_at(0.0, 5, 4, vec![spot(30.0, 5.0)])).resolve();
    let expected = RHO as f64 / PI * 8.0 / 4.0;
    let p = img.get(2, 2).r as f64;
    assert!((p - expected).abs() < 2e-3 * expected, "{p} vs {expected}");
    // At 45° off the axis: outside the 30° cone.
    let img = render_scene(&looking_down_at(2.0, 5, 4, vec![spot(30.0, 5.0)])).resolve();
    assert!(img.data.iter().all(|p| p.r == 0.0 && p.g == 0.0), "{:?}", img.get(2, 2));
    // In the falloff band (between 25° and 30°): strictly between.
    let x = 2.0 * 27.5f32.to_radians().tan();
    let img = render_scene(&looking_down_at(x, 5, 4, vec![spot(30.0, 5.0)])).resolve();
    let r2 = (x * x + 4.0) as f64;
    let full = RHO as f64 / PI * 8.0 * (2.0 / r2.sqrt()) / r2;
    let p = img.get(2, 2).r as f64;
    assert!(p > 0.05 * full && p < 0.95 * full, "falloff {p} vs full {full}");
}

#[test]
fn distant_light_gives_rho_over_pi_l_cos() {
    for theta in [0.0f32, 30.0, 60.0] {
        let t = theta.to_radians();
        let direction = Vec3::new(t.sin(), 0.0, t.cos());
        let light = LightDesc::Distant { direction, radiance: Rgb::splat(3.0) };
        for kind in [IntegratorKind::Path, IntegratorKind::Direct] {
            let mut scene = looking_down_at(0.0, 5, 4, vec![light.clone()]);
            scene.integrator.kind = kind;
            let img = render_scene(&scene).resolve();
            let expected = RHO as f64 / PI * 3.0 * t.cos() as f64;
            for p in &img.data {
                assert!((p.r as f64 - expected).abs() < 1e-4 * expected, "θ={theta}: {p:?} vs {expected}");
            }
        }
    }
}

#[test]
fn distant_light_is_shadowed() {
    // A small occluder above the plane casts a shadow on the viewed point.
    let mut scene = looking_down_at(0.0, 5, 4, vec![LightDesc::Distant { direction: Vec3::Z, radiance: Rgb::ONE }]);
    let mut occ = scene.shapes[0].clone();
    occ.mesh.positions = vec![
        Vec3::new(-0.5, -0.5, 0.5),
        Vec3::new(0.5, -0.5, 0.5),
        Vec3::new(0.5, 0.5, 0.5),
        Vec3::new(-0.5, 0.5, 0.5),
    ];
    occ.mesh.indices = vec![[0, 2, 1], [0, 3, 2]];
    scene.shapes.push(occ);
    scene.camera.world_from_camera = look_at(Vec3::new(0.0, 0.0, 0.4), Vec3::ZERO);
    scene.integrator.max_depth = 1;
    let img = render_scene(&scene).resolve();
    assert!(img.data.iter().all(|p| p.r == 0.0), "{:?}", img.get(2, 2));
}

#[test]
fn environment_renders_identically_with_any_thread_count() {
    let light = LightDesc::Infinite {
        radiance: Rgb::splat(0.5),
        image: Some(sun_map()),
        world_from_light: Mat4::from_rotation_x(0.4),
    };
    let mut scene = furnace_scene(0.5, 0.0, 24, 8, 5, 1);
    // Open the box: drop its top face (+z) so the sky comes in.
    let positions = scene.shapes[0].mesh.positions.clone();
    scene.shapes[0].mesh.indices.retain(|t| t.iter().any(|&i| positions[i as usize].z < 0.9));
    scene.shapes[0].emission = None;
    scene.lights = vec![light];
    scene.camera.world_from_camera = look_at(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| render_scene(&scene)).resolve()
    };
    let (a, b, c) = (run(1), run(2), run(3));
    assert!(a.data == b.data && a.data == c.data);
    assert!(a.data.iter().any(|p| p.r > 0.0));
}

// ---- parsing ---------------------------------------------------------------

fn parse(world: &str) -> Result<Scene, SceneError> {
    let src = format!(
        "WorldBegin\n{world}\nShape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0] \"integer indices\" [0 1 2]\n"
    );
    load_str(&src, "t.pbrt", Path::new("."))
}

#[test]
fn light_types_parse_with_pbrt_defaults() {
    let s = parse("LightSource \"point\"").unwrap();
    assert_eq!(s.lights, vec![LightDesc::Point { position: Vec3::ZERO, intensity: Rgb::ONE }]);
    let s = parse("Translate 1 2 3\nLightSource \"point\" \"point3 from\" [1 0 0] \"rgb I\" [1 2 3] \"float scale\" 2")
        .unwrap();
    assert_eq!(
        s.lights,
        vec![LightDesc::Point { position: Vec3::new(2.0, 2.0, 3.0), intensity: Rgb::new(2.0, 4.0, 6.0) }]
    );

    let s = parse("LightSource \"spot\"").unwrap();
    let LightDesc::Spot { position, direction, intensity, cos_falloff_start, cos_total_width } = s.lights[0].clone()
    else {
        panic!("{:?}", s.lights)
    };
    assert_eq!((position, direction, intensity), (Vec3::ZERO, Vec3::Z, Rgb::ONE));
    assert!((cos_total_width - 30f32.to_radians().cos()).abs() < 1e-6);
    assert!((cos_falloff_start - 25f32.to_radians().cos()).abs() < 1e-6);

    let s = parse("LightSource \"distant\" \"rgb L\" [2 2 2]").unwrap();
    assert_eq!(s.lights, vec![LightDesc::Distant { direction: -Vec3::Z, radiance: Rgb::splat(2.0) }]);
    let s = parse("LightSource \"distant\" \"point3 from\" [0 0 0] \"point3 to\" [1 0 0]").unwrap();
    assert_eq!(s.lights, vec![LightDesc::Distant { direction: -Vec3::X, radiance: Rgb::ONE }]);

    let s = parse("LightSource \"infinite\" \"rgb L\" [0.5 0.5 0.5] \"float scale\" 2").unwrap();
    assert_eq!(
        s.lights,
        vec![LightDesc::Infinite { radiance: Rgb::ONE, image: None, world_from_light: Mat4::IDENTITY }]
    );
    let s = parse("LightSource \"infinite\" \"float illuminance\" 3").unwrap();
    assert!(s.warnings.iter().any(|w| w.contains("illuminance")), "{:?}", s.warnings);
}

#[test]
fn unsupported_lights_fail_at_their_location() {
    for ty in ["goniometric", "projection"] {
        let e = parse(&format!("\n  LightSource \"{ty}\"")).unwrap_err().to_string();
        assert_eq!(e, format!("t.pbrt:3:3: light \"{ty}\" is not supported yet"));
    }
    let e = parse("LightSource \"laser\"").unwrap_err().to_string();
    assert!(e.starts_with("t.pbrt:2:1:") && e.contains("unknown light"), "{e}");
}

#[test]
fn missing_environment_map_is_a_located_error() {
    let e = parse("LightSource \"infinite\" \"string filename\" \"no-such-sky.exr\"").unwrap_err().to_string();
    assert!(e.starts_with("t.pbrt:2:") && e.contains("no-such-sky.exr"), "{e}");
}

#[test]
fn environment_maps_load_with_their_mapping() {
    let dir = tempfile::tempdir().unwrap();
    let wide = eclat::image::RgbImage::from_fn(8, 4, |x, y| Rgb::new(x as f32, y as f32, 1.0));
    let square = eclat::image::RgbImage::from_fn(4, 4, |x, _| Rgb::splat(x as f32));
    eclat::image::write_pfm(&dir.path().join("wide.pfm"), &wide).unwrap();
    eclat::image::write_exr(&dir.path().join("square.exr"), &square, &[], (0, 0), (4, 4)).unwrap();
    let scene_path = dir.path().join("s.pbrt");
    std::fs::write(
        &scene_path,
        "WorldBegin\nLightSource \"infinite\" \"string filename\" \"wide.pfm\" \"float scale\" 2\n\
         Rotate 90 1 0 0\nLightSource \"infinite\" \"string filename\" \"square.exr\"\n",
    )
    .unwrap();
    let s = load(&scene_path).unwrap();
    let LightDesc::Infinite { radiance, image: Some(im), .. } = &s.lights[0] else { panic!() };
    assert_eq!((*radiance, im.width, im.height, im.mapping), (Rgb::splat(2.0), 8, 4, EnvMapping::LatLong));
    assert_eq!(im.data, wide.data);
    let LightDesc::Infinite { image: Some(im), world_from_light, .. } = &s.lights[1] else { panic!() };
    assert_eq!(im.mapping, EnvMapping::EqualArea);
    assert!(world_from_light.abs_diff_eq(Mat4::from_rotation_x(90f32.to_radians()), 1e-6));
}

/// Samples per pixel of the many-lights test.
const SPP_MANY: u32 = 16;

/// 400 small down-facing emitters spread over a large floor: with the light
/// BVH each shading point mostly samples the emitters near it, with power
/// selection it picks any of them. Both are unbiased (same mean within 5σ),
/// the BVH with much less variance.
#[test]
fn light_bvh_matches_power_selection_with_lower_variance() {
    let mut emitters = TriangleMesh::default();
    for i in 0..20 {
        for j in 0..20 {
            let c = Vec3::new(-38.0 + 4.0 * i as f32, -38.0 + 4.0 * j as f32, 2.0);
            let b = emitters.positions.len() as u32;
            // Front faces -z: (b - a) × (c - a) points down.
            emitters.positions.extend([c, c + Vec3::new(0.0, 0.3, 0.0), c + Vec3::new(0.3, 0.0, 0.0)]);
            emitters.indices.push([b, b + 1, b + 2]);
        }
    }
    let render_with = |sampler: LightSamplerKind, seed: u64| {
        let mut s = plane_scene(Vec3::new(0.0, -70.0, 45.0), Vec3::ZERO, 32, SPP_MANY, vec![]);
        s.camera.fov_degrees = 60.0;
        s.sampler.seed = seed;
        s.integrator.kind = IntegratorKind::Direct;
        s.integrator.light_sampler = sampler;
        s.materials.push(NamedMaterial { name: "lamp".into(), material: Material::Diffuse { reflectance: Rgb::ZERO } });
        s.shapes.push(Shape::from_mesh(
            emitters.clone(),
            1,
            Some(AreaEmission { radiance: Rgb::splat(50.0), two_sided: false }),
            "lamps".into(),
        ));
        channel(&render_scene(&s).resolve(), 0)
    };
    let stats = |sampler| {
        let (a, b) = (render_with(sampler, 1), render_with(sampler, 2));
        let n = a.len() as f64;
        let mean = (a.iter().sum::<f64>() + b.iter().sum::<f64>()) / (2.0 * n);
        // Per-pixel variance from two independent renders: E[(a − b)²] = 2σ².
        let var = a.iter().zip(&b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / (2.0 * n);
        (mean, var, (var / (2.0 * n)).sqrt())
    };
    let (m_bvh, v_bvh, se_bvh) = stats(LightSamplerKind::Bvh);
    let (m_pow, v_pow, se_pow) = stats(LightSamplerKind::Power);
    eprintln!("bvh: mean {m_bvh:.5} var {v_bvh:.6}; power: mean {m_pow:.5} var {v_pow:.6}");
    let tol = 5.0 * (se_bvh * se_bvh + se_pow * se_pow).sqrt();
    assert!((m_bvh - m_pow).abs() < tol, "means differ: {m_bvh} vs {m_pow} (tol {tol})");
    assert!(v_bvh < 0.25 * v_pow, "light BVH variance {v_bvh} not well below power selection's {v_pow}");
}
