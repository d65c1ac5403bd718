//! Deterministic sample streams keyed by (seed, pixel, sample index, dimension).
//!
//! Every random number the renderer uses comes from a [`SampleStream`]; it holds
//! no state shared between pixels or threads, so a render split into tiles,
//! sample ranges or threads produces the same numbers as one run.

use crate::math::Vec2;
use crate::scene::SamplerKind;

/// Dimensions used by the camera (film position; one set of four).
pub const CAMERA_DIMENSIONS: u32 = 4;
/// Dimensions reserved per path vertex (two sets of four), so that a
/// dimension means the same thing on every path, which keeps the
/// low-discrepancy strata aligned.
pub const DIMENSIONS_PER_BOUNCE: u32 = 8;

/// Longest Owen-scrambled Sobol sequence `sobol_burley` provides (2^16).
const SOBOL_MAX_SAMPLES: u32 = 1 << 16;
/// Four-dimensional sets `sobol_burley` provides per seed.
const SOBOL_SETS: u32 = sobol_burley::NUM_DIMENSION_SETS_4D;

/// Sets whose unscrambled Sobol points come from [`SobolTable`] (dimensions
/// below 128: the camera and the first 15 bounces); the others run
/// `sobol_burley`'s bit loop.
const TABLE_SETS: u32 = 32;

/// Unscrambled Sobol points of the first [`TABLE_SETS`] sets by nibble of
/// the (bit-reversed, 16-bit) sample index, two neighbouring sets side by
/// side: `pairs[set][k][n]` holds the points of sets `set` and `set + 1` of
/// the index whose only non-zero nibble is `n` at nibble `k`. Sobol points
/// are XOR-linear in the index bits, so a point is the XOR of four entries:
/// four loads instead of a data-dependent loop over the index bits, whose
/// branch the processor cannot predict; and [`SampleStream::set_8d`] gets
/// both of a bounce's sets with four 32-byte loads (62 KiB, built once, of
/// which a path tracer touches the few sets of its camera and first
/// bounces).
struct SobolTable {
    pairs: Box<[[[[u32; 8]; 16]; 4]; TABLE_SETS as usize - 1]>,
}

impl SobolTable {
    fn get() -> &'static SobolTable {
        static TABLE: std::sync::OnceLock<SobolTable> = std::sync::OnceLock::new();
        TABLE.get_or_init(|| {
            let point = |set: usize, k: usize, n: usize| -> [u32; 4] {
                sobol_burley::parts::sobol_int4_rev((n as u32) << (16 + 4 * k), set as u32).into()
            };
            let pairs = Box::new(std::array::from_fn(|set| {
                std::array::from_fn(|k| {
                    std::array::from_fn(|n| {
                        let (a, b) = (point(set, k, n), point(set + 1, k, n));
                        [a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]]
                    })
                })
            }));
            SobolTable { pairs }
        })
    }

    /// `sobol_burley::parts::sobol_int4_rev(rev_index, set)` for `set <
    /// TABLE_SETS`: the first half of the pair that starts at `set`, or for
    /// the last set the second half of the pair before it.
    #[inline(always)]
    fn point(&self, rev_index: u32, set: u32) -> sobol_burley::parts::Int4 {
        let (start, half) = if set + 1 < TABLE_SETS { (set, 0) } else { (set - 1, 4) };
        let p = self.point_pair(rev_index, start);
        [p[half], p[half + 1], p[half + 2], p[half + 3]].into()
    }

    /// [`SobolTable::point`] of sets `set` and `set + 1` (`set + 1 <
    /// TABLE_SETS`), side by side: lane by lane the same XORs of the same
    /// entries.
    #[inline(always)]
    fn point_pair(&self, rev_index: u32, set: u32) -> [u32; 8] {
        let t = &self.pairs[set as usize];
        let nib = |k: usize| t[k][((rev_index >> (16 + 4 * k)) & 15) as usize];
        let (a, b, c, d) = (nib(0), nib(1), nib(2), nib(3));
        std::array::from_fn(|j| (a[j] ^ b[j]) ^ (c[j] ^ d[j]))
    }
}

