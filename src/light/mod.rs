//! Light sources and light sampling.
//!
//! Only diffuse area emitters on triangle meshes for now: each emissive
//! triangle is a light, chosen in proportion to its power and sampled
//! uniformly by area.

use crate::math::sampling::uniform_triangle;
use crate::math::{Vec2, Vec3};
use crate::scene::Scene;
use crate::spectrum::Rgb;

/// One emissive triangle.
#[derive(Clone, Copy, Debug)]
pub struct TriangleLight {
    /// Corners.
    pub v: [Vec3; 3],
    /// Unit front normal (emission side of one-sided lights).
    pub n: Vec3,
    /// Area.
    pub area: f32,
    /// Emitted radiance.
    pub radiance: Rgb,
    /// Emits from both sides.
    pub two_sided: bool,
}

impl TriangleLight {
    /// Radiance leaving the light toward direction `w` (pointing away from it).
    #[inline]
    pub fn radiance_toward(&self, w: Vec3) -> Rgb {
        if self.two_sided || self.n.dot(w) > 0.0 {
            self.radiance
        } else {
            Rgb::ZERO
        }
    }

    /// Emitted power (flux) in watts, per channel averaged.
    pub fn power(&self) -> f32 {
        let sides = if self.two_sided { 2.0 } else { 1.0 };
        self.radiance.average() * self.area * std::f32::consts::PI * sides
    }
}

/// A sampled point on a light, seen from a reference point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Point on the light.
    pub p: Vec3,
    /// Light normal at `p`.
    pub n: Vec3,
    /// Unit direction from the reference point to `p`.
    pub wi: Vec3,
    /// Distance from the reference point to `p`.
    pub dist: f32,
    /// Radiance arriving along `-wi`.
    pub radiance: Rgb,
    /// Solid-angle pdf, including the probability of choosing this light.
    pub pdf: f32,
}

/// All lights of a scene with a power-proportional selection distribution.
#[derive(Clone, Debug, Default)]
pub struct LightSet {
    lights: Vec<TriangleLight>,
    /// Cumulative distribution over lights (last entry = 1).
    cdf: Vec<f32>,
    /// Selection probability of each light.
    pmf: Vec<f32>,
}

impl LightSet {
    /// Collects every emissive triangle of `scene`. Also returns, for each
    /// triangle in shape-major order, its light index or `u32::MAX`.
    pub fn from_scene(scene: &Scene) -> (LightSet, Vec<u32>) {
        let mut lights = Vec::new();
        let mut prim_light = Vec::with_capacity(scene.triangle_count());
        for shape in &scene.shapes {
            for i in 0..shape.mesh.len() {
                let Some(e) = shape.emission.filter(|e| !e.radiance.is_black()) else {
                    prim_light.push(u32::MAX);
                    continue;
                };
                let v = shape.mesh.triangle(i);
                let c = (v[1] - v[0]).cross(v[2] - v[0]);
                let area = 0.5 * c.length();
                if !(area > 0.0) {
                    prim_light.push(u32::MAX);
                    continue;
                }
                let mut n = c.normalize();
                if !shape.mesh.normals.is_empty() {
                    let [a, b, cc] = shape.mesh.indices[i];
                    let ns = shape.mesh.normals[a as usize]
                        + shape.mesh.normals[b as usize]
                        + shape.mesh.normals[cc as usize];
                    if ns.dot(n) < 0.0 {
                        n = -n;
                    }
                }
                prim_light.push(lights.len() as u32);
                lights.push(TriangleLight { v, n, area, radiance: e.radiance, two_sided: e.two_sided });
            }
        }
        (LightSet::new(lights), prim_light)
    }

    /// Builds the selection distribution over `lights`.
    pub fn new(lights: Vec<TriangleLight>) -> LightSet {
        let total: f64 = lights.iter().map(|l| l.power() as f64).sum();
        let mut cdf = Vec::with_capacity(lights.len());
        let mut pmf = Vec::with_capacity(lights.len());
        let mut acc = 0.0f64;
        for l in &lights {
            let p = if total > 0.0 { l.power() as f64 / total } else { 1.0 / lights.len() as f64 };
            acc += p;
            pmf.push(p as f32);
            cdf.push(acc as f32);
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        LightSet { lights, cdf, pmf }
    }

    /// Number of lights.
    pub fn len(&self) -> usize {
        self.lights.len()
    }

    /// True when the scene has no lights.
    pub fn is_empty(&self) -> bool {
        self.lights.is_empty()
    }

    /// Light `i`.
    #[inline]
    pub fn get(&self, i: u32) -> &TriangleLight {
        &self.lights[i as usize]
    }

    /// Probability of selecting light `i`.
    #[inline]
    pub fn pmf(&self, i: u32) -> f32 {
        self.pmf[i as usize]
    }

    /// Total emitted power.
    pub fn total_power(&self) -> f32 {
        self.lights.iter().map(|l| l.power()).sum()
    }

    /// Solid-angle pdf that [`LightSet::sample`] from `p_ref` produces the point
    /// `p` on light `i`, whose normal is `n`.
    #[inline]
    pub fn pdf(&self, i: u32, p_ref: Vec3, p: Vec3) -> f32 {
        let l = &self.lights[i as usize];
        let d = p - p_ref;
        let dist2 = d.length_squared();
        let cos = l.n.dot(d).abs() / dist2.sqrt();
        if cos <= 0.0 {
            return 0.0;
        }
        self.pmf[i as usize] * dist2 / (cos * l.area)
    }

    /// Chooses a light by power with `u_light` and a point on it with `u`.
    #[inline]
    pub fn sample(&self, p_ref: Vec3, u_light: f32, u: Vec2) -> Option<LightSample> {
        if self.lights.is_empty() {
            return None;
        }
        let i = self.cdf.partition_point(|&c| c <= u_light).min(self.lights.len() - 1);
        let l = &self.lights[i];
        let [b0, b1, b2] = uniform_triangle(u);
        let p = l.v[0] * b0 + l.v[1] * b1 + l.v[2] * b2;
        let d = p - p_ref;
        let dist2 = d.length_squared();
        if !(dist2 > 0.0) {
            return None;
        }
        let dist = dist2.sqrt();
        let wi = d / dist;
        let cos = l.n.dot(-wi);
        let radiance = l.radiance_toward(-wi);
        if radiance.is_black() || cos == 0.0 {
            return None;
        }
        let pdf = self.pmf[i] * dist2 / (cos.abs() * l.area);
        Some(LightSample { p, n: l.n, wi, dist, radiance, pdf })
    }
}
