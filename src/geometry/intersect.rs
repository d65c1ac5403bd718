//! Ray–triangle intersection and robust secondary-ray spawning.
//!
//! [`intersect_triangle`] is the watertight test of Woop, Benthin & Wald,
//! "Watertight Ray/Triangle Intersection" (JCGT 2013), in the formulation of
//! pbrt-v4: the triangle is translated to the ray origin, permuted so that the
//! dominant ray axis becomes `z`, sheared so the ray becomes `+z`, and the hit
//! is decided by the signs of three 2D edge functions. An edge shared by two
//! triangles gives bit-identical (negated) edge values for both, and values
//! that round to zero are recomputed in `f64` (exact sign): rays through
//! shared edges and vertices never slip through a closed mesh.
//!
//! [`offset_ray_origin`] and [`spawn_ray_to`] move ray origins off the
//! surface they start on, so secondary rays do not re-hit it ("acne").

use super::Ray;
use crate::math::{Vec3, Vec4};
use glam::Vec3A;

/// `gamma(n) = n u / (1 - n u)` with `u` the unit round-off of `f32`
/// (Higham's error-bound constant, as in pbrt).
const fn gamma(n: u32) -> f64 {
    let u = f32::EPSILON as f64 * 0.5;
    n as f64 * u / (1.0 - n as f64 * u)
}

/// Relative part of the self-intersection offset: about 32 ulps of the
/// largest coordinate magnitude of the point.
pub(crate) const OFFSET_REL: f32 = 1.0 / (1u32 << 18) as f32;
/// Absolute part of the self-intersection offset (matters near the origin;
/// the same constant as Wächter & Binder's `float_scale`).
pub(crate) const OFFSET_ABS: f32 = 1.0 / (1u32 << 16) as f32;

/// A ray prepared for repeated watertight triangle tests: origin, dominant
/// axis and shear constants are computed once per ray.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WatertightRay {
    /// Ray origin (vertices are translated by it).
    o: Vec3,
    /// Index of the largest `|d|` component; it becomes the local `z`.
    pub(crate) kz: usize,
    /// The axes that become the local `x` and `y` (`kz + 1`, `kz + 2`,
    /// cyclically): [`WatertightRay::candidates4`] reads the vertex
    /// coordinates through them at run time, so the traversal has one copy
    /// for every axis instead of one per axis behind a branch on `kz`.
    kx: usize,
    /// See `kx`.
    ky: usize,
    /// The origin's `kx`, `ky` and `kz` coordinates (what
    /// [`WatertightRay::candidates4`] subtracts from a block's vertices).
    op: [f32; 3],
    /// Shear `-d.x / d.z` in the permuted frame.
    sx: f32,
    /// Shear `-d.y / d.z` in the permuted frame.
    sy: f32,
    /// Scale `1 / d.z` in the permuted frame.
    sz: f32,
    /// `|d.x|` in the permuted frame (scales the shear's rounding error).
    adx: f32,
    /// `|d.y|` in the permuted frame.
    ady: f32,
}

/// Four triangles translated to the ray origin, permuted and sheared
/// (lane `j` is triangle `j`): `x`, `y` and the unscaled `z` of each vertex
/// and the three `f32` edge functions, as [`WatertightRay::hit`] computes them.
pub(crate) struct Sheared4 {
    x: [Vec4; 3],
    y: [Vec4; 3],
    z: [Vec4; 3],
    e: [Vec4; 3],
}

/// Cyclic permutation moving component `K` to `z` (`kx = K+1`, `ky = K+2`).
/// Being a rotation it preserves orientation; `K` is a compile-time constant
/// so the hot loop has no per-vertex branching.
#[inline(always)]
fn permute<const K: usize>(v: Vec3) -> Vec3 {
    match K {
        0 => Vec3::new(v.y, v.z, v.x),
        1 => Vec3::new(v.z, v.x, v.y),
        _ => v,
    }
}

