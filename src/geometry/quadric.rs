//! Analytic surfaces: (partial) spheres, disks and cylinders under arbitrary
//! affine transforms, with pbrt-v4's parameterisation and orientation.
//!
//! Intersection happens in object space (as in pbrt): the ray is mapped by
//! the inverse transform in `f64`, the quadratic is solved in `f64`, and the
//! hit point is re-projected onto the surface before it is mapped back to
//! world space. The world-space point is therefore within a few `f32` ulps of
//! the true surface, which is what [`crate::geometry::offset_ray_origin`]
//! assumes, so rays spawned from it do not re-hit the surface.

use std::f64::consts::TAU;

use glam::{DMat3, DMat4, DVec3};

use super::{Aabb, Ray, TriangleMesh};
use crate::math::{Vec2, Vec3};

/// Object-space parameters of an analytic surface (pbrt-v4 names).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum QuadricKind {
    /// Sphere of `radius` around the origin, clipped to `z_min ≤ z ≤ z_max`
    /// and `0 ≤ φ ≤ phi_max`. `theta_z_min`/`theta_z_max` are
    /// `acos(z_min / r)`/`acos(z_max / r)`.
    Sphere {
        /// Radius.
        radius: f64,
        /// Lower z clip (clamped to `[-r, r]`).
        z_min: f64,
        /// Upper z clip (clamped to `[-r, r]`).
        z_max: f64,
        /// `acos(z_min / r)`.
        theta_z_min: f64,
        /// `acos(z_max / r)`.
        theta_z_max: f64,
        /// Largest azimuth, radians in `[0, 2π]`.
        phi_max: f64,
    },
    /// Annulus `inner_radius ≤ ρ ≤ radius` in the plane `z = height`, facing +z.
    Disk {
        /// Plane height.
        height: f64,
        /// Outer radius.
        radius: f64,
        /// Inner radius.
        inner_radius: f64,
        /// Largest azimuth, radians.
        phi_max: f64,
    },
    /// Cylinder `x² + y² = r²`, `z_min ≤ z ≤ z_max`, facing outward.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Lower end.
        z_min: f64,
        /// Upper end.
        z_max: f64,
        /// Largest azimuth, radians.
        phi_max: f64,
    },
}

impl QuadricKind {
    /// A pbrt `sphere` (`zmin`, `zmax` clamped to `[-r, r]`, `phimax` in degrees).
    pub fn sphere(radius: f64, z_min: f64, z_max: f64, phi_max_degrees: f64) -> QuadricKind {
        let r = radius;
        let (lo, hi) = (z_min.min(z_max).clamp(-r, r), z_min.max(z_max).clamp(-r, r));
        QuadricKind::Sphere {
            radius: r,
            z_min: lo,
            z_max: hi,
            theta_z_min: (lo / r).clamp(-1.0, 1.0).acos(),
            theta_z_max: (hi / r).clamp(-1.0, 1.0).acos(),
            phi_max: phi_max_degrees.clamp(0.0, 360.0).to_radians(),
        }
    }

    /// A pbrt `disk` (`phimax` in degrees).
    pub fn disk(height: f64, radius: f64, inner_radius: f64, phi_max_degrees: f64) -> QuadricKind {
        QuadricKind::Disk { height, radius, inner_radius, phi_max: phi_max_degrees.clamp(0.0, 360.0).to_radians() }
    }

    /// A pbrt `cylinder` (`phimax` in degrees).
    pub fn cylinder(radius: f64, z_min: f64, z_max: f64, phi_max_degrees: f64) -> QuadricKind {
        QuadricKind::Cylinder {
            radius,
            z_min: z_min.min(z_max),
            z_max: z_min.max(z_max),
            phi_max: phi_max_degrees.clamp(0.0, 360.0).to_radians(),
        }
    }

