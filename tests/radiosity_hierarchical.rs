//! Hierarchical radiosity against the closed forms the classical solver is
//! checked with, against the classical solver itself, and for determinism.

mod common;
use common::*;
use eclat::radiosity::form_factor::{FormFactorMethod, FormFactors};
use eclat::radiosity::hierarchical::{solve_hierarchical, HierarchicalOptions, HierarchicalSolution};
use eclat::radiosity::solve::{solve, SparseRows};
use eclat::radiosity::{RadiosityMesh, SolveOptions, Solver, Subdivision};
use eclat::scene::Scene;
use eclat::spectrum::Rgb;

fn hierarchical(scene: &Scene, opts: &HierarchicalOptions) -> HierarchicalSolution {
    let patches = RadiosityMesh::build(scene, Subdivision::MaxArea(f32::MAX)).unwrap();
    solve_hierarchical(&patches, opts, &mut |_, _| {}).unwrap()
}

/// Uniform enclosure: B = E/(1−ρ) on every leaf, after refinement.
#[test]
fn uniform_enclosure_is_e_over_one_minus_rho() {
    let (rho, e) = (0.6f32, 1.0f32);
    let scene = furnace_scene(rho, e, 8, 1, 5, 1);
    let opts = HierarchicalOptions { bf_epsilon: 0.003, min_area: 0.01, tolerance: 1e-7, ..Default::default() };
    let sol = hierarchical(&scene, &opts);
    let (mesh, b) = sol.leaf_mesh();
    assert!(mesh.len() > 12, "the solve must refine ({} leaves)", mesh.len());
    let expected = e as f64 / (1.0 - rho as f64);
    for (i, v) in b.iter().enumerate() {
        let rel = (v.g as f64 - expected).abs() / expected;
        assert!(rel < 0.005, "leaf {i}: {} vs {expected}", v.g);
    }
}

/// Floor-emitting cube: per-face means of the hierarchical solution agree
/// with a fine classical solution (analytic factors, 12×12 per face).
#[test]
fn floor_emitting_cube_matches_classical() {
    let mut scene = furnace_scene(0.5, 0.0, 8, 1, 5, 1);
    let floor = scene.shapes[0].clone();
    let is_floor = |t: &[u32; 3]| t.iter().all(|&k| (floor.mesh.positions[k as usize].y + 1.0).abs() < 1e-6);
    let (mut ground, mut walls) = (floor.clone(), floor.clone());
    ground.mesh.indices.retain(is_floor);
    walls.mesh.indices.retain(|t| !is_floor(t));
    ground.emission = Some(eclat::scene::AreaEmission { radiance: Rgb::splat(1.0), two_sided: false });
    walls.emission = None;
    scene.shapes = vec![ground, walls];
    let opts = HierarchicalOptions { bf_epsilon: 0.001, min_area: 1e-3, tolerance: 1e-7, ..Default::default() };
    let sol = hierarchical(&scene, &opts);
    let (hm, hb) = sol.leaf_mesh();
    let fine = RadiosityMesh::build(&scene, Subdivision::Elements(6 * 144)).unwrap();
    let ff = FormFactors::new(&fine, FormFactorMethod::Analytic { visibility_rays: 0 }, 1);
    let rows = SparseRows::from_source(&ff);
    let so =
        SolveOptions { solver: Solver::GaussSeidel, tolerance: 1e-8, max_iterations: 100_000, overrelaxation: 1.0 };
    let cb = solve(&fine, &rows, &so, &mut |_, _| {}).radiance;
    // Compare per face (by normal).
    let face_means = |mesh: &RadiosityMesh, b: &[Rgb]| {
        let mut acc = [(0.0f64, 0.0f64); 3]; // floor, ceiling, walls
        for (e, v) in mesh.elements.iter().zip(b) {
            let k = if e.normal.y > 0.5 {
                0
            } else if e.normal.y < -0.5 {
                1
            } else {
                2
            };
            acc[k].0 += e.area as f64 * v.r as f64;
            acc[k].1 += e.area as f64;
        }
        acc.map(|(a, w)| a / w)
    };
    let (h, c) = (face_means(&hm, &hb), face_means(&fine, &cb));
    eprintln!("hierarchical {h:?} ({} leaves, {} links), classical {c:?}", hm.len(), sol.links.len());
    for k in 0..3 {
        assert!((h[k] - c[k]).abs() < 0.01 * c[k], "face group {k}: {} vs {}", h[k], c[k]);
    }
}

