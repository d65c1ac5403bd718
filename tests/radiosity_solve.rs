//! Radiosity solvers against closed forms and against the path tracer.

mod common;
use common::*;
use eclat::geometry::Ray;
use eclat::integrator::{PathIntegrator, RayCounts, World};
use eclat::radiosity::form_factor::{FormFactorMethod, FormFactors};
use eclat::radiosity::solve::{solve, SparseRows};
use eclat::radiosity::{RadiosityMesh, SolveOptions, Solver, Subdivision};
use eclat::sampler::SampleStream;
use eclat::scene::{SamplerKind, Scene};
use eclat::spectrum::Rgb;

const SOLVERS: [Solver; 4] = [Solver::Jacobi, Solver::GaussSeidel, Solver::Southwell, Solver::Progressive];

fn solve_scene(
    scene: &Scene,
    sub: Subdivision,
    method: FormFactorMethod,
    solver: Solver,
    tol: f64,
) -> (RadiosityMesh, Vec<Rgb>, eclat::radiosity::Solution) {
    let mesh = RadiosityMesh::build(scene, sub).unwrap();
    let ff = FormFactors::new(&mesh, method, 1);
    let mut rows = SparseRows::from_source(&ff);
    rows.symmetrize(&mesh.elements.iter().map(|e| e.area).collect::<Vec<_>>());
    let opts = SolveOptions { solver, tolerance: tol, max_iterations: 1_000_000, overrelaxation: 1.0 };
    let sol = solve(&mesh, &rows, &opts, &mut |_, _| {});
    (mesh, sol.radiance.clone(), sol)
}

/// A closed uniform enclosure (every face emits E, reflectance ρ): B = E/(1−ρ) on every element.
#[test]
fn uniform_enclosure_is_e_over_one_minus_rho_for_every_solver() {
    let (rho, e) = (0.6f32, 1.0f32);
    let scene = furnace_scene(rho, e, 8, 1, 5, 1);
    let expected = e as f64 / (1.0 - rho as f64);
    for solver in SOLVERS {
        let (_, b, sol) = solve_scene(
            &scene,
            Subdivision::Elements(6 * 36),
            FormFactorMethod::Analytic { visibility_rays: 0 },
            solver,
            1e-6,
        );
        assert!(sol.converged, "{solver:?} did not converge");
        for (i, v) in b.iter().enumerate() {
            let rel = (v.g as f64 - expected).abs() / expected;
            assert!(rel < 0.005, "{solver:?} element {i}: {} vs {expected}", v.g);
        }
    }
}

/// Howell C-11 (parallel opposed unit squares at distance 1) and C-14
/// (perpendicular unit squares sharing an edge), the exact face factors of a unit cube.
fn cube_face_factors() -> (f64, f64) {
    let (x, y) = (1.0f64, 1.0f64);
    let (a, b) = (1.0 + x * x, 1.0 + y * y);
    let opposite = 2.0 / (std::f64::consts::PI * x * y)
        * ((a * b / (1.0 + x * x + y * y)).sqrt().ln()
            + x * b.sqrt() * (x / b.sqrt()).atan()
            + y * a.sqrt() * (y / a.sqrt()).atan()
            - x * x.atan()
            - y * y.atan());
    // Perpendicular with common edge: H = W = 1.
    let (h, w) = (1.0f64, 1.0f64);
    let t1 =
        w * (1.0 / w).atan() + h * (1.0 / h).atan() - (h * h + w * w).sqrt() * (1.0 / (h * h + w * w).sqrt()).atan();
    let p = (1.0 + w * w) * (1.0 + h * h) / (1.0 + w * w + h * h);
    let q = w * w * (1.0 + w * w + h * h) / ((1.0 + w * w) * (w * w + h * h));
    let r = h * h * (1.0 + h * h + w * w) / ((1.0 + h * h) * (h * h + w * w));
    let adjacent = (t1 + 0.25 * (p.ln() + w * w * q.ln() + h * h * r.ln())) / (std::f64::consts::PI * w);
    (opposite, adjacent)
}

