//! Eclat's `Bvh` against Embree 3 on the same triangles and rays
//! (`--features embree`): rays/s of both kernels, single-threaded, timed in
//! interleaved passes (median of [`PASSES`]), build time and memory, and an
//! agreement check of the answers.

use eclat::accel::{Bvh, EmbreeIsa, EmbreeOptions, EmbreeScene, Hit, LeafLayout};
use eclat::geometry::{intersect_triangle, Ray};
use eclat::math::Vec3;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Timed passes over the ray set per kernel (the median is reported).
const PASSES: usize = 9;

/// A timed kernel: one pass over all rays, returning the number of hits.
type Pass<'a> = Box<dyn Fn(&[Ray]) -> u32 + 'a>;

/// Median rays/s of each kernel, the kernels' passes interleaved so that a
/// noisy neighbour slows them all alike.
fn rays_per_s(rays: &[Ray], kernels: &[Pass]) -> Vec<f64> {
    let mut times = vec![Vec::with_capacity(PASSES); kernels.len()];
    for pass in 0..=PASSES {
        for (k, f) in kernels.iter().enumerate() {
            let start = Instant::now();
            black_box(f(black_box(rays)));
            // The first round only warms the caches up.
            if pass > 0 {
                times[k].push(start.elapsed().as_secs_f64());
            }
        }
    }
    times
        .into_iter()
        .map(|mut t| {
            t.sort_by(f64::total_cmp);
            rays.len() as f64 / t[t.len() / 2]
        })
        .collect()
}

/// Shortest of three runs of `f`, in milliseconds.
fn best_ms<T>(mut f: impl FnMut() -> (T, Duration)) -> (T, f64) {
    let mut best = f();
    for _ in 0..2 {
        let r = f();
        if r.1 < best.1 {
            best = r;
        }
    }
    (best.0, best.1.as_secs_f64() * 1e3)
}

/// Eclat build on a rayon pool of `threads` threads.
fn eclat_build_ms(tris: &[[Vec3; 3]], threads: usize) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("rayon pool");
    best_ms(|| {
        let start = Instant::now();
        let bvh = pool.install(|| Bvh::build(tris));
        let t = start.elapsed();
        drop(bvh);
        ((), t)
    })
    .1
}

/// Embree scene commit with `options`; the scene of the fastest run.
fn embree_build(tris: &[[Vec3; 3]], options: EmbreeOptions) -> (EmbreeScene, f64) {
    best_ms(|| {
        let em = EmbreeScene::with_options(tris, options).expect("Embree scene");
        let t = em.build_time();
        (em, t)
    })
}

/// Disagreements between two kernels' answers on the same rays.
#[derive(Default)]
struct Agreement {
    eclat_hits: usize,
    embree_hits: usize,
    /// Rays that one kernel hits and the other misses.
    hit_miss: usize,
    /// Rays both hit, at distances differing by more than float tolerance
    /// (`1e-4 t + 1e-6 |o|`: a few ulps of the hit point's coordinates).
    distance: usize,
    /// Rays both hit at the same distance, on different triangles (shared
    /// edges and vertices).
    prim: usize,
    /// Largest relative distance difference among the rays both hit.
    max_rel: f32,
    /// The most frequent (Eclat, Embree) triangle pairs of `prim`.
    prim_pairs: Vec<((u32, u32), usize)>,
    /// Any-hit queries answered differently.
    occluded: usize,
    /// The first few distance mismatches: ray index, both hits.
    examples: Vec<(usize, Hit, Hit)>,
}

fn agreement(bvh: &Bvh, em: &EmbreeScene, rays: &[Ray], t_max: f32) -> Agreement {
    let mut a = Agreement::default();
    let mut pairs = std::collections::HashMap::new();
    for (i, r) in rays.iter().enumerate() {
        let (x, y): (Option<Hit>, Option<Hit>) = (bvh.intersect(r, f32::INFINITY), em.intersect(r, f32::INFINITY));
        a.eclat_hits += x.is_some() as usize;
        a.embree_hits += y.is_some() as usize;
        match (x, y) {
            (Some(x), Some(y)) => {
                let dt = (x.t - y.t).abs();
                a.max_rel = a.max_rel.max(dt / x.t);
                if dt > 1e-4 * x.t + 1e-6 * r.o.abs().max_element().max(1.0) {
                    a.distance += 1;
                    if a.examples.len() < 3 {
                        a.examples.push((i, x, y));
                    }
                } else if x.prim != y.prim {
                    a.prim += 1;
                    *pairs.entry((x.prim, y.prim)).or_insert(0) += 1;
                }
            }
            (None, None) => {}
            _ => a.hit_miss += 1,
        }
        a.occluded += (bvh.occluded(r, t_max) != em.occluded(r, t_max)) as usize;
    }
    a.prim_pairs = pairs.into_iter().collect();
    a.prim_pairs.sort_by_key(|&(p, n)| (std::cmp::Reverse(n), p));
    a.prim_pairs.truncate(3);
    a
}

