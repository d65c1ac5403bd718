//! The render-time view of a scene: BVH, triangle lookup and lights together.

use crate::accel::Bvh;
use crate::geometry::Ray;
use crate::light::LightSet;
use crate::material::{choose_mix, Bsdf, Material};
use crate::math::{Vec2, Vec3};
use crate::scene::Scene;
use crate::spectrum::Rgb;
use crate::texture::TexCtx;

/// Geometry and lights prepared for ray queries; shared read-only by all threads.
#[derive(Debug)]
pub struct World<'a> {
    /// The scene this was built from.
    pub scene: &'a Scene,
    /// Acceleration structure over every triangle (shape-major order).
    pub bvh: Bvh,
    /// For each global triangle: (shape index, triangle index in shape).
    prims: Vec<(u32, u32)>,
    /// For each global triangle: its light index, or `u32::MAX`.
    prim_light: Vec<u32>,
    /// All lights: area triangles, point, spot, distant and environment lights.
    pub lights: LightSet,
    /// BSDF of each material when it does not depend on the shading point
    /// (`None`: textured or `mix`, evaluated in [`World::bsdf`]).
    bsdfs: Vec<Option<Bsdf>>,
    /// True when some shape has an `interface` material (shadow rays must
    /// then pass through such surfaces).
    has_interface: bool,
}

/// A ray–surface intersection with everything shading needs.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceHit {
    /// Hit point.
    pub p: Vec3,
    /// Ray parameter.
    pub t: f32,
    /// Unit geometric normal (front side, see [`crate::scene::Shape`]).
    pub ng: Vec3,
    /// Unit shading normal (on the same side as `ng`).
    pub ns: Vec3,
    /// Surface (texture) coordinates: interpolated mesh uvs, or pbrt's
    /// per-triangle default `(0,0), (1,0), (1,1)` when the mesh has none.
    pub uv: Vec2,
    /// Global triangle index.
    pub prim: u32,
    /// Light index of the triangle or `u32::MAX`.
    pub light: u32,
    /// Shape index.
    pub shape: u32,
}

impl<'a> World<'a> {
    /// Builds the BVH and light set for `scene`.
    pub fn new(scene: &'a Scene) -> World<'a> {
        let mut tris = Vec::with_capacity(scene.triangle_count());
        let mut prims = Vec::with_capacity(scene.triangle_count());
        for (si, shape) in scene.shapes.iter().enumerate() {
            for ti in 0..shape.mesh.len() {
                tris.push(shape.mesh.triangle(ti));
                prims.push((si as u32, ti as u32));
            }
        }
        let bvh = Bvh::build(&tris);
        let (mut lights, prim_light) = LightSet::from_scene(scene);
        lights.set_use_bvh(scene.integrator.light_sampler == crate::scene::LightSamplerKind::Bvh);
        let bsdfs: Vec<Option<Bsdf>> = scene.materials.iter().map(|m| m.material.constant_bsdf()).collect();
        let has_interface = scene.materials.iter().any(|m| matches!(m.material, Material::Interface));
        World { scene, bvh, prims, prim_light, lights, bsdfs, has_interface }
    }

    /// Closest intersection along `ray` with `t` in `(0, t_max)`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<SurfaceHit> {
        let hit = self.bvh.intersect(ray, t_max)?;
        let (si, ti) = self.prims[hit.prim as usize];
        let shape = &self.scene.shapes[si as usize];
        let mesh = &shape.mesh;
        let [ia, ib, ic] = mesh.indices[ti as usize];
        let (a, b, c) = (mesh.positions[ia as usize], mesh.positions[ib as usize], mesh.positions[ic as usize]);
        let b0 = 1.0 - hit.b1 - hit.b2;
        let p = a * b0 + b * hit.b1 + c * hit.b2;
        let mut ng = (b - a).cross(c - a).normalize_or_zero();
        let ns = if mesh.normals.is_empty() {
            ng
        } else {
            let n = mesh.normals[ia as usize] * b0
                + mesh.normals[ib as usize] * hit.b1
                + mesh.normals[ic as usize] * hit.b2;
            let n = n.normalize_or_zero();
            if n.dot(ng) < 0.0 {
                ng = -ng;
            }
            if n == Vec3::ZERO {
                ng
            } else {
                n
            }
        };
        let uv = if mesh.uvs.is_empty() {
            Vec2::new(hit.b1 + hit.b2, hit.b2)
        } else {
            mesh.uvs[ia as usize] * b0 + mesh.uvs[ib as usize] * hit.b1 + mesh.uvs[ic as usize] * hit.b2
        };
        Some(SurfaceHit {
            p,
            t: hit.t,
            ng,
            ns,
            uv,
            prim: hit.prim,
            light: self.prim_light[hit.prim as usize],
            shape: si,
        })
    }

    /// True when something blocks `ray` within `(0, t_max)`.
    #[inline]
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.bvh.occluded(ray, t_max)
    }

    /// BSDF at a hit seen from direction `wo` (pointing away; a `mix`
    /// hashes it with the position to choose). [`Bsdf::Null`] for an
    /// `interface` surface, which the integrators pass through.
    #[inline]
    pub fn bsdf(&self, hit: &SurfaceHit, wo: Vec3) -> Bsdf {
        let mut m = self.scene.shapes[hit.shape as usize].material;
        if let Some(Some(b)) = self.bsdfs.get(m) {
            return *b;
        }
        let ctx = TexCtx { p: hit.p, uv: hit.uv };
        // Nested mixes: bounded, in case of a (rejected by loaders) cycle.
        for _ in 0..64 {
            if let Some(Some(b)) = self.bsdfs.get(m) {
                return *b;
            }
            let Some(named) = self.scene.materials.get(m) else { break };
            match named.material {
                Material::Mix { materials, amount } => {
                    let amount = self.scene.textures.eval(amount, &ctx);
                    m = materials[choose_mix(amount, hit.p, wo, materials)] as usize;
                }
                ref other => return other.bsdf_at(&self.scene.textures, &ctx),
            }
        }
        Bsdf::Diffuse { reflectance: Rgb::ZERO }
    }

    /// Like [`World::occluded`], but surfaces with an `interface` material
    /// do not block (pbrt-v4 skips them for shadow rays too).
    #[inline]
    pub fn shadow_blocked(&self, ray: &Ray, t_max: f32) -> bool {
        if !self.has_interface {
            return self.occluded(ray, t_max);
        }
        let mut ray = *ray;
        let mut t_max = t_max;
        for _ in 0..256 {
            let Some(hit) = self.intersect(&ray, t_max) else { return false };
            if !matches!(self.bsdf(&hit, -ray.d), Bsdf::Null) {
                return true;
            }
            let o = crate::geometry::intersect::offset_ray_origin(hit.p, hit.ng, ray.d);
            let travelled = (o - ray.o).dot(ray.d) / ray.d.length_squared();
            t_max -= travelled;
            if !(t_max > 0.0) {
                return false;
            }
            ray = Ray::new(o, ray.d);
        }
        true
    }

    /// Radiance emitted at `hit` toward direction `w` (pointing away).
    #[inline]
    pub fn emitted(&self, hit: &SurfaceHit, w: Vec3) -> Rgb {
        if hit.light == u32::MAX {
            Rgb::ZERO
        } else {
            self.lights.get(hit.light).radiance_toward(w)
        }
    }
}
