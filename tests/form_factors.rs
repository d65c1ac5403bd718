#![allow(clippy::needless_range_loop)]
//! Form factors against Howell's catalogue of closed forms
//! (C-11 parallel directly opposed rectangles, C-14 perpendicular rectangles
//! with a common edge, the general parallel-rectangle formula), plus
//! enclosure row sums, reciprocity, visibility and determinism.
//!
//! Tolerances are the accuracy targets of the methods at 8 elements per unit
//! length: analytic 0.5 %, quadrature 1 %, hemicube (256²) 3 %. The measured
//! errors are well inside them (see the `report` test, run with
//! `--ignored --nocapture`), but a method that is wrong by a factor, loses a
//! face of the hemicube, double-counts a horizon or leaks through an
//! occluder is off by far more.

mod common;
use common::furnace_scene;
use eclat::geometry::TriangleMesh;
use eclat::material::Material;
use eclat::math::{Mat4, Vec2, Vec3};
use eclat::radiosity::form_factor::{group_factor, point_to_polygon, shape_elements, FormFactorMethod, FormFactors};
use eclat::radiosity::solve::SparseRows;
use eclat::radiosity::{RadiosityMesh, RowSource, Subdivision};
use eclat::scene::*;
use eclat::spectrum::Rgb;
use std::f64::consts::PI;

const ANALYTIC: FormFactorMethod = FormFactorMethod::Analytic { visibility_rays: 16 };
const HEMICUBE: FormFactorMethod = FormFactorMethod::Hemicube { resolution: 256 };
const QUADRATURE: FormFactorMethod = FormFactorMethod::Quadrature { order: 3 };

/// The methods with the relative accuracy the tests hold them to.
///
/// * Analytic: the receiver side is exact (contour integral), so the only
///   error is the emitter's Gauss rule, chosen by distance to stay below
///   ~0.05 % (see `analytic::emitter_points`); the visibility estimate is
///   exact where pairs are wholly visible or hidden, as in these scenes.
/// * Quadrature: tensor Gauss rules of order 3 on pairs at least two
///   diameters apart (error `O((d/r)⁶)`), the exact inner integral on
///   touching sub-pairs: also below 0.05 %.
/// * Hemicube: the centroid rule on the emitter (`(h/c)²`-type error, 0.7 %
///   for 1/8-wide elements a quarter apart) plus pixel aliasing (≤ 0.7 %
///   per row at 256²): 1.5 %.
///
/// The targets of the design (0.5 %, 1 %, 3 %) are thus met with margin.
const METHODS: [(FormFactorMethod, f64); 3] = [(ANALYTIC, 5e-4), (QUADRATURE, 5e-4), (HEMICUBE, 0.015)];

// ---------------------------------------------------------------- closed forms

/// Howell C-11: parallel, directly opposed rectangles `a × b` at distance `c`.
fn c11(a: f64, b: f64, c: f64) -> f64 {
    let (x, y) = (a / c, b / c);
    let (x2, y2) = (x * x, y * y);
    2.0 / (PI * x * y)
        * ((((1.0 + x2) * (1.0 + y2)) / (1.0 + x2 + y2)).sqrt().ln()
            + x * (1.0 + y2).sqrt() * (x / (1.0 + y2).sqrt()).atan()
            + y * (1.0 + x2).sqrt() * (y / (1.0 + x2).sqrt()).atan()
            - x * x.atan()
            - y * y.atan())
}

/// Howell C-14: from rectangle 1 (width `w`) to the perpendicular rectangle 2
/// (height `h`) sharing an edge of length `l`.
fn c14(w: f64, h: f64, l: f64) -> f64 {
    let (w, h) = (w / l, h / l);
    let (w2, h2) = (w * w, h * h);
    let s = (w2 + h2).sqrt();
    let log = ((1.0 + w2) * (1.0 + h2) / (1.0 + w2 + h2)).ln()
        + w2 * (w2 * (1.0 + w2 + h2) / ((1.0 + w2) * (w2 + h2))).ln()
        + h2 * (h2 * (1.0 + h2 + w2) / ((1.0 + h2) * (h2 + w2))).ln();
    (w * (1.0 / w).atan() + h * (1.0 / h).atan() - s * (1.0 / s).atan() + 0.25 * log) / (PI * w)
}

