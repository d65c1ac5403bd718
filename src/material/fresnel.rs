//! Fresnel reflectance and the reflection/refraction laws (pbrt-v4 §9.3–9.5).

use crate::math::Vec3;
use crate::spectrum::Rgb;

/// Unpolarised Fresnel reflectance of a dielectric interface (pbrt-v4
/// `FrDielectric`).
///
/// `cos_theta_i` is the cosine between the incident direction and the normal
/// on the *outside* (the side the normal points to); a negative cosine means
/// the ray arrives from inside and the relative index is inverted. `eta` is
/// `η_inside / η_outside`. Returns 1 under total internal reflection.
pub fn fr_dielectric(cos_theta_i: f32, eta: f32) -> f32 {
    let mut cos_i = cos_theta_i.clamp(-1.0, 1.0);
    let mut eta = eta;
    if cos_i < 0.0 {
        eta = 1.0 / eta;
        cos_i = -cos_i;
    }
    let sin2_i = 1.0 - cos_i * cos_i;
    let sin2_t = sin2_i / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let r_parl = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    (r_parl * r_parl + r_perp * r_perp) / 2.0
}

/// Parallel- and perpendicular-polarised amplitude reflectances squared
/// `(R_p, R_s)` of a dielectric interface (same conventions as
/// [`fr_dielectric`], whose value is their mean). `R_p` vanishes at
/// Brewster's angle `atan(η)`.
pub fn fr_dielectric_polarized(cos_theta_i: f32, eta: f32) -> (f32, f32) {
    let mut cos_i = cos_theta_i.clamp(-1.0, 1.0);
    let mut eta = eta;
    if cos_i < 0.0 {
        eta = 1.0 / eta;
        cos_i = -cos_i;
    }
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return (1.0, 1.0);
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let r_parl = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    (r_parl * r_parl, r_perp * r_perp)
}

/// Minimal complex number for [`fr_complex`].
#[derive(Clone, Copy, Debug)]
struct Complex {
    re: f32,
    im: f32,
}