fn cornell() -> Scene {
    eclat::scene::builtin("cornell-box").expect("built-in").expect("loads")
}

/// Same input, same solution, any thread count.
#[test]
fn hierarchical_is_deterministic_across_thread_counts() {
    let scene = cornell();
    let opts = HierarchicalOptions { bf_epsilon: 0.1, min_area: 1e-3, ..Default::default() };
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| hierarchical(&scene, &opts))
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.links, b.links);
    assert!(a.radiance == b.radiance);
}

fn per_shape(mesh: &RadiosityMesh, b: &[Rgb], shapes: usize) -> Vec<f64> {
    let mut sum = vec![(0.0f64, 0.0f64); shapes];
    for (e, v) in mesh.elements.iter().zip(b) {
        let s = &mut sum[mesh.patches[e.patch as usize].shape as usize];
        s.0 += e.area as f64 * v.average() as f64;
        s.1 += e.area as f64;
    }
    sum.iter().map(|(a, w)| if *w > 0.0 { a / w } else { 0.0 }).collect()
}

/// Cornell box: hierarchical radiosity (ε = 0.01) against classical
/// radiosity on a uniform 3000-element mesh (analytic factors, 8 shadow rays
/// per pair, reciprocity enforced), per-surface mean radiance within the
/// issue's 2 % (measured: 1.9 % worst, the ceiling; the classical mesh itself
/// moves by under 0.4 % from 3000 to 6000 elements). Without the per-receiver
/// error budget the ceiling was 2.6 % dark.
#[test]
fn cornell_box_hierarchical_agrees_with_classical() {
    let scene = cornell();
    let mesh = RadiosityMesh::build(&scene, Subdivision::Elements(3000)).unwrap();
    let ff = FormFactors::new(&mesh, FormFactorMethod::Analytic { visibility_rays: 8 }, 1);
    let mut rows = SparseRows::from_source(&ff);
    rows.symmetrize(&mesh.elements.iter().map(|e| e.area).collect::<Vec<_>>());
    let so =
        SolveOptions { solver: Solver::GaussSeidel, tolerance: 1e-5, max_iterations: 100_000, overrelaxation: 1.0 };
    let cb = solve(&mesh, &rows, &so, &mut |_, _| {}).radiance;
    let c = per_shape(&mesh, &cb, scene.shapes.len());
    let opts = HierarchicalOptions { bf_epsilon: 0.01, min_area: 1e-4, tolerance: 1e-5, ..Default::default() };
    let sol = hierarchical(&scene, &opts);
    let (hm, hb) = sol.leaf_mesh();
    let h = per_shape(&hm, &hb, scene.shapes.len());
    eprintln!("{} leaves, {} links, {} passes", hm.len(), sol.links.len(), sol.log.len());
    for (s, (a, b)) in h.iter().zip(&c).enumerate() {
        eprintln!("shape {s}: hierarchical {a:.5} classical {b:.5} ({:+.2} %)", 100.0 * (a - b) / b);
        if scene.shapes[s].emission.is_none() {
            assert!((a - b).abs() <= 0.02 * b, "shape {s}: {a} vs {b}");
        }
    }
}

/// A 10 × 4 × 10 room lit by a ceiling light, with `n` floating cubes of
/// side 0.12 on a jittered grid (one shape per cube), as pbrt-v4 text: the
/// clustering scale scene of `bench/hr_scale.py`, generated the same way.
fn cube_room(n: usize) -> Scene {
    cube_room_as(n, false)
}

