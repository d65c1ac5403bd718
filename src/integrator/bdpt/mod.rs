//! Bidirectional path tracing (Veach 1997, ch. 10; pbrt-v4 `BDPTIntegrator`).
//!
//! Each camera sample traces a camera subpath and a light subpath and
//! connects every prefix pair `(s light vertices, t camera vertices)`; each
//! strategy is weighted by the balance heuristic over all strategies that
//! could have produced the same path, computed from the ratio of reverse to
//! forward area densities along the path. Strategies with `t = 1` connect a
//! light vertex to the camera and land anywhere on the film: they are
//! splatted ([`SplatBuffer`]).
//!
//! Lights: area triangles, point and spot lights (what
//! [`crate::light::LightSet::sample_emission`] supports); the renderer falls
//! back to path tracing for scenes with distant or infinite lights.

mod vertex;

use self::vertex::{Kind, Mode, Vertex};
use super::{add_layer, RayCounts, World};
use crate::camera::PerspectiveCamera;
use crate::film::{Filter, SplatBuffer};
use crate::geometry::intersect::{offset_ray_origin, spawn_ray_to};
use crate::geometry::Ray;
use crate::math::{Frame, Vec2, Vec3};
use crate::sampler::{SampleStream, CAMERA_DIMENSIONS};
use crate::spectrum::Rgb;

/// Dimensions per camera-subpath vertex: BSDF (2), lobe (1), pad, light
/// point (2), light choice (1), pad.
const CAMERA_VERTEX_DIMS: u32 = 8;
/// Dimensions per light-subpath vertex: BSDF (2), lobe (1), pad.
const LIGHT_VERTEX_DIMS: u32 = 4;

/// Bidirectional path tracer; `max_depth` counts scattering events as in pbrt.
#[derive(Clone, Copy, Debug)]
pub struct BdptIntegrator {
    /// Maximum number of scattering events of a full path.
    pub max_depth: u32,
    /// [`crate::scene::IntegratorSettings::rr_depth`] of the path tracer
    /// that stands in for BDPT without a film or without emitting lights.
    /// The subpaths' own roulette starts after two bounces either way.
    pub rr_depth: u32,
}

/// Per-thread buffers for the two subpaths (no allocation per sample).
#[derive(Debug, Default)]
pub struct BdptScratch {
    camera: Vec<Vertex>,
    light: Vec<Vertex>,
}

/// What a camera sample needs besides the ray: the camera, the film filter and
/// the buffer light-to-camera connections splat into.
#[derive(Clone, Copy, Debug)]
pub struct SplatTarget<'a> {
    /// The camera the image is seen through.
    pub camera: &'a PerspectiveCamera,
    /// The film's pixel filter.
    pub filter: &'a Filter,
    /// Where `t = 1` strategies land.
    pub splats: &'a SplatBuffer,
    /// Whether splats also go to Neumann layers.
    pub layers: bool,
}

impl BdptIntegrator {
    /// Radiance of the camera strategies (`t ≥ 2`) for camera `ray`; the
    /// `t = 1` strategies are splatted into `target`.
    #[allow(clippy::too_many_arguments)]
    pub fn li(
        &self,
        world: &World,
        target: &SplatTarget,
        ray: Ray,
        stream: &mut SampleStream,
        layers: &mut [Rgb],
        rays: &mut RayCounts,
        scratch: &mut BdptScratch,
    ) -> Rgb {
        let camera = target.camera;
        let md = self.max_depth as usize;
        let BdptScratch { camera: cam, light } = scratch;
        cam.clear();
        light.clear();
        // Camera subpath.
        cam.push(Vertex::camera(ray.o, Rgb::ONE));
        let pdf_dir = camera.importance(ray.d).map_or(0.0, |(_, pdf, _)| pdf);
        if pdf_dir > 0.0 {
            let dims = |j: u32| CAMERA_DIMENSIONS + (j - 1) * CAMERA_VERTEX_DIMS;
            self.random_walk(world, ray, Rgb::ONE, pdf_dir, md + 1, Mode::Radiance, cam, stream, &dims, rays);
        }
        // Light subpath.
        let light_base = CAMERA_DIMENSIONS + (md as u32 + 2) * CAMERA_VERTEX_DIMS;
        stream.set_dimension(light_base);
        let u_sel = stream.next_1d();
        let _ = stream.next_1d();
        let u_pos = stream.next_2d();
        let u_dir = stream.next_2d();
        if let Some(es) = world.lights.sample_emission(u_sel, u_pos, u_dir) {
            light.push(Vertex::light(es.light, es.p, es.n, es.le, es.pdf_pos, es.delta_pos));
            let cos = if es.n == glam::Vec3::ZERO { 1.0 } else { es.n.dot(es.w).abs() };
            let beta = es.le * (cos / (es.pdf_pos * es.pdf_dir));
            let o = offset_ray_origin(es.p, es.n, es.w);
            let dims = |j: u32| light_base + 8 + (j - 1) * LIGHT_VERTEX_DIMS;
            let r = Ray::new(o, es.w);
            self.random_walk(world, r, beta, es.pdf_dir, md, Mode::Importance, light, stream, &dims, rays);
        }

        let mut l = Rgb::ZERO;
        for t in 1..=cam.len() {
            for s in 0..=light.len() {
                let depth = s as i64 + t as i64 - 2;
                if (s == 1 && t == 1) || depth < 0 || depth > md as i64 {
                    continue;
                }
                if t == 1 {
                    if let Some((c, raster)) = self.connect_camera(world, camera, light, s, rays) {
                        target.splats.add(raster, c, target.layers.then_some(depth as usize), target.filter);
                    }
                    continue;
                }
                let c = self.connect(world, camera, cam, light, s, t, stream, rays);
                if !c.is_black() {
                    l += c;
                    add_layer(layers, depth as u32, c);
                }
            }
        }
        l
    }

