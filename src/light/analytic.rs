//! Lights that are not emissive triangles: point, spot, distant and infinite
//! (environment) lights, as described by the scene ([`LightDesc`]) and as
//! prepared for sampling ([`Light`]).

use std::f32::consts::PI;

use super::env::{Distribution2D, EnvMapping, EnvironmentMap};
use crate::math::sampling::uniform_sphere;
use crate::math::{Mat3, Mat4, Vec2, Vec3};
use crate::spectrum::Rgb;

/// A light source given by a pbrt `LightSource` directive, in world space.
/// RGB values are linear intensity/radiance, already multiplied by `scale`.
#[derive(Clone, Debug, PartialEq)]
pub enum LightDesc {
    /// Isotropic point light (pbrt `point`).
    Point {
        /// World-space position.
        position: Vec3,
        /// Radiant intensity `I` (W/sr).
        intensity: Rgb,
    },
    /// Spot light with pbrt-v4's smoothstep falloff (pbrt `spot`).
    Spot {
        /// World-space position.
        position: Vec3,
        /// Unit world-space axis of the cone (the direction light travels).
        direction: Vec3,
        /// Intensity on the axis.
        intensity: Rgb,
        /// Cosine of the angle where the falloff starts (`coneangle - conedelta`).
        cos_falloff_start: f32,
        /// Cosine of the cone half-angle (`coneangle`); no light outside.
        cos_total_width: f32,
    },
    /// Directional light (pbrt `distant`).
    Distant {
        /// Unit world-space direction *toward* the light.
        direction: Vec3,
        /// Radiance `L` (irradiance on a surface facing the light).
        radiance: Rgb,
    },
    /// Infinitely far environment (pbrt `infinite`).
    Infinite {
        /// Constant radiance without an image, or the image multiplier with one.
        radiance: Rgb,
        /// Environment image, if any.
        image: Option<EnvironmentMap>,
        /// Light-to-world transform (rotation; the map's +z is light-space up).
        world_from_light: Mat4,
    },
}

