//! BVH build time and single-threaded ray throughput on two scenes:
//! the Cornell box (32 triangles) and a displaced sphere of 1 046 528
//! triangles. Ray queries are timed per batch of 100k rays
//! (`Throughput::Elements`, so criterion reports rays/s).
//!
//! With `--features embree` (needs the system `libembree3`, Debian
//! `libembree-dev`), Embree 3 traces the same rays on the same triangles
//! too (`rtcIntersect1` / `rtcOccluded1`, single-threaded), and a summary
//! per scene prints both kernels' rays/s, the ratio Eclat cost / Embree
//! cost, both builds' times and memory, and whether the answers agree.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, SamplingMode, Throughput};
use eclat::accel::{Bvh, LeafLayout};
use eclat::geometry::Ray;
use eclat::math::Vec3;
use std::hint::black_box;
use std::time::Duration;

// The sphere and the random numbers, shared with `examples/bvh_build.rs`.
#[path = "common/sphere.rs"]
mod sphere;
use sphere::{displaced_sphere, Rng};

const RAYS: usize = 100_000;

/// The Cornell box (original measurements, units of mm): five walls, the
/// light and the two blocks, as quads split in two.
fn cornell_box() -> Vec<[Vec3; 3]> {
    let quads: [[[f32; 3]; 4]; 18] = [
        // floor, ceiling, back, right, left
        [[552.8, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 559.2], [549.6, 0.0, 559.2]],
        [[556.0, 548.8, 0.0], [556.0, 548.8, 559.2], [0.0, 548.8, 559.2], [0.0, 548.8, 0.0]],
        [[549.6, 0.0, 559.2], [0.0, 0.0, 559.2], [0.0, 548.8, 559.2], [556.0, 548.8, 559.2]],
        [[0.0, 0.0, 559.2], [0.0, 0.0, 0.0], [0.0, 548.8, 0.0], [0.0, 548.8, 559.2]],
        [[552.8, 0.0, 0.0], [549.6, 0.0, 559.2], [556.0, 548.8, 559.2], [556.0, 548.8, 0.0]],
        // light
        [[343.0, 548.7, 227.0], [343.0, 548.7, 332.0], [213.0, 548.7, 332.0], [213.0, 548.7, 227.0]],
        // short block
        [[130.0, 165.0, 65.0], [82.0, 165.0, 225.0], [240.0, 165.0, 272.0], [290.0, 165.0, 114.0]],
        [[290.0, 0.0, 114.0], [290.0, 165.0, 114.0], [240.0, 165.0, 272.0], [240.0, 0.0, 272.0]],
        [[130.0, 0.0, 65.0], [130.0, 165.0, 65.0], [290.0, 165.0, 114.0], [290.0, 0.0, 114.0]],
        [[82.0, 0.0, 225.0], [82.0, 165.0, 225.0], [130.0, 165.0, 65.0], [130.0, 0.0, 65.0]],
        [[240.0, 0.0, 272.0], [240.0, 165.0, 272.0], [82.0, 165.0, 225.0], [82.0, 0.0, 225.0]],
        // tall block
        [[423.0, 330.0, 247.0], [265.0, 330.0, 296.0], [314.0, 330.0, 456.0], [472.0, 330.0, 406.0]],
        [[423.0, 0.0, 247.0], [423.0, 330.0, 247.0], [472.0, 330.0, 406.0], [472.0, 0.0, 406.0]],
        [[472.0, 0.0, 406.0], [472.0, 330.0, 406.0], [314.0, 330.0, 456.0], [314.0, 0.0, 456.0]],
        [[314.0, 0.0, 456.0], [314.0, 330.0, 456.0], [265.0, 330.0, 296.0], [265.0, 0.0, 296.0]],
        [[265.0, 0.0, 296.0], [265.0, 330.0, 296.0], [423.0, 330.0, 247.0], [423.0, 0.0, 247.0]],
        // block bottoms and the open front, closed so rays from inside always hit
        [[130.0, 0.0, 65.0], [82.0, 0.0, 225.0], [240.0, 0.0, 272.0], [290.0, 0.0, 114.0]],
        [[552.8, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 548.8, 0.0], [556.0, 548.8, 0.0]],
    ];
    let mut tris = Vec::new();
    for q in quads {
        let q = q.map(Vec3::from);
        tris.push([q[0], q[1], q[2]]);
        tris.push([q[0], q[2], q[3]]);
    }
    tris
}

/// Rays from random points inside the box in random directions.
fn box_rays() -> Vec<Ray> {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    (0..RAYS)
        .map(|_| {
            let o = Vec3::new(20.0 + 510.0 * rng.f(), 10.0 + 530.0 * rng.f(), 10.0 + 540.0 * rng.f());
            Ray::new(o, rng.dir())
        })
        .collect()
}

/// The sphere's rays (see [`sphere::sphere_ray`]).
fn sphere_rays() -> Vec<Ray> {
    let mut rng = Rng(sphere::RAY_SEED);
    (0..RAYS).map(|_| sphere::sphere_ray(&mut rng)).collect()
}