    /// pbrt shape name.
    pub fn name(&self) -> &'static str {
        match self {
            QuadricKind::Sphere { .. } => "sphere",
            QuadricKind::Disk { .. } => "disk",
            QuadricKind::Cylinder { .. } => "cylinder",
        }
    }

    /// Object-space surface area.
    pub fn area(&self) -> f64 {
        match *self {
            QuadricKind::Sphere { radius, z_min, z_max, phi_max, .. } => phi_max * radius * (z_max - z_min),
            QuadricKind::Disk { radius, inner_radius, phi_max, .. } => {
                phi_max * 0.5 * (radius * radius - inner_radius * inner_radius)
            }
            QuadricKind::Cylinder { radius, z_min, z_max, phi_max } => (z_max - z_min) * radius * phi_max,
        }
    }

    /// Object-space bounds.
    fn bounds(&self) -> (DVec3, DVec3) {
        match *self {
            QuadricKind::Sphere { radius: r, z_min, z_max, .. }
            | QuadricKind::Cylinder { radius: r, z_min, z_max, .. } => {
                (DVec3::new(-r, -r, z_min), DVec3::new(r, r, z_max))
            }
            QuadricKind::Disk { height, radius: r, .. } => (DVec3::new(-r, -r, height), DVec3::new(r, r, height)),
        }
    }

    /// Point and (unnormalised, oriented) object normal at surface
    /// coordinates `uv` (pbrt's parameterisation).
    pub fn point_at(&self, uv: Vec2) -> (DVec3, DVec3) {
        let (u, v) = (uv.x as f64, uv.y as f64);
        match *self {
            QuadricKind::Sphere { radius, theta_z_min, theta_z_max, phi_max, .. } => {
                let phi = u * phi_max;
                let theta = theta_z_min + v * (theta_z_max - theta_z_min);
                let p = radius * DVec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
                (p, p)
            }
            QuadricKind::Disk { height, radius, inner_radius, phi_max } => {
                let phi = u * phi_max;
                let r = radius - v * (radius - inner_radius);
                (DVec3::new(r * phi.cos(), r * phi.sin(), height), DVec3::Z)
            }
            QuadricKind::Cylinder { radius, z_min, z_max, phi_max } => {
                let phi = u * phi_max;
                let p = DVec3::new(radius * phi.cos(), radius * phi.sin(), z_min + v * (z_max - z_min));
                (p, DVec3::new(p.x, p.y, 0.0))
            }
        }
    }

    /// Samples a point uniformly by object-space area; returns the point and
    /// the outward (unflipped) object normal.
    pub fn sample_area(&self, u: Vec2) -> (DVec3, DVec3) {
        let (u0, u1) = (u.x as f64, u.y as f64);
        match *self {
            QuadricKind::Sphere { radius, z_min, z_max, phi_max, .. } => {
                // Archimedes: z is uniform on a sphere zone.
                let z = (z_min + u0 * (z_max - z_min)).clamp(-radius, radius);
                let phi = u1 * phi_max;
                let rho = (radius * radius - z * z).max(0.0).sqrt();
                let p = DVec3::new(rho * phi.cos(), rho * phi.sin(), z);
                (p, p)
            }
            QuadricKind::Disk { height, radius, inner_radius, phi_max } => {
                if inner_radius == 0.0 && phi_max >= TAU {
                    let d = crate::math::sampling::concentric_disk(u);
                    (DVec3::new(d.x as f64 * radius, d.y as f64 * radius, height), DVec3::Z)
                } else {
                    let r2 = inner_radius * inner_radius + u0 * (radius * radius - inner_radius * inner_radius);
                    let (r, phi) = (r2.max(0.0).sqrt(), u1 * phi_max);
                    (DVec3::new(r * phi.cos(), r * phi.sin(), height), DVec3::Z)
                }
            }
            QuadricKind::Cylinder { radius, z_min, z_max, phi_max } => {
                let phi = u1 * phi_max;
                let p = DVec3::new(radius * phi.cos(), radius * phi.sin(), z_min + u0 * (z_max - z_min));
                (p, DVec3::new(p.x, p.y, 0.0))
            }
        }
    }

    /// Object-space intersection with `o + t d`, `t` in `(0, t_max)`:
    /// `(t, point on the surface, uv)`.
    pub fn intersect(&self, o: DVec3, d: DVec3, t_max: f64) -> Option<(f64, DVec3, Vec2)> {
        self.intersect_where(o, d, t_max, |_, _, _| true)
    }

    /// Like [`QuadricKind::intersect`], but only hits for which
    /// `accept(t, p, uv)` is true count: a rejected near hit lets the far
    /// one through (alpha-masked spheres and cylinders).
    pub fn intersect_where(
        &self,
        o: DVec3,
        d: DVec3,
        t_max: f64,
        mut accept: impl FnMut(f64, DVec3, Vec2) -> bool,
    ) -> Option<(f64, DVec3, Vec2)> {
        match *self {
            QuadricKind::Sphere { radius: r, z_min, z_max, theta_z_min, theta_z_max, phi_max } => {
                let a = d.length_squared();
                let b = 2.0 * d.dot(o);
                let c = o.length_squared() - r * r;
                for t in roots(a, b, c)? {
                    if !(t > 0.0 && t < t_max) {
                        continue;
                    }
                    let mut p = o + d * t;
                    p *= r / p.length();
                    if p.x == 0.0 && p.y == 0.0 {
                        p.x = 1e-5 * r;
                    }
                    let phi = azimuth(p);
                    if (z_min > -r && p.z < z_min) || (z_max < r && p.z > z_max) || phi > phi_max {
                        continue;
                    }
                    let theta = (p.z / r).clamp(-1.0, 1.0).acos();
                    let dt = theta_z_max - theta_z_min;
                    let v = if dt != 0.0 { (theta - theta_z_min) / dt } else { 0.0 };
                    let uv = Vec2::new((phi / phi_max) as f32, v as f32);
                    if accept(t, p, uv) {
                        return Some((t, p, uv));
                    }
                }
                None
            }
            QuadricKind::Disk { height, radius, inner_radius, phi_max } => {
                if d.z == 0.0 {
                    return None;
                }
                let t = (height - o.z) / d.z;
                if !(t > 0.0 && t < t_max) {
                    return None;
                }
                let mut p = o + d * t;
                p.z = height;
                let dist2 = p.x * p.x + p.y * p.y;
                if dist2 > radius * radius || dist2 < inner_radius * inner_radius {
                    return None;
                }
                let phi = azimuth(p);
                if phi > phi_max {
                    return None;
                }
                let r_hit = dist2.sqrt();
                let dr = radius - inner_radius;
                let v = if dr != 0.0 { (radius - r_hit) / dr } else { 0.0 };
                let uv = Vec2::new((phi / phi_max) as f32, v as f32);
                accept(t, p, uv).then_some((t, p, uv))
            }
            QuadricKind::Cylinder { radius: r, z_min, z_max, phi_max } => {
                let a = d.x * d.x + d.y * d.y;
                let b = 2.0 * (d.x * o.x + d.y * o.y);
                let c = o.x * o.x + o.y * o.y - r * r;
                for t in roots(a, b, c)? {
                    if !(t > 0.0 && t < t_max) {
                        continue;
                    }
                    let mut p = o + d * t;
                    let rho = (p.x * p.x + p.y * p.y).sqrt();
                    p.x *= r / rho;
                    p.y *= r / rho;
                    let phi = azimuth(p);
                    if p.z < z_min || p.z > z_max || phi > phi_max {
                        continue;
                    }
                    let v = if z_max > z_min { (p.z - z_min) / (z_max - z_min) } else { 0.0 };
                    let uv = Vec2::new((phi / phi_max) as f32, v as f32);
                    if accept(t, p, uv) {
                        return Some((t, p, uv));
                    }
                }
                None
            }
        }
    }

    /// Outward (unflipped) object normal at a surface point `p`.
    pub fn normal_at(&self, p: DVec3) -> DVec3 {
        match self {
            QuadricKind::Sphere { .. } => p,
            QuadricKind::Disk { .. } => DVec3::Z,
            QuadricKind::Cylinder { .. } => DVec3::new(p.x, p.y, 0.0),
        }
    }
}

