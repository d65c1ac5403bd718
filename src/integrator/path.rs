//! Unbiased path tracing with next-event estimation and multiple importance
//! sampling (Veach 1997; pbrt-v4 `PathIntegrator`).

use super::{add_layer, RayCounts, World};
use crate::geometry::intersect::{offset_ray_origin, spawn_ray_to};
use crate::geometry::Ray;
use crate::math::sampling::power_heuristic;
use crate::math::{Frame, Vec2};
use crate::sampler::{SampleStream, CAMERA_DIMENSIONS, DIMENSIONS_PER_BOUNCE};
use crate::spectrum::Rgb;

/// Most `interface` surfaces one path may pass through.
pub(crate) const MAX_SKIPS: u32 = 256;

/// Path tracer. `max_depth` counts scattering events as in pbrt: 0 shows
/// emitters only, 1 is direct lighting, and so on.
#[derive(Clone, Copy, Debug)]
pub struct PathIntegrator {
    /// Maximum number of scattering events.
    pub max_depth: u32,
}

impl PathIntegrator {
    /// Radiance along `ray`; see [`super::Integrator::li`]. Always inlined
    /// (into the render loop's instruction-set variants, `render::Isa`).
    #[inline(always)]
    pub fn li(
        &self,
        world: &World,
        mut ray: Ray,
        stream: &mut SampleStream,
        layers: &mut [Rgb],
        rays: &mut RayCounts,
    ) -> Rgb {
        let mut l = Rgb::ZERO;
        let mut beta = Rgb::ONE;
        let mut depth = 0u32;
        // State of the previous vertex, for MIS on emitters hit by BSDF sampling.
        let mut specular_bounce = true;
        let mut prev_p = ray.o;
        let mut prev_pdf = 0.0f32;
        // Product of eta² over transmissions: Russian roulette looks at
        // beta·eta_scale so radiance scaling inside glass does not kill paths (pbrt-v4).
        let mut eta_scale = 1.0f32;
        // Interface surfaces passed through (bounded against precision loops).
        let mut skips = 0u32;
        loop {
            rays.closest += 1;
            let Some(hit) = world.intersect(&ray, f32::INFINITY) else {
                // The ray leaves the scene: environment lights.
                if world.lights.has_environment() {
                    let le = world.lights.le_escape(ray.d);
                    if !le.is_black() {
                        let w = if specular_bounce {
                            1.0
                        } else {
                            power_heuristic(prev_pdf, world.lights.pdf_escape(ray.d))
                        };
                        let c = beta * le * w;
                        l += c;
                        add_layer(layers, depth, c);
                    }
                }
                break;
            };
            let wo = -ray.d;

            // Emission reached by the previous bounce (or seen directly).
            if hit.light != u32::MAX {
                let le = world.emitted(&hit, wo);
                if !le.is_black() {
                    let w = if specular_bounce {
                        1.0
                    } else {
                        let light_pdf = world.lights.pdf(hit.light, prev_p, hit.p);
                        power_heuristic(prev_pdf, light_pdf)
                    };
                    let c = beta * le * w;
                    l += c;
                    add_layer(layers, depth, c);
                }
            }
            // An `interface` surface: continue through it without a bounce
            // (pbrt-v4 `SkipIntersection`); the path state is unchanged.
            let bsdf = world.bsdf(&hit, wo);
            if bsdf.is_null() {
                skips += 1;
                if skips > MAX_SKIPS {
                    break;
                }
                ray = Ray::new(offset_ray_origin(hit.p, hit.ng, ray.d), ray.d);
                continue;
            }
            if depth == self.max_depth {
                break;
            }
            depth += 1;

            // Shading frame on the side the path arrives from.
            let inside = hit.ng.dot(wo) < 0.0;
            let (ng, ns) = if inside { (-hit.ng, -hit.ns) } else { (hit.ng, hit.ns) };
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
                if let Some(ls) = world.lights.sample(hit.p, u_select, u_light) {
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
                                let c = beta * f * ls.radiance * (wi_local.z.abs() * w / ls.pdf);
                                l += c;
                                add_layer(layers, depth, c);
                            }
                        }
                    }
                }
            }

            // Continue the path by sampling the BSDF.
            let Some(bs) = bsdf.sample(wo_local, u_lobe, u_bsdf) else { break };
            let wi = frame.to_world(bs.wi);
            if (wi.dot(ng) > 0.0) != (bs.wi.z > 0.0) {
                break; // shading and geometric normals disagree on the side
            }
            beta *= bs.weight;
            if beta.is_black() {
                break;
            }
            if bs.transmission {
                eta_scale *= bs.eta * bs.eta;
            }
            specular_bounce = bs.specular;
            prev_pdf = bs.pdf;
            prev_p = hit.p;

            // Russian roulette (unbiased: survivors are reweighted by 1/(1-q)).
            let m = beta.max_component() * eta_scale;
            if m < 1.0 && depth > 1 {
                let q = (1.0 - m).max(0.0);
                if u_rr < q {
                    break;
                }
                beta *= 1.0 / (1.0 - q);
            }
            ray = Ray::new(offset_ray_origin(hit.p, ng, wi), wi);
        }
        l
    }
}
