//! The `bvh` bench's displaced sphere, its rays and their random numbers,
//! shared with `examples/bvh_build.rs` (included by `#[path]`).

use eclat::geometry::Ray;
use eclat::math::Vec3;

/// A UV sphere of radius ~1 with a bumpy radial displacement:
/// `2 nu (nv - 1)` triangles (1 046 528 for 1024 x 512).
pub fn displaced_sphere(nu: usize, nv: usize) -> Vec<[Vec3; 3]> {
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

/// xorshift64* in `[0, 1)`.
pub struct Rng(pub u64);

impl Rng {
    /// The next number in `[0, 1)`.
    pub fn f(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 40) as f32 / (1u64 << 24) as f32
    }
    /// A uniformly distributed unit vector (rejection from the cube).
    pub fn dir(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.f(), self.f(), self.f()) * 2.0 - Vec3::ONE;
            if v.length_squared() > 1e-4 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }
}

/// Seed of the sphere's ray stream.
pub const RAY_SEED: u64 = 0xD1B5_4A32_D192_ED03;

/// A ray from a sphere of radius 3 toward a random point within radius 1.2
/// of the centre (most hit the displaced sphere).
pub fn sphere_ray(rng: &mut Rng) -> Ray {
    let o = rng.dir() * 3.0;
    let target = rng.dir() * 1.2 * rng.f().cbrt();
    Ray::new(o, (target - o).normalize())
}