/// A closed cube with only the floor emitting, one element per face: the
/// face radiosities solve the exact 6×6 system built from Howell's factors.
#[test]
fn floor_emitting_cube_matches_exact_six_by_six_solution() {
    let (fo, fa) = cube_face_factors();
    assert!((fo + 4.0 * fa - 1.0).abs() < 1e-4, "closed-form factors must sum to 1: {}", fo + 4.0 * fa);
    let rho = 0.5f64;
    // Faces: 0 floor (emits 1), 1 ceiling (opposite), 2..5 walls.
    // By symmetry: B_floor = 1 + ρ(fo B_c + 4 fa B_w), B_c = ρ(fo B_f + 4 fa B_w), B_w = ρ(fa B_f + fa B_c + fo B_w + 2 fa B_w).
    // Solve the 3×3 reduced system by fixed-point iteration (contraction, ρ < 1).
    let (mut bf, mut bc, mut bw) = (1.0f64, 0.0, 0.0);
    for _ in 0..10_000 {
        let nf = 1.0 + rho * (fo * bc + 4.0 * fa * bw);
        let nc = rho * (fo * bf + 4.0 * fa * bw);
        let nw = rho * (fa * bf + fa * bc + (fo + 2.0 * fa) * bw);
        (bf, bc, bw) = (nf, nc, nw);
    }
    let mut scene = furnace_scene(rho as f32, 0.0, 8, 1, 5, 1);
    // Floor = the -y face: emit only there.
    let floor = scene.shapes[0].clone();
    let mut walls = floor.clone();
    let mut ground = floor.clone();
    ground.mesh.indices.retain(|t| t.iter().all(|&k| (floor.mesh.positions[k as usize].y + 1.0).abs() < 1e-6));
    walls.mesh.indices.retain(|t| !t.iter().all(|&k| (floor.mesh.positions[k as usize].y + 1.0).abs() < 1e-6));
    ground.emission = Some(eclat::scene::AreaEmission { radiance: Rgb::splat(1.0), two_sided: false });
    walls.emission = None;
    scene.shapes = vec![ground, walls];
    // The hemicube measures factors from element centres (a point-to-area
    // approximation), so it is checked on a finer mesh in the next test.
    for method in [FormFactorMethod::Analytic { visibility_rays: 0 }, FormFactorMethod::Quadrature { order: 4 }] {
        let tol = match method {
            FormFactorMethod::Analytic { .. } => 0.005,
            _ => 0.01,
        };
        let (mesh, b, _) = solve_scene(&scene, Subdivision::MaxArea(4.0), method, Solver::GaussSeidel, 1e-9);
        assert_eq!(mesh.len(), 6, "one element per face");
        for (i, e) in mesh.elements.iter().enumerate() {
            let expected = if e.normal.y > 0.5 {
                bf
            } else if e.normal.y < -0.5 {
                bc
            } else {
                bw
            };
            let rel = (b[i].r as f64 - expected).abs() / expected;
            assert!(rel < tol, "{method:?} face {i} (n = {:?}): {} vs exact {expected}", e.normal, b[i].r);
        }
    }
}

/// Hemicube (res 256) and analytic factors on the same 6×6-per-face mesh of
/// the floor-emitting cube give the same element radiosities within 3 %.
#[test]
fn floor_emitting_cube_hemicube_agrees_with_analytic() {
    let mut scene = furnace_scene(0.5, 0.0, 8, 1, 5, 6);
    let cube = scene.shapes[0].clone();
    let on_floor = |t: &[u32; 3]| t.iter().all(|&k| (cube.mesh.positions[k as usize].y + 1.0).abs() < 1e-6);
    let mut ground = cube.clone();
    let mut walls = cube.clone();
    ground.mesh.indices.retain(|t| on_floor(t));
    walls.mesh.indices.retain(|t| !on_floor(t));
    ground.emission = Some(eclat::scene::AreaEmission { radiance: Rgb::splat(1.0), two_sided: false });
    walls.emission = None;
    scene.shapes = vec![ground, walls];
    let sub = Subdivision::MaxArea(4.0 / 36.0 + 1e-4);
    let (_, a, _) =
        solve_scene(&scene, sub, FormFactorMethod::Analytic { visibility_rays: 0 }, Solver::GaussSeidel, 1e-9);
    let (mesh, h, _) =
        solve_scene(&scene, sub, FormFactorMethod::Hemicube { resolution: 256 }, Solver::GaussSeidel, 1e-9);
    for i in 0..mesh.len() {
        let rel = (h[i].r - a[i].r).abs() / a[i].r;
        assert!(rel < 0.03, "element {i}: hemicube {} analytic {}", h[i].r, a[i].r);
    }
}

fn cornell() -> Scene {
    eclat::scene::builtin("cornell-box").unwrap().unwrap()
}

/// All four solvers reach the same B on the Cornell box; shooting's unshot energy falls monotonically.
#[test]
fn solvers_agree_and_shooting_is_monotone() {
    let scene = cornell();
    let mesh = RadiosityMesh::build(&scene, Subdivision::Elements(600)).unwrap();
    let ff = FormFactors::new(&mesh, FormFactorMethod::Analytic { visibility_rays: 4 }, 3);
    let mut rows = SparseRows::from_source(&ff);
    rows.symmetrize(&mesh.elements.iter().map(|e| e.area).collect::<Vec<_>>());
    let tol = 1e-5;
    let mut results = Vec::new();
    for solver in SOLVERS {
        let opts = SolveOptions { solver, tolerance: tol, max_iterations: 1_000_000, overrelaxation: 1.0 };
        let sol = solve(&mesh, &rows, &opts, &mut |_, _| {});
        assert!(sol.converged, "{solver:?}");
        if solver.is_shooting() {
            for w in sol.log.windows(2) {
                assert!(
                    w[1].residual <= w[0].residual * (1.0 + 1e-5),
                    "{solver:?}: unshot energy rose {} -> {}",
                    w[0].residual,
                    w[1].residual
                );
            }
        }
        results.push(sol.radiance);
    }
    // Residual tolerance 1e-5 of the emitted power bounds the solution error
    // by about tol/(1-ρmax); compare the area-weighted power difference.
    let total: f64 = mesh.elements.iter().zip(&results[0]).map(|(e, b)| e.area as f64 * b.average() as f64).sum();
    for (k, r) in results.iter().enumerate().skip(1) {
        let diff: f64 = mesh
            .elements
            .iter()
            .zip(r.iter().zip(&results[0]))
            .map(|(e, (a, b))| e.area as f64 * (a.average() - b.average()).abs() as f64)
            .sum();
        assert!(diff / total < 1e-3, "solver {:?} differs from Jacobi by {}", SOLVERS[k], diff / total);
    }
}