/// [`cube_room`], the cubes as instances of one object when `instanced`.
fn cube_room_as(n: usize, instanced: bool) -> Scene {
    let mut s = String::from("WorldBegin\nMaterial \"diffuse\" \"rgb reflectance\" [ 0.7 0.7 0.7 ]\n");
    let quad = |p: [[f32; 3]; 4]| {
        let pts: Vec<String> = p.iter().map(|v| format!("{} {} {}", v[0], v[1], v[2])).collect();
        format!("Shape \"trianglemesh\" \"point3 P\" [ {} ] \"integer indices\" [ 0 1 2 0 2 3 ]\n", pts.join(" "))
    };
    let (w, h, d) = (10.0f32, 4.0f32, 10.0f32);
    s += &quad([[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, 0.0, d], [0.0, 0.0, d]]);
    s += &quad([[0.0, h, 0.0], [0.0, h, d], [w, h, d], [w, h, 0.0]]);
    s += &quad([[0.0, 0.0, 0.0], [0.0, 0.0, d], [0.0, h, d], [0.0, h, 0.0]]);
    s += &quad([[w, 0.0, 0.0], [w, h, 0.0], [w, h, d], [w, 0.0, d]]);
    s += &quad([[0.0, 0.0, d], [w, 0.0, d], [w, h, d], [0.0, h, d]]);
    s += &quad([[0.0, 0.0, 0.0], [0.0, h, 0.0], [w, h, 0.0], [w, 0.0, 0.0]]);
    s += "AttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [ 20 20 20 ]\n";
    s += &quad([[4.0, h - 0.01, 4.0], [6.0, h - 0.01, 4.0], [6.0, h - 0.01, 6.0], [4.0, h - 0.01, 6.0]]);
    s += "AttributeEnd\n";
    let k = (1..).find(|&k: &usize| k * k * (k / 2 + 1) >= n).unwrap();
    let (sx, sy, sz) = ((w - 1.0) / k as f32, (h - 0.9) / (k / 2 + 1) as f32, (d - 1.0) / k as f32);
    let mut rng = 0x1234_5678_9abc_def0u64;
    let mut next = || {
        rng = eclat::sampler::mix64(rng);
        (rng >> 40) as f32 / (1u64 << 24) as f32
    };
    const CUBE: &str = "[ 0 2 3 0 3 1 4 5 7 4 7 6 0 1 5 0 5 4 2 6 7 2 7 3 0 4 6 0 6 2 1 3 7 1 7 5 ]";
    let a = 0.12f32;
    let corners = |x: f32, y: f32, z: f32| -> String {
        let v: Vec<String> = (0..8)
            .map(|c| {
                let (dx, dy, dz) = ((c >> 2) & 1, (c >> 1) & 1, c & 1);
                format!("{} {} {}", x + dx as f32 * a, y + dy as f32 * a, z + dz as f32 * a)
            })
            .collect();
        v.join(" ")
    };
    if instanced {
        s += &format!(
            "ObjectBegin \"cube\"\nShape \"trianglemesh\" \"point3 P\" [ {} ] \"integer indices\" {CUBE}\nObjectEnd\n",
            corners(0.0, 0.0, 0.0)
        );
    }
    let mut placed = 0;
    'outer: for i in 0..k {
        for j in 0..k / 2 + 1 {
            for l in 0..k {
                if placed == n {
                    break 'outer;
                }
                placed += 1;
                let x = 0.5 + (i as f32 + 0.1 + 0.5 * next()) * sx;
                let y = 0.3 + (j as f32 + 0.1 + 0.4 * next()) * sy;
                let z = 0.5 + (l as f32 + 0.1 + 0.5 * next()) * sz;
                if instanced {
                    s += &format!("AttributeBegin Translate {x} {y} {z} ObjectInstance \"cube\" AttributeEnd\n");
                } else {
                    s += &format!(
                        "Shape \"trianglemesh\" \"point3 P\" [ {} ] \"integer indices\" {CUBE}\n",
                        corners(x, y, z)
                    );
                }
            }
        }
    }
    eclat::scene::load_str(&s, "room.pbrt", std::path::Path::new(".")).unwrap_or_else(|e| panic!("{e}"))
}

/// Area-weighted mean radiance of the room's walls (shapes 0–5) and of all
/// cubes (shapes after the light).
fn room_means(mesh: &RadiosityMesh, b: &[Rgb]) -> (f64, f64) {
    let (mut room, mut cubes) = ((0.0f64, 0.0f64), (0.0f64, 0.0f64));
    for (e, v) in mesh.elements.iter().zip(b) {
        let shape = mesh.patches[e.patch as usize].shape;
        let acc = if shape < 6 {
            &mut room
        } else if shape > 6 {
            &mut cubes
        } else {
            continue;
        };
        acc.0 += e.area as f64 * v.average() as f64;
        acc.1 += e.area as f64;
    }
    (room.0 / room.1, cubes.0 / cubes.1)
}

