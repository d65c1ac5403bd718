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