impl WatertightRay {
    /// Precomputes the permutation and shear for `ray`.
    #[inline]
    pub(crate) fn new(ray: &Ray) -> WatertightRay {
        // The dominant axis without branches: for diffuse bounces it is a
        // coin toss, and its two nested branches were a quarter of the path
        // tracer's mispredicted branches (cachegrind `--branch-sim`).
        use std::hint::select_unpredictable as select;
        let a = ray.d.abs();
        let kz: usize = select(a.x > a.y, select(a.x > a.z, 0, 2), select(a.y > a.z, 1, 2));
        let (kx, ky) = (select(kz == 2, 0, kz + 1), select(kz == 0, 2, kz.wrapping_sub(1)));
        // `permute::<kz>(ray.d)`, by index (`kz + 1`, `kz + 2` into the
        // doubled coordinates).
        let da = [ray.d.x, ray.d.y, ray.d.z, ray.d.x, ray.d.y];
        let d = Vec3::new(da[kz + 1], da[kz + 2], da[kz]);
        let sz = 1.0 / d.z;
        let oa = [ray.o.x, ray.o.y, ray.o.z, ray.o.x, ray.o.y];
        let op = [oa[kz + 1], oa[kz + 2], oa[kz]];
        WatertightRay { o: ray.o, kz, kx, ky, op, sx: -d.x * sz, sy: -d.y * sz, sz, adx: d.x.abs(), ady: d.y.abs() }
    }

    /// A ray from its fields as [`WatertightRay::new`] computes them (the
    /// path tracer's lanes compute them for eight rays at once, with the
    /// same operations): origin `o`, the axes `k = [kx, ky, kz]`, the
    /// origin `op` in the permuted frame, and `s = [sx, sy, sz, adx, ady]`.
    #[inline(always)]
    pub(crate) fn from_parts(o: Vec3, k: [usize; 3], op: [f32; 3], s: [f32; 5]) -> WatertightRay {
        let [kx, ky, kz] = k;
        let [sx, sy, sz, adx, ady] = s;
        WatertightRay { o, kz, kx, ky, op, sx, sy, sz, adx, ady }
    }