    /// Extends `path` (which holds its first vertex) by up to `max_bounces`
    /// surface vertices, sampling BSDFs; `pdf` is the solid-angle density of
    /// `ray`'s direction at the first vertex. `dims(j)` is the first sample
    /// dimension of vertex `j`.
    #[allow(clippy::too_many_arguments)]
    fn random_walk(
        &self,
        world: &World,
        mut ray: Ray,
        mut beta: Rgb,
        pdf: f32,
        max_bounces: usize,
        mode: Mode,
        path: &mut Vec<Vertex>,
        stream: &mut SampleStream,
        dims: &dyn Fn(u32) -> u32,
        rays: &mut RayCounts,
    ) {
        let mut pdf_fwd = pdf;
        let mut bounces = 0;
        // Russian roulette looks at the throughput relative to the start
        // (light subpaths start at `Le / pdf`, far from 1), times the η²
        // product of refractions as in the path tracer.
        let beta0 = beta.max_component();
        let mut eta_scale = 1.0f32;
        let mut skips = 0u32;
        if max_bounces == 0 {
            return;
        }
        loop {
            rays.closest += 1;
            let Some(hit) = world.intersect(&ray, f32::INFINITY) else { break };
            let bsdf_here = world.bsdf(&hit, -ray.d);
            if bsdf_here.is_null() {
                // An `interface` surface: the ray continues unchanged (the
                // densities from the previous vertex still apply).
                skips += 1;
                if skips > 256 {
                    break;
                }
                ray = Ray::new(offset_ray_origin(hit.p, hit.ng, ray.d), ray.d);
                continue;
            }
            let prev = *path.last().expect("subpath has a first vertex");
            let mut v = Vertex {
                kind: Kind::Surface,
                p: hit.p,
                ng: hit.ng,
                ns: hit.ns,
                beta,
                pdf_fwd: 0.0,
                pdf_rev: 0.0,
                delta: false,
                delta_light: false,
                bsdf: bsdf_here,
                light: hit.light,
            };
            v.pdf_fwd = prev.convert_density(pdf_fwd, &v);
            bounces += 1;
            if bounces >= max_bounces {
                path.push(v);
                break;
            }
            let wo = -ray.d;
            let (inside, ng, ns) = hit.facing(wo);
            let bsdf = if inside { v.bsdf.flipped() } else { v.bsdf };
            let frame = Frame::from_normal(ns);
            let wo_l = frame.to_local(wo);
            stream.set_dimension(dims(path.len() as u32));
            let u = stream.next_2d();
            let uc = stream.next_1d();
            let u_rr = stream.next_1d();
            let Some(bs) = (if wo_l.z > 0.0 { bsdf.sample(wo_l, uc, u) } else { None }) else {
                path.push(v);
                break;
            };
            let wi = frame.to_world(bs.wi);
            if (wi.dot(ng) > 0.0) != (bs.wi.z > 0.0) {
                path.push(v);
                break;
            }
            let mut weight = bs.weight;
            if mode == Mode::Importance {
                if bs.transmission {
                    weight *= bs.eta * bs.eta;
                }
                // Shading normals make importance transport non-symmetric
                // (Veach 1997, §5.3): |wo·ns||wi·ng| / (|wo·ng||wi·ns|).
                let num = wo.dot(ns).abs() * wi.dot(ng).abs();
                let den = wo.dot(ng).abs() * wi.dot(ns).abs();
                weight *= if den > 0.0 { num / den } else { 0.0 };
            }
            let (mut fwd, mut rev) = (bs.pdf, v.bsdf_pdf(wi, wo));
            if bs.specular {
                v.delta = true;
                fwd = 0.0;
                rev = 0.0;
            }
            beta *= weight;
            let n = path.len();
            path[n - 1].pdf_rev = v.convert_density(rev, &prev);
            path.push(v);
            if beta.is_black() || !beta.is_finite() {
                break;
            }
            if bs.transmission {
                eta_scale *= if mode == Mode::Radiance { bs.eta * bs.eta } else { 1.0 / (bs.eta * bs.eta) };
            }
            // Unbiased Russian roulette (the MIS weights still sum to one
            // over strategies, so every strategy stays unbiased).
            let m = beta.max_component() * eta_scale / beta0;
            if bounces > 2 && m < 1.0 {
                let q = (1.0 - m).max(0.0);
                if u_rr < q {
                    break;
                }
                beta *= 1.0 / (1.0 - q);
            }
            pdf_fwd = fwd;
            ray = Ray::new(offset_ray_origin(hit.p, ng, wi), wi);
        }
    }

