//! The render-time view of a scene: acceleration structures, hit lookup and
//! lights together.
//!
//! Geometry is a two-level structure. The scene's own shapes form the
//! top-level [`Blas`] (opaque triangles on the fast path, non-opaque
//! triangles and analytic shapes in their own structures). Each instanced
//! object gets one [`Blas`] in object space, built once and shared by all
//! its instances; a [`BoxBvh`] over the instances' world boxes finds the
//! candidates, and rays are mapped into object space per instance (the ray
//! parameter `t` is unchanged by the affine map, so hits compare directly).

use super::blas::{Blas, PrimHit};
use crate::accel::{BoxBvh, LeafLayout};
use crate::geometry::{Aabb, Ray};
use crate::light::LightSet;
use crate::material::{choose_mix, Bsdf, Material};
use crate::math::{Mat3, Mat4, Vec2, Vec3};
use crate::scene::{Scene, Shape};
use crate::spectrum::Rgb;
use crate::texture::TexCtx;
use glam::Vec3A;

/// One placed instance, with its transforms precomputed.
#[derive(Clone, Copy, Debug)]
struct Placement {
    object: u32,
    world_from_object: Mat4,
    object_from_world: Mat4,
    /// Inverse transpose of the linear part (normals).
    normal: Mat3,
    /// Sign of the determinant (a mirroring placement flips triangle winding).
    det_sign: f32,
}

/// Geometry and lights prepared for ray queries; shared read-only by all threads.
#[derive(Debug)]
pub struct World<'a> {
    /// The scene this was built from.
    pub scene: &'a Scene,
    /// The scene's own shapes.
    top: Blas,
    /// All shapes by global shape id: the scene's shapes, then each
    /// object's shapes in object order.
    shapes: Vec<&'a Shape>,
    /// For each scene shape: index of its first triangle in shape-major order.
    tri_offset: Vec<u32>,
    /// For each triangle of the scene's shapes (shape-major): light index or `u32::MAX`.
    prim_light: Vec<u32>,
    /// One BLAS per object.
    objects: Vec<Blas>,
    /// Instances that have geometry and an invertible placement.
    placements: Vec<Placement>,
    /// Index into [`Scene::instances`] of each placement.
    placement_ids: Vec<u32>,
    /// Top level over `placements`.
    tlas: BoxBvh,
    /// Only opaque triangles and no instances: queries go straight to the
    /// triangle BVH, whose triangle order is then the global shape-major order.
    triangles_only: bool,
    /// All lights: area triangles and shapes, point, spot, distant and environment lights.
    pub lights: LightSet,
    /// BSDF of each material when it does not depend on the shading point
    /// (`None`: textured or `mix`, evaluated in [`World::bsdf`]).
    bsdfs: Vec<Option<Bsdf>>,
    /// True when some shape has an `interface` material (shadow rays must
    /// then pass through such surfaces).
    has_interface: bool,
    /// Reflectance of each scene shape when the path tracer's lane kernel
    /// (`integrator::lanes`) can render the world, else empty; see
    /// [`World::supports_lanes`].
    lane_reflectance: Vec<Rgb>,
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
    /// per-triangle default `(0,0), (1,0), (1,1)` when the mesh has none;
    /// pbrt's `(u, v)` parameterisation on analytic shapes.
    pub uv: Vec2,
    /// Global triangle index (shape-major over [`Scene::shapes`]), or
    /// `u32::MAX` for analytic shapes and instanced geometry.
    pub prim: u32,
    /// Light index of the surface or `u32::MAX`.
    pub light: u32,
    /// Shape id: an index into [`Scene::shapes`], or for instanced geometry
    /// `scene.shapes.len()` plus the position of the shape among all
    /// objects' shapes (see [`World::shape`]).
    pub shape: u32,
    /// Index into [`Scene::instances`], or `u32::MAX`.
    pub instance: u32,
}

impl SurfaceHit {
    /// The geometric and shading normals turned to the side `wo` leaves
    /// from, and whether that is the back (`ng · wo < 0`). Negated by a
    /// multiplication with a selected `±1` rather than a branch: which side
    /// a path arrives from is often a coin toss (4 % of a path tracer's
    /// mispredictions); `-1 · x` is `-x` bit for bit.
    #[inline(always)]
    pub fn facing(&self, wo: Vec3) -> (bool, Vec3, Vec3) {
        let inside = self.ng.dot(wo) < 0.0;
        let sign = std::hint::select_unpredictable(inside, -1.0, 1.0);
        (inside, self.ng * sign, self.ns * sign)
    }
}

