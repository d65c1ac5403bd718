//! The path tracer's lane kernel (eight paths at a time in SIMD lanes) gives
//! the image of the one-path loop bit for bit, on every kind of light, with
//! and without shading normals, with either sampler and roulette setting;
//! and it runs exactly on the scenes it supports.

use eclat::integrator::World;
use eclat::render::{render_world_isa, Isa, NoProgress, RenderOptions};
use eclat::scene::{load_str, Scene};
use std::path::Path;

/// A closed-on-five-sides room with two boxes, every kind of light, a black
/// wall, a mesh with shading normals and one without.
const ROOM: &str = r#"
LookAt 0 1 3.2  0 1 0  0 1 0
Camera "perspective" "float fov" 50
Sampler "SAMPLER" "integer pixelsamples" SPP
Integrator "path" "integer maxdepth" MAXDEPTH "integer rrdepth" RRDEPTH
Film "rgb" "integer xresolution" 24 "integer yresolution" 20
WorldBegin
OTHER_LIGHTS
Material "diffuse" "rgb reflectance" [0.7 0.7 0.7]
Shape "trianglemesh" "integer indices" [0 1 2 0 2 3]
    "point3 P" [-1 0 -1  1 0 -1  1 0 1  -1 0 1]
    "normal N" [0 1 0  0.1 1 0  0 1 0.1  -0.1 1 0]
Shape "trianglemesh" "integer indices" [0 1 2 0 2 3]
    "point3 P" [-1 2 -1  -1 2 1  1 2 1  1 2 -1]
Material "diffuse" "rgb reflectance" [0.1 0.6 0.2]
Shape "trianglemesh" "integer indices" [0 1 2 0 2 3]
    "point3 P" [-1 0 -1  -1 2 -1  1 2 -1  1 0 -1]
Material "diffuse" "rgb reflectance" [0 0 0]
Shape "trianglemesh" "integer indices" [0 1 2 0 2 3]
    "point3 P" [-1 0 -1  -1 0 1  -1 2 1  -1 2 -1]
Material "diffuse" "rgb reflectance" [0.8 0.3 0.2]
Shape "trianglemesh" "integer indices" [0 1 2 0 2 3  4 5 6 4 6 7  0 4 7 0 7 3]
    "point3 P" [-0.3 0 -0.3  0.3 0 -0.3  0.3 0.6 -0.3  -0.3 0.6 -0.3
                -0.3 0 0.3  0.3 0 0.3  0.3 0.6 0.3  -0.3 0.6 0.3]
"#;

/// Lights other than area lights.
const OTHER_LIGHTS: &str = r#"
LightSource "point" "point3 from" [0.5 1.7 0.5] "rgb I" [0.8 0.6 0.4]
LightSource "spot" "point3 from" [-0.6 1.9 0.2] "point3 to" [0 0 0] "float coneangle" 40 "rgb I" [1 1 2]
LightSource "distant" "point3 from" [1 3 2] "point3 to" [0 0 0] "rgb L" [0.2 0.2 0.2]
LightSource "infinite" "rgb L" [0.05 0.1 0.2]
"#;

/// A one-sided square lamp under the ceiling (one parallelogram light).
const LAMP: &str = r#"
AttributeBegin
AreaLightSource "diffuse" "rgb L" [6 5 4]
Shape "trianglemesh" "integer indices" [0 1 2 0 2 3]
    "point3 P" [-0.3 1.99 -0.3  0.3 1.99 -0.3  0.3 1.99 0.3  -0.3 1.99 0.3]
AttributeEnd
"#;

/// A two-sided triangle light standing in the room.
const TRIANGLE_LAMP: &str = r#"
AttributeBegin
AreaLightSource "diffuse" "rgb L" [1 2 3] "bool twosided" true
Shape "trianglemesh" "integer indices" [0 1 2]
    "point3 P" [0.9 0.2 -0.9  0.9 1.2 -0.9  0.9 0.7 0.4]
AttributeEnd
"#;

fn room(sampler: &str, max_depth: u32, rr_depth: u32, extra: &str) -> Scene {
    room_lit(sampler, max_depth, rr_depth, &format!("{LAMP}{TRIANGLE_LAMP}{extra}"), OTHER_LIGHTS)
}