/// Parallel rectangles in any position: `[x1,x2]×[y1,y2]` at `z = 0` to
/// `[ξ1,ξ2]×[η1,η2]` at `z = c` (Howell C-13's double sum of `G`).
fn parallel_general(x: [f64; 2], y: [f64; 2], xi: [f64; 2], eta: [f64; 2], c: f64) -> f64 {
    let g = |x: f64, y: f64, eta: f64, xi: f64| {
        let (u, v) = (x - xi, y - eta);
        let (su, sv) = ((u * u + c * c).sqrt(), (v * v + c * c).sqrt());
        (v * su * (v / su).atan() + u * sv * (u / sv).atan() - 0.5 * c * c * (u * u + v * v + c * c).ln()) / (2.0 * PI)
    };
    let mut sum = 0.0;
    for (i, &xv) in x.iter().enumerate() {
        for (j, &yv) in y.iter().enumerate() {
            for (k, &ev) in eta.iter().enumerate() {
                for (l, &xiv) in xi.iter().enumerate() {
                    let sign = if (i + j + k + l) % 2 == 0 { 1.0 } else { -1.0 };
                    sum += sign * g(xv, yv, ev, xiv);
                }
            }
        }
    }
    sum / ((x[1] - x[0]) * (y[1] - y[0]))
}

// ---------------------------------------------------------------- scenes

/// A one-sided quad (two triangles), corners counter-clockwise from the front.
fn quad(c: [Vec3; 4], name: &str) -> Shape {
    let mesh =
        TriangleMesh { positions: c.to_vec(), normals: vec![], uvs: vec![], indices: vec![[0, 1, 2], [0, 2, 3]] };
    Shape {
        mesh,
        material: 0,
        emission: None,
        origin: name.into(),
        surface: eclat::scene::Surface::Mesh,
        alpha: 1.0,
        alpha_texture: None,
    }
}

/// Axis-aligned rectangle `[x0,x1]×[y0,y1]` at height `z`, facing `+z` (up) or `−z`.
fn rect_z(x0: f32, x1: f32, y0: f32, y1: f32, z: f32, up: bool, name: &str) -> Shape {
    let (a, b, c, d) = (Vec3::new(x0, y0, z), Vec3::new(x1, y0, z), Vec3::new(x1, y1, z), Vec3::new(x0, y1, z));
    quad(if up { [a, b, c, d] } else { [a, d, c, b] }, name)
}

fn scene(shapes: Vec<Shape>) -> Scene {
    let mut s = furnace_scene(0.5, 0.0, 8, 1, 1, 1);
    s.shapes = shapes;
    s.materials =
        vec![NamedMaterial { name: "grey".into(), material: Material::Diffuse { reflectance: Rgb::splat(0.5) } }];
    s.camera = CameraDesc { world_from_camera: Mat4::IDENTITY, fov_degrees: 60.0 };
    s.film.filter = FilterDesc::Box { radius: Vec2::splat(0.5) };
    s
}

/// Elements of side `h` (square-ish, `1/h` per unit length exactly).
fn mesh(shapes: Vec<Shape>, h: f32) -> RadiosityMesh {
    RadiosityMesh::build(&scene(shapes), Subdivision::MaxArea(h * h * 1.0001)).expect("mesh")
}

/// Shape-to-shape factors `(F_{0→1}, F_{1→0})` and the areas.
fn factors(m: &RadiosityMesh, method: FormFactorMethod) -> (f64, f64, f64, f64) {
    let ff = FormFactors::new(m, method, 7);
    let (s, t) = (shape_elements(m, 0), shape_elements(m, 1));
    let area = |e: &[u32]| e.iter().map(|&i| m.elements[i as usize].area as f64).sum::<f64>();
    (group_factor(m, &ff, &s, &t), group_factor(m, &ff, &t, &s), area(&s), area(&t))
}

