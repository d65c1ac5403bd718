//! The BVH traversal's set-up for eight rays at once ([`Prepared8`]), and
//! the closest-hit and any-hit queries of one of them
//! ([`Bvh::intersect_lane`], [`Bvh::occluded_lane`]), for the path tracer's
//! lane kernel (`integrator::lanes`).
//!
//! The queries read the lane's set-up inside the traversal's own compiled
//! copy, so its fields go straight from the lane arrays into registers:
//! copying it out into a [`PreparedRay`] for [`Bvh::intersect_prepared`]
//! took about 40 instructions a ray, mostly stores the traversal then read
//! back.

use super::{Bvh, Hit, Kernel, PreparedRay, RayBoxes};
use crate::geometry::intersect::WatertightRay;
use crate::math::lanes::{lane3, Avx2, F8, W};
use crate::math::Vec4;

/// The set-up of eight rays for the BVH traversal (`PreparedRay::new` of
/// each), made in lanes by [`Prepared8::new`]: the dominant axis, the
/// permutation, the shear, the reciprocals and the slab test's clamp, with
/// the scalar code's IEEE operations, so the same values bit for bit. One
/// array per field; [`Prepared8::ray`] copies out lane `i`'s.
pub(crate) struct Prepared8 {
    /// The rays' origins (both set-ups keep the origin itself too).
    o: [[f32; W]; 3],
    /// `WatertightRay`'s axes `kx`, `ky`, `kz` per lane.
    k: [[u32; W]; 3],
    /// The origin in the permuted frame.
    op: [[f32; W]; 3],
    /// `WatertightRay`'s `sx`, `sy`, `sz`, `adx`, `ady`.
    s: [[f32; W]; 5],
    /// `RayBoxes`' clamped reciprocal direction.
    inv: [[f32; W]; 3],
    /// `RayBoxes`' negative-axis bits.
    neg: [u32; W],
}

impl Prepared8 {
    /// The set-up of the rays with origins `o` and directions `d`.
    #[inline(always)]
    pub(crate) fn new(t: Avx2, o: &[[f32; W]; 3], d: &[[f32; W]; 3]) -> Prepared8 {
        // No closures here: they would not inherit the caller's AVX2 and
        // would be called, not inlined.
        let (ox, oy, oz) = (t.load(&o[0]), t.load(&o[1]), t.load(&o[2]));
        let (dx, dy, dz) = (t.load(&d[0]), t.load(&d[1]), t.load(&d[2]));
        // `WatertightRay::new`: the dominant axis `kz` (0 where `is0`, 1
        // where `is1`, else 2) and the cyclic permutation that makes it `z`:
        // `(y, z, x)` for 0, `(z, x, y)` for 1.
        let (ax, ay, az) = (dx.abs(), dy.abs(), dz.abs());
        let xy = ax.gt(ay);
        let (is0, is1) = (xy & ax.gt(az), !xy & ay.gt(az));
        let (u0, u1, u2) = (t.splat_u(0), t.splat_u(1), t.splat_u(2));
        let kx = is0.select_u(u1, is1.select_u(u2, u0));
        let ky = is0.select_u(u2, is1.select_u(u0, u1));
        let kz = is0.select_u(u0, is1.select_u(u1, u2));
        let dpx = is0.select(dy, is1.select(dz, dx));
        let dpy = is0.select(dz, is1.select(dx, dy));
        let dpz = is0.select(dx, is1.select(dy, dz));
        let opx = is0.select(oy, is1.select(oz, ox));
        let opy = is0.select(oz, is1.select(ox, oy));
        let opz = is0.select(ox, is1.select(oy, oz));
        let one = t.splat(1.0);
        let sz = one / dpz;
        // `RayBoxes::new`: reciprocals, non-finite ones clamped to
        // `±f32::MAX` with the direction's sign (`copysign`).
        let (max, sign) = (t.splat_u(f32::MAX.to_bits()), t.splat_u(0x8000_0000));
        let (ix, iy, iz) = (one / dx, one / dy, one / dz);
        let ix = ix.is_finite().select(ix, F8::from_bits(max.or(dx.to_bits().and(sign))));
        let iy = iy.is_finite().select(iy, F8::from_bits(max.or(dy.to_bits().and(sign))));
        let iz = iz.is_finite().select(iz, F8::from_bits(max.or(dz.to_bits().and(sign))));
        let zero = t.splat(0.0);
        let neg =
            dx.lt(zero).select_u(u1, u0).or(dy.lt(zero).select_u(u2, u0)).or(dz.lt(zero).select_u(t.splat_u(4), u0));
        Prepared8 {
            o: *o,
            k: [kx.to_array(), ky.to_array(), kz.to_array()],
            op: [opx.to_array(), opy.to_array(), opz.to_array()],
            s: [
                (-dpx * sz).to_array(),
                (-dpy * sz).to_array(),
                sz.to_array(),
                dpx.abs().to_array(),
                dpy.abs().to_array(),
            ],
            inv: [ix.to_array(), iy.to_array(), iz.to_array()],
            neg: neg.to_array(),
        }
    }