/// `atan2(y, x)` in `[0, 2π)`.
fn azimuth(p: DVec3) -> f64 {
    let phi = p.y.atan2(p.x);
    if phi < 0.0 {
        phi + TAU
    } else {
        phi
    }
}

/// Real roots of `a t² + b t + c` in increasing order (numerically stable form).
fn roots(a: f64, b: f64, c: f64) -> Option<[f64; 2]> {
    if a == 0.0 || !a.is_finite() {
        return None;
    }
    let disc = b * b - 4.0 * a * c;
    if !(disc >= 0.0) {
        return None;
    }
    let root = disc.sqrt();
    let q = if b < 0.0 { -0.5 * (b - root) } else { -0.5 * (b + root) };
    let (t0, t1) = if q == 0.0 { (0.0, 0.0) } else { (q / a, c / q) };
    Some(if t0 <= t1 { [t0, t1] } else { [t1, t0] })
}

/// An analytic surface placed in the world: parameters, transforms and
/// orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quadric {
    /// Object-space shape.
    pub kind: QuadricKind,
    /// Object-to-world transform (the CTM when the shape was declared).
    pub world_from_object: DMat4,
    /// Its inverse.
    pub object_from_world: DMat4,
    /// Normal transform (inverse transpose of the linear part).
    pub normal_matrix: DMat3,
    /// pbrt's `reverseOrientation ^ transformSwapsHandedness`: the front
    /// (emitting) side is the inside.
    pub flip_normal: bool,
}