/// Parallel opposed `a × b` rectangles at distance `c` (shape 0 below, facing up).
fn parallel_scene(a: f32, b: f32, c: f32) -> Vec<Shape> {
    vec![rect_z(0.0, a, 0.0, b, 0.0, true, "S"), rect_z(0.0, a, 0.0, b, c, false, "T")]
}

/// Floor `[0,w]×[0,l]` (shape 0, up) and the wall `x = 0`, `z ∈ [0,h]` (shape 1, facing +x).
fn perpendicular_scene(w: f32, h: f32, l: f32) -> Vec<Shape> {
    let wall = [Vec3::ZERO, Vec3::new(0.0, l, 0.0), Vec3::new(0.0, l, h), Vec3::new(0.0, 0.0, h)];
    vec![rect_z(0.0, w, 0.0, l, 0.0, true, "floor"), quad(wall, "wall")]
}

fn check(label: &str, method: FormFactorMethod, tol: f64, got: f64, expected: f64) {
    let err = (got - expected).abs() / expected;
    assert!(
        err <= tol,
        "{label} {method:?}: {got:.6} vs {expected:.6} (error {:.3} %, tolerance {} %)",
        err * 100.0,
        tol * 100.0
    );
}

/// Checks `F_{S→T}` against `expected` and reciprocity `A_S F_ST = A_T F_TS`.
fn check_pair(label: &str, shapes: &[Shape], h: f32, expected: f64) {
    let m = mesh(shapes.to_vec(), h);
    for (method, tol) in METHODS {
        let (fst, fts, a_s, a_t) = factors(&m, method);
        check(label, method, tol, fst, expected);
        check(&format!("{label} reciprocity"), method, tol, a_t * fts, a_s * fst);
    }
}

// ---------------------------------------------------------------- tests

#[test]
fn closed_forms_are_consistent() {
    // Known values: unit squares at unit distance, unit squares at 90°.
    assert!((c11(1.0, 1.0, 1.0) - 0.19982).abs() < 1e-5);
    assert!((c14(1.0, 1.0, 1.0) - 0.20004).abs() < 1e-5);
    // The general formula reduces to C-11 when the rectangles are opposed.
    for (a, b, c) in [(1.0, 1.0, 1.0), (1.0, 2.0, 0.5), (3.0, 0.5, 2.0)] {
        let g = parallel_general([0.0, a], [0.0, b], [0.0, a], [0.0, b], c);
        assert!((g - c11(a, b, c)).abs() < 1e-12, "{g} vs {}", c11(a, b, c));
    }
}

#[test]
fn parallel_opposed_unit_squares() {
    for c in [0.25f32, 0.5, 1.0, 2.0] {
        check_pair(&format!("C-11 squares at {c}"), &parallel_scene(1.0, 1.0, c), 0.125, c11(1.0, 1.0, c as f64));
    }
}

#[test]
fn parallel_opposed_rectangles() {
    check_pair("C-11 1×2 at 1", &parallel_scene(1.0, 2.0, 1.0), 0.125, c11(1.0, 2.0, 1.0));
    check_pair("C-11 2×0.5 at 0.5", &parallel_scene(2.0, 0.5, 0.5), 0.125, c11(2.0, 0.5, 0.5));
}

#[test]
fn parallel_offset_rectangles() {
    // S = [0,1]², T = [0.5,2]×[0.25,1.25] one unit above.
    let shapes = vec![rect_z(0.0, 1.0, 0.0, 1.0, 0.0, true, "S"), rect_z(0.5, 2.0, 0.25, 1.25, 1.0, false, "T")];
    let expected = parallel_general([0.0, 1.0], [0.0, 1.0], [0.5, 2.0], [0.25, 1.25], 1.0);
    check_pair("C-13 offset", &shapes, 0.125, expected);
}