/// The random-number source of one camera sample.
///
/// Values are drawn four dimensions at a time (`sobol_burley::sample_4d`
/// computes a set with SIMD for about the cost of one dimension) and handed
/// out one by one; [`SampleStream::set_dimension`] jumps to a set boundary.
#[derive(Clone, Copy, Debug)]
pub struct SampleStream {
    kind: SamplerKind,
    key: u64,
    sample_index: u32,
    /// Next dimension to hand out.
    dimension: u32,
    /// Values of the current set of four, and which set they belong to.
    buf: [f32; 4],
    buf_set: u32,
    /// Sobol scramble seed of the first [`SOBOL_SETS`] sets, and the sample
    /// index shuffled by it (the part of `sobol_burley::sample_4d` that
    /// depends only on the sample, computed once per stream).
    sobol_seed: u32,
    shuffled_rev_index: u32,
}

/// What the streams of one pixel share: the pixel's hash and Sobol scramble
/// seed, computed once for all its samples ([`PixelStreams::sample`] gives
/// the same stream as [`SampleStream::new`]).
#[derive(Clone, Copy, Debug)]
pub struct PixelStreams {
    kind: SamplerKind,
    key: u64,
    sobol_seed: u32,
    /// The Owen-scramble key of the sample-index shuffle (see [`sobol_shuffle`]).
    shuffle_key: u32,
}

impl PixelStreams {
    /// The streams of pixel `pixel` (a global pixel index).
    #[inline(always)]
    pub fn new(kind: SamplerKind, seed: u64, pixel: u64) -> PixelStreams {
        let key = mix64(seed ^ mix64(pixel.wrapping_add(0x9e37_79b9_7f4a_7c15)));
        let sobol_seed = sobol_seed(key, 0);
        PixelStreams { kind, key, sobol_seed, shuffle_key: shuffle_key(sobol_seed) }
    }

    /// The stream of sample `sample_index`.
    #[inline(always)]
    pub fn sample(&self, sample_index: u32) -> SampleStream {
        let kind = if sample_index >= SOBOL_MAX_SAMPLES { SamplerKind::Independent } else { self.kind };
        let (sobol_seed, shuffled_rev_index) = match kind {
            SamplerKind::Sobol => (self.sobol_seed, sobol_shuffle(sample_index, self.shuffle_key)),
            SamplerKind::Independent => (0, 0),
        };
        SampleStream {
            kind,
            key: self.key,
            sample_index,
            dimension: 0,
            buf: [0.0; 4],
            buf_set: u32::MAX,
            sobol_seed,
            shuffled_rev_index,
        }
    }
}

impl SampleStream {
    /// Stream for sample `sample_index` of pixel `pixel` (a global pixel
    /// index, independent of crop or tile).
    #[inline(always)]
    pub fn new(kind: SamplerKind, seed: u64, pixel: u64, sample_index: u32) -> SampleStream {
        PixelStreams::new(kind, seed, pixel).sample(sample_index)
    }

    /// Jumps to dimension `d` (used to give each path vertex a fixed block).
    #[inline]
    pub fn set_dimension(&mut self, d: u32) {
        self.dimension = d;
    }

    /// The current dimension.
    pub fn dimension(&self) -> u32 {
        self.dimension
    }