/// A ray–quadric hit in world space.
#[derive(Clone, Copy, Debug)]
pub struct QuadricHit {
    /// Ray parameter (of the world ray).
    pub t: f32,
    /// World-space point.
    pub p: Vec3,
    /// Unit world-space front normal.
    pub n: Vec3,
    /// pbrt surface coordinates.
    pub uv: Vec2,
}

impl Quadric {
    /// Places `kind` with `world_from_object`; `None` when the transform is
    /// singular or not finite.
    pub fn new(kind: QuadricKind, world_from_object: DMat4, reverse_orientation: bool) -> Option<Quadric> {
        let det = world_from_object.determinant();
        if !(det != 0.0 && det.is_finite()) {
            return None;
        }
        let object_from_world = world_from_object.inverse();
        let normal_matrix = DMat3::from_mat4(object_from_world).transpose();
        Some(Quadric {
            kind,
            world_from_object,
            object_from_world,
            normal_matrix,
            flip_normal: reverse_orientation ^ (DMat3::from_mat4(world_from_object).determinant() < 0.0),
        })
    }

    /// World-space bounds (the transformed object box), padded outward.
    pub fn world_bounds(&self) -> Aabb {
        let (lo, hi) = self.kind.bounds();
        let mut b = Aabb::EMPTY;
        for i in 0..8 {
            let c = DVec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
            b.grow(self.world_from_object.transform_point3(c).as_vec3());
        }
        let pad = 1e-5 * b.diagonal().length() + 1e-6 * b.min.abs().max(b.max.abs()).max_element();
        Aabb { min: b.min - Vec3::splat(pad), max: b.max + Vec3::splat(pad) }
    }

    /// World-space unit front normal for the object-space outward normal `n_obj`.
    #[inline]
    pub fn world_normal(&self, n_obj: DVec3) -> Vec3 {
        let n = (self.normal_matrix * n_obj).normalize_or_zero();
        (if self.flip_normal { -n } else { n }).as_vec3()
    }

    /// Ratio of world to object area at a point with object normal `n_obj`
    /// (`|det M| · |M⁻ᵀ n̂|`).
    #[inline]
    pub fn area_scale(&self, n_obj: DVec3) -> f64 {
        let n = n_obj.normalize_or_zero();
        DMat3::from_mat4(self.world_from_object).determinant().abs() * (self.normal_matrix * n).length()
    }