    /// Strategy `(s, t = 1)`: light vertex `s - 1` seen by the camera.
    /// Returns the weighted contribution and the raster position it lands at.
    fn connect_camera(
        &self,
        world: &World,
        camera: &PerspectiveCamera,
        light: &mut [Vertex],
        s: usize,
        rays: &mut RayCounts,
    ) -> Option<(Rgb, Vec2)> {
        let qs = light[s - 1];
        if !qs.connectible() {
            return None;
        }
        let d = camera.origin() - qs.p;
        let dist2 = d.length_squared();
        if !(dist2 > 0.0) {
            return None;
        }
        let wi = d / dist2.sqrt();
        let (we, _, raster) = camera.importance(-wi)?;
        let cos_lens = camera.forward().dot(-wi);
        let pdf = dist2 / cos_lens;
        let mut sampled = Vertex::camera(camera.origin(), Rgb::splat(we / pdf));
        let mut c = match qs.kind {
            Kind::Surface => {
                let wo = (light[s - 2].p - qs.p).normalize_or_zero();
                qs.beta * qs.f(wo, wi, Mode::Importance) * sampled.beta * qs.ns.dot(wi).abs()
            }
            _ => {
                // A light vertex seen directly (s = 1 is excluded; kept for completeness).
                return None;
            }
        };
        if c.is_black() {
            return None;
        }
        let (ray, t_max) = spawn_ray_to(qs.p, qs.ng, sampled.p, glam::Vec3::ZERO);
        rays.shadow += 1;
        if world.shadow_blocked(&ray, t_max) {
            return None;
        }
        sampled.pdf_fwd = 0.0;
        c *= mis_weight(world, camera, &mut [sampled], light, Some(sampled), s, 1);
        Some((c, raster))
    }

    /// Strategies with `t ≥ 2` (camera vertex `t - 1` connected to light
    /// vertex `s - 1`, to a fresh light sample for `s = 1`, or an emitter
    /// hit for `s = 0`), MIS-weighted.
    #[allow(clippy::too_many_arguments)]
    fn connect(
        &self,
        world: &World,
        camera: &PerspectiveCamera,
        cam: &mut [Vertex],
        light: &mut [Vertex],
        s: usize,
        t: usize,
        stream: &mut SampleStream,
        rays: &mut RayCounts,
    ) -> Rgb {
        let pt = cam[t - 1];
        let wo_pt = (cam[t - 2].p - pt.p).normalize_or_zero();
        let mut sampled = None;
        let c = if s == 0 {
            pt.beta * pt.le(world, &cam[t - 2])
        } else if s == 1 {
            if !pt.connectible() {
                return Rgb::ZERO;
            }
            stream.set_dimension(CAMERA_DIMENSIONS + (t as u32 - 2) * CAMERA_VERTEX_DIMS + 4);
            let u = stream.next_2d();
            let u_sel = stream.next_1d();
            let Some(ls) = world.lights.sample(pt.p, Vec3::ZERO, u_sel, u) else { return Rgb::ZERO };
            let delta = world.lights.is_delta_position(ls.light);
            let mut v = Vertex::light(ls.light, ls.p, ls.n, ls.radiance * (1.0 / ls.pdf), 0.0, delta);
            v.pdf_fwd = v.pdf_light_origin(world, &pt);
            let f = pt.f(wo_pt, ls.wi, Mode::Radiance);
            let c = pt.beta * f * v.beta * pt.ns.dot(ls.wi).abs();
            if c.is_black() {
                return Rgb::ZERO;
            }
            let (ray, t_max) = spawn_ray_to(pt.p, pt.ng, ls.p, ls.n);
            rays.shadow += 1;
            if world.shadow_blocked(&ray, t_max) {
                return Rgb::ZERO;
            }
            sampled = Some(v);
            c
        } else {
            let qs = light[s - 1];
            if !qs.connectible() || !pt.connectible() {
                return Rgb::ZERO;
            }
            let d = pt.p - qs.p;
            let dist2 = d.length_squared();
            if !(dist2 > 0.0) {
                return Rgb::ZERO;
            }
            let w = d / dist2.sqrt(); // from qs toward pt
            let wo_qs = (light[s - 2].p - qs.p).normalize_or_zero();
            let fq = qs.f(wo_qs, w, Mode::Importance);
            let fp = pt.f(wo_pt, -w, Mode::Radiance);
            let g = qs.ns.dot(w).abs() * pt.ns.dot(w).abs() / dist2;
            let c = qs.beta * fq * fp * pt.beta * g;
            if c.is_black() {
                return Rgb::ZERO;
            }
            let (ray, t_max) = spawn_ray_to(pt.p, pt.ng, qs.p, qs.ng);
            rays.shadow += 1;
            if world.shadow_blocked(&ray, t_max) {
                return Rgb::ZERO;
            }
            c
        };
        if c.is_black() {
            return Rgb::ZERO;
        }
        c * mis_weight(world, camera, cam, light, sampled, s, t)
    }
}

