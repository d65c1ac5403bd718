//! Deterministic hashing of floats and a tiny generator seeded from hashes:
//! the stochastic BSDFs (pbrt-v4 `LayeredBxDF`) and material choice of
//! `mix` draw their random numbers from the directions they are given, so a
//! result never depends on threads or call order.

use crate::math::Vec3;

/// SplitMix64 finaliser: a bijective 64-bit mix.
#[inline]
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Hash of a sequence of floats (by their bit patterns; `-0.0 ≠ 0.0`).
#[inline]
pub(crate) fn hash_floats(v: &[f32]) -> u64 {
    let mut h = 0x9E37_79B9_7F4A_7C15u64;
    for x in v {
        h = mix64(h ^ x.to_bits() as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
    }
    h
}

/// Hash of a vector.
#[inline]
pub(crate) fn hash_vec3(v: Vec3) -> u64 {
    hash_floats(&[v.x, v.y, v.z])
}

/// A uniform float in `[0, 1)` from a hash.
#[inline]
pub(crate) fn hash_to_unit(h: u64) -> f32 {
    (mix64(h) >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

/// SplitMix64 stream seeded from two hashes (pbrt's `RNG(seq, offset)`).
#[derive(Clone, Debug)]
pub(crate) struct HashRng(u64);

impl HashRng {
    /// A stream for the pair `(a, b)`.
    #[inline]
    pub(crate) fn new(a: u64, b: u64) -> HashRng {
        HashRng(mix64(a ^ mix64(b.wrapping_add(0x632B_E59B_D9B4_E019))))
    }

    /// Next uniform float in `[0, 1)`.
    #[inline]
    pub(crate) fn uniform(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        (mix64(self.0) >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }
}