    /// Closest hit along a world ray with `t` in `(0, t_max)`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<QuadricHit> {
        self.intersect_where(ray, t_max, |_| true)
    }

    /// Closest hit along a world ray with `t` in `(0, t_max)` that `accept`
    /// keeps (the alpha hook; every root is offered in order).
    #[inline]
    pub fn intersect_where(
        &self,
        ray: &Ray,
        t_max: f32,
        mut accept: impl FnMut(&QuadricHit) -> bool,
    ) -> Option<QuadricHit> {
        let o = self.object_from_world.transform_point3(ray.o.as_dvec3());
        let d = self.object_from_world.transform_vector3(ray.d.as_dvec3());
        let mut found = None;
        self.kind.intersect_where(o, d, t_max as f64, |t, p_obj, uv| {
            let t = t as f32;
            if !(t > 0.0 && t < t_max) {
                return false;
            }
            let p = self.world_from_object.transform_point3(p_obj).as_vec3();
            let hit = QuadricHit { t, p, n: self.world_normal(self.kind.normal_at(p_obj)), uv };
            let keep = accept(&hit);
            if keep {
                found = Some(hit);
            }
            keep
        })?;
        found
    }

    /// Uniform similarity transform: `Some((world centre, world radius))` for
    /// a full sphere under rotation, translation and uniform scale (where
    /// cone sampling applies).
    pub fn as_full_sphere(&self) -> Option<(Vec3, f32)> {
        let QuadricKind::Sphere { radius, z_min, z_max, phi_max, .. } = self.kind else { return None };
        if z_min > -radius || z_max < radius || phi_max < TAU {
            return None;
        }
        let m = DMat3::from_mat4(self.world_from_object);
        let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
        let s = a.length();
        let tol = 1e-6 * s * s;
        let similar = (b.length_squared() - s * s).abs() <= tol
            && (c.length_squared() - s * s).abs() <= tol
            && a.dot(b).abs() <= tol
            && b.dot(c).abs() <= tol
            && a.dot(c).abs() <= tol;
        similar.then(|| (self.world_from_object.transform_point3(DVec3::ZERO).as_vec3(), (radius * s) as f32))
    }

    /// World-space surface area: the object area times the mean world/object
    /// area ratio over a 64 × 64 stratified set of area-uniform object points
    /// (exact when the ratio is constant, e.g. for similarity transforms).
    pub fn world_area(&self) -> f64 {
        const N: usize = 64;
        let mut sum = 0.0;
        for j in 0..N {
            for i in 0..N {
                let u = Vec2::new((i as f32 + 0.5) / N as f32, (j as f32 + 0.5) / N as f32);
                sum += self.area_scale(self.kind.sample_area(u).1);
            }
        }
        sum / (N * N) as f64 * self.kind.area()
    }

    /// A world-space tessellation (front side = front normal), `nu × nv`
    /// quads, with pbrt uvs; used by radiosity and other triangle consumers.
    pub fn tessellate(&self, nu: usize, nv: usize) -> TriangleMesh {
        let (nu, nv) = (nu.max(3), nv.max(1));
        let mut positions = Vec::with_capacity((nu + 1) * (nv + 1));
        let mut uvs = Vec::with_capacity((nu + 1) * (nv + 1));
        for j in 0..=nv {
            for i in 0..=nu {
                let uv = Vec2::new(i as f32 / nu as f32, j as f32 / nv as f32);
                let (p, _) = self.kind.point_at(uv);
                positions.push(self.world_from_object.transform_point3(p).as_vec3());
                uvs.push(uv);
            }
        }
        let id = |i: usize, j: usize| (j * (nu + 1) + i) as u32;
        let mut indices = Vec::with_capacity(2 * nu * nv);
        for j in 0..nv {
            for i in 0..nu {
                let quad = [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)];
                let uvc = Vec2::new((i as f32 + 0.5) / nu as f32, (j as f32 + 0.5) / nv as f32);
                let (_, n_obj) = self.kind.point_at(uvc);
                let front = self.world_normal(n_obj);
                for tri in [[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]] {
                    let [a, b, c] = tri.map(|k| positions[k as usize]);
                    let cr = (b - a).cross(c - a);
                    if cr.length_squared() == 0.0 || !cr.is_finite() {
                        continue; // pole
                    }
                    indices.push(if cr.dot(front) < 0.0 { [tri[0], tri[2], tri[1]] } else { tri });
                }
            }
        }
        TriangleMesh { positions, normals: Vec::new(), uvs, indices }
    }
}