fn room_lit(sampler: &str, max_depth: u32, rr_depth: u32, extra: &str, other_lights: &str) -> Scene {
    room_spp(sampler, 6, max_depth, rr_depth, extra, other_lights)
}

fn room_spp(sampler: &str, spp: u32, max_depth: u32, rr_depth: u32, extra: &str, other_lights: &str) -> Scene {
    let src = ROOM
        .replace("SPP", &spp.to_string())
        .replace("OTHER_LIGHTS", other_lights)
        .replace("SAMPLER", sampler)
        .replace("MAXDEPTH", &max_depth.to_string())
        .replace("RRDEPTH", &rr_depth.to_string())
        + extra;
    load_str(&src, "room.pbrt", Path::new(".")).expect("room loads")
}

/// Renders `scene` with the lane kernel on and off; the images must be the
/// same bit for bit and the kernel must have run where it can.
fn lanes_match_paths(scene: &Scene, what: &str) {
    if Isa::detect() != Isa::X86_64V3 {
        eprintln!("no x86-64-v3: the lane kernel does not run here");
        return;
    }
    let world = World::new(scene);
    assert!(world.supports_lanes(), "{what}: the lane kernel should support this scene");
    let on = RenderOptions::full(scene);
    let off = RenderOptions { lanes: false, ..on.clone() };
    let (a, sa) = render_world_isa(&world, &on, &NoProgress, Isa::X86_64V3);
    let (b, sb) = render_world_isa(&world, &off, &NoProgress, Isa::X86_64V3);
    assert!(sa.lanes && !sb.lanes, "{what}: lanes {} / {}", sa.lanes, sb.lanes);
    assert_eq!(sa.rays, sb.rays, "{what}: ray counts differ");
    let (a, b) = (a.resolve(), b.resolve());
    let bits = |c: &eclat::spectrum::Rgb| [c.r.to_bits(), c.g.to_bits(), c.b.to_bits()];
    let differing = a.data.iter().zip(&b.data).filter(|(x, y)| bits(x) != bits(y)).count();
    assert_eq!(differing, 0, "{what}: {differing} values differ between the lane kernel and one path at a time");
    assert!(a.data.iter().any(|v| v.max_component() > 0.0), "{what}: black image");
}

#[test]
fn lane_kernel_is_bit_identical_on_every_light_kind() {
    for (sampler, max_depth, rr_depth) in
        [("sobol", 5, 3), ("sobol", 65, 1), ("independent", 7, 0), ("sobol", 1, 3), ("sobol", 0, 3)]
    {
        let scene = room(sampler, max_depth, rr_depth, "");
        lanes_match_paths(&scene, &format!("room, {sampler}, maxdepth {max_depth}, rrdepth {rr_depth}"));
    }
}

#[test]
fn lane_kernel_is_bit_identical_with_a_single_area_light() {
    // One light: chosen with probability 1, sampled without a per-lane choice.
    for (lamp, what) in [(LAMP, "one parallelogram lamp"), (TRIANGLE_LAMP, "one two-sided triangle")] {
        for (max_depth, rr_depth) in [(5, 3), (65, 1)] {
            let scene = room_lit("sobol", max_depth, rr_depth, lamp, "");
            lanes_match_paths(&scene, &format!("room, {what}, maxdepth {max_depth}, rrdepth {rr_depth}"));
        }
    }
}

#[test]
fn lane_kernel_keeps_the_sample_order_beyond_its_ring() {
    // 24 pixels × 64 samples per row is more than the 1 024 finished samples
    // the row loop's ring holds, so it wraps around; without roulette some
    // paths outlive many others. (A unit test in `render` fills the ring.)
    let mut scene = room_spp("sobol", 64, 40, 40, &format!("{LAMP}{TRIANGLE_LAMP}"), "");
    scene.film.yresolution = 3;
    lanes_match_paths(&scene, "room, 64 spp, maxdepth 40, no roulette");
}