/// pbrt-v4's `HashFloat(r.o, r.d)`: a deterministic value in `[0, 1)` per
/// ray, compared against fractional alpha.
#[inline]
pub fn alpha_hash(ray: &Ray) -> f32 {
    let mut h: u64 = 0x9e37_79b9_7f4a_7c15;
    for v in [ray.o.x, ray.o.y, ray.o.z, ray.d.x, ray.d.y, ray.d.z] {
        h ^= v.to_bits() as u64;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
    }
    h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    h ^= h >> 33;
    (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

impl<'a> World<'a> {
    /// Builds the acceleration structures and light set for `scene`, the
    /// triangle BVHs' leaves in the default [`LeafLayout::Vertices`].
    pub fn new(scene: &'a Scene) -> World<'a> {
        World::with_layout(scene, LeafLayout::Vertices)
    }

    /// [`World::new`] with the triangle BVHs' leaves in `layout`
    /// ([`LeafLayout::Indexed`]: less memory, slower ray queries; the same
    /// hits either way).
    pub fn with_layout(scene: &'a Scene, layout: LeafLayout) -> World<'a> {
        let mut shapes: Vec<&Shape> = scene.shapes.iter().collect();
        let top = Blas::new(scene.shapes.iter().enumerate().map(|(i, s)| (i as u32, s)), layout);
        let mut objects = Vec::with_capacity(scene.objects.len());
        for obj in &scene.objects {
            let first = shapes.len() as u32;
            shapes.extend(obj.shapes.iter());
            objects.push(Blas::new(obj.shapes.iter().enumerate().map(|(k, s)| (first + k as u32, s)), layout));
        }
        let mut placements = Vec::new();
        let mut boxes = Vec::new();
        for (k, inst) in scene.instances.iter().enumerate() {
            let Some(blas) = objects.get(inst.object) else { continue };
            let m = inst.world_from_object;
            let det = m.determinant();
            if blas.is_empty() || !(det != 0.0 && det.is_finite()) {
                continue;
            }
            let inv = m.inverse();
            let b = blas.bounds();
            let mut wb = Aabb::EMPTY;
            for c in 0..8 {
                let corner = Vec3::new(
                    if c & 1 == 0 { b.min.x } else { b.max.x },
                    if c & 2 == 0 { b.min.y } else { b.max.y },
                    if c & 4 == 0 { b.min.z } else { b.max.z },
                );
                wb.grow(m.transform_point3(corner));
            }
            // Pad for the rounding of the transform (of the corners here, and
            // of rays into object space), relative to the largest term.
            let scale = m.w_axis.truncate().abs().max_element()
                + Mat3::from_mat4(m).abs().to_cols_array().iter().sum::<f32>()
                    * b.min.abs().max(b.max.abs()).max_element();
            let pad = 1e-5 * (wb.min.abs().max(wb.max.abs()).max_element() + scale) + 1e-6 * wb.diagonal().length();
            boxes.push(Aabb { min: wb.min - Vec3::splat(pad), max: wb.max + Vec3::splat(pad) });
            placements.push((
                k as u32,
                Placement {
                    object: inst.object as u32,
                    world_from_object: m,
                    object_from_world: inv,
                    normal: Mat3::from_mat4(inv).transpose(),
                    det_sign: det.signum(),
                },
            ));
        }
        let tlas = BoxBvh::build(&boxes);
        let mut tri_offset = Vec::with_capacity(scene.shapes.len());
        let mut acc = 0u32;
        for s in &scene.shapes {
            tri_offset.push(acc);
            acc += s.mesh.len() as u32;
        }
        let (mut lights, prim_light) = LightSet::from_scene(scene);
        lights.set_use_bvh(scene.integrator.light_sampler == crate::scene::LightSamplerKind::Bvh);
        let bsdfs: Vec<Option<Bsdf>> = scene.materials.iter().map(|m| m.material.constant_bsdf()).collect();
        let has_interface = scene.materials.iter().any(|m| matches!(m.material, Material::Interface));
        let (placement_ids, placements): (Vec<u32>, Vec<Placement>) = placements.into_iter().unzip();
        let triangles_only = top.is_triangles_only() && tlas.is_empty();
        // The lane kernel's scenes: opaque triangles only, every material
        // an untextured `diffuse`.
        let lane_reflectance = if triangles_only && !has_interface {
            scene
                .shapes
                .iter()
                .map(|s| match bsdfs.get(s.material) {
                    Some(Some(Bsdf::Diffuse { reflectance })) => Some(*reflectance),
                    _ => None,
                })
                .collect::<Option<Vec<Rgb>>>()
                .unwrap_or_default()
        } else {
            Vec::new()
        };
        World {
            scene,
            top,
            shapes,
            tri_offset,
            prim_light,
            objects,
            placements,
            placement_ids,
            tlas,
            triangles_only,
            lights,
            bsdfs,
            has_interface,
            lane_reflectance,
        }
    }

    /// True when the path tracer can run eight paths at a time in SIMD
    /// lanes on this world (`integrator::lanes`): only opaque triangle
    /// meshes and no instances, every material an untextured `diffuse`.
    /// Any lights.
    pub fn supports_lanes(&self) -> bool {
        !self.lane_reflectance.is_empty()
    }

    /// The triangle BVH of a [`World::supports_lanes`] world and its map
    /// from BVH triangle to (shape, triangle).
    #[inline(always)]
    pub(super) fn opaque_triangles(&self) -> (&crate::accel::Bvh, &super::blas::PrimMap) {
        self.top.opaque_triangles()
    }

    /// Light index of global triangle `prim` of the scene's shapes, or `u32::MAX`.
    #[inline(always)]
    pub(super) fn prim_light(&self, prim: u32) -> u32 {
        self.prim_light[prim as usize]
    }

    /// Diffuse reflectance of scene shape `shape` of a [`World::supports_lanes`] world.
    #[inline(always)]
    pub(super) fn lane_reflectance(&self, shape: u32) -> Rgb {
        self.lane_reflectance[shape as usize]
    }

    /// Shape by global shape id (see [`SurfaceHit::shape`]).
    #[inline]
    pub fn shape(&self, id: u32) -> &Shape {
        self.shapes[id as usize]
    }

    /// Bytes held by all acceleration structures: the scene's own BLAS, one
    /// BLAS per object (shared by its instances), the top level and the
    /// instance table. Meshes are not included.
    pub fn accel_memory_bytes(&self) -> usize {
        self.top.memory_bytes()
            + self.objects.iter().map(Blas::memory_bytes).sum::<usize>()
            + self.tlas.memory_bytes()
            + self.placements.len() * std::mem::size_of::<Placement>()
    }

    /// The alpha hook: false when `ray` passes through candidate `hit` of a
    /// non-opaque shape. The opacity (constant, or the alpha texture at the
    /// hit): 0 is invisible, values in `(0, 1)` are compared with
    /// [`alpha_hash`] (pbrt-v4), 1 is opaque.
    #[inline]
    fn alpha_passes(&self, hit: &PrimHit, ray: &Ray) -> bool {
        let shape = match *hit {
            PrimHit::Tri { shape, .. } | PrimHit::Quad { shape, .. } => shape,
        };
        let s = self.shapes[shape as usize];
        let a = match s.alpha_texture {
            None => s.alpha,
            Some(t) => {
                let (p, uv) = match *hit {
                    PrimHit::Quad { hit, .. } => (hit.p, hit.uv),
                    PrimHit::Tri { tri, b1, b2, .. } => {
                        let [a, b, c] = s.mesh.triangle(tri as usize);
                        (a * (1.0 - b1 - b2) + b * b1 + c * b2, self.hit_uv(hit))
                    }
                };
                self.scene.textures.eval(crate::texture::Param::Tex(t), &TexCtx { p, uv })
            }
        };
        if a >= 1.0 {
            true
        } else if a <= 0.0 || a.is_nan() {
            false
        } else {
            alpha_hash(ray) <= a
        }
    }

    /// Surface coordinates of a candidate hit (for alpha textures).
    fn hit_uv(&self, hit: &PrimHit) -> Vec2 {
        match *hit {
            PrimHit::Quad { hit, .. } => hit.uv,
            PrimHit::Tri { shape, tri, b1, b2 } => tri_uv(self.shapes[shape as usize], tri, b1, b2),
        }
    }

    /// Closest intersection along `ray` with `t` in `(0, t_max)`.
    #[inline(always)]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<SurfaceHit> {
        if self.triangles_only {
            let (bvh, map) = self.top.opaque_triangles();
            let h = bvh.intersect(ray, t_max)?;
            let (shape, tri) = map.get(h.prim);
            return Some(self.world_triangle_hit(h.t, shape, tri, h.b1, h.b2, h.prim));
        }
        self.intersect_general(ray, t_max)
    }

    /// [`World::intersect`] with alpha, analytic shapes and instances.
    #[inline(never)]
    fn intersect_general(&self, ray: &Ray, t_max: f32) -> Option<SurfaceHit> {
        let alpha = |h: &PrimHit, r: &Ray| self.alpha_passes(h, r);
        let mut best = self.top.closest(ray, t_max, &alpha).map(|(t, h)| (t, h, u32::MAX));
        if !self.tlas.is_empty() {
            let t0 = best.map_or(t_max, |b| b.0);
            self.tlas.closest(ray, t0, |i, tm| {
                let pl = &self.placements[i as usize];
                let r = Ray::new(
                    pl.object_from_world.transform_point3(ray.o),
                    pl.object_from_world.transform_vector3(ray.d),
                );
                let (t, h) = self.objects[pl.object as usize].closest(&r, tm, &alpha)?;
                best = Some((t, h, i));
                Some(t)
            });
        }
        let (t, h, placement) = best?;
        Some(self.surface_hit(t, h, placement))
    }

    /// True when something blocks `ray` within `(0, t_max)`.
    #[inline(always)]
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        if self.triangles_only {
            return self.top.opaque_triangles().0.occluded(ray, t_max);
        }
        self.occluded_general(ray, t_max)
    }

    /// [`World::occluded`] with alpha, analytic shapes and instances.
    #[inline(never)]
    fn occluded_general(&self, ray: &Ray, t_max: f32) -> bool {
        let alpha = |h: &PrimHit, r: &Ray| self.alpha_passes(h, r);
        if self.top.any(ray, t_max, &alpha) {
            return true;
        }
        !self.tlas.is_empty()
            && self.tlas.any(ray, t_max, |i| {
                let pl = &self.placements[i as usize];
                let r = Ray::new(
                    pl.object_from_world.transform_point3(ray.o),
                    pl.object_from_world.transform_vector3(ray.d),
                );
                self.objects[pl.object as usize].any(&r, t_max, &alpha)
            })
    }

    /// Hit record on triangle `tri` of scene shape `shape` (global triangle `prim`).
    #[inline(always)]
    fn world_triangle_hit(&self, t: f32, shape: u32, tri: u32, b1: f32, b2: f32, prim: u32) -> SurfaceHit {
        let s = self.shapes[shape as usize];
        let mesh = &s.mesh;
        let [ia, ib, ic] = mesh.indices[tri as usize];
        // In SIMD lanes (`Vec3A`): the same IEEE operations in the same
        // order as the scalar `Vec3` code, so bit for bit the same record,
        // in about half the instructions.
        // One bounds check for the three indices (the per-vertex arrays are
        // as long as `positions`, see `TriangleMesh`) instead of one per load.
        let nv = mesh.positions.len();
        assert!((ia.max(ib).max(ic) as usize) < nv, "triangle index out of range");
        let v = |k: u32| Vec3A::from(mesh.positions[k as usize]);
        let (a, b, c) = (v(ia), v(ib), v(ic));
        let b0 = 1.0 - b1 - b2;
        let p = a * b0 + b * b1 + c * b2;
        let mut ng = (b - a).cross(c - a).normalize_or_zero();
        let ns = if mesh.normals.is_empty() {
            ng
        } else {
            let normals = &mesh.normals[..nv];
            let n = |k: u32| Vec3A::from(normals[k as usize]);
            let n = (n(ia) * b0 + n(ib) * b1 + n(ic) * b2).normalize_or_zero();
            if n.dot(ng) < 0.0 {
                ng = -ng;
            }
            if n == Vec3A::ZERO {
                ng
            } else {
                n
            }
        };
        let uv = if mesh.uvs.is_empty() {
            Vec2::new(b1 + b2, b2)
        } else {
            let uvs = &mesh.uvs[..nv];
            uvs[ia as usize] * b0 + uvs[ib as usize] * b1 + uvs[ic as usize] * b2
        };
        SurfaceHit {
            p: p.into(),
            t,
            ng: ng.into(),
            ns: ns.into(),
            uv,
            prim,
            light: self.prim_light[prim as usize],
            shape,
            instance: u32::MAX,
        }
    }

    /// Full hit record from a candidate (`placement` = `u32::MAX` for the
    /// scene's own shapes).
    fn surface_hit(&self, t: f32, h: PrimHit, placement: u32) -> SurfaceHit {
        let pl = self.placements.get(placement as usize);
        let instance = pl.map_or(u32::MAX, |_| self.placement_ids[placement as usize]);
        match h {
            PrimHit::Quad { shape, hit } => {
                let (p, n) = match pl {
                    None => (hit.p, hit.n),
                    Some(pl) => (pl.world_from_object.transform_point3(hit.p), (pl.normal * hit.n).normalize_or_zero()),
                };
                let light = if pl.is_none() { self.lights.shape_light(shape as usize) } else { u32::MAX };
                SurfaceHit { p, t, ng: n, ns: n, uv: hit.uv, prim: u32::MAX, light, shape, instance }
            }
            PrimHit::Tri { shape, tri, b1, b2 } => {
                let Some(pl) = pl else {
                    return self.world_triangle_hit(t, shape, tri, b1, b2, self.tri_offset[shape as usize] + tri);
                };
                // Instanced: vertices to world space, normals by the inverse
                // transpose; a mirroring placement reverses the winding.
                let s = self.shapes[shape as usize];
                let mesh = &s.mesh;
                let [ia, ib, ic] = mesh.indices[tri as usize];
                let m = &pl.world_from_object;
                let (a, b, c) = (
                    m.transform_point3(mesh.positions[ia as usize]),
                    m.transform_point3(mesh.positions[ib as usize]),
                    m.transform_point3(mesh.positions[ic as usize]),
                );
                let b0 = 1.0 - b1 - b2;
                let p = a * b0 + b * b1 + c * b2;
                let mut ng = (b - a).cross(c - a).normalize_or_zero() * pl.det_sign;
                let ns = if mesh.normals.is_empty() {
                    ng
                } else {
                    let n = mesh.normals[ia as usize] * b0
                        + mesh.normals[ib as usize] * b1
                        + mesh.normals[ic as usize] * b2;
                    let n = (pl.normal * n).normalize_or_zero();
                    if n.dot(ng) < 0.0 {
                        ng = -ng;
                    }
                    if n == Vec3::ZERO {
                        ng
                    } else {
                        n
                    }
                };
                let uv = tri_uv(s, tri, b1, b2);
                SurfaceHit { p, t, ng, ns, uv, prim: u32::MAX, light: u32::MAX, shape, instance }
            }
        }
    }

    /// BSDF at a hit seen from direction `wo` (pointing away; a `mix`
    /// hashes it with the position to choose). [`Bsdf::Null`] for an
    /// `interface` surface, which the integrators pass through.
    #[inline(always)]
    pub fn bsdf(&self, hit: &SurfaceHit, wo: Vec3) -> Bsdf {
        let m = self.shapes[hit.shape as usize].material;
        if let Some(Some(b)) = self.bsdfs.get(m) {
            return *b;
        }
        self.bsdf_textured(m, hit, wo)
    }

    /// [`World::bsdf`] of a textured or mixed material `m`.
    #[inline(never)]
    fn bsdf_textured(&self, mut m: usize, hit: &SurfaceHit, wo: Vec3) -> Bsdf {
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
    #[inline(always)]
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
            self.lights.emitted(hit.light, hit.ng, w)
        }
    }
}

/// Interpolated uv of triangle `tri` of `s` (pbrt's default per-triangle uvs without mesh uvs).
#[inline(always)]
fn tri_uv(s: &Shape, tri: u32, b1: f32, b2: f32) -> Vec2 {
    let mesh = &s.mesh;
    if mesh.uvs.is_empty() {
        return Vec2::new(b1 + b2, b2);
    }
    let [ia, ib, ic] = mesh.indices[tri as usize];
    mesh.uvs[ia as usize] * (1.0 - b1 - b2) + mesh.uvs[ib as usize] * b1 + mesh.uvs[ic as usize] * b2
}
