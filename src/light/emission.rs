//! Sampling light *leaving* the lights (a point and a direction), for
//! integrators that trace paths from the lights (bidirectional path tracing).
//!
//! Supported: area triangles (uniform point, cosine-weighted direction),
//! point lights (uniform sphere) and spot lights (uniform cone). Distant,
//! infinite and analytic-shape lights and lights with fractional alpha have
//! no emission sampling here;
//! [`LightSet::supports_emission`] tells callers to use another integrator.

use super::{analytic::smooth_step, Light, LightSet};
use crate::math::sampling::cosine_hemisphere;
use crate::math::{Frame, Vec2, Vec3};
use crate::spectrum::Rgb;
use std::f32::consts::{FRAC_1_PI, PI};

/// A sampled emission: a point on a light and a direction leaving it.
#[derive(Clone, Copy, Debug)]
pub struct EmissionSample {
    /// Index of the light (area triangles first, then the others).
    pub light: u32,
    /// Point on the light.
    pub p: Vec3,
    /// Unit surface normal at `p` on the emitting side, zero for point and spot lights.
    pub n: Vec3,
    /// Unit emission direction.
    pub w: Vec3,
    /// Radiance (area lights) or intensity (point and spot) along `w`.
    pub le: Rgb,
    /// Probability of choosing this light times the positional density
    /// (per area for area lights, 1 for point and spot lights).
    pub pdf_pos: f32,
    /// Solid-angle density of `w`.
    pub pdf_dir: f32,
    /// True for point and spot lights (a position no ray can hit).
    pub delta_pos: bool,
}

/// Uniform direction in the cone of half-angle `acos(cos_max)` around +z.
fn uniform_cone(u: Vec2, cos_max: f32) -> Vec3 {
    let cos = (1.0 - u.x) + u.x * cos_max;
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    Vec3::new(sin * phi.cos(), sin * phi.sin(), cos)
}

impl LightSet {
    /// True when every light can be sampled by [`LightSet::sample_emission`].
    pub fn supports_emission(&self) -> bool {
        self.shapes.is_empty()
            && self.alpha.iter().all(|&a| a >= 1.0)
            && self.others.iter().all(|l| matches!(l, Light::Point { .. } | Light::Spot { .. }))
    }

    /// Chooses a light by power with `u_light`, a point on it with `u_pos` and
    /// an emission direction with `u_dir`.
    pub fn sample_emission(&self, u_light: f32, u_pos: Vec2, u_dir: Vec2) -> Option<EmissionSample> {
        if self.is_empty() {
            return None;
        }
        let i = self.cdf.partition_point(|&c| c <= u_light).min(self.len() - 1);
        let pmf = self.pmf[i];
        if !(pmf > 0.0) {
            return None;
        }
        let s = match self.lights.get(i) {
            Some(l) => {
                let p = l.point(u_pos);
                let (mut u, mut pdf_side) = (u_dir, 1.0);
                let mut n = l.n;
                if l.two_sided {
                    // Pick a side with probability 1/2, reusing the coordinate.
                    pdf_side = 0.5;
                    if u.x < 0.5 {
                        u.x *= 2.0;
                    } else {
                        u.x = 2.0 * u.x - 1.0;
                        n = -n;
                    }
                    u.x = u.x.min(1.0 - f32::EPSILON / 2.0);
                }
                let local = cosine_hemisphere(u);
                let w = Frame::from_normal(n).to_world(local).normalize();
                EmissionSample {
                    light: i as u32,
                    p,
                    n,
                    w,
                    le: l.radiance,
                    pdf_pos: pmf / l.area,
                    pdf_dir: pdf_side * local.z * FRAC_1_PI,
                    delta_pos: false,
                }
            }
            None => match self.others.get(i - self.lights.len() - self.shapes.len()) {
                Some(Light::Point { p, i: intensity }) => EmissionSample {
                    light: i as u32,
                    p: *p,
                    n: Vec3::ZERO,
                    w: crate::math::sampling::uniform_sphere(u_dir),
                    le: *intensity,
                    pdf_pos: pmf,
                    pdf_dir: 0.25 * FRAC_1_PI,
                    delta_pos: true,
                },
                Some(Light::Spot { p, axis, i: intensity, cos_start, cos_end }) => {
                    let local = uniform_cone(u_dir, *cos_end);
                    let w = Frame::from_normal(*axis).to_world(local).normalize();
                    EmissionSample {
                        light: i as u32,
                        p: *p,
                        n: Vec3::ZERO,
                        w,
                        le: *intensity * smooth_step(*cos_end, *cos_start, local.z),
                        pdf_pos: pmf,
                        pdf_dir: 1.0 / (2.0 * PI * (1.0 - cos_end)),
                        delta_pos: true,
                    }
                }
                _ => return None,
            },
        };
        (s.pdf_dir > 0.0 && !s.le.is_black() && s.w.is_finite()).then_some(s)
    }