impl Complex {
    fn new(re: f32, im: f32) -> Complex {
        Complex { re, im }
    }
    fn add(self, o: Complex) -> Complex {
        Complex::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: Complex) -> Complex {
        Complex::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: Complex) -> Complex {
        Complex::new(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
    }
    fn div(self, o: Complex) -> Complex {
        let s = 1.0 / (o.re * o.re + o.im * o.im);
        Complex::new(s * (self.re * o.re + self.im * o.im), s * (self.im * o.re - self.re * o.im))
    }
    fn norm(self) -> f32 {
        self.re * self.re + self.im * self.im
    }
    /// Principal square root (pbrt-v4 `pstd::sqrt` for complex).
    fn sqrt(self) -> Complex {
        let n = self.norm().sqrt();
        if n == 0.0 {
            return Complex::new(0.0, 0.0);
        }
        let t1 = (0.5 * (n + self.re.abs())).sqrt();
        let t2 = 0.5 * self.im / t1;
        if self.re >= 0.0 {
            Complex::new(t1, t2)
        } else {
            Complex::new(t2.abs(), t1.copysign(self.im))
        }
    }
}

/// Fresnel reflectance of a conductor with complex index `eta + i k`
/// (relative to the outside medium), for `cos_theta_i` in `[0, 1]`
/// (pbrt-v4 `FrComplex`, one wavelength).
pub fn fr_complex(cos_theta_i: f32, eta: f32, k: f32) -> f32 {
    let cos_i = cos_theta_i.clamp(0.0, 1.0);
    let eta = Complex::new(eta, k);
    let cos_c = Complex::new(cos_i, 0.0);
    let sin2_i = Complex::new(1.0 - cos_i * cos_i, 0.0);
    let sin2_t = sin2_i.div(eta.mul(eta));
    let cos_t = Complex::new(1.0, 0.0).sub(sin2_t).sqrt();
    let r_parl = eta.mul(cos_c).sub(cos_t).div(eta.mul(cos_c).add(cos_t));
    let r_perp = cos_c.sub(eta.mul(cos_t)).div(cos_c.add(eta.mul(cos_t)));
    (r_parl.norm() + r_perp.norm()) / 2.0
}

/// [`fr_complex`] per RGB channel.
pub fn fr_complex_rgb(cos_theta_i: f32, eta: Rgb, k: Rgb) -> Rgb {
    Rgb::new(
        fr_complex(cos_theta_i, eta.r, k.r),
        fr_complex(cos_theta_i, eta.g, k.g),
        fr_complex(cos_theta_i, eta.b, k.b),
    )
}

/// Mirror reflection of `wo` about `n`: `-wo + 2 (wo·n) n`.
#[inline]
pub fn reflect(wo: Vec3, n: Vec3) -> Vec3 {
    -wo + 2.0 * wo.dot(n) * n
}

/// Refraction of `wi` through the interface with normal `n` and relative
/// index `eta = η_inside / η_outside` (inside = opposite to `n`), pbrt-v4
/// `Refract`. Returns the transmitted direction and the relative index
/// actually crossed (`eta`, or `1/eta` when `wi` is on the inside), or `None`
/// under total internal reflection.
pub fn refract(wi: Vec3, n: Vec3, eta: f32) -> Option<(Vec3, f32)> {
    let mut cos_i = n.dot(wi);
    let (mut eta, mut n) = (eta, n);
    if cos_i < 0.0 {
        eta = 1.0 / eta;
        cos_i = -cos_i;
        n = -n;
    }
    let sin2_i = (1.0 - cos_i * cos_i).max(0.0);
    let sin2_t = sin2_i / (eta * eta);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    Some((-wi / eta + (cos_i / eta - cos_t) * n, eta))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dielectric_known_values() {
        assert!((fr_dielectric(1.0, 1.5) - 0.04).abs() < 1e-6);
        // Same from inside at normal incidence.
        assert!((fr_dielectric(-1.0, 1.5) - 0.04).abs() < 1e-6);
        assert!((fr_dielectric(1.0, 1.0 / 1.5) - 0.04).abs() < 1e-6);
        // Grazing → 1.
        assert!(fr_dielectric(1e-4, 1.5) > 0.99);
        // Brewster: R_p = 0 at atan(1.5).
        let cb = 1.5f32.atan().cos();
        let (rp, rs) = fr_dielectric_polarized(cb, 1.5);
        assert!(rp < 1e-6 && rs > 0.1, "rp {rp} rs {rs}");
        assert!((fr_dielectric(cb, 1.5) - (rp + rs) / 2.0).abs() < 1e-6);
        // TIR beyond the critical angle asin(1/1.5) for light inside.
        let crit = (1.0f32 / 1.5).asin();
        assert_eq!(fr_dielectric((crit + 0.01).cos(), 1.0 / 1.5), 1.0);
        assert_eq!(fr_dielectric(-(crit + 0.01).cos(), 1.5), 1.0);
        assert!(fr_dielectric((crit - 0.01).cos(), 1.0 / 1.5) < 1.0);
    }

    #[test]
    fn conductor_normal_incidence() {
        for (n, k) in [(0.2004f32, 3.9129f32), (0.143, 3.983), (1.1, 2.4), (1.5, 0.0)] {
            let want = ((n - 1.0).powi(2) + k * k) / ((n + 1.0).powi(2) + k * k);
            assert!((fr_complex(1.0, n, k) - want).abs() < 1e-5);
        }
        // k = 0 reduces to the dielectric formula at all angles.
        for c in [0.1f32, 0.5, 0.9] {
            assert!((fr_complex(c, 1.5, 0.0) - fr_dielectric(c, 1.5)).abs() < 1e-5);
        }
    }

    #[test]
    fn refraction_obeys_snell() {
        let wi = Vec3::new(0.5, 0.2, 0.8).normalize();
        let (wt, etap) = refract(wi, Vec3::Z, 1.5).unwrap();
        assert_eq!(etap, 1.5);
        let sin_i = (1.0 - wi.z * wi.z).sqrt();
        let sin_t = (1.0 - wt.z * wt.z).sqrt();
        assert!((sin_i - 1.5 * sin_t).abs() < 1e-5 && wt.z < 0.0);
        assert!((wt.length() - 1.0).abs() < 1e-5);
        // Round trip.
        let (back, e2) = refract(wt, Vec3::Z, 1.5).unwrap();
        assert!((back - wi).length() < 1e-5 && (e2 - 1.0 / 1.5).abs() < 1e-6);
    }
}
