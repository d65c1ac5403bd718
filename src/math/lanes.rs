//! Eight-lane `f32` arithmetic in 256-bit AVX registers, for code that runs
//! eight independent computations side by side (structure of arrays), such
//! as eight paths of the path tracer's lane kernel (`integrator::lanes`).
//!
//! Each operation is the IEEE operation the scalar code does, lane by lane
//! (no fused multiply-adds; `max`/`min` with `f32::max`'s NaN rule), so a
//! lane computes bit for bit what the scalar code computes.
//!
//! Written on `std::arch` rather than left to the auto-vectoriser: plain
//! loops over `[f32; 8]` came out as 4-wide code with shuffles rebuilding
//! the lanes (no faster than one path at a time), and `std::simd` is
//! unstable.
//!
//! **Safety.** The intrinsics need AVX2. Every value of these types is made
//! from an [`Avx2`] token or from another value of them, and a token exists
//! only after the processor was found to have AVX2 ([`Avx2::detect`]), so
//! the `unsafe` blocks below only run where the instructions exist. In code
//! compiled without AVX2 the intrinsics are calls instead of inlined
//! instructions: correct but slow, so callers run this code from the render
//! loop's x86-64-v3 copy.
#![allow(unsafe_code)]

use super::Vec3;
use std::arch::x86_64::*;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// Number of lanes.
pub const W: usize = 8;

/// Proof that this processor has AVX2 (see the module's safety note).
#[derive(Clone, Copy, Debug)]
pub struct Avx2 {
    _private: (),
}

impl Avx2 {
    /// The token, when AVX2 is there (and `ECLAT_ISA=baseline` is not set).
    pub fn detect() -> Option<Avx2> {
        crate::render::v3_enabled().then_some(Avx2 { _private: () })
    }
    /// All lanes `v`.
    #[inline(always)]
    pub fn splat(self, v: f32) -> F8 {
        // SAFETY: the token proves AVX2 (module note).
        F8(unsafe { _mm256_set1_ps(v) })
    }
    /// Lanes from an array.
    #[inline(always)]
    pub fn load(self, v: &[f32; W]) -> F8 {
        // SAFETY: as in `splat`; the array holds eight floats.
        F8(unsafe { _mm256_loadu_ps(v.as_ptr()) })
    }
    /// `u32` lanes from an array.
    #[inline(always)]
    pub fn load_u(self, v: &[u32; W]) -> U8 {
        // SAFETY: as in `load`.
        U8(unsafe { _mm256_loadu_si256(v.as_ptr().cast()) })
    }
    /// All `u32` lanes `v`.
    #[inline(always)]
    pub fn splat_u(self, v: u32) -> U8 {
        // SAFETY: as in `splat`.
        U8(unsafe { _mm256_set1_epi32(v as i32) })
    }
    /// Lane `i` true where bit `i` of `bits` is set.
    #[inline(always)]
    pub fn mask(self, bits: u32) -> M8 {
        // SAFETY: as in `splat`.
        unsafe {
            let lane_bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
            let b = _mm256_and_si256(_mm256_set1_epi32(bits as i32), lane_bits);
            M8(_mm256_castsi256_ps(_mm256_cmpeq_epi32(b, lane_bits)))
        }
    }
    /// The transpose of eight rows of eight floats: `out[k][i] = rows[i][k]`
    /// (eight rows of one value per lane to eight lanes of one value per
    /// row, in 24 shuffles instead of 64 scalar moves).
    #[inline(always)]
    pub fn transpose(self, rows: &[[f32; W]; W]) -> [[f32; W]; W] {
        // SAFETY: as in `load`; every array holds eight floats.
        unsafe {
            let r: [__m256; W] = std::array::from_fn(|i| _mm256_loadu_ps(rows[i].as_ptr()));
            // Pairs of rows interleaved, then pairs of pairs, then halves.
            let (t0, t1) = (_mm256_unpacklo_ps(r[0], r[1]), _mm256_unpackhi_ps(r[0], r[1]));
            let (t2, t3) = (_mm256_unpacklo_ps(r[2], r[3]), _mm256_unpackhi_ps(r[2], r[3]));
            let (t4, t5) = (_mm256_unpacklo_ps(r[4], r[5]), _mm256_unpackhi_ps(r[4], r[5]));
            let (t6, t7) = (_mm256_unpacklo_ps(r[6], r[7]), _mm256_unpackhi_ps(r[6], r[7]));
            let (s0, s1) = (_mm256_shuffle_ps::<0x44>(t0, t2), _mm256_shuffle_ps::<0xEE>(t0, t2));
            let (s2, s3) = (_mm256_shuffle_ps::<0x44>(t1, t3), _mm256_shuffle_ps::<0xEE>(t1, t3));
            let (s4, s5) = (_mm256_shuffle_ps::<0x44>(t4, t6), _mm256_shuffle_ps::<0xEE>(t4, t6));
            let (s6, s7) = (_mm256_shuffle_ps::<0x44>(t5, t7), _mm256_shuffle_ps::<0xEE>(t5, t7));
            let c = [
                _mm256_permute2f128_ps::<0x20>(s0, s4),
                _mm256_permute2f128_ps::<0x20>(s1, s5),
                _mm256_permute2f128_ps::<0x20>(s2, s6),
                _mm256_permute2f128_ps::<0x20>(s3, s7),
                _mm256_permute2f128_ps::<0x31>(s0, s4),
                _mm256_permute2f128_ps::<0x31>(s1, s5),
                _mm256_permute2f128_ps::<0x31>(s2, s6),
                _mm256_permute2f128_ps::<0x31>(s3, s7),
            ];
            let mut out = [[0.0f32; W]; W];
            for (o, v) in out.iter_mut().zip(c) {
                _mm256_storeu_ps(o.as_mut_ptr(), v);
            }
            out
        }
    }
    /// Eight vectors from three coordinate arrays.
    #[inline(always)]
    pub fn load_v(self, v: &[[f32; W]; 3]) -> V8 {
        V8 { x: self.load(&v[0]), y: self.load(&v[1]), z: self.load(&v[2]) }
    }
}