#[test]
fn perpendicular_rectangles_with_a_common_edge() {
    for (w, h, l) in [(1.0f32, 1.0f32, 1.0f32), (1.0, 2.0, 1.0), (2.0, 1.0, 1.0), (1.0, 1.0, 2.0), (0.5, 1.5, 1.0)] {
        let label = format!("C-14 w={w} h={h} l={l}");
        check_pair(&label, &perpendicular_scene(w, h, l), 0.125, c14(w as f64, h as f64, l as f64));
    }
}

#[test]
fn triangle_patches_match_quads() {
    // T (one unit above S, facing down) as two triangle shapes: triangle
    // elements (Duffy map, triangle rasterisation) must add up to C-11.
    let (a, b, c, d) =
        (Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(1.0, 1.0, 1.0), Vec3::new(0.0, 1.0, 1.0));
    let tri = |p: [Vec3; 3], name: &str| {
        let mesh = TriangleMesh { positions: p.to_vec(), normals: vec![], uvs: vec![], indices: vec![[0, 1, 2]] };
        Shape {
            mesh,
            material: 0,
            emission: None,
            origin: name.into(),
            surface: eclat::scene::Surface::Mesh,
            alpha: 1.0,
            alpha_texture: None,
        }
    };
    let shapes = vec![rect_z(0.0, 1.0, 0.0, 1.0, 0.0, true, "S"), tri([a, c, b], "T1"), tri([a, d, c], "T2")];
    let m = mesh(shapes, 0.125);
    assert!(m.patches[1..].iter().all(|p| p.n_corners == 3 && p.normal.z < -0.99));
    let s = shape_elements(&m, 0);
    let t: Vec<u32> = [1, 2].iter().flat_map(|&k| shape_elements(&m, k)).collect();
    let area: f64 = t.iter().map(|&i| m.elements[i as usize].area as f64).sum();
    let expected = c11(1.0, 1.0, 1.0);
    for (method, tol) in METHODS {
        let ff = FormFactors::new(&m, method, 5);
        check("triangles S→T", method, tol, group_factor(&m, &ff, &s, &t), expected);
        check("triangles T→S", method, tol, area * group_factor(&m, &ff, &t, &s), expected);
    }
}