    /// Computes the four values of dimension set `set`.
    #[inline(always)]
    fn fill(&mut self, set: u32) {
        self.buf = match self.kind {
            SamplerKind::Sobol if set < TABLE_SETS => {
                let sobol = SobolTable::get().point(self.shuffled_rev_index, set);
                scramble_4d(sobol, set, self.sobol_seed)
            }
            SamplerKind::Sobol if set < SOBOL_SETS => sobol_4d(self.shuffled_rev_index, set, self.sobol_seed),
            SamplerKind::Sobol => {
                // Beyond the sets one seed offers, re-seed: a fresh, independent scramble.
                let seed = sobol_seed(self.key, set / SOBOL_SETS);
                sobol_burley::sample_4d(self.sample_index, set % SOBOL_SETS, seed)
            }
            SamplerKind::Independent => {
                let h0 = mix64(self.key ^ mix64(((self.sample_index as u64) << 32) | set as u64));
                let h1 = mix64(h0);
                // 24 random bits each → exactly representable f32 in [0, 1).
                let f = |h: u64| (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32);
                [f(h0), f(h0 << 24), f(h1), f(h1 << 24)]
            }
        };
        self.buf_set = set;
    }

    /// Next value in `[0, 1)`.
    #[inline(always)]
    pub fn next_1d(&mut self) -> f32 {
        let d = self.dimension;
        self.dimension += 1;
        let set = d / 4;
        if set != self.buf_set {
            self.fill(set);
        }
        self.buf[(d % 4) as usize]
    }

    /// The four values of the set starting at dimension `d` (a multiple of
    /// four), leaving the stream at `d + 4`: one set, without the
    /// per-value bookkeeping of [`SampleStream::next_1d`]. The same values
    /// as four `next_1d` calls from `d`.
    #[inline(always)]
    pub fn set_4d(&mut self, d: u32) -> [f32; 4] {
        debug_assert_eq!(d % 4, 0);
        let set = d / 4;
        if set != self.buf_set {
            self.fill(set);
        }
        self.dimension = d + 4;
        self.buf
    }

    /// The eight values of the two sets starting at dimension `d` (a
    /// multiple of four), leaving the stream at `d + 8`: the same values as
    /// `set_4d(d)` then `set_4d(d + 4)`. Table-backed Sobol sets are
    /// scrambled together, eight lanes at a time (one 256-bit pass with
    /// x86-64-v3 instead of two 128-bit ones).
    #[inline(always)]
    pub fn set_8d(&mut self, d: u32) -> [f32; 8] {
        debug_assert_eq!(d % 4, 0);
        let set = d / 4;
        if self.kind == SamplerKind::Sobol && set + 1 < TABLE_SETS && self.buf_set != set {
            let sobol = SobolTable::get().point_pair(self.shuffled_rev_index, set);
            let v = scramble_8d(sobol, set, self.sobol_seed);
            self.buf = [v[4], v[5], v[6], v[7]];
            self.buf_set = set + 1;
            self.dimension = d + 8;
            return v;
        }
        let [a0, a1, a2, a3] = self.set_4d(d);
        let [b0, b1, b2, b3] = self.set_4d(d + 4);
        [a0, a1, a2, a3, b0, b1, b2, b3]
    }

    /// Next pair of values in `[0, 1)²`.
    #[inline(always)]
    pub fn next_2d(&mut self) -> Vec2 {
        let x = self.next_1d();
        let y = self.next_1d();
        Vec2::new(x, y)
    }
}

/// Scramble seed of the Sobol sets `block * SOBOL_SETS ..` of a stream.
#[inline]
fn sobol_seed(key: u64, block: u32) -> u32 {
    (mix64(key ^ block as u64) >> 32) as u32
}

/// The scramble key of the sample-index shuffle of scramble seed `seed`
/// (the part of [`sobol_shuffle`] that depends only on the pixel).
#[inline]
fn shuffle_key(seed: u32) -> u32 {
    sobol_burley::parts::hash(seed ^ 0x79c68e4a)
}

/// The sample-index shuffle of `sobol_burley::sample_4d` (bit-reversed),
/// with the key [`shuffle_key`] of its seed.
#[inline]
fn sobol_shuffle(sample_index: u32, key: u32) -> u32 {
    sobol_burley::parts::owen_scramble_rev(sample_index.reverse_bits(), key)
}

