//! Object instancing against the flattened equivalent: 1 000 instances of a
//! 1 000-triangle mesh (a bumpy sphere) on a 10 × 10 × 10 grid with random
//! rotations and scales. Reports build time (`World::new`), memory (meshes
//! plus acceleration structures) and single-threaded closest-hit rays/s for
//! both forms.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, SamplingMode, Throughput};
use eclat::geometry::{Ray, TriangleMesh};
use eclat::integrator::World;
use eclat::math::{Mat4, Quat, Vec3};
use eclat::scene::{Instance, ObjectDef, Scene, Shape};
use std::hint::black_box;
use std::time::Duration;

const RAYS: usize = 100_000;

/// xorshift64* in `[0, 1)`.
struct Rng(u64);

impl Rng {
    fn f(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 40) as f32 / (1u64 << 24) as f32
    }
    fn dir(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.f(), self.f(), self.f()) * 2.0 - Vec3::ONE;
            if v.length_squared() > 1e-4 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }
}

/// A bumpy UV sphere of radius ~1: `2 nu (nv - 1)` triangles (1 000 for 25 × 21).
fn bumpy_sphere(nu: usize, nv: usize) -> TriangleMesh {
    let mut positions = Vec::new();
    for j in 0..=nv {
        for i in 0..nu {
            let th = std::f32::consts::PI * j as f32 / nv as f32;
            let ph = std::f32::consts::TAU * i as f32 / nu as f32;
            let r = 1.0 + 0.1 * (5.0 * ph).sin() * (4.0 * th).sin();
            positions.push(r * Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()));
        }
    }
    let id = |i: usize, j: usize| (j * nu + i % nu) as u32;
    let mut indices = Vec::new();
    for j in 0..nv {
        for i in 0..nu {
            if j != 0 {
                indices.push([id(i, j), id(i, j + 1), id(i + 1, j)]);
            }
            if j != nv - 1 {
                indices.push([id(i + 1, j), id(i, j + 1), id(i + 1, j + 1)]);
            }
        }
    }
    TriangleMesh { positions, normals: Vec::new(), uvs: Vec::new(), indices }
}

fn instanced_scene() -> Scene {
    let mesh = bumpy_sphere(25, 21);
    assert_eq!(mesh.len(), 1000);
    let mut rng = Rng(0x1234_5678_9ABC_DEF1);
    let mut instances = Vec::new();
    for z in 0..10 {
        for y in 0..10 {
            for x in 0..10 {
                let rot = Quat::from_axis_angle(rng.dir(), std::f32::consts::TAU * rng.f());
                let s = 0.6 + 0.6 * rng.f();
                let t = Vec3::new(x as f32, y as f32, z as f32) * 3.0 - Vec3::splat(13.5);
                let world_from_object = Mat4::from_scale_rotation_translation(Vec3::splat(s), rot, t);
                instances.push(Instance { object: 0, world_from_object });
            }
        }
    }
    let shape = Shape::from_mesh(mesh, 0, None, "bench".into());
    Scene {
        objects: vec![ObjectDef { name: "bumpy".into(), shapes: vec![shape] }],
        instances,
        materials: eclat::scene::builtin("cornell-box").expect("built-in").expect("loads").materials,
        ..Scene::default()
    }
}

/// Rays from a sphere of radius 40 toward random points in the grid.
fn rays() -> Vec<Ray> {
    let mut rng = Rng(0xD1B5_4A32_D192_ED03);
    (0..RAYS)
        .map(|_| {
            let o = rng.dir() * 40.0;
            let target = (Vec3::new(rng.f(), rng.f(), rng.f()) * 2.0 - Vec3::ONE) * 15.0;
            Ray::new(o, (target - o).normalize())
        })
        .collect()
}

fn mesh_bytes(s: &Scene) -> usize {
    let m = |t: &TriangleMesh| {
        std::mem::size_of_val(t.positions.as_slice())
            + std::mem::size_of_val(t.normals.as_slice())
            + std::mem::size_of_val(t.uvs.as_slice())
            + std::mem::size_of_val(t.indices.as_slice())
    };
    s.shapes.iter().map(|x| m(&x.mesh)).sum::<usize>()
        + s.objects.iter().flat_map(|o| o.shapes.iter()).map(|x| m(&x.mesh)).sum::<usize>()
        + s.instances.len() * std::mem::size_of::<Instance>()
}

fn bench_instancing(c: &mut Criterion) {
    let inst = instanced_scene();
    let flat = inst.flatten_instances();
    let rays = rays();
    for (name, scene) in [("instanced", &inst), ("flattened", &flat)] {
        let world = World::new(scene);
        let accel = world.accel_memory_bytes();
        let meshes = mesh_bytes(scene);
        let hits = rays.iter().filter(|r| world.intersect(r, f32::INFINITY).is_some()).count();
        eprintln!(
            "{name}: {} world triangles; memory {:.2} MiB (meshes {:.2} MiB + accel {:.2} MiB); {:.1}% of rays hit",
            scene.triangle_count() + scene.instanced_triangle_count(),
            (accel + meshes) as f64 / (1 << 20) as f64,
            meshes as f64 / (1 << 20) as f64,
            accel as f64 / (1 << 20) as f64,
            100.0 * hits as f64 / rays.len() as f64
        );
        let mut g = c.benchmark_group(format!("instancing/{name}"));
        g.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(4));
        g.sampling_mode(SamplingMode::Flat);
        g.bench_function("build (World::new)", |b| {
            b.iter_batched(|| (), |_| World::new(black_box(scene)), BatchSize::PerIteration)
        });
        g.throughput(Throughput::Elements(rays.len() as u64));
        g.bench_function("closest_hit (rays)", |b| {
            b.iter(|| {
                let mut n = 0u32;
                for r in &rays {
                    n += world.intersect(black_box(r), f32::INFINITY).is_some() as u32;
                }
                n
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench_instancing);
criterion_main!(benches);
