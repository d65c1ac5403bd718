//! Diffuse area lights on analytic surfaces (spheres, disks, cylinders).
//!
//! * Full spheres under a similarity transform, seen from outside: uniform
//!   sampling of the cone of directions the sphere subtends (pbrt-v4
//!   `Sphere::Sample(ctx, u)`), pdf `1 / (2π (1 − cos θmax))`.
//! * Everything else (partial or ellipsoidal spheres, points inside a
//!   sphere, disks, cylinders): uniform sampling of the object-space area
//!   (disks with the concentric map), converted to a world area density with
//!   the local area ratio `|det M| |M⁻ᵀ n̂|`, which makes the pdf exact under
//!   any affine transform.

use std::f64::consts::PI;

use glam::DVec3;

use crate::geometry::Quadric;
use crate::math::{Frame, Vec2, Vec3};
use crate::spectrum::Rgb;

/// An emissive analytic shape.
#[derive(Clone, Copy, Debug)]
pub struct ShapeLight {
    /// The surface, in world space.
    pub quadric: Quadric,
    /// Emitted radiance.
    pub radiance: Rgb,
    /// Emits from both sides.
    pub two_sided: bool,
    /// World-space area.
    pub area: f32,
    /// `(centre, radius)` when the light is a full sphere under a similarity
    /// transform (cone sampling applies from outside).
    cone: Option<(Vec3, f32)>,
}

/// A point sampled on a [`ShapeLight`]: point, unit front normal, solid-angle pdf.
#[derive(Clone, Copy, Debug)]
pub struct ShapeSample {
    /// Point on the surface.
    pub p: Vec3,
    /// Unit front normal at `p`.
    pub n: Vec3,
    /// Solid-angle pdf with respect to the reference point.
    pub pdf: f32,
}

impl ShapeLight {
    /// An emitter on `quadric`.
    pub fn new(quadric: Quadric, radiance: Rgb, two_sided: bool) -> ShapeLight {
        let area = quadric.world_area() as f32;
        ShapeLight { quadric, radiance, two_sided, area, cone: quadric.as_full_sphere() }
    }

    /// Radiance leaving the light toward `w` (pointing away) at a point with
    /// front normal `n`.
    #[inline]
    pub fn radiance_toward(&self, n: Vec3, w: Vec3) -> Rgb {
        if self.two_sided || n.dot(w) > 0.0 {
            self.radiance
        } else {
            Rgb::ZERO
        }
    }

    /// Emitted power in watts (channel average), `π L A` per emitting side.
    pub fn power(&self) -> f32 {
        let sides = if self.two_sided { 2.0 } else { 1.0 };
        self.radiance.average() * self.area * std::f32::consts::PI * sides
    }

    /// Front normal at the surface point `p`.
    fn normal_at(&self, p: Vec3) -> (Vec3, DVec3) {
        let p_obj = self.quadric.object_from_world.transform_point3(p.as_dvec3());
        let n_obj = self.quadric.kind.normal_at(p_obj);
        (self.quadric.world_normal(n_obj), n_obj)
    }

    /// Cone parameters from `p_ref`: `(centre, radius, 1 − cos θmax)` when
    /// `p_ref` is outside a cone-sampled sphere.
    #[inline]
    fn cone_from(&self, p_ref: Vec3) -> Option<(DVec3, f64, f64)> {
        let (c, r) = self.cone?;
        let (c, r) = (c.as_dvec3(), r as f64);
        let dc2 = (c - p_ref.as_dvec3()).length_squared();
        if dc2 <= r * r {
            return None;
        }
        let sin2 = r * r / dc2;
        let cos_max = (1.0 - sin2).max(0.0).sqrt();
        Some((c, r, sin2 / (1.0 + cos_max)))
    }

    /// Samples a point as seen from `p_ref` with `u`.
    pub fn sample(&self, p_ref: Vec3, u: Vec2) -> Option<ShapeSample> {
        if let Some((c, r, one_minus_cos_max)) = self.cone_from(p_ref) {
            let sin2_max = r * r / (c - p_ref.as_dvec3()).length_squared();
            let cos_theta = 1.0 - u.x as f64 * one_minus_cos_max;
            let sin2_theta = (1.0 - cos_theta) * (1.0 + cos_theta);
            let sin_max = sin2_max.sqrt();
            // Angle at the centre between the direction to p_ref and the point.
            let cos_alpha = sin2_theta / sin_max + cos_theta * (1.0 - sin2_theta / sin2_max).max(0.0).sqrt();
            let sin_alpha = (1.0 - cos_alpha * cos_alpha).max(0.0).sqrt();
            let phi = 2.0 * PI * u.y as f64;
            let w = DVec3::new(sin_alpha * phi.cos(), sin_alpha * phi.sin(), cos_alpha);
            let frame = Frame::from_normal((c - p_ref.as_dvec3()).normalize().as_vec3());
            let n_out = -frame.to_world(w.as_vec3()).as_dvec3().normalize();
            let p = (c + r * n_out).as_vec3();
            let n = if self.quadric.flip_normal { -n_out } else { n_out }.as_vec3();
            let pdf = (1.0 / (2.0 * PI * one_minus_cos_max)) as f32;
            return (pdf.is_finite() && pdf > 0.0).then_some(ShapeSample { p, n, pdf });
        }
        let (p_obj, n_obj) = self.quadric.kind.sample_area(u);
        let p = self.quadric.world_from_object.transform_point3(p_obj).as_vec3();
        let n = self.quadric.world_normal(n_obj);
        let pdf = self.solid_angle_pdf(p_ref, p, n, n_obj);
        (pdf > 0.0).then_some(ShapeSample { p, n, pdf })
    }

    /// Solid-angle pdf that [`ShapeLight::sample`] from `p_ref` gives the
    /// surface point `p`.
    pub fn pdf(&self, p_ref: Vec3, p: Vec3) -> f32 {
        if let Some((_, _, one_minus_cos_max)) = self.cone_from(p_ref) {
            return (1.0 / (2.0 * PI * one_minus_cos_max)) as f32;
        }
        let (n, n_obj) = self.normal_at(p);
        self.solid_angle_pdf(p_ref, p, n, n_obj)
    }

    /// Area density converted to solid angle at `p_ref`.
    fn solid_angle_pdf(&self, p_ref: Vec3, p: Vec3, n: Vec3, n_obj: DVec3) -> f32 {
        let d = (p - p_ref).as_dvec3();
        let dist2 = d.length_squared();
        let cos = n.as_dvec3().dot(d).abs() / dist2.sqrt();
        let area = self.quadric.kind.area() * self.quadric.area_scale(n_obj);
        if !(cos > 0.0 && area > 0.0 && dist2 > 0.0) {
            return 0.0;
        }
        let pdf = (dist2 / (cos * area)) as f32;
        if pdf.is_finite() {
            pdf
        } else {
            0.0
        }
    }
}
