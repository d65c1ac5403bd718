//! Unbiased path tracing with next-event estimation and multiple importance
//! sampling (Veach 1997; pbrt-v4 `PathIntegrator`).

use super::{add_layer, RayCounts, SurfaceHit, World};
use crate::geometry::intersect::{offset_ray_origin, spawn_ray_to};
use crate::geometry::Ray;
use crate::math::sampling::power_heuristic;
use crate::math::{Frame, Vec2, Vec3};
use crate::sampler::{SampleStream, CAMERA_DIMENSIONS, DIMENSIONS_PER_BOUNCE};
use crate::spectrum::Rgb;
use std::hint::select_unpredictable;

/// Most `interface` surfaces one path may pass through.
pub(crate) const MAX_SKIPS: u32 = 256;

/// Path tracer. `max_depth` counts scattering events as in pbrt: 0 shows
/// emitters only, 1 is direct lighting, and so on.
#[derive(Clone, Copy, Debug)]
pub struct PathIntegrator {
    /// Maximum number of scattering events.
    pub max_depth: u32,
    /// Scattering events before Russian roulette may end the path (see
    /// [`crate::scene::IntegratorSettings::rr_depth`]).
    pub rr_depth: u32,
}

/// The state of one path between two ray casts: what [`PathIntegrator::li`]
/// carries around its loop; `integrator::lanes::PathLanes` keeps the same
/// fields for eight paths, one array per coordinate.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PathState {
    /// The ray to cast next.
    pub ray: Ray,
    /// Radiance gathered so far.
    pub l: Rgb,
    /// Throughput.
    pub beta: Rgb,
    /// Scattering events so far.
    pub depth: u32,
    /// The previous vertex (for MIS on emitters hit by BSDF sampling): was
    /// its sample a Dirac lobe, where was it, and with what pdf.
    pub specular_bounce: bool,
    pub prev_p: Vec3,
    /// Shading normal there (what light selection weighed lights by).
    pub prev_n: Vec3,
    pub prev_pdf: f32,
    /// Product of eta² over transmissions: Russian roulette looks at
    /// beta·eta_scale so radiance scaling inside glass does not kill paths (pbrt-v4).
    pub eta_scale: f32,
    /// Interface surfaces passed through (bounded against precision loops).
    pub skips: u32,
}

impl PathState {
    /// A path starting with the camera ray `ray`.
    #[inline(always)]
    pub fn new(ray: Ray) -> PathState {
        PathState {
            ray,
            l: Rgb::ZERO,
            beta: Rgb::ONE,
            depth: 0,
            specular_bounce: true,
            prev_p: ray.o,
            prev_n: Vec3::ZERO,
            prev_pdf: 0.0,
            eta_scale: 1.0,
            skips: 0,
        }
    }
}

impl PathIntegrator {
    /// Radiance along `ray`; see [`super::Integrator::li`]. Always inlined
    /// (into the render loop's instruction-set variants, `render::Isa`).
    #[inline(always)]
    pub fn li(
        &self,
        world: &World,
        ray: Ray,
        stream: &mut SampleStream,
        layers: &mut [Rgb],
        rays: &mut RayCounts,
    ) -> Rgb {
        let mut st = PathState::new(ray);
        loop {
            rays.closest += 1;
            let hit = world.intersect(&st.ray, f32::INFINITY);
            if !self.bounce(world, &mut st, hit, stream, layers, rays) {
                return st.l;
            }
        }
    }