/// Clustering changes how links start, not the answer: on the Cornell box
/// the clustered solve matches the unclustered one per surface, and in a
/// room of 40 cubes (247 patches) it matches on walls and cubes while the
/// first pass needs several times fewer links.
#[test]
fn clustering_agrees_with_unclustered_and_links_less() {
    let scene = cornell();
    let opts = HierarchicalOptions { bf_epsilon: 0.03, min_area: 1e-3, tolerance: 1e-6, ..Default::default() };
    let plain = hierarchical(&scene, &opts);
    let clustered = hierarchical(&scene, &HierarchicalOptions { clustering: true, ..opts });
    assert!(clustered.hierarchy.clusters.clusters.len() > 1);
    let (pm, pb) = plain.leaf_mesh();
    let (cm, cb) = clustered.leaf_mesh();
    let (p, c) = (per_shape(&pm, &pb, scene.shapes.len()), per_shape(&cm, &cb, scene.shapes.len()));
    for (s, (a, b)) in c.iter().zip(&p).enumerate() {
        eprintln!("cornell shape {s}: clustered {a:.5} plain {b:.5} ({:+.2} %)", 100.0 * (a - b) / b);
        assert!((a - b).abs() <= 0.01 * b, "shape {s}: {a} vs {b}");
    }

    let room = cube_room(40);
    let opts = HierarchicalOptions { bf_epsilon: 0.05, min_area: 2e-3, tolerance: 1e-6, ..Default::default() };
    let plain = hierarchical(&room, &opts);
    let clustered = hierarchical(&room, &HierarchicalOptions { clustering: true, ..opts });
    let (p, c) = (room_means(&plain.leaf_mesh().0, &plain.leaf_mesh().1), {
        let (m, b) = clustered.leaf_mesh();
        room_means(&m, &b)
    });
    let first = |s: &HierarchicalSolution| s.log[1.min(s.log.len() - 1)].links;
    eprintln!(
        "room: plain walls {:.5} cubes {:.5}, {} links after pass 1; clustered walls {:.5} cubes {:.5}, {} links ({} with clusters)",
        p.0,
        p.1,
        first(&plain),
        c.0,
        c.1,
        first(&clustered),
        clustered.cluster_link_count()
    );
    assert!((c.0 - p.0).abs() <= 0.01 * p.0, "walls: {} vs {}", c.0, p.0);
    assert!((c.1 - p.1).abs() <= 0.02 * p.1, "cubes: {} vs {}", c.1, p.1);
    assert!(clustered.cluster_link_count() > 0);
    assert!(3 * first(&clustered) < first(&plain), "clustering must cut the initial links");
}

/// Clustered initial linking grows about as s log s: from 100 to 800 cubes
/// (s × 8) the links after the first pass grow far less than the 64× of all
/// pairs.
#[test]
fn clustered_initial_linking_is_subquadratic() {
    let opts = HierarchicalOptions {
        bf_epsilon: 0.05,
        min_area: 2e-3,
        max_refinements: 1,
        clustering: true,
        ..Default::default()
    };
    let links = |n: usize| {
        let sol = hierarchical(&cube_room(n), &opts);
        (sol.hierarchy.roots, sol.log[1].links)
    };
    let ((s1, l1), (s2, l2)) = (links(100), links(800));
    let (rs, rl) = (s2 as f64 / s1 as f64, l2 as f64 / l1 as f64);
    eprintln!("s {s1} -> {s2} (x{rs:.1}): links after pass 1 {l1} -> {l2} (x{rl:.1})");
    // s log s predicts rs · log(s2)/log(s1) ≈ 11; allow twice that, far
    // below the quadratic 64.
    assert!(rl < 2.0 * rs * (s2 as f64).ln() / (s1 as f64).ln(), "x{rl:.1}");
}