/// Mean outgoing radiance of each Cornell box surface: radiosity (fine mesh)
/// versus the path tracer, which estimates L(x, n) at uniformly sampled
/// surface points (unbiased; standard error from the samples).
#[test]
fn cornell_box_radiosity_agrees_with_path_tracer_per_surface() {
    let scene = cornell();
    let (mesh, b, _) = solve_scene(
        &scene,
        Subdivision::Elements(3000),
        FormFactorMethod::Analytic { visibility_rays: 8 },
        Solver::GaussSeidel,
        1e-5,
    );
    let world = World::new(&scene);
    let pt = PathIntegrator { max_depth: 65, rr_depth: eclat::scene::DEFAULT_RR_DEPTH };
    for (si, shape) in scene.shapes.iter().enumerate() {
        if shape.emission.is_some() {
            continue;
        }
        // Radiosity: area-weighted mean over the shape's elements.
        let (mut sum, mut area) = (0.0f64, 0.0f64);
        for (e, v) in mesh.elements.iter().zip(&b) {
            if mesh.patches[e.patch as usize].shape as usize == si {
                sum += e.area as f64 * v.average() as f64;
                area += e.area as f64;
            }
        }
        let rad = sum / area;
        // Path tracer: area-uniform points on the shape's radiosity elements
        // (whose normals give the side that faces the scene).
        let elems: Vec<&eclat::radiosity::Element> =
            mesh.elements.iter().filter(|e| mesh.patches[e.patch as usize].shape as usize == si).collect();
        let total: f32 = elems.iter().map(|e| e.area).sum();
        let n = 20_000u32;
        let mut vals = Vec::with_capacity(n as usize);
        let mut counts = RayCounts::default();
        for k in 0..n {
            let mut st = SampleStream::new(SamplerKind::Independent, 11, si as u64, k);
            st.set_dimension(200);
            let mut u = st.next_1d() * total;
            let mut t = 0;
            while t + 1 < elems.len() && u >= elems[t].area {
                u -= elems[t].area;
                t += 1;
            }
            let e = elems[t];
            let p = e.point_at(st.next_1d(), st.next_1d());
            let nrm = e.normal;
            // Look at p from just in front of it, straight down the normal.
            let ray = Ray::new(p + nrm * 1e-3, -nrm);
            st.set_dimension(0);
            let l = pt.li(&world, ray, &mut st, &mut [], &mut counts);
            vals.push(l.average() as f64);
        }
        let (mean, se) = mean_and_stderr(&vals);
        let rel = (rad - mean).abs() / mean;
        eprintln!("shape {si}: radiosity {rad:.5} path {mean:.5} ± {se:.5} ({:+.2} %)", 100.0 * (rad - mean) / mean);
        // 3 % (discretisation) plus 4σ of the path-traced estimate.
        assert!((rad - mean).abs() <= 0.03 * mean + 4.0 * se, "shape {si}: {rel}");
    }
}

/// The radiosity image of the shared Cornell box from its camera against
/// Tungsten's path-traced reference: per-channel means within 2 %.
#[test]
fn cornell_box_radiosity_image_matches_tungsten_means() {
    let (Some(scene_path), Some(reference)) =
        (shared("cornell-box/scene-v4.pbrt"), shared("cornell-box/TungstenRender.exr"))
    else {
        eprintln!("skipped: shared scenes not present");
        return;
    };
    let mut scene = eclat::scene::load(&scene_path).unwrap();
    scene.film.xresolution = 128;
    scene.film.yresolution = 128;
    let (mesh, b, _) = solve_scene(
        &scene,
        Subdivision::Elements(1500),
        FormFactorMethod::Hemicube { resolution: 128 },
        Solver::Progressive,
        1e-4,
    );
    let v = eclat::radiosity::interpolate::vertex_radiance(&mesh, &b);
    let view = eclat::radiosity::display::SolutionView::new(&mesh, &b, &v);
    let img = eclat::radiosity::display::render_solution(&scene, &view, false, 4).resolve();
    let reference = eclat::image::read_exr_rgb(&reference).unwrap().downsample_box(8);
    let (m, r) = (img.mean(), reference.mean());
    let rel_mse = eclat::image::relative_mse(&img, &reference);
    eprintln!("radiosity image means {m:?} vs Tungsten {r:?}, relative MSE {rel_mse:.4}");
    for c in 0..3 {
        assert!((m[c] - r[c]).abs() < 0.02 * r[c], "channel {c}: {} vs {}", m[c], r[c]);
    }
}