/// pbrt-v4 `SmoothStep(a, b, x)`.
pub(super) fn smooth_step(a: f32, b: f32, x: f32) -> f32 {
    if a == b {
        return if x < a { 0.0 } else { 1.0 };
    }
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// An environment light ready for sampling.
#[derive(Clone, Debug)]
pub struct EnvLight {
    scale: Rgb,
    map: Option<(EnvironmentMap, Distribution2D)>,
    world_from_light: Mat3,
    light_from_world: Mat3,
}

impl EnvLight {
    /// Prepares the importance-sampling distribution of the map.
    pub fn new(scale: Rgb, image: Option<&EnvironmentMap>, world_from_light: Mat4) -> EnvLight {
        let m = Mat3::from_mat4(world_from_light);
        let (world_from_light, inv) =
            if m.determinant().abs() > 1e-12 { (m, m.inverse()) } else { (Mat3::IDENTITY, Mat3::IDENTITY) };
        let map = image.filter(|im| im.width > 0 && im.height > 0).map(|im| {
            let (w, h) = (im.width as usize, im.height as usize);
            let mut func = Vec::with_capacity(w * h);
            for y in 0..h {
                let s = match im.mapping {
                    EnvMapping::LatLong => ((y as f32 + 0.5) / h as f32 * PI).sin(),
                    EnvMapping::EqualArea => 1.0,
                };
                for x in 0..w {
                    let v = im.data.get(y * w + x).map_or(0.0, |c| c.average());
                    func.push(if v.is_finite() { v.max(0.0) * s } else { 0.0 });
                }
            }
            let dist = Distribution2D::new(&func, w, h);
            (im.clone(), dist)
        });
        EnvLight { scale, map, world_from_light, light_from_world: inv }
    }

    /// Radiance arriving from world direction `-dir`, i.e. seen looking along `dir`.
    pub fn le(&self, dir: Vec3) -> Rgb {
        match &self.map {
            None => self.scale,
            Some((im, _)) => {
                let d = (self.light_from_world * dir).normalize_or_zero();
                self.scale * im.lookup(im.dir_to_uv(d))
            }
        }
    }

    /// Samples a world direction toward the environment: `(wi, pdf, Le)`.
    pub fn sample(&self, u: Vec2) -> Option<(Vec3, f32, Rgb)> {
        match &self.map {
            None => Some((uniform_sphere(u), 1.0 / (4.0 * PI), self.scale)),
            Some((im, dist)) => {
                let (uv, pdf_uv) = dist.sample(u);
                let jac = im.jacobian(uv);
                if !(pdf_uv > 0.0 && jac > 0.0) {
                    return None;
                }
                let wi = (self.world_from_light * im.uv_to_dir(uv)).normalize_or_zero();
                if wi == Vec3::ZERO {
                    return None;
                }
                Some((wi, pdf_uv / jac, self.scale * im.lookup(uv)))
            }
        }
    }

    /// Solid-angle density of [`EnvLight::sample`] producing world direction `dir`.
    pub fn pdf(&self, dir: Vec3) -> f32 {
        match &self.map {
            None => 1.0 / (4.0 * PI),
            Some((im, dist)) => {
                let d = (self.light_from_world * dir).normalize_or_zero();
                let uv = im.dir_to_uv(d);
                let jac = im.jacobian(uv);
                if jac > 0.0 {
                    dist.pdf(uv) / jac
                } else {
                    0.0
                }
            }
        }
    }

    /// Average radiance over the sphere (channel average).
    fn average(&self) -> f32 {
        let a = match &self.map {
            None => 1.0,
            Some((im, dist)) if dist.integral() > 0.0 => im.average(),
            Some(_) => 0.0,
        };
        self.scale.average() * a
    }
}

/// A non-area light prepared for sampling.
#[derive(Clone, Debug)]
pub enum Light {
    /// Point light.
    Point {
        /// Position.
        p: Vec3,
        /// Intensity.
        i: Rgb,
    },
    /// Spot light.
    Spot {
        /// Position.
        p: Vec3,
        /// Unit axis (direction light travels).
        axis: Vec3,
        /// Intensity on the axis.
        i: Rgb,
        /// Cosine where the falloff starts.
        cos_start: f32,
        /// Cosine of the cone half-angle.
        cos_end: f32,
    },
    /// Distant light.
    Distant {
        /// Unit direction toward the light.
        w: Vec3,
        /// Radiance.
        l: Rgb,
    },
    /// Environment light.
    Infinite(Box<EnvLight>),
}

/// What sampling a [`Light`] from a point gives.
pub(crate) struct Incident {
    /// Unit direction toward the light.
    pub wi: Vec3,
    /// Distance to the light (`None` when it is infinitely far).
    pub dist: Option<f32>,
    /// Arriving radiance (for delta lights: the incident irradiance factor).
    pub radiance: Rgb,
    /// Solid-angle pdf (1 for delta lights).
    pub pdf: f32,
}

impl Light {
    /// Prepares a scene light.
    pub fn new(desc: &LightDesc) -> Light {
        match desc {
            LightDesc::Point { position, intensity } => Light::Point { p: *position, i: *intensity },
            LightDesc::Spot { position, direction, intensity, cos_falloff_start, cos_total_width } => Light::Spot {
                p: *position,
                axis: direction.normalize_or_zero(),
                i: *intensity,
                cos_start: *cos_falloff_start,
                cos_end: *cos_total_width,
            },
            LightDesc::Distant { direction, radiance } => {
                Light::Distant { w: direction.normalize_or_zero(), l: *radiance }
            }
            LightDesc::Infinite { radiance, image, world_from_light } => {
                Light::Infinite(Box::new(EnvLight::new(*radiance, image.as_ref(), *world_from_light)))
            }
        }
    }

    /// True for point, spot and distant lights (no MIS possible).
    pub fn is_delta(&self) -> bool {
        !matches!(self, Light::Infinite(_))
    }

    /// Emitted power; `radius` is that of the scene's bounding sphere.
    pub fn power(&self, radius: f32) -> f32 {
        match self {
            Light::Point { i, .. } => 4.0 * PI * i.average(),
            Light::Spot { i, cos_start, cos_end, .. } => 2.0 * PI * i.average() * (1.0 - 0.5 * (cos_start + cos_end)),
            Light::Distant { l, .. } => PI * radius * radius * l.average(),
            Light::Infinite(env) => PI * radius * radius * env.average(),
        }
    }

    /// Samples incident light at `p_ref`.
    pub(crate) fn sample(&self, p_ref: Vec3, u: Vec2) -> Option<Incident> {
        let toward = |p: Vec3| {
            let d = p - p_ref;
            let d2 = d.length_squared();
            (d2 > 0.0 && d2.is_finite()).then(|| (d / d2.sqrt(), d2))
        };
        let inc = match self {
            Light::Point { p, i } => {
                let (wi, d2) = toward(*p)?;
                Incident { wi, dist: Some(d2.sqrt()), radiance: *i / d2, pdf: 1.0 }
            }
            Light::Spot { p, axis, i, cos_start, cos_end } => {
                let (wi, d2) = toward(*p)?;
                let falloff = smooth_step(*cos_end, *cos_start, axis.dot(-wi));
                Incident { wi, dist: Some(d2.sqrt()), radiance: *i * (falloff / d2), pdf: 1.0 }
            }
            Light::Distant { w, l } => Incident { wi: *w, dist: None, radiance: *l, pdf: 1.0 },
            Light::Infinite(env) => {
                let (wi, pdf, radiance) = env.sample(u)?;
                Incident { wi, dist: None, radiance, pdf }
            }
        };
        (!inc.radiance.is_black() && inc.pdf > 0.0 && inc.radiance.is_finite()).then_some(inc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spot_falloff_is_pbrt_smoothstep() {
        assert_eq!(smooth_step(0.5, 0.8, 0.4), 0.0);
        assert_eq!(smooth_step(0.5, 0.8, 0.9), 1.0);
        assert!((smooth_step(0.5, 0.8, 0.65) - 0.5).abs() < 1e-6);
    }

    #[test]
    fn env_pdf_matches_sample() {
        let data: Vec<Rgb> = (0..32).map(|i| Rgb::splat((i % 7) as f32 + 0.1)).collect();
        for mapping in [EnvMapping::LatLong, EnvMapping::EqualArea] {
            let (w, h) = if mapping == EnvMapping::LatLong { (8, 4) } else { (4, 8) };
            let im = EnvironmentMap { width: w, height: h, data: data.clone(), mapping };
            let env = EnvLight::new(Rgb::ONE, Some(&im), Mat4::from_rotation_x(0.3));
            for k in 0..40 {
                let u = Vec2::new((k as f32 * 0.618 + 0.01) % 1.0, (k as f32 * 0.377 + 0.02) % 1.0);
                let (wi, pdf, le) = env.sample(u).unwrap();
                let p2 = env.pdf(wi);
                assert!((p2 - pdf).abs() < 2e-3 * pdf, "{mapping:?}: {pdf} vs {p2}");
                let l2 = env.le(wi);
                assert!((l2.r - le.r).abs() < 1e-4, "{mapping:?}: {le:?} vs {l2:?}");
            }
        }
    }
}