    /// Watertight test against one triangle, with `K == self.kz`.
    ///
    /// Returns `(t, b1, b2)` for `t` in `(0, t_max)`; `t` is conservatively
    /// positive (a rounding-error bound), so hits at the origin are rejected.
    #[inline(always)]
    pub(crate) fn hit<const K: usize>(&self, t_max: f32, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<(f32, f32, f32)> {
        debug_assert_eq!(K, self.kz);
        // Translate, permute, shear (x, y only; z is scaled later, on hits).
        let p0 = permute::<K>(v0 - self.o);
        let p1 = permute::<K>(v1 - self.o);
        let p2 = permute::<K>(v2 - self.o);
        let (x0, y0) = (p0.x + self.sx * p0.z, p0.y + self.sy * p0.z);
        let (x1, y1) = (p1.x + self.sx * p1.z, p1.y + self.sy * p1.z);
        let (x2, y2) = (p2.x + self.sx * p2.z, p2.y + self.sy * p2.z);
        // Edge functions. The f32 values of a shared edge are exact negations
        // for both triangles (commutative products, symmetric rounding); when
        // one is zero the three are recomputed in f64, where the products of
        // f32 values are exact, so the sign is exact (Woop et al. §3.3).
        let e0 = x1 * y2 - y1 * x2;
        let e1 = x2 * y0 - y2 * x0;
        let e2 = x0 * y1 - y0 * x1;
        self.hit_sheared::<false>(t_max, || ([x0, x1, x2], [y0, y1, y2]), [p0.z, p1.z, p2.z], [e0, e1, e2])
    }

    /// The rest of [`WatertightRay::hit`] from the sheared vertices (`xy`
    /// gives their `x` and `y`, needed only in the rare cases; `z` unscaled,
    /// in the permuted frame) and their `f32` edge functions `e`.
    ///
    /// `PRETESTED`: `e` passed the sign test of
    /// [`WatertightRay::candidates4`] (no mixed signs unless one is zero),
    /// so the sign test is needed only after the `f64` recomputation.
    #[inline(always)]
    fn hit_sheared<const PRETESTED: bool>(
        &self,
        t_max: f32,
        xy: impl Fn() -> ([f32; 3], [f32; 3]),
        z: [f32; 3],
        e: [f32; 3],
    ) -> Option<(f32, f32, f32)> {
        let [mut e0, mut e1, mut e2] = e;
        let recomputed = e0 == 0.0 || e1 == 0.0 || e2 == 0.0;
        if recomputed {
            let ([x0, x1, x2], [y0, y1, y2]) = xy();
            let (dx0, dy0, dx1, dy1, dx2, dy2) = (x0 as f64, y0 as f64, x1 as f64, y1 as f64, x2 as f64, y2 as f64);
            e0 = (dx1 * dy2 - dy1 * dx2) as f32;
            e1 = (dx2 * dy0 - dy2 * dx0) as f32;
            e2 = (dx0 * dy1 - dy0 * dx1) as f32;
        }
        if (recomputed || !PRETESTED) && (e0 < 0.0 || e1 < 0.0 || e2 < 0.0) && (e0 > 0.0 || e1 > 0.0 || e2 > 0.0) {
            return None;
        }
        let (e0, e1, e2) = (e0 as f64, e1 as f64, e2 as f64);
        let det = e0 + e1 + e2;
        if det == 0.0 {
            return None;
        }
        let (z0, z1, z2) = (z[0] * self.sz, z[1] * self.sz, z[2] * self.sz);
        let t_scaled = e0 * z0 as f64 + e1 * z1 as f64 + e2 * z2 as f64;
        let inv_det = 1.0 / det;
        let t = (t_scaled * inv_det) as f32;
        // Also rejects NaN (degenerate rays, non-finite vertices).
        if !(t < t_max && t > 0.0) {
            return None;
        }
        // Conservative `t > 0`. The computed `t` is a convex combination of
        // the z_i, so a triangle whose z_i all exceed their rounding error
        // lies in front of the origin and any hit has `t > 0`. Otherwise the
        // triangle straddles the origin (the self-intersection case): bound
        // the error of `t` from the rounding of z_i and of the edge functions
        // (whose errors only act through the spread of the z_i) and require
        // `t` to exceed it. Unlike pbrt-v4's bound this does not grow with
        // (distance / triangle size), which would drop small, distant hits.
        // No NaN reaches this point (a NaN z_i, x_i or y_i makes `t` NaN,
        // rejected above), so plain comparisons give `f32::max`'s and
        // `min`'s values without their NaN handling.
        let max = |a: f32, b: f32| if a > b { a } else { b };
        let min = |a: f32, b: f32| if a < b { a } else { b };
        let max_z = max(max(z0.abs(), z1.abs()), z2.abs()) as f64;
        let min_z = min(min(z0, z1), z2) as f64;
        let delta_z = gamma(3) * max_z;
        if min_z <= delta_z {
            let ([x0, x1, x2], [y0, y1, y2]) = xy();
            let max_x = max(max(x0.abs(), x1.abs()), x2.abs()) as f64;
            let max_y = max(max(y0.abs(), y1.abs()), y2.abs()) as f64;
            let delta_x = gamma(5) * (max_x + self.adx as f64 * max_z);
            let delta_y = gamma(5) * (max_y + self.ady as f64 * max_z);
            let delta_e = 2.0 * (gamma(2) * max_x * max_y + delta_y * max_x + delta_x * max_y);
            let denom = det.abs() - 3.0 * delta_e;
            if denom <= 0.0 {
                return None;
            }
            let max_zs = max(max(z0, z1), z2) as f64;
            let spread = max_zs - min_z + 2.0 * delta_z;
            let delta_t = delta_z + 3.0 * delta_e * spread / denom + gamma(1) * t as f64;
            if (t as f64) <= delta_t {
                return None;
            }
        }
        Some((t, (e1 * inv_det) as f32, (e2 * inv_det) as f32))
    }

    /// The edge-function test of [`WatertightRay::hit`] on four triangles at
    /// once (`v[k][a]`: coordinate `a` of vertex `k`, one triangle per lane):
    /// returns a bit mask of the lanes `hit` may accept. A lane is dropped
    /// only when its `f32` edge values, computed with exactly the operations
    /// of `hit`, have mixed signs and none is zero (`hit` rejects those
    /// without its `f64` fallback); the result of `hit` on the remaining
    /// lanes decides.
    ///
    /// Also returns the sheared vertices and edge values, from which
    /// [`WatertightRay::hit_lane`] finishes the test of one lane.
    #[inline(always)]
    pub(crate) fn candidates4(&self, v: &[[Vec4; 3]; 3]) -> (u32, Sheared4) {
        // Axes of the permuted frame (see `permute`), chosen at run time:
        // reading `vk[kx]` costs the same as a constant index.
        let (kx, ky, kz) = (self.kx, self.ky, self.kz);
        let [ox, oy, oz] = self.op.map(Vec4::splat);
        let (sx, sy) = (Vec4::splat(self.sx), Vec4::splat(self.sy));
        let xy = |vk: &[Vec4; 3]| {
            let (px, py, pz) = (vk[kx] - ox, vk[ky] - oy, vk[kz] - oz);
            (px + sx * pz, py + sy * pz, pz)
        };
        let (x0, y0, z0) = xy(&v[0]);
        let (x1, y1, z1) = xy(&v[1]);
        let (x2, y2, z2) = xy(&v[2]);
        let e0 = x1 * y2 - y1 * x2;
        let e1 = x2 * y0 - y2 * x0;
        let e2 = x0 * y1 - y0 * x1;
        let z = Vec4::ZERO;
        let neg = e0.cmplt(z) | e1.cmplt(z) | e2.cmplt(z);
        let pos = e0.cmpgt(z) | e1.cmpgt(z) | e2.cmpgt(z);
        let zero = e0.cmpeq(z) | e1.cmpeq(z) | e2.cmpeq(z);
        let sheared = Sheared4 { x: [x0, x1, x2], y: [y0, y1, y2], z: [z0, z1, z2], e: [e0, e1, e2] };
        ((!(neg & pos) | zero).bitmask(), sheared)
    }

    /// [`WatertightRay::hit`] on lane `j` (0..4) of the triangles whose
    /// sheared vertices [`WatertightRay::candidates4`] computed: the same
    /// `f32` values, so the same answer bit for bit, without gathering and
    /// transforming the vertices again. `j` must be one of the lanes
    /// `candidates4` returned (their sign test is then skipped).
    #[inline(always)]
    pub(crate) fn hit_lane(&self, t_max: f32, s: &Sheared4, j: usize) -> Option<(f32, f32, f32)> {
        let lane = |v: &[Vec4; 3]| v.map(|c| c.to_array()[j & 3]);
        self.hit_sheared::<true>(t_max, || (lane(&s.x), lane(&s.y)), lane(&s.z), lane(&s.e))
    }

    /// Runtime-dispatched [`WatertightRay::hit`].
    #[inline]
    fn hit_dyn(&self, t_max: f32, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<(f32, f32, f32)> {
        match self.kz {
            0 => self.hit::<0>(t_max, v0, v1, v2),
            1 => self.hit::<1>(t_max, v0, v1, v2),
            _ => self.hit::<2>(t_max, v0, v1, v2),
        }
    }
}

/// Watertight ray–triangle intersection (Woop, Benthin & Wald 2013).
///
/// Returns `(t, b1, b2)` with `t` in `(0, t_max)` and `b1`, `b2` the
/// barycentric weights of `v1` and `v2` (the weight of `v0` is
/// `1 - b1 - b2`). Both faces are hit (no backface culling). Rays through an
/// edge or vertex shared by two triangles hit at least one of them. Parallel
/// rays, degenerate triangles, zero directions and non-finite input miss.
#[inline]
pub fn intersect_triangle(ray: &Ray, t_max: f32, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<(f32, f32, f32)> {
    WatertightRay::new(ray).hit_dyn(t_max, v0, v1, v2)
}

/// Robust self-intersection avoidance: offsets the surface point `p`
/// (geometric normal `ng`, any length) along `±ng`, toward the side of the
/// direction `w` the new ray will travel.
///
/// The offset distance is an error bound for `p` that scales with its
/// magnitude, `2^-18 ‖p‖∞ + 2^-16` (pbrt-v4's error-bound offset with the
/// bound estimated from `|p|`, of the same size as the integer-ULP offset of
/// Wächter & Binder); each coordinate is then rounded one more ulp away from
/// `p`, as in pbrt-v4. This assumes `p` was computed by barycentric
/// interpolation of the triangle's vertices (as the BVH's `b1`, `b2` allow),
/// not as `o + t d` from a distant origin. A zero `ng` returns `p` unchanged.
#[inline(always)]
pub fn offset_ray_origin(p: Vec3, ng: Vec3, w: Vec3) -> Vec3 {
    // SIMD lanes, the same operations as the scalar code (see `spawn_ray_to`).
    let n = unit_or_zero(ng.into());
    if n == Vec3A::ZERO {
        return p;
    }
    let n = if n.dot(w.into()) < 0.0 { -n } else { n };
    let off = n * offset_distance(p.into());
    ulp_away3(Vec3A::from(p) + off, off).into()
}

/// [`ulp_away`] on three lanes at once: SSE2 integer operations on x86-64
/// (the same bits: a test checks), else lane by lane.
#[inline(always)]
#[allow(unsafe_code)]
fn ulp_away3(q: Vec3A, o: Vec3A) -> Vec3A {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: SSE2 is part of the x86-64 baseline: every x86_64 CPU has it.
        unsafe { ulp_away3_sse2(q, o) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        Vec3A::new(ulp_away(q.x, o.x), ulp_away(q.y, o.y), ulp_away(q.z, o.z))
    }
}

/// The SSE2 body of [`ulp_away3`] (inlined: SSE2 is the baseline).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
#[inline]
fn ulp_away3_sse2(q: Vec3A, o: Vec3A) -> Vec3A {
    use std::arch::x86_64::*;
    let (qb, ob) = (_mm_castps_si128(q.into()), _mm_castps_si128(o.into()));
    let blend = |m: __m128i, a: __m128i, b: __m128i| _mm_or_si128(_mm_and_si128(m, a), _mm_andnot_si128(m, b));
    let sign = _mm_set1_epi32(i32::MIN);
    let one = _mm_set1_epi32(1);
    let magnitude = _mm_andnot_si128(sign, qb);
    // All ones where `q` and `o` differ in sign (the step goes inward).
    let inward = _mm_srai_epi32::<31>(_mm_xor_si128(qb, ob));
    let stepped = _mm_add_epi32(qb, _mm_or_si128(inward, one));
    let zero = _mm_cmpeq_epi32(magnitude, _mm_setzero_si128());
    let bits = blend(zero, _mm_or_si128(_mm_and_si128(ob, sign), one), stepped);
    let inf = _mm_set1_epi32(0x7f80_0000);
    let movable = _mm_or_si128(_mm_cmplt_epi32(magnitude, inf), _mm_and_si128(_mm_cmpeq_epi32(magnitude, inf), inward));
    // `o > 0 || o < 0`: false for zeros and NaN.
    let ops: __m128 = o.into();
    let nonzero = _mm_castps_si128(_mm_or_ps(_mm_cmplt_ps(ops, _mm_setzero_ps()), _mm_cmpgt_ps(ops, _mm_setzero_ps())));
    Vec3A::from(_mm_castsi128_ps(blend(_mm_and_si128(movable, nonzero), bits, qb)))
}

/// `q.next_up()` when `o > 0`, `q.next_down()` when `o < 0`, else `q`: the
/// same bits for every `q` (a test checks), computed on the integer bits with
/// selects (`select_unpredictable`) instead of branches, since the sign of an
/// offset is a coin toss (the branches were 5 % of a path tracer's
/// mispredictions). A finite non-zero `q` steps its bit pattern by one (up in
/// magnitude when it has `o`'s sign, down otherwise); a zero goes to the
/// smallest subnormal with `o`'s sign; an infinity moves only inward (to
/// `±f32::MAX`) and NaN not at all.
#[cfg(any(test, not(target_arch = "x86_64")))]
#[inline(always)]
fn ulp_away(q: f32, o: f32) -> f32 {
    use std::hint::select_unpredictable;
    let (qb, ob) = (q.to_bits(), o.to_bits());
    let sign = 0x8000_0000u32;
    let magnitude = qb & !sign;
    let outward = (qb ^ ob) & sign == 0;
    let stepped = select_unpredictable(outward, qb.wrapping_add(1), qb.wrapping_sub(1));
    let bits = select_unpredictable(magnitude == 0, (ob & sign) | 1, stepped);
    let movable = magnitude < 0x7f80_0000 || (magnitude == 0x7f80_0000 && !outward);
    let bits = select_unpredictable(o == 0.0 || o.is_nan() || !movable, qb, bits);
    f32::from_bits(bits)
}

/// A shadow ray between two points: from surface point `p0` (normal `n0`) to
/// surface point `p1` (normal `n1`, or [`Vec3::ZERO`] when `p1` is not on a
/// surface, e.g. a point light).
///
/// Both ends are offset off their surfaces toward each other, as in
/// [`offset_ray_origin`] but by a distance scaled by the larger of the two
/// points (the intersection test's rounding grows with both). At a corner
/// (floor meeting a wall) a point on or within rounding error of the shared
/// edge is not moved away from the *other* face by its own normal offset, so
/// an end lying within the offset distance of the other end's surface plane
/// is also pushed along that surface's normal, to the side the other end was
/// offset to: the segment then runs through the open space of the corner.
///
/// Returns `(ray, t_max)` such that `occluded(&ray, t_max)` tests the open
/// segment: `ray.d` spans the offset segment (not unit length) and
/// `t_max <= 1` also leaves out the last offset distance before a surface
/// end (`t_max = 1` for a point-light end).
#[inline(always)]
pub fn spawn_ray_to(p0: Vec3, n0: Vec3, p1: Vec3, n1: Vec3) -> (Ray, f32) {
    // In SIMD lanes (`Vec3A`): the same IEEE operations in the same order as
    // scalar `Vec3` code, so the same ray bit for bit, in fewer instructions.
    let (p0, p1) = (Vec3A::from(p0), Vec3A::from(p1));
    let dist = offset_distance(p0.abs().max(p1.abs()));
    let (n0, n1) = (unit_or_zero(n0.into()), unit_or_zero(n1.into()));
    let s0 = if n0.dot(p1 - p0) < 0.0 { -n0 } else { n0 };
    let mut o = p0 + s0 * dist;
    let s1 = if n1.dot(o - p1) < 0.0 { -n1 } else { n1 };
    let mut end = p1 + s1 * dist;
    // Corners (a zero normal adds nothing).
    if s1.dot(o - p1) < dist {
        o += s1 * dist;
    }
    if s0.dot(end - p0) < dist {
        end += s0 * dist;
    }
    let d = end - o;
    let len = d.length();
    let t_max = if n1 == Vec3A::ZERO {
        1.0
    } else if len > 0.0 {
        1.0 - (dist / len).min(0.25)
    } else {
        0.0
    };
    (Ray::new(o.into(), d.into()), t_max)
}

/// `n.normalize_or_zero()`, skipping the square root and division when
/// `|n|²` is exactly 1 (then the result is `n` itself, bit for bit): the
/// normals passed in are usually normalised already.
#[inline(always)]
fn unit_or_zero(n: Vec3A) -> Vec3A {
    if n.length_squared() == 1.0 {
        n
    } else {
        n.normalize_or_zero()
    }
}

/// The distance [`offset_ray_origin`] moves `p` (before the final ulp
/// rounding); `p` may also be a componentwise bound of several points.
#[inline(always)]
fn offset_distance(p: Vec3A) -> f32 {
    OFFSET_REL * p.abs().max_element() + OFFSET_ABS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ulp_away_is_next_up_or_down() {
        let mut values = vec![
            0.0f32,
            -0.0,
            f32::from_bits(1),
            -f32::from_bits(1),
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE,
            1.0,
            -1.0,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
            1e-30,
            -3.5e12,
        ];
        // Random bit patterns (xorshift), NaNs and subnormals included.
        let mut x = 0x1234_5678u32;
        for _ in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            values.push(f32::from_bits(x));
        }
        // The definition `ulp_away` replaces.
        let reference = |q: f32, o: f32| {
            if o > 0.0 {
                q.next_up()
            } else if o < 0.0 {
                q.next_down()
            } else {
                q
            }
        };
        let same = |a: f32, b: f32| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
        for &q in &values {
            for o in [1.0f32, -1.0, 0.0, -0.0, 1e-40, -1e-40, f32::INFINITY, f32::NEG_INFINITY, f32::NAN] {
                let want = reference(q, o);
                let got = ulp_away(q, o);
                assert!(same(got, want), "q {q:e} ({:#x}) o {o:e}: {got:e}, want {want:e}", q.to_bits());
                // Three lanes: `o`, a zero offset, and `-o`.
                let got3 = ulp_away3(Vec3A::new(q, 1.0, q), Vec3A::new(o, 0.0, -o));
                assert!(
                    same(got3.x, want) && got3.y == 1.0 && same(got3.z, reference(q, -o)),
                    "q {q:e} o {o:e}: {got3}"
                );
            }
        }
    }

    const A: Vec3 = Vec3::new(0.0, 0.0, 0.0);
    const B: Vec3 = Vec3::new(1.0, 0.0, 0.0);
    const C: Vec3 = Vec3::new(0.0, 1.0, 0.0);

    fn down_at(x: f32, y: f32) -> Ray {
        Ray::new(Vec3::new(x, y, 2.0), Vec3::new(0.0, 0.0, -1.0))
    }

    #[test]
    fn hit_interior_reports_t_and_barycentrics() {
        let (t, b1, b2) = intersect_triangle(&down_at(0.25, 0.5), f32::INFINITY, A, B, C).unwrap();
        assert!((t - 2.0).abs() < 1e-6);
        assert!((b1 - 0.25).abs() < 1e-6 && (b2 - 0.5).abs() < 1e-6);
        // Barycentrics reproduce the hit point.
        let p = A * (1.0 - b1 - b2) + B * b1 + C * b2;
        assert!((p - down_at(0.25, 0.5).at(t)).length() < 1e-6);
    }

    #[test]
    fn miss_outside() {
        for (x, y) in [(0.6, 0.6), (-0.1, 0.5), (0.5, -0.1), (2.0, 2.0), (-1.0, -1.0)] {
            assert!(intersect_triangle(&down_at(x, y), f32::INFINITY, A, B, C).is_none(), "{x} {y}");
        }
    }

    #[test]
    fn edges_and_vertices_hit() {
        for (x, y) in [(0.5, 0.0), (0.0, 0.5), (0.5, 0.5), (0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.25, 0.75)] {
            let h = intersect_triangle(&down_at(x, y), f32::INFINITY, A, B, C);
            assert!(h.is_some(), "edge/vertex ({x}, {y}) missed");
        }
    }

    #[test]
    fn parallel_and_degenerate_rays_miss() {
        // In the triangle's plane.
        let r = Ray::new(Vec3::new(-1.0, 0.2, 0.0), Vec3::new(1.0, 0.0, 0.0));
        assert!(intersect_triangle(&r, f32::INFINITY, A, B, C).is_none());
        // Parallel, above the plane.
        let r = Ray::new(Vec3::new(-1.0, 0.2, 0.5), Vec3::new(1.0, 0.1, 0.0));
        assert!(intersect_triangle(&r, f32::INFINITY, A, B, C).is_none());
        // Zero and NaN directions.
        let r = Ray::new(Vec3::new(0.2, 0.2, 1.0), Vec3::ZERO);
        assert!(intersect_triangle(&r, f32::INFINITY, A, B, C).is_none());
        let r = Ray::new(Vec3::new(0.2, 0.2, 1.0), Vec3::new(f32::NAN, 0.0, -1.0));
        assert!(intersect_triangle(&r, f32::INFINITY, A, B, C).is_none());
        // Degenerate triangle (zero area) and NaN vertex.
        assert!(intersect_triangle(&down_at(0.5, 0.0), f32::INFINITY, A, B, B * 0.5).is_none());
        let nan = Vec3::new(f32::NAN, 0.0, 0.0);
        assert!(intersect_triangle(&down_at(0.1, 0.1), f32::INFINITY, nan, B, C).is_none());
    }

    #[test]
    fn both_faces_hit() {
        let up = Ray::new(Vec3::new(0.2, 0.2, -3.0), Vec3::new(0.0, 0.0, 1.0));
        let (t, ..) = intersect_triangle(&up, f32::INFINITY, A, B, C).unwrap();
        assert!((t - 3.0).abs() < 1e-6);
        // Reversed winding as well.
        assert!(intersect_triangle(&up, f32::INFINITY, A, C, B).is_some());
        assert!(intersect_triangle(&down_at(0.2, 0.2), f32::INFINITY, A, C, B).is_some());
    }

    #[test]
    fn small_distant_triangles_hit() {
        // Triangle size / distance down to 1e-7 (pbrt-v4's t bound rejects
        // hits beyond a ratio of about 3e-6).
        for (size, dist) in [(1e-3f32, 1e4f32), (1.0, 1e7), (1e-4, 3e2)] {
            let c = Vec3::new(dist, 0.3 * dist, -0.2 * dist);
            let (a, b, d) = (c, c + Vec3::new(0.0, size, 0.0), c + Vec3::new(0.0, 0.0, size));
            let target = a * 0.4 + b * 0.3 + d * 0.3;
            let o = Vec3::new(0.5, -0.25, 0.125);
            let r = Ray::new(o, target - o);
            let (t, ..) = intersect_triangle(&r, f32::INFINITY, a, b, d).expect("distant hit");
            assert!((t - 1.0).abs() < 1e-3);
        }
    }

    #[test]
    fn t_range_is_open() {
        let r = down_at(0.2, 0.2);
        assert!(intersect_triangle(&r, 2.0, A, B, C).is_none(), "t == t_max must miss");
        assert!(intersect_triangle(&r, 2.0001, A, B, C).is_some());
        assert!(intersect_triangle(&r, 1.0, A, B, C).is_none());
        assert!(intersect_triangle(&r, 0.0, A, B, C).is_none());
        // Behind the origin.
        let away = Ray::new(Vec3::new(0.2, 0.2, 2.0), Vec3::new(0.0, 0.0, 1.0));
        assert!(intersect_triangle(&away, f32::INFINITY, A, B, C).is_none());
        // Origin exactly on the triangle: t = 0 is not a hit.
        let on = Ray::new(Vec3::new(0.2, 0.2, 0.0), Vec3::new(0.3, -0.1, 1.0));
        assert!(intersect_triangle(&on, f32::INFINITY, A, B, C).is_none());
        // Direction length scales t.
        let (t, ..) = intersect_triangle(&Ray::new(r.o, r.d * 4.0), f32::INFINITY, A, B, C).unwrap();
        assert!((t - 0.5).abs() < 1e-6);
    }

    #[test]
    fn shared_edge_of_quad_never_leaks() {
        // Quad split along its diagonal; rays aimed at points of the diagonal.
        let d = Vec3::new(1.0, 1.0, 0.0);
        for i in 1..1000 {
            let s = i as f32 / 1000.0;
            let target = Vec3::new(s, s, 0.0);
            for o in [Vec3::new(s, s, 1.0), Vec3::new(0.3, -0.2, 1.7), Vec3::new(-2.0, 3.0, -0.9)] {
                let r = Ray::new(o, target - o);
                let h0 = intersect_triangle(&r, f32::INFINITY, A, B, d);
                let h1 = intersect_triangle(&r, f32::INFINITY, A, d, C);
                assert!(h0.is_some() || h1.is_some(), "leak at s = {s}, o = {o}");
            }
        }
    }

    #[test]
    fn offset_moves_to_the_side_of_w() {
        let p = Vec3::new(0.3, 0.0, 0.4);
        let up = offset_ray_origin(p, Vec3::Y, Vec3::new(0.1, 1.0, 0.0));
        let down = offset_ray_origin(p, Vec3::Y, Vec3::new(0.1, -1.0, 0.0));
        assert!(up.y > 0.0 && down.y < 0.0);
        assert_eq!((up.x, up.z), (p.x, p.z));
        // Normal length and sign do not matter, only the side of w.
        assert_eq!(offset_ray_origin(p, -3.0 * Vec3::Y, Vec3::Y), up);
        // Zero normal: unchanged.
        assert_eq!(offset_ray_origin(p, Vec3::ZERO, Vec3::Y), p);
        // Scales with the magnitude of p.
        let far = Vec3::new(1e4, 0.0, 0.0);
        assert!(offset_ray_origin(far, Vec3::Y, Vec3::Y).y > 1e4 * 1e-6);
    }

    #[test]
    fn spawn_ray_to_spans_the_segment() {
        let p0 = Vec3::new(0.5, 0.0, 0.5);
        let p1 = Vec3::new(0.0, 0.5, 0.5);
        let (r, t_max) = spawn_ray_to(p0, Vec3::Y, p1, Vec3::X);
        assert!(t_max < 1.0 && t_max > 0.999);
        assert!(r.o.x > 0.0, "corner pull keeps the origin off the wall");
        assert!(r.o.y > 0.0 && (r.o - p0).length() < 1e-3);
        let end = r.at(1.0);
        assert!(end.x > 0.0 && (end - p1).length() < 1e-3);
        // Floor and wall are not hit inside (0, t_max).
        let floor = [Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 1.0)];
        let wall = [Vec3::ZERO, Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 0.0, 1.0)];
        assert!(intersect_triangle(&r, t_max, floor[0], floor[1], floor[2]).is_none());
        assert!(intersect_triangle(&r, t_max, wall[0], wall[1], wall[2]).is_none());
        // Point-light target: no offset at the far end.
        let (r, _) = spawn_ray_to(p0, Vec3::Y, Vec3::new(0.5, 1.0, 0.5), Vec3::ZERO);
        assert!((r.at(1.0) - Vec3::new(0.5, 1.0, 0.5)).length() < 1e-6);
    }
}