/// Closed cube of six inward quads, 4 × 4 elements each: row sums, face-to-face
/// factors (C-11 / C-14 for 2 × 2 faces) and element reciprocity.
#[test]
fn enclosure_rows_sum_to_one_and_are_reciprocal() {
    let m =
        RadiosityMesh::build(&furnace_scene(0.5, 1.0, 8, 1, 1, 1), Subdivision::MaxArea(0.25 * 1.0001)).expect("mesh");
    assert_eq!((m.len(), m.patches.len()), (96, 6));
    for (method, tol) in METHODS {
        let ff = FormFactors::new(&m, method, 3);
        let rows = SparseRows::from_source(&ff);
        let mut dense = vec![vec![0.0f64; m.len()]; m.len()];
        for (i, d) in dense.iter_mut().enumerate() {
            let sum = rows.row_sum(i);
            // Every direction from every point of a closed cube meets a face.
            // The hemicube's sum is its table's, 1, up to rounding and the
            // odd pixel lost along a shared edge (one pixel ≤ 2e-5).
            let row_tol = if method == HEMICUBE { 1e-4 } else { tol };
            assert!((sum - 1.0).abs() <= row_tol, "{method:?}: row {i} sums to {sum}");
            for &(j, f) in &rows.entries[rows.offsets[i]..rows.offsets[i + 1]] {
                assert!(f > 0.0 && j as usize != i);
                d[j as usize] = f as f64;
            }
        }
        // Face to face (4 × 4 elements per face, 2 × 2 faces).
        for (p, pp) in m.patches.iter().enumerate() {
            for (q, pq) in m.patches.iter().enumerate() {
                let (from, to): (Vec<u32>, Vec<u32>) = (pp.elements.clone().collect(), pq.elements.clone().collect());
                let f = group_factor(&m, &rows, &from, &to);
                let dot = pp.normal.dot(pq.normal);
                if p == q {
                    assert_eq!(f, 0.0);
                } else if dot < -0.5 {
                    check(&format!("cube faces {p}→{q}"), method, tol, f, c11(2.0, 2.0, 2.0));
                } else {
                    check(&format!("cube faces {p}→{q}"), method, tol, f, c14(2.0, 2.0, 2.0));
                }
            }
        }
        // Reciprocity A_i F_ij = A_j F_ji, pair by pair for analytic and
        // quadrature. The hemicube evaluates F_{dA→Aⱼ} at the emitter's
        // centroid (plus pixel aliasing), which is not reciprocal for near
        // pairs (neighbours are off by ~25 %): its rows are held to the exact
        // centroid factors instead, and its mean asymmetry to theirs.
        let centroid = |i: usize, j: usize| {
            let (ei, ej) = (&m.elements[i], &m.elements[j]);
            if i == j {
                0.0
            } else {
                point_to_polygon(ei.center, ei.normal, ej.polygon())
            }
        };
        let asymmetry = |f: &dyn Fn(usize, usize) -> f64| {
            let (mut asym, mut total) = (0.0, 0.0);
            for i in 0..m.len() {
                for j in 0..i {
                    let (a, b) = (f(i, j) * m.elements[i].area as f64, f(j, i) * m.elements[j].area as f64);
                    asym += (a - b).abs();
                    total += a.max(b);
                }
            }
            asym / total
        };
        if method == HEMICUBE {
            for (i, d) in dense.iter().enumerate() {
                let l1: f64 = d.iter().enumerate().map(|(j, f)| (f - centroid(i, j)).abs()).sum();
                assert!(l1 <= tol, "hemicube row {i}: Σ|F - F_centroid| = {l1}");
            }
            let (h, c) = (asymmetry(&|i, j| dense[i][j]), asymmetry(&centroid));
            assert!(
                h <= c + tol,
                "hemicube mean reciprocity error {:.3} % (centroid rule: {:.3} %)",
                100.0 * h,
                100.0 * c
            );
        } else {
            for i in 0..m.len() {
                for j in 0..i {
                    let (a, b) = (dense[i][j] * m.elements[i].area as f64, dense[j][i] * m.elements[j].area as f64);
                    let err = (a - b).abs() / a.max(b).max(1e-30);
                    assert!(err <= tol, "{method:?}: A F({i},{j}) = {a} vs A F({j},{i}) = {b}");
                }
            }
        }
    }
}

#[test]
fn full_occluder_blocks_everything() {
    // A 3 × 3 plate halfway between two unit squares: no segment gets past it.
    let mut shapes = parallel_scene(1.0, 1.0, 1.0);
    shapes.push(rect_z(-1.0, 2.0, -1.0, 2.0, 0.5, false, "blocker"));
    let m = mesh(shapes, 0.125);
    for (method, _) in METHODS {
        let (fst, fts, ..) = factors(&m, method);
        assert!(fst < 1e-6 && fts < 1e-6, "{method:?}: {fst} {fts}");
    }
}

#[test]
fn half_occluder_blocks_half() {
    // A plate just above the left half of S (x < 0.5) hides it from T; by
    // symmetry the right half's factor is F_C11 and F_{S→T} = F_C11 / 2.
    let mut shapes = parallel_scene(1.0, 1.0, 1.0);
    shapes.push(rect_z(-0.5, 0.5, -0.5, 1.5, 1e-3, true, "blocker"));
    let m = mesh(shapes, 0.125);
    let expected = 0.5 * c11(1.0, 1.0, 1.0);
    for (method, tol) in METHODS {
        let (fst, _, _, _) = factors(&m, method);
        // At 1e-3 above S the plate's shadow edge is sharp only to within a
        // strip of 5e-4 (1e-3 × the largest slope 0.5) on each side of
        // x = 0.5: at most 0.1 % of a half's area changes sides.
        check("half occluder", method, tol + 0.001, fst, expected);
    }
}