    /// Densities with which [`LightSet::sample_emission`] produces light `i`
    /// at point `p` and direction `w`: `(pmf × positional density, solid-angle density of w)`.
    pub fn pdf_emission(&self, i: u32, w: Vec3) -> (f32, f32) {
        let i = i as usize;
        let Some(&pmf) = self.pmf.get(i) else { return (0.0, 0.0) };
        match self.lights.get(i) {
            Some(l) => {
                let cos = l.n.dot(w);
                let pdf_dir = if l.two_sided { 0.5 * cos.abs() * FRAC_1_PI } else { cos.max(0.0) * FRAC_1_PI };
                (pmf / l.area, pdf_dir)
            }
            None => match self.others.get(i - self.lights.len() - self.shapes.len()) {
                Some(Light::Point { .. }) => (pmf, 0.25 * FRAC_1_PI),
                Some(Light::Spot { axis, cos_end, .. }) => {
                    let pdf = if axis.dot(w) >= *cos_end { 1.0 / (2.0 * PI * (1.0 - cos_end)) } else { 0.0 };
                    (pmf, pdf)
                }
                _ => (0.0, 0.0),
            },
        }
    }

    /// True when light `i` is a point or spot light.
    pub fn is_delta_position(&self, i: u32) -> bool {
        (i as usize) >= self.lights.len() + self.shapes.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::TriangleLight;

    fn lights() -> LightSet {
        let tri = TriangleLight {
            v: [Vec3::ZERO, Vec3::X, Vec3::Y],
            n: Vec3::Z,
            area: 0.5,
            radiance: Rgb::splat(2.0),
            two_sided: true,
            parallelogram: false,
        };
        let spot = Light::Spot { p: Vec3::ONE, axis: -Vec3::Z, i: Rgb::ONE, cos_start: 0.9, cos_end: 0.8 };
        LightSet::with_lights(vec![tri], vec![Light::Point { p: Vec3::ONE, i: Rgb::ONE }, spot], 1.0)
    }

    #[test]
    fn emission_pdfs_match_samples() {
        let set = lights();
        assert!(set.supports_emission());
        for k in 0..300 {
            let f = |a: f32| (k as f32 * a + 0.013).fract();
            let Some(s) = set.sample_emission(f(0.618), Vec2::new(f(0.377), f(0.123)), Vec2::new(f(0.711), f(0.291)))
            else {
                continue;
            };
            let (pp, pd) = set.pdf_emission(s.light, s.w);
            assert!((pp - s.pdf_pos).abs() <= 1e-5 * pp, "{pp} vs {}", s.pdf_pos);
            assert!((pd - s.pdf_dir).abs() <= 1e-4 * pd.max(1e-3), "{pd} vs {}", s.pdf_dir);
            assert_eq!(s.delta_pos, set.is_delta_position(s.light));
        }
    }
}