/// Times both kernels on `rays` over `tris` and prints the comparison.
pub fn compare(name: &str, tris: &[[Vec3; 3]], rays: &[Ray], bvh: &Bvh) {
    // Shadow-style segments, as in the criterion any-hit benchmark.
    let t_max = if tris.len() > 1000 { 2.0 } else { 400.0 };
    let (em, em_ms_1) = embree_build(tris, EmbreeOptions { threads: 1, ..Default::default() });
    let (_, em_ms_all) = embree_build(tris, EmbreeOptions::default());
    let scene = |options| EmbreeScene::with_options(tris, options).expect("Embree scene");
    let robust = scene(EmbreeOptions { robust: true, ..Default::default() });
    // Embree's memory-saving layout, the counterpart of indexed leaves.
    let em_compact = scene(EmbreeOptions { compact: true, ..Default::default() });
    // Embree limited to AVX2, the instruction set of Eclat's x86-64-v3 code.
    let avx2 = scene(EmbreeOptions { max_isa: Some(EmbreeIsa::Avx2), ..Default::default() });
    // `Bvh::intersect` / `occluded` run their x86-64-v3 copy where the
    // processor has it (`ECLAT_ISA=baseline` measures the portable copy).
    let eclat_label = match eclat::render::Isa::detect() {
        eclat::render::Isa::X86_64V3 => "eclat (x86-64-v3)",
        eclat::render::Isa::Baseline => "eclat (baseline x86-64)",
    };
    // The compact layout over the same triangles as an indexed mesh.
    let (pos, idx) = super::index_soup(tris);
    let compact = Bvh::build_indexed(&pos, &idx, LeafLayout::Indexed);

    let kernels: Vec<(&str, Pass, Pass)> = vec![
        (
            eclat_label,
            Box::new(|rs: &[Ray]| rs.iter().map(|r| bvh.intersect(black_box(r), f32::INFINITY).is_some() as u32).sum()),
            Box::new(|rs: &[Ray]| rs.iter().map(|r| bvh.occluded(black_box(r), t_max) as u32).sum()),
        ),
        (
            "eclat (indexed leaves)",
            Box::new(|rs: &[Ray]| {
                rs.iter().map(|r| compact.intersect(black_box(r), f32::INFINITY).is_some() as u32).sum()
            }),
            Box::new(|rs: &[Ray]| rs.iter().map(|r| compact.occluded(black_box(r), t_max) as u32).sum()),
        ),
        (
            "embree",
            Box::new(|rs: &[Ray]| rs.iter().map(|r| em.intersect(black_box(r), f32::INFINITY).is_some() as u32).sum()),
            Box::new(|rs: &[Ray]| rs.iter().map(|r| em.occluded(black_box(r), t_max) as u32).sum()),
        ),
        (
            "embree (robust)",
            Box::new(|rs: &[Ray]| {
                rs.iter().map(|r| robust.intersect(black_box(r), f32::INFINITY).is_some() as u32).sum()
            }),
            Box::new(|rs: &[Ray]| rs.iter().map(|r| robust.occluded(black_box(r), t_max) as u32).sum()),
        ),
        (
            "embree (compact)",
            Box::new(|rs: &[Ray]| {
                rs.iter().map(|r| em_compact.intersect(black_box(r), f32::INFINITY).is_some() as u32).sum()
            }),
            Box::new(|rs: &[Ray]| rs.iter().map(|r| em_compact.occluded(black_box(r), t_max) as u32).sum()),
        ),
        (
            "embree (max_isa=avx2)",
            Box::new(|rs: &[Ray]| {
                rs.iter().map(|r| avx2.intersect(black_box(r), f32::INFINITY).is_some() as u32).sum()
            }),
            Box::new(|rs: &[Ray]| rs.iter().map(|r| avx2.occluded(black_box(r), t_max) as u32).sum()),
        ),
    ];
    let labels: Vec<&str> = kernels.iter().map(|k| k.0).collect();
    let (closest, any): (Vec<Pass>, Vec<Pass>) = kernels.into_iter().map(|k| (k.1, k.2)).unzip();
    let (c, a) = (rays_per_s(rays, &closest), rays_per_s(rays, &any));
    let embree = labels.iter().position(|&l| l == "embree").expect("embree row");

    eprintln!(
        "{name}: Eclat vs Embree 3, single-threaded, median of {PASSES} interleaved passes over {} rays",
        rays.len()
    );
    eprintln!("  {:<24} {:>16} {:>16} {:>22}", "kernel", "closest Mrays/s", "any Mrays/s", "cost / Embree (c, a)");
    for (k, label) in labels.iter().enumerate() {
        let (rc, ra) = (c[embree] / c[k], a[embree] / a[k]);
        eprintln!("  {label:<24} {:>16.2} {:>16.2} {:>14.2}x {:>5.2}x", c[k] / 1e6, a[k] / 1e6, rc, ra);
    }
    eprintln!(
        "  build: eclat {:.3} ms (1 thread), {:.3} ms ({} threads); embree {:.3} ms (threads=1), {:.3} ms (default)",
        eclat_build_ms(tris, 1),
        eclat_build_ms(tris, rayon::current_num_threads()),
        rayon::current_num_threads(),
        em_ms_1,
        em_ms_all
    );
    let n = tris.len() as f64;
    eprintln!(
        "  memory: eclat {} B ({:.1} B/triangle); embree BVH {} B ({:.1} B/triangle), device total {} B with the input buffers",
        bvh.memory_bytes(),
        bvh.memory_bytes() as f64 / n,
        em.bvh_bytes(),
        em.bvh_bytes() as f64 / n,
        em.device_bytes()
    );
    eprintln!(
        "  embree (compact) BVH {} B ({:.1} B/triangle)",
        em_compact.bvh_bytes(),
        em_compact.bvh_bytes() as f64 / n
    );
    // Mesh: 12-byte positions and index triples (the soup's shared vertices).
    let mesh = pos.len() * 12 + idx.len() * 12;
    eprintln!(
        "  with the mesh ({:.1} B/triangle): eclat {:.1} B/triangle; indexed leaves {} B ({:.1} B/triangle with the \
         index triples, its own copy of the positions included)",
        mesh as f64 / n,
        (bvh.memory_bytes() + mesh) as f64 / n,
        compact.memory_bytes(),
        (compact.memory_bytes() + idx.len() * 12) as f64 / n
    );
    for (i, r) in rays.iter().enumerate() {
        let (a, b) = (bvh.intersect(r, f32::INFINITY), compact.intersect(r, f32::INFINITY));
        let bits = |h: Option<Hit>| h.map(|h| (h.prim, h.t.to_bits(), h.b1.to_bits(), h.b2.to_bits()));
        assert_eq!(bits(a), bits(b), "ray {i}: indexed leaves must give the same hits");
    }
    for (label, scene) in [("embree", &em), ("embree (robust)", &robust)] {
        let g = agreement(bvh, scene, rays, t_max);
        eprintln!(
            "  agreement with {label}: hits {} vs {}; {} hit/miss, {} distance beyond float tolerance (max rel {:.1e}), \
             {} other triangle at equal t (most often {:?}); {} any-hit mismatches",
            g.eclat_hits,
            g.embree_hits,
            g.hit_miss,
            g.distance,
            g.max_rel,
            g.prim,
            g.prim_pairs,
            g.occluded
        );
        // Which kernel is right: the nearest hit of a brute-force loop over
        // the watertight test.
        for (i, x, y) in g.examples {
            let brute = tris
                .iter()
                .enumerate()
                .filter_map(|(p, v)| intersect_triangle(&rays[i], f32::INFINITY, v[0], v[1], v[2]).map(|h| (h.0, p)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            eprintln!(
                "    ray {i}: eclat t={} prim {}, {label} t={} prim {} (u={}, v={}); brute force {brute:?}",
                x.t, x.prim, y.t, y.prim, y.b1, y.b2
            );
        }
    }
}