    /// One step of the path after its ray was cast and hit `hit` (or
    /// nothing): emission there, next-event estimation, and the next ray
    /// into `st.ray`. False when the path ends.
    #[inline(always)]
    pub(crate) fn bounce(
        &self,
        world: &World,
        st: &mut PathState,
        hit: Option<SurfaceHit>,
        stream: &mut SampleStream,
        layers: &mut [Rgb],
        rays: &mut RayCounts,
    ) -> bool {
        let ray = st.ray;
        let Some(hit) = hit else {
            // The ray leaves the scene: environment lights.
            if world.lights.has_environment() {
                let le = world.lights.le_escape(ray.d);
                if !le.is_black() {
                    let w = if st.specular_bounce {
                        1.0
                    } else {
                        power_heuristic(st.prev_pdf, world.lights.pdf_escape(ray.d))
                    };
                    let c = st.beta * le * w;
                    st.l += c;
                    add_layer(layers, st.depth, c);
                }
            }
            return false;
        };
        let wo = -ray.d;

        // Emission reached by the previous bounce (or seen directly).
        if hit.light != u32::MAX {
            let le = world.emitted(&hit, wo);
            if !le.is_black() {
                let w = if st.specular_bounce {
                    1.0
                } else {
                    let light_pdf = world.lights.pdf(hit.light, st.prev_p, st.prev_n, hit.p);
                    power_heuristic(st.prev_pdf, light_pdf)
                };
                let c = st.beta * le * w;
                st.l += c;
                add_layer(layers, st.depth, c);
            }
        }
        // An `interface` surface: continue through it without a bounce
        // (pbrt-v4 `SkipIntersection`); the path state is unchanged.
        let bsdf = world.bsdf(&hit, wo);
        if bsdf.is_null() {
            st.skips += 1;
            if st.skips > MAX_SKIPS {
                return false;
            }
            st.ray = Ray::new(offset_ray_origin(hit.p, hit.ng, ray.d), ray.d);
            return true;
        }
        if st.depth == self.max_depth {
            return false;
        }
        st.depth += 1;
        let depth = st.depth;

        // Shading frame on the side the path arrives from.
        let (inside, ng, ns) = hit.facing(wo);
        let frame = Frame::from_normal(ns);
        let wo_local = frame.to_local(wo);
        // The frame faces the viewer; an interface seen from its back swaps sides.
        let bsdf = if inside { bsdf.flipped() } else { bsdf };
        // One 4D set for the two 2D decisions, the next for the 1D ones
        // (both in one pass).
        let d0 = CAMERA_DIMENSIONS + (depth - 1) * DIMENSIONS_PER_BOUNCE;
        let [l0, l1, b0, b1, u_select, u_rr, u_lobe, _] = stream.set_8d(d0);
        let (u_light, u_bsdf) = (Vec2::new(l0, l1), Vec2::new(b0, b1));

        // Next-event estimation: sample a light, trace a shadow ray.
        if !bsdf.is_specular() {
            if let Some(ls) = world.lights.sample(hit.p, ns, u_select, u_light) {
                let wi_local = frame.to_local(ls.wi);
                // The geometric and shading normals must agree on which side
                // wi is (reflection vs transmission): no light leaks.
                if (ls.wi.dot(ng) > 0.0) == (wi_local.z > 0.0) {
                    let f = bsdf.eval(wo_local, wi_local);
                    if !f.is_black() {
                        let (shadow, t_max) = spawn_ray_to(hit.p, ng, ls.p, ls.n);
                        rays.shadow += 1;
                        if !world.shadow_blocked(&shadow, t_max) {
                            let bsdf_pdf = bsdf.pdf(wo_local, wi_local);
                            let w = if ls.is_delta { 1.0 } else { power_heuristic(ls.pdf, bsdf_pdf) };
                            let c = st.beta * f * ls.radiance * (wi_local.z.abs() * w / ls.pdf);
                            st.l += c;
                            add_layer(layers, depth, c);
                        }
                    }
                }
            }
        }

        // Continue the path by sampling the BSDF.
        let Some(bs) = bsdf.sample(wo_local, u_lobe, u_bsdf) else { return false };
        let wi = frame.to_world(bs.wi);
        if (wi.dot(ng) > 0.0) != (bs.wi.z > 0.0) {
            return false; // shading and geometric normals disagree on the side
        }
        st.beta *= bs.weight;
        if st.beta.is_black() {
            return false;
        }
        if bs.transmission {
            st.eta_scale *= bs.eta * bs.eta;
        }
        st.specular_bounce = bs.specular;
        st.prev_pdf = bs.pdf;
        st.prev_p = hit.p;
        st.prev_n = ns;

        // Russian roulette (unbiased: survivors are reweighted by 1/(1-q)).
        // Whether it applies is selected, not branched on (a path-dependent
        // coin toss for the predictor); without it `q = 0`, which no
        // `u_rr >= 0` is below, and the weight is 1 (`x * 1 == x`), so only
        // the termination itself is a branch.
        let m = st.beta.max_component() * st.eta_scale;
        let roulette = m < 1.0 && depth > self.rr_depth;
        let q = select_unpredictable(roulette, (1.0 - m).max(0.0), 0.0);
        if u_rr < q {
            return false;
        }
        st.beta *= select_unpredictable(roulette, 1.0 / (1.0 - q), 1.0);
        st.ray = Ray::new(offset_ray_origin(hit.p, ng, wi), wi);
        true
    }
}
