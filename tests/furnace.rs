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
    check_rr(rho, le, max_depth, kind, sampler, eclat::scene::DEFAULT_RR_DEPTH, expected)
}

fn check_rr(rho: f32, le: f32, max_depth: u32, kind: IntegratorKind, sampler: SamplerKind, rr: u32, expected: f64) {
    let mut scene = furnace_scene(rho, le, 32, 16, max_depth, 2);
    scene.integrator.kind = kind;
    scene.integrator.rr_depth = rr;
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

/// Russian roulette is unbiased wherever it starts: from the first
/// scattering event, pbrt-v4's second, the default, or never within the
/// truncated depth (the series up to 6 reflections, and unbounded).
#[test]
fn path_roulette_start_keeps_the_series() {
    for rr in [0u32, 1, 5, 1000] {
        check_rr(0.7, 2.0, 6, IntegratorKind::Path, SamplerKind::Sobol, rr, series(0.7, 2.0, 6));
        check_rr(0.8, 1.0, 100_000, IntegratorKind::Path, SamplerKind::Independent, rr, 1.0 / (1.0 - 0.8));
    }
}

#[test]
fn direct_gives_two_terms() {
    for sampler in [SamplerKind::Sobol, SamplerKind::Independent] {
        check(0.6, 1.5, 5, IntegratorKind::Direct, sampler, series(0.6, 1.5, 1));
    }
}

/// Bidirectional path tracing: every strategy, including light vertices
/// splatted onto the film through the pinhole (t = 1), must add up to the
/// same series.
#[test]
fn bdpt_gives_the_series_unbounded_and_truncated() {
    for sampler in [SamplerKind::Sobol, SamplerKind::Independent] {
        check(0.6, 1.0, 100_000, IntegratorKind::Bdpt, sampler, 1.0 / (1.0 - 0.6));
        for k in [0u32, 1, 2, 4] {
            check(0.7, 2.0, k, IntegratorKind::Bdpt, sampler, series(0.7, 2.0, k));
        }
    }
}

/// The test must be able to fail: a wrong expectation (the series one term
/// short) is rejected.
#[test]
#[should_panic]
fn furnace_detects_a_missing_bounce() {
    check(0.7, 2.0, 3, IntegratorKind::Path, SamplerKind::Sobol, series(0.7, 2.0, 2));
}

/// An ideal mirror of reflectance 0.5 facing the camera reflects an emitter
/// behind the camera: every pixel is exactly 0.5·Le (path and direct).
#[test]
fn mirror_reflects_emitter_scaled_by_reflectance() {
    use eclat::geometry::TriangleMesh;
    use eclat::material::Material;
    use eclat::math::Vec3;
    use eclat::scene::{AreaEmission, NamedMaterial, Shape};
    use eclat::spectrum::Rgb;
    let quad = |z: f32, half: f32, facing_minus_z: bool| TriangleMesh {
        positions: vec![
            Vec3::new(-half, -half, z),
            Vec3::new(half, -half, z),
            Vec3::new(half, half, z),
            Vec3::new(-half, half, z),
        ],
        indices: if facing_minus_z { vec![[0, 2, 1], [0, 3, 2]] } else { vec![[0, 1, 2], [0, 2, 3]] },
        ..Default::default()
    };
    for kind in [IntegratorKind::Path, IntegratorKind::Direct] {
        let mut scene = furnace_scene(0.5, 1.0, 8, 4, 5, 1);
        scene.materials = vec![
            NamedMaterial { name: "mirror".into(), material: Material::Mirror { reflectance: Rgb::splat(0.5) } },
            NamedMaterial { name: "black".into(), material: Material::Diffuse { reflectance: Rgb::ZERO } },
        ];
        scene.shapes = vec![
            Shape {
                mesh: quad(2.0, 10.0, true),
                material: 0,
                emission: None,
                origin: "mirror".into(),
                surface: eclat::scene::Surface::Mesh,
                alpha: 1.0,
                alpha_texture: None,
            },
            Shape {
                mesh: quad(-2.0, 100.0, false),
                material: 1,
                emission: Some(AreaEmission { radiance: Rgb::new(3.0, 2.0, 1.0), two_sided: false }),
                origin: "light".into(),
                surface: eclat::scene::Surface::Mesh,
                alpha: 1.0,
                alpha_texture: None,
            },
        ];
        scene.camera.fov_degrees = 40.0;
        scene.integrator.kind = kind;
        let (film, _) = render(&scene, &RenderOptions::full(&scene), &NoProgress);
        for p in &film.resolve().data {
            assert!(
                (p.r - 1.5).abs() < 1e-4 && (p.g - 1.0).abs() < 1e-4 && (p.b - 0.5).abs() < 1e-4,
                "{kind:?}: {p:?}"
            );
        }
    }
}