/// Eight `f32` lanes.
#[derive(Clone, Copy, Debug)]
pub struct F8(__m256);

/// Eight lane conditions, each all ones (true) or zero (false).
#[derive(Clone, Copy, Debug)]
pub struct M8(__m256);

/// Eight `u32` lanes.
#[derive(Clone, Copy, Debug)]
pub struct U8(__m256i);

/// Eight 3-vectors, one coordinate per [`F8`].
#[derive(Clone, Copy, Debug)]
pub struct V8 {
    /// x coordinates.
    pub x: F8,
    /// y coordinates.
    pub y: F8,
    /// z coordinates.
    pub z: F8,
}

// SAFETY (every `unsafe` block from here on): one of the operands is a
// value of these types, which exists only where AVX2 does (module note).

impl F8 {
    /// All lanes `v` (the token comes from `self`).
    #[inline(always)]
    pub fn splat_like(self, v: f32) -> F8 {
        F8(unsafe { _mm256_set1_ps(v) })
    }
    /// The lanes as an array.
    #[inline(always)]
    pub fn to_array(self) -> [f32; W] {
        let mut a = [0.0; W];
        unsafe { _mm256_storeu_ps(a.as_mut_ptr(), self.0) };
        a
    }
    /// Square root per lane.
    #[inline(always)]
    pub fn sqrt(self) -> F8 {
        F8(unsafe { _mm256_sqrt_ps(self.0) })
    }
    /// Absolute value per lane.
    #[inline(always)]
    pub fn abs(self) -> F8 {
        F8(unsafe { _mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0) })
    }
    /// `f32::max` per lane, as LLVM lowers it on x86: `maxps(o, self)`,
    /// and `o` where `self` is NaN.
    #[inline(always)]
    pub fn max(self, o: F8) -> F8 {
        unsafe {
            let m = _mm256_max_ps(o.0, self.0);
            F8(_mm256_blendv_ps(m, o.0, _mm256_cmp_ps::<_CMP_UNORD_Q>(self.0, self.0)))
        }
    }
    /// `f32::min` per lane (as [`F8::max`]).
    #[inline(always)]
    pub fn min(self, o: F8) -> F8 {
        unsafe {
            let m = _mm256_min_ps(o.0, self.0);
            F8(_mm256_blendv_ps(m, o.0, _mm256_cmp_ps::<_CMP_UNORD_Q>(self.0, self.0)))
        }
    }
    /// `if self > o { self } else { o }` per lane: SSE's `maxps`, which is
    /// what `glam`'s `Vec3A::max` and `max_element` compute.
    #[inline(always)]
    pub fn max_ps(self, o: F8) -> F8 {
        F8(unsafe { _mm256_max_ps(self.0, o.0) })
    }
    /// `1.0f32.copysign(self)` per lane.
    #[inline(always)]
    pub fn sign_one(self) -> F8 {
        unsafe { F8(_mm256_or_ps(_mm256_and_ps(self.0, _mm256_set1_ps(-0.0)), _mm256_set1_ps(1.0))) }
    }
    /// The lanes' bit patterns.
    #[inline(always)]
    pub fn to_bits(self) -> U8 {
        U8(unsafe { _mm256_castps_si256(self.0) })
    }
    /// Lanes from bit patterns.
    #[inline(always)]
    pub fn from_bits(b: U8) -> F8 {
        F8(unsafe { _mm256_castsi256_ps(b.0) })
    }
    /// `self < o` per lane (false with NaN, like `<`).
    #[inline(always)]
    pub fn lt(self, o: F8) -> M8 {
        M8(unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0) })
    }
    /// `self > o` per lane.
    #[inline(always)]
    pub fn gt(self, o: F8) -> M8 {
        M8(unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(self.0, o.0) })
    }
    /// `self == o` per lane.
    #[inline(always)]
    pub fn eq(self, o: F8) -> M8 {
        M8(unsafe { _mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, o.0) })
    }
    /// Finite (neither infinite nor NaN) per lane.
    #[inline(always)]
    pub fn is_finite(self) -> M8 {
        self.abs().lt(self.splat_like(f32::INFINITY))
    }
    /// Infinite per lane.
    #[inline(always)]
    pub fn is_infinite(self) -> M8 {
        self.abs().eq(self.splat_like(f32::INFINITY))
    }
}

