//! BVH build time on the `bvh` bench's displaced UV sphere (1 046 528
//! triangles), for profiling the builder on its own:
//!
//! ```text
//! cargo build --release --example bvh_build
//! RAYON_NUM_THREADS=1 target/release/examples/bvh_build 5      # best of 5 builds
//! RAYON_NUM_THREADS=1 valgrind --tool=callgrind target/release/examples/bvh_build 1
//! RAYON_NUM_THREADS=1 valgrind --tool=callgrind target/release/examples/bvh_build 0  # generation only
//! target/release/examples/bvh_build 1 --checksum
//! target/release/examples/bvh_build 1 --scene ../shared/scenes/cornell-box/scene-v4.pbrt
//! ```
//!
//! The argument is the number of builds (0 builds nothing: subtract that
//! run's instructions to get the build's own). `--checksum` traces 20 000
//! rays into the last tree and prints a hash of every closest hit, which
//! stays the same when a change leaves the tree unchanged (`--hits` prints
//! only that, so that callgrind's count of the run, less that of a run
//! without it, is the cost of the 20 000 queries), and a hash of the
//! traversal tree's arrays (`Bvh::structure_hash`), which stays the same only
//! when they are unchanged bit for bit. `--shuffle` builds
//! over the triangles in a random order instead of the mesh's. `--scene FILE`
//! builds over a pbrt scene's mesh shapes instead, joined into one indexed
//! mesh (opaque shapes first, as the renderer does), and prints the SAH cost
//! of the renderer's triangle tree.

use std::time::Instant;

use eclat::accel::{Bvh, LeafLayout};

#[path = "../benches/common/sphere.rs"]
mod sphere;
use sphere::{displaced_sphere, sphere_ray, Rng, RAY_SEED};

/// Hash of the closest hits of the first 20 000 of the bench's sphere rays.
fn checksum(bvh: &Bvh) -> u64 {
    let mut rng = Rng(RAY_SEED);
    let mut sum = 0u64;
    for _ in 0..20_000 {
        if let Some(h) = bvh.intersect(&sphere_ray(&mut rng), f32::INFINITY) {
            for x in [h.prim, h.t.to_bits(), h.b1.to_bits(), h.b2.to_bits()] {
                sum = (sum ^ x as u64).wrapping_mul(0x100_0000_01b3);
            }
        }
    }
    sum
}

/// The mesh shapes of the pbrt scene `path` joined into one indexed mesh,
/// opaque shapes first (the renderer's triangle BVH input).
fn scene_mesh(path: &str) -> (Vec<eclat::math::Vec3>, Vec<[u32; 3]>) {
    let scene = eclat::scene::load(std::path::Path::new(path)).unwrap_or_else(|e| {
        eprintln!("{path}: {e}");
        std::process::exit(1);
    });
    let meshes = scene.shapes.iter().filter(|s| matches!(s.surface, eclat::scene::Surface::Mesh));
    let (opaque, cut): (Vec<_>, Vec<_>) = meshes.partition(|s| s.is_opaque());
    let (mut positions, mut indices) = (Vec::new(), Vec::new());
    for s in opaque.into_iter().chain(cut) {
        let base = positions.len() as u32;
        positions.extend_from_slice(&s.mesh.positions);
        indices.extend(s.mesh.indices.iter().map(|t| t.map(|i| i + base)));
    }
    (positions, indices)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(k) = args.iter().position(|a| a == "--scene") {
        let Some(path) = args.get(k + 1) else {
            eprintln!("usage: bvh_build --scene FILE");
            std::process::exit(2);
        };
        let (positions, indices) = scene_mesh(path);
        let bvh = Bvh::build_indexed(&positions, &indices, LeafLayout::Vertices);
        println!(
            "{path}: {} triangles, {} nodes, SAH {:.4}, {} bytes, structure hash {:016x}",
            indices.len(),
            bvh.node_count(),
            bvh.sah_cost(),
            bvh.memory_bytes(),
            bvh.structure_hash()
        );
        return;
    }
    let builds: usize = match args.iter().find(|a| !a.starts_with("--")).map(|a| a.parse()) {
        None => 1,
        Some(Ok(n)) => n,
        Some(Err(_)) => {
            eprintln!("usage: bvh_build [BUILDS] [--checksum | --hits] [--shuffle]");
            std::process::exit(2);
        }
    };
    let mut tris = displaced_sphere(1024, 512);
    if args.iter().any(|a| a == "--shuffle") {
        let mut s = 0x9E37_79B9_7F4A_7C15u64;
        for i in (1..tris.len()).rev() {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            tris.swap(i, (s % (i as u64 + 1)) as usize);
        }
    }
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..builds {
        // The previous tree is freed first, so every build starts alike.
        drop(last.take());
        let t = Instant::now();
        let bvh = Bvh::build(&tris);
        let dt = t.elapsed().as_secs_f64();
        best = best.min(dt);
        println!(
            "build {:.1} ms ({:.2} M triangles/s), {} nodes, SAH {:.3}, {} bytes",
            dt * 1e3,
            tris.len() as f64 / dt / 1e6,
            bvh.node_count(),
            bvh.sah_cost(),
            bvh.memory_bytes()
        );
        last = Some(bvh);
    }
    if builds > 0 {
        println!("best {:.1} ms ({:.2} M triangles/s)", best * 1e3, tris.len() as f64 / best / 1e6);
    }
    if let (true, Some(bvh)) = (args.iter().any(|a| a == "--checksum"), &last) {
        println!("closest-hit checksum {:016x}, structure hash {:016x}", checksum(bvh), bvh.structure_hash());
    } else if let (true, Some(bvh)) = (args.iter().any(|a| a == "--hits"), &last) {
        println!("closest-hit checksum {:016x}", checksum(bvh));
    }
}