/// Clustering is deterministic across thread counts too.
#[test]
fn clustered_solve_is_deterministic_across_thread_counts() {
    let scene = cube_room(30);
    let opts = HierarchicalOptions { bf_epsilon: 0.1, min_area: 5e-3, clustering: true, ..Default::default() };
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| hierarchical(&scene, &opts))
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.links, b.links);
    assert!(a.radiance == b.radiance && a.cluster_radiance == b.cluster_radiance);
}

/// The uniform enclosure with clustering: B = E/(1−ρ) on every leaf.
#[test]
fn clustered_uniform_enclosure_is_e_over_one_minus_rho() {
    let (rho, e) = (0.6f32, 1.0f32);
    let scene = furnace_scene(rho, e, 8, 1, 5, 1);
    let opts = HierarchicalOptions {
        bf_epsilon: 0.003,
        min_area: 0.01,
        tolerance: 1e-7,
        clustering: true,
        ..Default::default()
    };
    let sol = hierarchical(&scene, &opts);
    let (_, b) = sol.leaf_mesh();
    let expected = e as f64 / (1.0 - rho as f64);
    for (i, v) in b.iter().enumerate() {
        let rel = (v.g as f64 - expected).abs() / expected;
        assert!(rel < 0.005, "leaf {i}: {} vs {expected}", v.g);
    }
}

/// Instanced radiosity: cubes placed as instances of one object give the
/// same solution as the same cubes written out, with radiance per instance
/// (each patch knows its instance), while the shadow rays go through the
/// shared object BVH: the occluders take a fraction of the memory.
#[test]
fn instanced_radiosity_matches_copies_with_shared_geometry() {
    use eclat::radiosity::hierarchical::{solve_hierarchical_in, Occluders, PatchOccluders, SceneOccluders};
    let opts = HierarchicalOptions { bf_epsilon: 0.05, min_area: 2e-3, clustering: true, ..Default::default() };
    let copies = cube_room_as(200, false);
    let instanced = cube_room_as(200, true);
    assert_eq!(instanced.instances.len(), 200);
    let (pc, pi) = (
        RadiosityMesh::build(&copies, Subdivision::MaxArea(f32::MAX)).unwrap(),
        RadiosityMesh::build(&instanced, Subdivision::MaxArea(f32::MAX)).unwrap(),
    );
    assert_eq!(pc.patches.len(), pi.patches.len());
    let per_instance = pi.patches.iter().filter(|p| p.instance != eclat::radiosity::NO_INSTANCE).count();
    assert_eq!(per_instance, 200 * 6, "six faces per instance");
    let (oc, oi) = (PatchOccluders::new(&pc), SceneOccluders::new(&instanced));
    let a = solve_hierarchical_in(&pc, &oc, &opts, &mut |_, _| {}).unwrap();
    let b = solve_hierarchical_in(&pi, &oi, &opts, &mut |_, _| {}).unwrap();
    let ((ma, ba), (mb, bb)) = (a.leaf_mesh(), b.leaf_mesh());
    let (ra, rb) = (room_means(&ma, &ba), room_means(&mb, &bb));
    eprintln!(
        "copies: walls {:.5} cubes {:.5}, occluders {} B; instanced: walls {:.5} cubes {:.5}, occluders {} B",
        ra.0,
        ra.1,
        oc.memory_bytes(),
        rb.0,
        rb.1,
        oi.memory_bytes()
    );
    assert!((ra.0 - rb.0).abs() <= 0.005 * ra.0 && (ra.1 - rb.1).abs() <= 0.01 * ra.1);
    // Instances differ in light: the cubes' radiances are not all equal.
    let cube_b: Vec<f32> = mb
        .elements
        .iter()
        .zip(&bb)
        .filter(|(e, _)| mb.patches[e.patch as usize].instance != eclat::radiosity::NO_INSTANCE)
        .map(|(_, v)| v.average())
        .collect();
    let (lo, hi) = cube_b.iter().fold((f32::MAX, 0.0f32), |(l, h), &v| (l.min(v), h.max(v)));
    assert!(hi > 2.0 * lo, "per-instance radiance: {lo} .. {hi}");
    assert!(2 * oi.memory_bytes() < oc.memory_bytes(), "{} vs {}", oi.memory_bytes(), oc.memory_bytes());
}