#[test]
fn lane_kernel_is_bit_identical_on_a_large_mesh() {
    // A bumpy floor of 2 × 200² triangles: a tree of more than 4 MiB, whose
    // traversal prefetches (`Bvh::intersect_lane`'s out-of-line copy).
    let n = 200;
    let (mut p, mut idx) = (String::new(), String::new());
    for j in 0..=n {
        for i in 0..=n {
            let (x, z) = (-1.0 + 2.0 * i as f32 / n as f32, -1.0 + 2.0 * j as f32 / n as f32);
            p += &format!("{x} {} {z} ", 0.05 * ((7.0 * x).sin() * (5.0 * z).cos()) + 0.05);
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i;
            idx += &format!("{a} {} {} {a} {} {} ", a + 1, a + n + 2, a + n + 2, a + n + 1);
        }
    }
    let floor = format!("Shape \"trianglemesh\" \"integer indices\" [{idx}] \"point3 P\" [{p}]\n");
    let scene = room_lit("sobol", 5, 3, &format!("{LAMP}{floor}"), "");
    lanes_match_paths(&scene, "room with an 80 000-triangle floor");
}

#[test]
fn lane_kernel_is_bit_identical_on_the_cornell_boxes() {
    let mut builtin = eclat::scene::builtin("cornell-box").expect("built-in").expect("loads");
    (builtin.film.xresolution, builtin.film.yresolution, builtin.sampler.spp) = (40, 40, 8);
    lanes_match_paths(&builtin, "built-in Cornell box");
    // The shared scene has shading normals and a parallelogram lamp.
    if let Some(path) = common_shared("cornell-box/scene-v4.pbrt") {
        let mut s = eclat::scene::load(&path).expect("shared Cornell box loads");
        (s.film.xresolution, s.film.yresolution, s.sampler.spp, s.integrator.max_depth) = (32, 32, 8, 7);
        lanes_match_paths(&s, "shared Cornell box");
    }
}

/// The shared scenes folder beside the checkout, when it is there.
fn common_shared(rel: &str) -> Option<std::path::PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes").join(rel);
    p.exists().then_some(p)
}

#[test]
fn lane_kernel_runs_only_where_it_is_exact() {
    // A mirror, a sphere, a textured material or an interface each take the
    // scene off the lane kernel; the render still works, one path at a time.
    let unsupported = [
        "Material \"conductor\"\nShape \"trianglemesh\" \"integer indices\" [0 1 2] \"point3 P\" [0 0 0 0.1 0 0 0 0.1 0]\n",
        "Shape \"sphere\" \"float radius\" 0.1\n",
        "Texture \"c\" \"spectrum\" \"checkerboard\"\nMaterial \"diffuse\" \"texture reflectance\" \"c\"\n\
         Shape \"trianglemesh\" \"integer indices\" [0 1 2] \"point3 P\" [0 0 0 0.1 0 0 0 0.1 0]\n",
        "Material \"interface\"\nShape \"trianglemesh\" \"integer indices\" [0 1 2] \"point3 P\" [0 0 0 0.1 0 0 0 0.1 0]\n",
    ];
    for extra in unsupported {
        let scene = room("sobol", 5, 3, extra);
        let world = World::new(&scene);
        assert!(!world.supports_lanes(), "should not run lanes with:\n{extra}");
        let (film, stats) = render_world_isa(&world, &RenderOptions::full(&scene), &NoProgress, Isa::detect());
        assert!(!stats.lanes);
        assert!(film.resolve().data.iter().all(|v| v.r.is_finite() && v.g.is_finite() && v.b.is_finite()));
    }
    // Direct lighting and Neumann layers keep the one-path loop too.
    let mut scene = room("sobol", 5, 3, "");
    let world = World::new(&scene);
    let layered = RenderOptions { neumann_layers: 3, ..RenderOptions::full(&scene) };
    assert!(!render_world_isa(&world, &layered, &NoProgress, Isa::detect()).1.lanes);
    scene.integrator.kind = eclat::scene::IntegratorKind::Direct;
    let world = World::new(&scene);
    assert!(!render_world_isa(&world, &RenderOptions::full(&scene), &NoProgress, Isa::detect()).1.lanes);
}
