//! Furnace tests: inside a closed diffuse enclosure of reflectance ρ whose
//! walls all emit Le, the radiance everywhere is the Neumann series
//! `Le Σ ρⁿ` — `Le/(1−ρ)` unbounded, `Le(1−ρᵏ⁺¹)/(1−ρ)` with at most k
//! reflections. Tolerances are 5 standard errors of the image mean (estimated
//! from the pixel spread, pixels being independent estimates).

mod common;
use common::*;
use eclat::render::{render, NoProgress, RenderOptions};
use eclat::scene::{IntegratorKind, SamplerKind};

fn check(rho: f32, le: f32, max_depth: u32, kind: IntegratorKind, sampler: SamplerKind, expected: f64) {
    let mut scene = furnace_scene(rho, le, 32, 16, max_depth, 2);
    scene.integrator.kind = kind;
    scene.sampler.kind = sampler;
    let (film, _) = render(&scene, &RenderOptions::full(&scene), &NoProgress);
    let img = film.resolve();
    for c in 0..3 {
        let v: Vec<f64> = img.data.iter().map(|p| p.to_array()[c] as f64).collect();
        let (mean, se) = mean_and_stderr(&v);
        // 5σ plus f32 round-off of the accumulation.
        let tol = 5.0 * se + 1e-5 * expected;
        assert!(
            (mean - expected).abs() <= tol,
            "{kind:?}/{sampler:?} rho={rho} depth={max_depth}: mean {mean} expected {expected} (tol {tol}, se {se})"
        );
    }
}

fn series(rho: f64, le: f64, k: u32) -> f64 {
    le * (1.0 - rho.powi(k as i32 + 1)) / (1.0 - rho)
}

#[test]
fn path_unbounded_depth_gives_le_over_one_minus_rho() {
    for sampler in [SamplerKind::Sobol, SamplerKind::Independent] {
        for rho in [0.5f32, 0.8] {
            check(rho, 1.0, 100_000, IntegratorKind::Path, sampler, 1.0 / (1.0 - rho as f64));
        }
    }
}

#[test]
fn path_with_maxdepth_k_gives_truncated_series() {
    for sampler in [SamplerKind::Sobol, SamplerKind::Independent] {
        for k in [0u32, 1, 2, 5] {
            check(0.7, 2.0, k, IntegratorKind::Path, sampler, series(0.7, 2.0, k));
        }
    }
}

#[test]
fn direct_gives_two_terms() {
    for sampler in [SamplerKind::Sobol, SamplerKind::Independent] {
        check(0.6, 1.5, 5, IntegratorKind::Direct, sampler, series(0.6, 1.5, 1));
    }
}

/// The test must be able to fail: a wrong expectation (the series one term
/// short) is rejected.
#[test]
#[should_panic]
fn furnace_detects_a_missing_bounce() {
    check(0.7, 2.0, 3, IntegratorKind::Path, SamplerKind::Sobol, series(0.7, 2.0, 2));
}