#[test]
fn rows_do_not_depend_on_the_thread_count() {
    let mut shapes = parallel_scene(1.0, 1.0, 1.0);
    shapes.push(rect_z(0.2, 0.7, 0.1, 0.6, 0.5, false, "blocker"));
    let m = mesh(shapes, 0.25);
    for method in [ANALYTIC, HEMICUBE, QUADRATURE] {
        let ff = FormFactors::new(&m, method, 11);
        let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().expect("pool");
        let one = pool(1).install(|| SparseRows::from_source(&ff));
        let two = pool(2).install(|| SparseRows::from_source(&ff));
        assert_eq!(one.offsets, two.offsets, "{method:?}");
        assert!(one.entries.iter().zip(&two.entries).all(|(a, b)| a.0 == b.0 && a.1.to_bits() == b.1.to_bits()));
        // Same seed, new instance: identical; other seed: the jitter changes.
        let again = SparseRows::from_source(&FormFactors::new(&m, method, 11));
        assert_eq!(one.entries, again.entries);
        if method != QUADRATURE {
            let other = SparseRows::from_source(&FormFactors::new(&m, method, 12));
            assert_ne!(one.entries, other.entries, "{method:?} ignores the seed");
        }
    }
}

#[test]
fn degenerate_requests_are_harmless() {
    let m = mesh(parallel_scene(1.0, 1.0, 1.0), 0.5);
    for (method, _) in METHODS {
        let ff = FormFactors::new(&m, method, 1);
        assert_eq!(ff.len(), m.len());
        let mut row = vec![(9, 9.0)];
        ff.row(m.len() + 5, &mut row);
        assert!(row.is_empty());
        assert_eq!(group_factor(&m, &ff, &[], &[0, 1]), 0.0);
        assert_eq!(group_factor(&m, &ff, &[0, 1], &[]), 0.0);
        // Elements of one plane see nothing of each other.
        assert_eq!(group_factor(&m, &ff, &shape_elements(&m, 0), &shape_elements(&m, 0)), 0.0);
    }
}

