//! The shared Cornell box against Tungsten's converged render
//! (`../shared/scenes/cornell-box/TungstenRender.exr`, 1024², linear),
//! compared at 256² after box-downsampling the reference.

mod common;
use common::*;
use eclat::image::{read_exr_rgb, relative_mse, RgbImage};
use eclat::render::{render, NoProgress, RenderOptions};

fn render_cornell(spp: u32) -> RgbImage {
    let path = shared("cornell-box/scene-v4.pbrt").expect("shared scene");
    let mut scene = eclat::scene::load(&path).expect("scene loads");
    scene.film.xresolution = 256;
    scene.film.yresolution = 256;
    scene.sampler.spp = spp;
    // The reference is compared after a 4× box downsample, i.e. a box pixel
    // filter; the scene's triangle filter would blur edges and leave a
    // constant error floor that hides the convergence we want to see.
    scene.film.filter = eclat::scene::FilterDesc::Box { radius: eclat::math::Vec2::splat(0.5) };
    let (film, _) = render(&scene, &RenderOptions::full(&scene), &NoProgress);
    film.resolve()
}

#[test]
fn cornell_box_matches_tungsten() {
    let Some(reference) = shared("cornell-box/TungstenRender.exr") else {
        eprintln!("skipped: shared scenes not present");
        return;
    };
    let reference = read_exr_rgb(&reference).expect("reference").downsample_box(4);
    let low = render_cornell(8);
    let high = render_cornell(64);
    let m_ref = reference.mean();
    let m = high.mean();
    for c in 0..3 {
        let rel = (m[c] - m_ref[c]).abs() / m_ref[c];
        eprintln!(
            "channel {c}: eclat {:.5} tungsten {:.5} ({:+.2} %)",
            m[c],
            m_ref[c],
            100.0 * (m[c] - m_ref[c]) / m_ref[c]
        );
        assert!(rel < 0.02, "channel {c} mean off by {:.2} %", 100.0 * rel);
    }
    let e_low = relative_mse(&low, &reference);
    let e_high = relative_mse(&high, &reference);
    eprintln!("relative MSE: 8 spp {e_low:.5}, 64 spp {e_high:.5}");
    // 8× the samples cut the (variance-dominated) error ~8×; require 4×.
    assert!(e_high < 0.25 * e_low, "relMSE did not fall: {e_low} -> {e_high}");
}

fn render_veach(spp: u32) -> RgbImage {
    let path = shared("veach-bidir/scene-v4.pbrt").expect("shared scene");
    let mut scene = eclat::scene::load(&path).expect("scene loads");
    assert_eq!(scene.integrator.kind, eclat::scene::IntegratorKind::Bdpt, "the scene asks for bdpt");
    scene.film.xresolution = 64;
    scene.film.yresolution = 64;
    scene.sampler.spp = spp;
    scene.film.filter = eclat::scene::FilterDesc::Box { radius: eclat::math::Vec2::splat(0.5) };
    let (film, _) = render(&scene, &RenderOptions::full(&scene), &NoProgress);
    film.resolve()
}

/// Veach's bidirectional test scene (lights hidden in lamps, a glass egg):
/// the scene's own integrator, bidirectional path tracing, against
/// Tungsten's converged render, at 64² (reference box-downsampled 16×).
#[test]
fn veach_bidir_matches_tungsten() {
    let Some(reference) = shared("veach-bidir/TungstenRender.exr") else {
        eprintln!("skipped: shared scenes not present");
        return;
    };
    let reference = read_exr_rgb(&reference).expect("reference").downsample_box(16);
    let low = render_veach(2);
    let high = render_veach(16);
    let m_ref = reference.mean();
    let m = high.mean();
    for c in 0..3 {
        let rel = (m[c] - m_ref[c]) / m_ref[c];
        eprintln!("channel {c}: eclat {:.5} tungsten {:.5} ({:+.2} %)", m[c], m_ref[c], 100.0 * rel);
        assert!(rel.abs() < 0.03, "channel {c} mean off by {:.2} %", 100.0 * rel);
    }
    let e_low = relative_mse(&low, &reference);
    let e_high = relative_mse(&high, &reference);
    eprintln!("relative MSE: 2 spp {e_low:.5}, 16 spp {e_high:.5}");
    // 8× the samples: the variance part falls 8×; a small systematic part
    // (≈ 0.02, the +1 % red bias) remains. Require a 2× drop.
    assert!(e_high < 0.5 * e_low, "relMSE did not fall: {e_low} -> {e_high}");
}