/// `sobol_burley::sample_4d(sample_index, set, seed)` from the precomputed
/// [`sobol_shuffle`]`(sample_index, shuffle_key(seed))`: the same operations, so the same
/// values (a test checks).
#[inline]
fn sobol_4d(shuffled_rev_index: u32, set: u32, seed: u32) -> [f32; 4] {
    scramble_4d(sobol_burley::parts::sobol_int4_rev(shuffled_rev_index, set), set, seed)
}

/// Per-dimension scramble keys of a set's four lanes (`sobol_burley::sample_4d`).
const LANE_KEYS: [u32; 4] = [0x912f69ba, 0x174f18ab, 0x691e72ca, 0xb40cc1b8];

/// The Owen scramble and float conversion of `sobol_burley::sample_4d`,
/// applied to the unscrambled point `sobol` of set `set`.
///
/// Written lane by lane on plain `u32`s (the same operations as
/// `sobol_burley`'s `Int4` path, so the same values): the compiler
/// vectorises it for the instruction set it compiles for, where `Int4`
/// fixes SSE2 at build time and emulates the 32-bit multiplies.
#[inline(always)]
fn scramble_4d(sobol: sobol_burley::parts::Int4, set: u32, seed: u32) -> [f32; 4] {
    use sobol_burley::parts::{hash, owen_scramble_rev, u32_to_f32_norm};
    let sobol: [u32; 4] = sobol.into();
    let s = seed.wrapping_mul(0x9c8f2d3b) ^ set;
    let [k0, k1, k2, k3] = LANE_KEYS;
    let lanes = [s ^ k0, s ^ k1, s ^ k2, s ^ k3];
    std::array::from_fn(|k| u32_to_f32_norm(owen_scramble_rev(sobol[k], hash(lanes[k])).reverse_bits()))
}

/// [`scramble_4d`] of sets `set` (lanes 0–3 of `sobol`) and `set + 1`
/// (lanes 4–7) in one pass of eight lanes: the same operations lane by lane, so the same
/// values.
#[inline(always)]
fn scramble_8d(sobol: [u32; 8], set: u32, seed: u32) -> [f32; 8] {
    use sobol_burley::parts::{hash, owen_scramble_rev, u32_to_f32_norm};
    let m = seed.wrapping_mul(0x9c8f2d3b);
    let (s, t) = (m ^ set, m ^ (set + 1));
    let [k0, k1, k2, k3] = LANE_KEYS;
    let lanes = [s ^ k0, s ^ k1, s ^ k2, s ^ k3, t ^ k0, t ^ k1, t ^ k2, t ^ k3];
    std::array::from_fn(|k| u32_to_f32_norm(owen_scramble_rev(sobol[k], hash(lanes[k])).reverse_bits()))
}