macro_rules! f8_binop {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for F8 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, o: F8) -> F8 {
                F8(unsafe { $intr(self.0, o.0) })
            }
        }
        impl $tr<f32> for F8 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, o: f32) -> F8 {
                self.$f(self.splat_like(o))
            }
        }
        impl $tr<F8> for f32 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, o: F8) -> F8 {
                o.splat_like(self).$f(o)
            }
        }
    };
}
f8_binop!(Add, add, _mm256_add_ps);
f8_binop!(Sub, sub, _mm256_sub_ps);
f8_binop!(Mul, mul, _mm256_mul_ps);
f8_binop!(Div, div, _mm256_div_ps);

impl Neg for F8 {
    type Output = F8;
    #[inline(always)]
    fn neg(self) -> F8 {
        F8(unsafe { _mm256_xor_ps(self.0, _mm256_set1_ps(-0.0)) })
    }
}

impl M8 {
    /// Bit `i` set when lane `i` is true.
    #[inline(always)]
    pub fn bits(self) -> u32 {
        unsafe { _mm256_movemask_ps(self.0) as u32 }
    }
    /// `a` where true, `b` where false.
    #[inline(always)]
    pub fn select(self, a: F8, b: F8) -> F8 {
        F8(unsafe { _mm256_blendv_ps(b.0, a.0, self.0) })
    }
    /// [`M8::select`] on `u32` lanes.
    #[inline(always)]
    pub fn select_u(self, a: U8, b: U8) -> U8 {
        U8(unsafe { _mm256_castps_si256(_mm256_blendv_ps(_mm256_castsi256_ps(b.0), _mm256_castsi256_ps(a.0), self.0)) })
    }
    /// [`M8::select`] on vectors.
    #[inline(always)]
    pub fn select_v(self, a: V8, b: V8) -> V8 {
        V8 { x: self.select(a.x, b.x), y: self.select(a.y, b.y), z: self.select(a.z, b.z) }
    }
}