/// The indexed mesh of a triangle soup: bit-identical vertices shared, the
/// triangles in their order (so hit indices match the soup's).
fn index_soup(tris: &[[Vec3; 3]]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut ids = std::collections::HashMap::new();
    let mut pos = Vec::new();
    let idx = tris
        .iter()
        .map(|t| {
            t.map(|v| {
                *ids.entry(v.to_array().map(f32::to_bits)).or_insert_with(|| {
                    pos.push(v);
                    (pos.len() - 1) as u32
                })
            })
        })
        .collect();
    (pos, idx)
}

fn report(name: &str, tris: &[[Vec3; 3]], bvh: &Bvh) {
    eprintln!(
        "{name}: {} triangles, {} nodes, {} bytes ({:.1} bytes/triangle)",
        tris.len(),
        bvh.node_count(),
        bvh.memory_bytes(),
        bvh.memory_bytes() as f64 / tris.len() as f64
    );
}

fn bench_bvh(c: &mut Criterion) {
    let scenes = [("cornell", cornell_box(), box_rays()), ("sphere_1m", displaced_sphere(1024, 512), sphere_rays())];
    for (name, tris, rays) in &scenes {
        let bvh = Bvh::build(tris);
        report(name, tris, &bvh);

        let mut g = c.benchmark_group(format!("bvh_build/{name}"));
        g.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(4));
        g.sampling_mode(if tris.len() > 1000 { SamplingMode::Flat } else { SamplingMode::Auto });
        g.throughput(Throughput::Elements(tris.len() as u64));
        g.bench_function("build (triangles)", |b| {
            b.iter_batched(|| (), |_| Bvh::build(black_box(tris)), BatchSize::PerIteration)
        });
        g.finish();

        let mut g = c.benchmark_group(format!("bvh_trace/{name}"));
        g.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
        g.throughput(Throughput::Elements(rays.len() as u64));
        g.bench_function("closest_hit (rays)", |b| {
            b.iter(|| {
                let mut hits = 0u32;
                for r in rays {
                    hits += bvh.intersect(black_box(r), f32::INFINITY).is_some() as u32;
                }
                hits
            })
        });
        g.bench_function("any_hit (rays)", |b| {
            b.iter(|| {
                let mut hits = 0u32;
                for r in rays {
                    // Shadow-style segments: length 2 for the sphere (about
                    // half reach the surface), 400 in the box.
                    let t_max = if tris.len() > 1000 { 2.0 } else { 400.0 };
                    hits += bvh.occluded(black_box(r), t_max) as u32;
                }
                hits
            })
        });
        // The compact layout (leaves index the mesh's vertices).
        let (pos, idx) = index_soup(tris);
        let compact = Bvh::build_indexed(&pos, &idx, LeafLayout::Indexed);
        g.bench_function("closest_hit indexed leaves (rays)", |b| {
            b.iter(|| rays.iter().map(|r| compact.intersect(black_box(r), f32::INFINITY).is_some() as u32).sum::<u32>())
        });
        g.bench_function("any_hit indexed leaves (rays)", |b| {
            let t_max = if tris.len() > 1000 { 2.0 } else { 400.0 };
            b.iter(|| rays.iter().map(|r| compact.occluded(black_box(r), t_max) as u32).sum::<u32>())
        });
        #[cfg(feature = "embree")]
        {
            let em = eclat::accel::EmbreeScene::with_options(tris, Default::default()).expect("Embree scene");
            let t_max = if tris.len() > 1000 { 2.0 } else { 400.0 };
            g.bench_function("embree closest_hit (rays)", |b| {
                b.iter(|| rays.iter().map(|r| em.intersect(black_box(r), f32::INFINITY).is_some() as u32).sum::<u32>())
            });
            g.bench_function("embree any_hit (rays)", |b| {
                b.iter(|| rays.iter().map(|r| em.occluded(black_box(r), t_max) as u32).sum::<u32>())
            });
        }
        g.finish();
        #[cfg(feature = "embree")]
        against_embree::compare(name, tris, rays, &bvh);
        // Checksum of all closest hits (prim, t, barycentrics): equal
        // checksums mean the tree change did not change any answer.
        let (mut hit, mut sum) = (0usize, 0u64);
        for r in rays {
            if let Some(h) = bvh.intersect(r, f32::INFINITY) {
                hit += 1;
                for x in [h.prim, h.t.to_bits(), h.b1.to_bits(), h.b2.to_bits()] {
                    sum = (sum ^ x as u64).wrapping_mul(0x100_0000_01b3);
                }
            }
        }
        eprintln!("{name}: {:.1}% of the rays hit, hit checksum {sum:016x}", 100.0 * hit as f64 / rays.len() as f64);
    }
}

#[cfg(feature = "embree")]
mod against_embree;

criterion_group!(benches, bench_bvh);
criterion_main!(benches);