/// Balance-heuristic weight of strategy `(s, t)` (pbrt-v4 `MISWeight`):
/// `1 / Σ_k p_k / p_s`, the ratios accumulated from reverse and forward
/// densities along the path. `sampled` replaces the connecting vertex of
/// `s = 1` or `t = 1` strategies. The vertices are restored on return.
fn mis_weight(
    world: &World,
    camera: &PerspectiveCamera,
    cam: &mut [Vertex],
    light: &mut [Vertex],
    sampled: Option<Vertex>,
    s: usize,
    t: usize,
) -> f32 {
    if s + t == 2 {
        return 1.0;
    }
    let cam_saved: SavedEnds = save(cam, t);
    let light_saved: SavedEnds = save(light, s);
    if let Some(v) = sampled {
        if s == 1 {
            light[0] = v;
        } else if t == 1 {
            cam[0] = v;
        }
    }
    // The connecting vertices and their predecessors get the densities of
    // the reverse walks through the connection.
    let pt = cam[t - 1];
    let pt_minus = (t > 1).then(|| cam[t - 2]);
    let qs = (s > 0).then(|| light[s - 1]);
    let qs_minus = (s > 1).then(|| light[s - 2]);
    cam[t - 1].delta = false;
    cam[t - 1].pdf_rev = match (&qs, &pt_minus) {
        (Some(q), _) => q.pdf(world, camera, qs_minus.as_ref(), &pt),
        (None, Some(pm)) => pt.pdf_light_origin(world, pm),
        (None, None) => 0.0,
    };
    if let Some(pm) = &pt_minus {
        cam[t - 2].pdf_rev = match &qs {
            Some(q) => pt.pdf(world, camera, Some(q), pm),
            None => pt.pdf_light(world, pm),
        };
    }
    if let Some(q) = &qs {
        light[s - 1].delta = false;
        light[s - 1].pdf_rev = pt.pdf(world, camera, pt_minus.as_ref(), q);
        if let Some(qm) = &qs_minus {
            light[s - 2].pdf_rev = q.pdf(world, camera, Some(&pt), qm);
        }
    }
    let remap0 = |f: f32| if f != 0.0 { f } else { 1.0 };
    let mut sum = 0.0f32;
    let mut ri = 1.0f32;
    for i in (1..t).rev() {
        ri *= remap0(cam[i].pdf_rev) / remap0(cam[i].pdf_fwd);
        if !cam[i].delta && !cam[i - 1].delta {
            sum += ri;
        }
    }
    ri = 1.0;
    for i in (0..s).rev() {
        ri *= remap0(light[i].pdf_rev) / remap0(light[i].pdf_fwd);
        let delta_before = if i > 0 { light[i - 1].delta } else { light[0].delta_light };
        if !light[i].delta && !delta_before {
            sum += ri;
        }
    }
    restore(cam, t, cam_saved);
    restore(light, s, light_saved);
    let w = 1.0 / (1.0 + sum);
    if w.is_finite() {
        w
    } else {
        0.0
    }
}

/// The (up to) two last vertices of a subpath prefix, saved before
/// [`mis_weight`] edits them.
type SavedEnds = [Option<Vertex>; 2];

fn save(path: &[Vertex], n: usize) -> SavedEnds {
    [n.checked_sub(1).map(|i| path[i]), n.checked_sub(2).map(|i| path[i])]
}

fn restore(path: &mut [Vertex], n: usize, saved: SavedEnds) {
    if let Some(v) = saved[0] {
        path[n - 1] = v;
    }
    if let Some(v) = saved[1] {
        path[n - 2] = v;
    }
}
