//! BVH build time on the `bvh` bench's displaced UV sphere (1 046 528
//! triangles), for profiling the builder on its own:
//!
//! ```text
//! cargo build --release --example bvh_build
//! RAYON_NUM_THREADS=1 target/release/examples/bvh_build 5      # best of 5 builds
//! RAYON_NUM_THREADS=1 valgrind --tool=callgrind target/release/examples/bvh_build 1
//! RAYON_NUM_THREADS=1 valgrind --tool=callgrind target/release/examples/bvh_build 0  # generation only
//! target/release/examples/bvh_build 1 --checksum
//! ```
//!
//! The argument is the number of builds (0 builds nothing: subtract that
//! run's instructions to get the build's own). `--checksum` traces 20 000
//! rays into the last tree and prints a hash of every closest hit, which
//! stays the same when a change leaves the tree unchanged. `--shuffle` builds
//! over the triangles in a random order instead of the mesh's.

use std::time::Instant;

use eclat::accel::Bvh;
use eclat::geometry::Ray;
use eclat::math::Vec3;

/// xorshift64* in `[0, 1)` (the same stream as the bench's rays).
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

/// The bench's sphere: radius ~1 with a bumpy radial displacement,
/// `2 nu (nv - 1)` triangles.
fn displaced_sphere(nu: usize, nv: usize) -> Vec<[Vec3; 3]> {
    let vert = |i: usize, j: usize| {
        let th = std::f32::consts::PI * j as f32 / nv as f32;
        let ph = std::f32::consts::TAU * (i % nu) as f32 / nu as f32;
        let r = 1.0 + 0.05 * (17.0 * ph).sin() * (13.0 * th).sin() + 0.01 * (91.0 * ph + 57.0 * th).sin();
        r * Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos())
    };
    let mut tris = Vec::with_capacity(2 * nu * nv);
    for j in 0..nv {
        for i in 0..nu {
            if j != 0 {
                tris.push([vert(i, j), vert(i, j + 1), vert(i + 1, j)]);
            }
            if j != nv - 1 {
                tris.push([vert(i + 1, j), vert(i, j + 1), vert(i + 1, j + 1)]);
            }
        }
    }
    tris
}

/// Hash of the closest hits of 20 000 rays from a sphere of radius 3 toward
/// points near the centre.
fn checksum(bvh: &Bvh) -> u64 {
    let mut rng = Rng(0xD1B5_4A32_D192_ED03);
    let mut sum = 0u64;
    for _ in 0..20_000 {
        let o = rng.dir() * 3.0;
        let target = rng.dir() * 1.2 * rng.f().cbrt();
        if let Some(h) = bvh.intersect(&Ray::new(o, (target - o).normalize()), f32::INFINITY) {
            for x in [h.prim, h.t.to_bits(), h.b1.to_bits(), h.b2.to_bits()] {
                sum = (sum ^ x as u64).wrapping_mul(0x100_0000_01b3);
            }
        }
    }
    sum
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let builds: usize = match args.iter().find(|a| !a.starts_with("--")).map(|a| a.parse()) {
        None => 1,
        Some(Ok(n)) => n,
        Some(Err(_)) => {
            eprintln!("usage: bvh_build [BUILDS] [--checksum] [--shuffle]");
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
        println!("closest-hit checksum {:016x}", checksum(bvh));
    }
}