/// Accuracy table and timing (run with `--ignored --nocapture`).
#[test]
#[ignore]
fn report() {
    let cases: Vec<(String, Vec<Shape>, f64)> = vec![
        ("C-11 1×1 c=0.25".into(), parallel_scene(1.0, 1.0, 0.25), c11(1.0, 1.0, 0.25)),
        ("C-11 1×1 c=0.5".into(), parallel_scene(1.0, 1.0, 0.5), c11(1.0, 1.0, 0.5)),
        ("C-11 1×1 c=1".into(), parallel_scene(1.0, 1.0, 1.0), c11(1.0, 1.0, 1.0)),
        ("C-11 1×1 c=2".into(), parallel_scene(1.0, 1.0, 2.0), c11(1.0, 1.0, 2.0)),
        ("C-11 1×2 c=1".into(), parallel_scene(1.0, 2.0, 1.0), c11(1.0, 2.0, 1.0)),
        (
            "C-13 offset".into(),
            vec![rect_z(0.0, 1.0, 0.0, 1.0, 0.0, true, "S"), rect_z(0.5, 2.0, 0.25, 1.25, 1.0, false, "T")],
            parallel_general([0.0, 1.0], [0.0, 1.0], [0.5, 2.0], [0.25, 1.25], 1.0),
        ),
        ("C-14 1,1,1".into(), perpendicular_scene(1.0, 1.0, 1.0), c14(1.0, 1.0, 1.0)),
        ("C-14 w1 h2 l1".into(), perpendicular_scene(1.0, 2.0, 1.0), c14(1.0, 2.0, 1.0)),
        ("C-14 w2 h1 l1".into(), perpendicular_scene(2.0, 1.0, 1.0), c14(2.0, 1.0, 1.0)),
        ("C-14 w1 h1 l2".into(), perpendicular_scene(1.0, 1.0, 2.0), c14(1.0, 1.0, 2.0)),
    ];
    println!("| case | exact | analytic | quadrature | hemicube |");
    for (label, shapes, exact) in cases {
        let m = mesh(shapes, 0.125);
        let errs: Vec<String> = [ANALYTIC, QUADRATURE, HEMICUBE]
            .iter()
            .map(|&me| {
                let (f, r, a, b) = factors(&m, me);
                format!("{:+.4} % (recip {:+.4} %)", (f / exact - 1.0) * 100.0, (b * r / (a * f) - 1.0) * 100.0)
            })
            .collect();
        println!("| {label} | {exact:.5} | {} |", errs.join(" | "));
    }
    let m = RadiosityMesh::build(&furnace_scene(0.5, 1.0, 8, 1, 1, 1), Subdivision::MaxArea(0.25 * 1.0001)).unwrap();
    for me in [ANALYTIC, QUADRATURE, HEMICUBE] {
        let rows = SparseRows::from_source(&FormFactors::new(&m, me, 3));
        let worst = (0..m.len()).map(|i| (rows.row_sum(i) - 1.0).abs()).fold(0.0, f64::max);
        // Element reciprocity by distance (centroids, in element diameters).
        let mut buckets = [0.0f64; 4];
        for i in 0..m.len() {
            for &(j, f) in &rows.entries[rows.offsets[i]..rows.offsets[i + 1]] {
                let j = j as usize;
                let back = rows.entries[rows.offsets[j]..rows.offsets[j + 1]]
                    .iter()
                    .find(|e| e.0 as usize == i)
                    .map_or(0.0, |e| e.1);
                let (a, b) = (f as f64 * m.elements[i].area as f64, back as f64 * m.elements[j].area as f64);
                let ratio = m.elements[i].center.distance(m.elements[j].center) / (0.5f32 * 2f32.sqrt());
                let k = if ratio < 1.0 {
                    0
                } else if ratio < 2.0 {
                    1
                } else if ratio < 4.0 {
                    2
                } else {
                    3
                };
                buckets[k] = buckets[k].max((a - b).abs() / a.max(b));
            }
        }
        println!("cube 4×4/face {me:?}: worst |row sum − 1| = {:.4} %, reciprocity by distance <1, <2, <4, ≥4 diameters: {:.3?} %", worst * 100.0, buckets.map(|b| b * 100.0));
    }
    // ~1k elements: 6 faces × 13 × 13.
    let m = RadiosityMesh::build(
        &furnace_scene(0.5, 1.0, 8, 1, 1, 1),
        Subdivision::MaxArea((2.0f32 / 13.0).powi(2) * 1.0001),
    )
    .unwrap();
    for me in [
        ANALYTIC,
        FormFactorMethod::Analytic { visibility_rays: 0 },
        QUADRATURE,
        FormFactorMethod::Quadrature { order: 2 },
        HEMICUBE,
        FormFactorMethod::Hemicube { resolution: 128 },
    ] {
        let ff = FormFactors::new(&m, me, 3);
        let mut row = Vec::new();
        let t0 = std::time::Instant::now();
        let k = 20;
        let mut worst = 0.0f64;
        for r in 0..k {
            let i = r * m.len() / k;
            ff.row(i, &mut row);
            worst = worst.max((row.iter().map(|e| e.1 as f64).sum::<f64>() - 1.0).abs());
        }
        let dt = t0.elapsed().as_secs_f64() / k as f64;
        println!(
            "{} elements {me:?}: {:.2} ms/row (1 thread), worst |row sum − 1| {:.3} %",
            m.len(),
            dt * 1e3,
            worst * 100.0
        );
    }
}