impl BitAnd for M8 {
    type Output = M8;
    #[inline(always)]
    fn bitand(self, o: M8) -> M8 {
        M8(unsafe { _mm256_and_ps(self.0, o.0) })
    }
}
impl BitOr for M8 {
    type Output = M8;
    #[inline(always)]
    fn bitor(self, o: M8) -> M8 {
        M8(unsafe { _mm256_or_ps(self.0, o.0) })
    }
}
impl Not for M8 {
    type Output = M8;
    #[inline(always)]
    fn not(self) -> M8 {
        unsafe { M8(_mm256_xor_ps(self.0, _mm256_castsi256_ps(_mm256_set1_epi32(-1)))) }
    }
}

impl U8 {
    /// The lanes as an array.
    #[inline(always)]
    pub fn to_array(self) -> [u32; W] {
        let mut a = [0; W];
        unsafe { _mm256_storeu_si256(a.as_mut_ptr().cast(), self.0) };
        a
    }
    /// Wrapping sum per lane.
    #[inline(always)]
    pub fn wrapping_add(self, o: U8) -> U8 {
        U8(unsafe { _mm256_add_epi32(self.0, o.0) })
    }
    /// Bitwise and per lane.
    #[inline(always)]
    pub fn and(self, o: U8) -> U8 {
        U8(unsafe { _mm256_and_si256(self.0, o.0) })
    }
    /// Bitwise or per lane.
    #[inline(always)]
    pub fn or(self, o: U8) -> U8 {
        U8(unsafe { _mm256_or_si256(self.0, o.0) })
    }
    /// All ones where `self` and `o` differ in the top bit, else zero.
    #[inline(always)]
    pub fn top_bits_differ(self, o: U8) -> U8 {
        U8(unsafe { _mm256_srai_epi32::<31>(_mm256_xor_si256(self.0, o.0)) })
    }
    /// `self == o` per lane.
    #[inline(always)]
    pub fn eq(self, o: U8) -> M8 {
        M8(unsafe { _mm256_castsi256_ps(_mm256_cmpeq_epi32(self.0, o.0)) })
    }
    /// `self > o` per lane, both below 2³¹ (a signed compare).
    #[inline(always)]
    pub fn gt(self, o: U8) -> M8 {
        M8(unsafe { _mm256_castsi256_ps(_mm256_cmpgt_epi32(self.0, o.0)) })
    }
    /// `self < o` per lane, both below 2³¹.
    #[inline(always)]
    pub fn lt(self, o: U8) -> M8 {
        o.gt(self)
    }
    /// The mask's lanes as `u32` (all ones or zero).
    #[inline(always)]
    pub fn from_mask(m: M8) -> U8 {
        U8(unsafe { _mm256_castps_si256(m.0) })
    }
    /// `self + 1` where `m`, else `self`.
    #[inline(always)]
    pub fn increment(self, m: M8) -> U8 {
        // A true lane is all ones (−1): subtracting it adds one.
        U8(unsafe { _mm256_sub_epi32(self.0, U8::from_mask(m).0) })
    }
    /// All lanes `v` (the token comes from `self`).
    #[inline(always)]
    pub fn splat_as(self, v: u32) -> U8 {
        U8(unsafe { _mm256_set1_epi32(v as i32) })
    }
}