/// A 64-bit finaliser (SplitMix64 / Stafford variant 13): a bijective hash.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean_and_var(kind: SamplerKind) -> (f64, f64) {
        let n = 4096;
        let mut s = 0.0;
        let mut s2 = 0.0;
        for i in 0..n {
            let mut st = SampleStream::new(kind, 7, 123, i);
            st.set_dimension(5);
            let v = st.next_1d() as f64;
            assert!((0.0..1.0).contains(&v));
            s += v;
            s2 += v * v;
        }
        let m = s / n as f64;
        (m, s2 / n as f64 - m * m)
    }

    #[test]
    fn streams_are_uniform() {
        for kind in [SamplerKind::Sobol, SamplerKind::Independent] {
            let (m, v) = mean_and_var(kind);
            // Uniform: mean 1/2 (σ of the mean ≈ 0.0045 for independent), variance 1/12.
            assert!((m - 0.5).abs() < 0.02, "{kind:?} mean {m}");
            assert!((v - 1.0 / 12.0).abs() < 0.01, "{kind:?} var {v}");
        }
    }

    #[test]
    fn set_8d_is_two_set_4d() {
        for kind in [SamplerKind::Sobol, SamplerKind::Independent] {
            for (pixel, index) in [(0u64, 0u32), (17, 5), (123_456, 1023), (9, SOBOL_MAX_SAMPLES + 3)] {
                for d in (0..4 * TABLE_SETS + 16).step_by(4) {
                    let mut a = SampleStream::new(kind, 3, pixel, index);
                    let mut b = a;
                    let v = a.set_8d(d);
                    let (x, y) = (b.set_4d(d), b.set_4d(d + 4));
                    assert_eq!(v[..4], x, "{kind:?} d {d}");
                    assert_eq!(v[4..], y, "{kind:?} d {d}");
                    // The stream continues identically.
                    assert_eq!(a.next_1d(), b.next_1d());
                    assert_eq!(a.dimension(), b.dimension());
                }
            }
        }
    }

    #[test]
    fn sobol_4d_matches_sobol_burley() {
        for seed in [0u32, 1, 0x1234_5678, u32::MAX] {
            for index in (0..SOBOL_MAX_SAMPLES).step_by(97).chain([0, 1, 2, 63, SOBOL_MAX_SAMPLES - 1]) {
                let sh = sobol_shuffle(index, shuffle_key(seed));
                for set in [0, 1, 2, 7, SOBOL_SETS / 2, SOBOL_SETS - 1] {
                    let a = sobol_4d(sh, set, seed);
                    let b = sobol_burley::sample_4d(index, set, seed);
                    assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "index {index} set {set} seed {seed}");
                }
            }
        }
    }

    #[test]
    fn sobol_table_matches_the_bit_loop() {
        let table = SobolTable::get();
        for set in 0..TABLE_SETS {
            for index in (0..SOBOL_MAX_SAMPLES).step_by(61).chain([0, 1, SOBOL_MAX_SAMPLES - 1]) {
                let rev = index.reverse_bits();
                let a: [u32; 4] = table.point(rev, set).into();
                let b: [u32; 4] = sobol_burley::parts::sobol_int4_rev(rev, set).into();
                assert_eq!(a, b, "index {index} set {set}");
                if set + 1 < TABLE_SETS {
                    let c: [u32; 4] = sobol_burley::parts::sobol_int4_rev(rev, set + 1).into();
                    let pair = table.point_pair(rev, set);
                    assert_eq!((&pair[..4], &pair[4..]), (&b[..], &c[..]), "pair, index {index} set {set}");
                }
            }
        }
    }

    #[test]
    fn set_4d_matches_next_1d() {
        for kind in [SamplerKind::Sobol, SamplerKind::Independent] {
            for d in [0, 4, 8, 120, 128, 1024] {
                let mut a = SampleStream::new(kind, 3, 77, 5);
                let mut b = a;
                b.set_dimension(d);
                let one = [b.next_1d(), b.next_1d(), b.next_1d(), b.next_1d()];
                assert_eq!(a.set_4d(d), one, "{kind:?} dimension {d}");
                assert_eq!(a.dimension(), d + 4);
            }
        }
    }

    #[test]
    fn streams_are_deterministic_and_keyed() {
        let a = SampleStream::new(SamplerKind::Sobol, 1, 2, 3).next_2d();
        let b = SampleStream::new(SamplerKind::Sobol, 1, 2, 3).next_2d();
        let c = SampleStream::new(SamplerKind::Sobol, 1, 3, 3).next_2d();
        let d = SampleStream::new(SamplerKind::Sobol, 2, 2, 3).next_2d();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }

    #[test]
    fn high_dimensions_and_indices_stay_in_range() {
        let mut st = SampleStream::new(SamplerKind::Sobol, 0, 0, 70_000);
        st.set_dimension(1000);
        for _ in 0..100 {
            let v = st.next_1d();
            assert!((0.0..1.0).contains(&v));
        }
    }
}
