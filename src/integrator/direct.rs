//! Direct lighting: emission plus one reflection of emitted light (`Le + R Le`),
//! estimated with light and BSDF sampling combined by MIS.

use super::path::MAX_SKIPS;
use super::{add_layer, RayCounts, World};
use crate::geometry::intersect::{offset_ray_origin, spawn_ray_to};
use crate::geometry::Ray;
use crate::math::sampling::power_heuristic;
use crate::math::Frame;
use crate::sampler::{SampleStream, CAMERA_DIMENSIONS};
use crate::spectrum::Rgb;

/// Direct-lighting integrator (the first two terms of the Neumann series).
#[derive(Clone, Copy, Debug, Default)]
pub struct DirectIntegrator;

impl DirectIntegrator {
    /// Radiance along `ray`; see [`super::Integrator::li`]. Always inlined
    /// (into the render loop's instruction-set variants).
    #[inline(always)]
    pub fn li(
        &self,
        world: &World,
        ray: Ray,
        stream: &mut SampleStream,
        layers: &mut [Rgb],
        rays: &mut RayCounts,
    ) -> Rgb {
        let mut ray = ray;
        let mut l = Rgb::ZERO;
        // The first surface that is not an `interface` (emitters passed
        // through still count).
        let mut skips = 0u32;
        let (hit, bsdf) = loop {
            rays.closest += 1;
            let Some(hit) = world.intersect(&ray, f32::INFINITY) else {
                let le = world.lights.le_escape(ray.d);
                add_layer(layers, 0, le);
                return l + le;
            };
            let e = world.emitted(&hit, -ray.d);
            add_layer(layers, 0, e);
            l += e;
            let bsdf = world.bsdf(&hit, -ray.d);
            if !bsdf.is_null() {
                break (hit, bsdf);
            }
            skips += 1;
            if skips > MAX_SKIPS {
                return l;
            }
            ray = Ray::new(offset_ray_origin(hit.p, hit.ng, ray.d), ray.d);
        };
        let wo = -ray.d;

        let (inside, ng, ns) = hit.facing(wo);
        let frame = Frame::from_normal(ns);
        let wo_local = frame.to_local(wo);
        let bsdf = if inside { bsdf.flipped() } else { bsdf };
        stream.set_dimension(CAMERA_DIMENSIONS);
        // One 4D set for the two 2D decisions, the next for the 1D ones.
        let u_light = stream.next_2d();
        let u_bsdf = stream.next_2d();
        let u_select = stream.next_1d();
        let u_lobe = stream.next_1d();
        let mut direct = Rgb::ZERO;

        // Light sampling.
        if !bsdf.is_specular() {
            if let Some(ls) = world.lights.sample(hit.p, ns, u_select, u_light) {
                let wi_local = frame.to_local(ls.wi);
                let f = bsdf.eval(wo_local, wi_local);
                if (ls.wi.dot(ng) > 0.0) == (wi_local.z > 0.0) && !f.is_black() {
                    let (shadow, t_max) = spawn_ray_to(hit.p, ng, ls.p, ls.n);
                    rays.shadow += 1;
                    if !world.shadow_blocked(&shadow, t_max) {
                        let w = if ls.is_delta { 1.0 } else { power_heuristic(ls.pdf, bsdf.pdf(wo_local, wi_local)) };
                        direct += f * ls.radiance * (wi_local.z.abs() * w / ls.pdf);
                    }
                }
            }
        }

        // BSDF sampling.
        if let Some(bs) = bsdf.sample(wo_local, u_lobe, u_bsdf) {
            let wi = frame.to_world(bs.wi);
            if (wi.dot(ng) > 0.0) == (bs.wi.z > 0.0) {
                let mut next = Ray::new(offset_ray_origin(hit.p, ng, wi), wi);
                for _ in 0..=MAX_SKIPS {
                    rays.closest += 1;
                    match world.intersect(&next, f32::INFINITY) {
                        None => {
                            let le = world.lights.le_escape(wi);
                            if !le.is_black() {
                                let w = if bs.specular {
                                    1.0
                                } else {
                                    power_heuristic(bs.pdf, world.lights.pdf_escape(wi))
                                };
                                direct += bs.weight * le * w;
                            }
                            break;
                        }
                        Some(h2) => {
                            if h2.light != u32::MAX {
                                let le = world.emitted(&h2, -wi);
                                let w = if bs.specular {
                                    1.0
                                } else {
                                    power_heuristic(bs.pdf, world.lights.pdf(h2.light, hit.p, ns, h2.p))
                                };
                                direct += bs.weight * le * w;
                            }
                            if !world.bsdf(&h2, -wi).is_null() {
                                break;
                            }
                            next = Ray::new(offset_ray_origin(h2.p, h2.ng, wi), wi);
                        }
                    }
                }
            }
        }
        add_layer(layers, 1, direct);
        l += direct;
        l
    }
}