impl V8 {
    /// Lane `i` as a [`Vec3`] (from the stored arrays; for per-lane code).
    #[inline(always)]
    pub fn lanes(&self) -> [[f32; W]; 3] {
        [self.x.to_array(), self.y.to_array(), self.z.to_array()]
    }
    /// `(x·x' + y·y') + z·z'`: the order of `Vec3::dot` and of `glam`'s SSE2 `Vec3A::dot`.
    #[inline(always)]
    pub fn dot(self, o: V8) -> F8 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Cross product, each coordinate as `a·b − c·d` (as `glam` computes it).
    #[inline(always)]
    pub fn cross(self, o: V8) -> V8 {
        V8 { x: self.y * o.z - o.y * self.z, y: self.z * o.x - o.z * self.x, z: self.x * o.y - o.x * self.y }
    }
    /// Absolute value per coordinate.
    #[inline(always)]
    pub fn abs(self) -> V8 {
        V8 { x: self.x.abs(), y: self.y.abs(), z: self.z.abs() }
    }
    /// `glam`'s `Vec3A::max` (SSE `maxps` per coordinate).
    #[inline(always)]
    pub fn max_ps(self, o: V8) -> V8 {
        V8 { x: self.x.max_ps(o.x), y: self.y.max_ps(o.y), z: self.z.max_ps(o.z) }
    }
    /// `glam`'s `Vec3A::max_element`: `maxps(maxps(x, y), z)`.
    #[inline(always)]
    pub fn max_element(self) -> F8 {
        self.x.max_ps(self.y).max_ps(self.z)
    }
    /// All three coordinates zero (either sign) per lane.
    #[inline(always)]
    pub fn is_zero(self) -> M8 {
        let z = self.x.splat_like(0.0);
        self.x.eq(z) & self.y.eq(z) & self.z.eq(z)
    }
    /// `glam`'s `normalize_or_zero`: times `1 / sqrt(|v|²)` when that is
    /// finite and positive, else zero.
    #[inline(always)]
    pub fn normalize_or_zero(self) -> V8 {
        let rcp = 1.0 / self.dot(self).sqrt();
        let zero = rcp.splat_like(0.0);
        let ok = rcp.is_finite() & rcp.gt(zero);
        ok.select_v(self * rcp, V8 { x: zero, y: zero, z: zero })
    }
}

