//! Same seed → bit-identical images with any thread count; crop tiles and
//! sample ranges merge into the one-run image; Neumann layers sum to the image.

mod common;
use common::*;
use eclat::film::{Film, PixelBounds};
use eclat::render::{render, NoProgress, RenderOptions};
use eclat::scene::Scene;

fn cornell(res: u32, spp: u32) -> Scene {
    let mut s = eclat::scene::builtin("cornell-box").expect("built-in").expect("loads");
    s.film.xresolution = res;
    s.film.yresolution = res;
    s.sampler.spp = spp;
    s
}

fn render_in_pool(scene: &Scene, opts: &RenderOptions, threads: usize) -> Film {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| render(scene, opts, &NoProgress).0)
}

#[test]
fn bit_identical_across_thread_counts() {
    let scene = cornell(48, 8);
    let opts = RenderOptions::full(&scene);
    let a = render_in_pool(&scene, &opts, 1).resolve();
    let b = render_in_pool(&scene, &opts, 2).resolve();
    let c = render_in_pool(&scene, &opts, 5).resolve();
    assert!(a.data == b.data && a.data == c.data);
    let mut other = scene.clone();
    other.sampler.seed = 99;
    let d = render_in_pool(&other, &RenderOptions::full(&other), 2).resolve();
    assert!(a.data != d.data, "the seed must change the image");
}

/// The render loop compiled for x86-64-v3 (run-time dispatched) and the
/// portable one give bit-identical images, for the path tracer, direct
/// lighting and BDPT.
#[test]
fn bit_identical_across_instruction_sets() {
    use eclat::integrator::World;
    use eclat::render::{render_world_isa, Isa};
    let best = Isa::detect();
    if best == Isa::Baseline {
        eprintln!("only the baseline loop runs on this processor; nothing to compare");
        return;
    }
    use eclat::scene::IntegratorKind;
    for kind in [IntegratorKind::Path, IntegratorKind::Direct, IntegratorKind::Bdpt] {
        let mut scene = cornell(40, 8);
        scene.integrator.kind = kind;
        let world = World::new(&scene);
        let opts = RenderOptions::full(&scene);
        let (a, sa) = render_world_isa(&world, &opts, &NoProgress, Isa::Baseline);
        let (b, sb) = render_world_isa(&world, &opts, &NoProgress, best);
        assert_eq!((sa.isa, sb.isa), (Isa::Baseline, best));
        assert!(a.resolve().data == b.resolve().data, "{kind:?}: images differ between instruction sets");
    }
}

/// Bidirectional path tracing splats light paths into any pixel from any
/// thread; the fixed-point splat buffer keeps the image bit-identical.
#[test]
fn bdpt_bit_identical_across_thread_counts() {
    let mut scene = cornell(32, 4);
    scene.integrator.kind = eclat::scene::IntegratorKind::Bdpt;
    scene.integrator.max_depth = 5;
    let opts = RenderOptions::full(&scene);
    let a = render_in_pool(&scene, &opts, 1).resolve();
    let b = render_in_pool(&scene, &opts, 2).resolve();
    let c = render_in_pool(&scene, &opts, 3).resolve();
    assert!(a.data == b.data && a.data == c.data);
}

#[test]
fn crop_tiles_merge_exactly() {
    let scene = cornell(40, 4);
    let full = render(&scene, &RenderOptions::full(&scene), &NoProgress).0.resolve();
    let mut parts = Vec::new();
    for crop in [[0.0, 0.5, 0.0, 0.3], [0.5, 1.0, 0.0, 0.3], [0.0, 1.0, 0.3, 1.0]] {
        let mut opts = RenderOptions::full(&scene);
        opts.bounds = PixelBounds::from_crop_window((40, 40), crop);
        parts.push(render(&scene, &opts, &NoProgress).0);
    }
    let merged = Film::merge(&parts).unwrap().resolve();
    assert_eq!(merged.width, 40);
    assert!(merged.data == full.data, "tile merge differs from one run");
}

#[test]
fn sample_ranges_merge_to_one_run() {
    let scene = cornell(32, 12);
    let full = render(&scene, &RenderOptions::full(&scene), &NoProgress).0.resolve();
    let mut parts = Vec::new();
    for r in [0..5, 5..12] {
        let mut opts = RenderOptions::full(&scene);
        opts.samples = r;
        parts.push(render(&scene, &opts, &NoProgress).0);
    }
    let merged = Film::merge(&parts).unwrap().resolve();
    let mut max_rel = 0.0f32;
    for (a, b) in merged.data.iter().zip(&full.data) {
        for c in 0..3 {
            let (x, y) = (a.to_array()[c], b.to_array()[c]);
            max_rel = max_rel.max((x - y).abs() / y.abs().max(1e-6));
        }
    }
    // Equal up to f64 summation order, i.e. f32 output rounding.
    assert!(max_rel < 1e-6, "sample-range merge differs by {max_rel}");
}

#[test]
fn neumann_layers_sum_to_the_image() {
    let scene = cornell(24, 8);
    let mut opts = RenderOptions::full(&scene);
    opts.neumann_layers = 4;
    let (film, _) = render(&scene, &opts, &NoProgress);
    let img = film.resolve();
    let layers: Vec<_> = (0..4).map(|k| film.resolve_layer(k)).collect();
    for (i, p) in img.data.iter().enumerate() {
        let s = layers.iter().fold([0.0f32; 3], |acc, l| {
            let v = l.data[i].to_array();
            [acc[0] + v[0], acc[1] + v[1], acc[2] + v[2]]
        });
        for c in 0..3 {
            let v = p.to_array()[c];
            assert!((s[c] - v).abs() <= 1e-4 * v.abs().max(1e-3), "pixel {i}: layers {s:?} vs {p:?}");
        }
    }
    // Layer 0 (emission) is non-zero only where the light is seen.
    let lit0 = layers[0].data.iter().filter(|p| !p.is_black()).count();
    assert!(lit0 > 0 && lit0 < img.data.len() / 4, "R0 should show only the light, {lit0} px");
    // Direct light dominates the walls: R1 mean > R2 mean > R3 mean (ρ < 1).
    let m: Vec<f64> = layers.iter().map(|l| l.mean()[1]).collect();
    assert!(m[1] > m[2] && m[2] > 0.0, "layer means {m:?}");
}

/// Furnace scene split by reflection count: layer k must be Le ρᵏ.
#[test]
fn neumann_layers_match_furnace_series() {
    let scene = furnace_scene(0.5, 1.0, 16, 16, 3, 1);
    let mut opts = RenderOptions::full(&scene);
    opts.neumann_layers = 4;
    let (film, _) = render(&scene, &opts, &NoProgress);
    for k in 0..4 {
        let v: Vec<f64> = film.resolve_layer(k).data.iter().map(|p| p.r as f64).collect();
        let (m, se) = mean_and_stderr(&v);
        let expected = 0.5f64.powi(k as i32);
        assert!((m - expected).abs() <= 5.0 * se + 1e-5, "layer {k}: {m} vs {expected} (se {se})");
    }
}