    /// Lane `i`'s set-up.
    #[inline(always)]
    pub(crate) fn ray(&self, i: usize) -> PreparedRay {
        let o = lane3(&self.o, i);
        let k = [self.k[0][i] as usize, self.k[1][i] as usize, self.k[2][i] as usize];
        let op = [self.op[0][i], self.op[1][i], self.op[2][i]];
        let s = [self.s[0][i], self.s[1][i], self.s[2][i], self.s[3][i], self.s[4][i]];
        PreparedRay {
            wr: WatertightRay::from_parts(o, k, op, s),
            rb: RayBoxes {
                o: o.extend(0.0),
                inv_d: Vec4::new(self.inv[0][i], self.inv[1][i], self.inv[2][i], 0.0),
                neg: self.neg[i],
            },
        }
    }
}

impl Bvh {
    /// [`Bvh::intersect`] of lane `i` of `rays`.
    #[inline(always)]
    #[allow(unsafe_code)]
    pub(crate) fn intersect_lane(&self, rays: &Prepared8, i: usize, t_max: f32) -> Option<Hit> {
        if self.kernel == Kernel::V3 && self.len != 0 {
            // SAFETY: the v3 kernels are chosen only when
            // `render::v3_enabled()` holds, which checked that the processor
            // has every feature the v3 copies are compiled with.
            return unsafe {
                if self.prefetch {
                    self.intersect_v3_prefetch_lane(rays, i, t_max)
                } else {
                    self.intersect_v3_lane(rays, i, t_max)
                }
            };
        }
        self.intersect_prepared(&rays.ray(i), t_max)
    }

    /// [`Bvh::occluded`] of lane `i` of `rays`.
    #[inline(always)]
    #[allow(unsafe_code)]
    pub(crate) fn occluded_lane(&self, rays: &Prepared8, i: usize, t_max: f32) -> bool {
        if self.kernel == Kernel::V3 && self.len != 0 {
            // SAFETY: as in `intersect_lane`.
            return unsafe { self.occluded_v3_lane(rays, i, t_max) };
        }
        self.occluded_prepared(&rays.ray(i), t_max)
    }

    /// `Bvh::intersect_v3` of lane `i` of `rays`.
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
    fn intersect_v3_lane(&self, rays: &Prepared8, i: usize, t_max: f32) -> Option<Hit> {
        self.intersect_isa::<true, false, false>(&rays.ray(i), t_max)
    }

    /// `Bvh::intersect_v3_prefetch` (large trees) of lane `i` of `rays`,
    /// out of line: small trees' lane kernels inline only the other copy.
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
    #[inline(never)]
    fn intersect_v3_prefetch_lane(&self, rays: &Prepared8, i: usize, t_max: f32) -> Option<Hit> {
        self.intersect_isa::<true, false, true>(&rays.ray(i), t_max)
    }

    /// `Bvh::occluded_v3` of lane `i` of `rays`.
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
    fn occluded_v3_lane(&self, rays: &Prepared8, i: usize, t_max: f32) -> bool {
        self.occluded_isa::<true, false>(&rays.ray(i), t_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Ray;

    #[test]
    fn prepared_lanes_match_the_one_ray_set_up() {
        let Some(t) = Avx2::detect() else { return };
        // Random rays, and directions with zero, negative-zero, tied,
        // infinite and NaN components (each axis dominant in turn).
        let special = [0.0, -0.0, 1.0, -1.0, 0.5, f32::INFINITY, f32::NEG_INFINITY, f32::NAN];
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state = crate::sampler::mix64(state.wrapping_add(0x9e37_79b9_7f4a_7c15));
            (state >> 40) as f32 / (1u64 << 24) as f32 * 4.0 - 2.0
        };
        for round in 0..400 {
            let (mut o, mut d) = ([[0.0f32; W]; 3], [[0.0f32; W]; 3]);
            for i in 0..W {
                for a in 0..3 {
                    o[a][i] = next();
                    d[a][i] = if round % 4 == 0 { special[(round / 4 + 3 * i + a) % special.len()] } else { next() };
                }
            }
            let lanes = Prepared8::new(t, &o, &d);
            for i in 0..W {
                let ray = Ray::new(lane3(&o, i), lane3(&d, i));
                let (a, b) = (lanes.ray(i), PreparedRay::new(&ray));
                // Debug shows every field, -0.0 and NaN included.
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "round {round}, lane {i}, ray {ray:?}");
            }
        }
    }
}