impl Add for V8 {
    type Output = V8;
    #[inline(always)]
    fn add(self, o: V8) -> V8 {
        V8 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
}
impl Sub for V8 {
    type Output = V8;
    #[inline(always)]
    fn sub(self, o: V8) -> V8 {
        V8 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
}
impl Mul<F8> for V8 {
    type Output = V8;
    #[inline(always)]
    fn mul(self, s: F8) -> V8 {
        V8 { x: self.x * s, y: self.y * s, z: self.z * s }
    }
}
impl std::ops::Div<F8> for V8 {
    type Output = V8;
    #[inline(always)]
    fn div(self, s: F8) -> V8 {
        V8 { x: self.x / s, y: self.y / s, z: self.z / s }
    }
}
impl Neg for V8 {
    type Output = V8;
    #[inline(always)]
    fn neg(self) -> V8 {
        V8 { x: -self.x, y: -self.y, z: -self.z }
    }
}

/// A [`Vec3`] from lane `i` of three coordinate arrays.
#[inline(always)]
pub fn lane3(v: &[[f32; W]; 3], i: usize) -> Vec3 {
    Vec3::new(v[0][i], v[1][i], v[2][i])
}

/// Writes `p` into lane `i` of three coordinate arrays.
#[inline(always)]
pub fn set_lane3(v: &mut [[f32; W]; 3], i: usize, p: Vec3) {
    (v[0][i], v[1][i], v[2][i]) = (p.x, p.y, p.z);
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3A;

    fn arrays(seed: u32) -> [[f32; W]; 3] {
        let mut s = seed;
        let mut c = || {
            s = s.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
            (s >> 8) as f32 / (1u32 << 24) as f32 * 4.0 - 2.0
        };
        let mut a = [[0.0; W]; 3];
        for row in a.iter_mut() {
            for v in row.iter_mut() {
                *v = c();
            }
        }
        a
    }

    /// The lane operations give `glam`'s and `f32`'s results bit for bit.
    #[test]
    fn lanes_match_scalar() {
        let Some(t) = Avx2::detect() else { return };
        for seed in 0..200 {
            let (ea, eb) = (arrays(seed), arrays(seed + 1000));
            let (a, b) = (t.load_v(&ea), t.load_v(&eb));
            let dot = a.dot(b).to_array();
            let cross = a.cross(b).lanes();
            let n = a.normalize_or_zero().lanes();
            let m = a.abs().max_element().to_array();
            let mx = a.x.max(b.x).to_array();
            let mn = a.y.min(b.y).to_array();
            let sq = a.z.abs().sqrt().to_array();
            let sg = a.x.sign_one().to_array();
            for i in 0..W {
                let (va, vb) = (Vec3A::from(lane3(&ea, i)), Vec3A::from(lane3(&eb, i)));
                assert_eq!(dot[i].to_bits(), va.dot(vb).to_bits());
                assert_eq!(dot[i].to_bits(), lane3(&ea, i).dot(lane3(&eb, i)).to_bits());
                assert_eq!(lane3(&cross, i), Vec3::from(va.cross(vb)));
                assert_eq!(lane3(&n, i), Vec3::from(va.normalize_or_zero()));
                assert_eq!(m[i].to_bits(), va.abs().max_element().to_bits());
                assert_eq!(mx[i].to_bits(), ea[0][i].max(eb[0][i]).to_bits());
                assert_eq!(mn[i].to_bits(), ea[1][i].min(eb[1][i]).to_bits());
                assert_eq!(sq[i].to_bits(), ea[2][i].abs().sqrt().to_bits());
                assert_eq!(sg[i], 1.0f32.copysign(ea[0][i]));
            }
        }
        // Zero, NaN and infinities take the scalar paths' branches.
        let special = [0.0, -0.0, f32::NAN, f32::INFINITY, -f32::INFINITY, 1e-30, -1e30, 2.0];
        let s = t.load(&special);
        let r = t.load(&[0.0, 0.0, 1.0, f32::NAN, 0.5, -0.0, f32::NAN, -3.0]);
        let (mx, mn) = (s.max(r).to_array(), s.min(r).to_array());
        let rr = r.to_array();
        for i in 0..W {
            assert_eq!(mx[i].to_bits(), special[i].max(rr[i]).to_bits(), "max lane {i}");
            assert_eq!(mn[i].to_bits(), special[i].min(rr[i]).to_bits(), "min lane {i}");
        }
        assert_eq!(s.is_finite().bits(), 0b1110_0011);
        assert_eq!(s.is_infinite().bits(), 0b0001_1000);
        let z = t.splat(0.0);
        assert_eq!(V8 { x: z, y: z, z }.normalize_or_zero().lanes(), [[0.0; W]; 3]);
    }

    #[test]
    fn transpose_swaps_rows_and_lanes() {
        let Some(t) = Avx2::detect() else { return };
        let rows: [[f32; W]; W] = std::array::from_fn(|i| std::array::from_fn(|k| (10 * i + k) as f32));
        let out = t.transpose(&rows);
        for (i, row) in rows.iter().enumerate() {
            for (k, &x) in row.iter().enumerate() {
                assert_eq!(out[k][i], x, "row {i} lane {k}");
            }
        }
    }

    #[test]
    fn masks_select_and_count() {
        let Some(t) = Avx2::detect() else { return };
        let m = t.mask(0b1010_0110);
        assert_eq!(m.bits(), 0b1010_0110);
        let s = m.select(t.splat(1.0), t.splat(2.0)).to_array();
        for (i, v) in s.iter().enumerate() {
            assert_eq!(*v, if 0b1010_0110 >> i & 1 == 1 { 1.0 } else { 2.0 });
        }
        assert_eq!((!m).bits(), 0b0101_1001);
        let d = t.load_u(&[0, 1, 2, 3, 4, 5, 6, 7]).increment(m).to_array();
        assert_eq!(d, [0, 2, 3, 3, 4, 6, 6, 8]);
    }
}
