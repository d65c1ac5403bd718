//! Embree 3 ray kernel over a triangle soup, for comparison with [`Bvh`]
//! (`--features embree`; links the system `libembree3`, Debian
//! `libembree-dev` 3.13).
//!
//! Built on the `embree3` crate (safe bindings for Embree 3.13.5), so this
//! module needs no `unsafe` of its own. The queries take and return the same
//! types as [`Bvh::intersect`] and [`Bvh::occluded`]: Embree's `u`, `v` are
//! the barycentric weights of the second and third vertex, like
//! [`Hit::b1`] / [`Hit::b2`].
//!
//! Embree's triangle test is not watertight unless the scene is built with
//! [`EmbreeOptions::robust`]; rays through shared edges can then miss or
//! hit differently from [`Bvh`].
//!
//! [`Bvh`]: super::Bvh
//! [`Bvh::intersect`]: super::Bvh::intersect
//! [`Bvh::occluded`]: super::Bvh::occluded

use std::sync::atomic::{AtomicIsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use embree3::{
    BufferUsage, Config, Device, Format, GeometryKind, IntersectContext, Ray as ERay, RayHit, Scene, SceneFlags,
    INVALID_ID,
};

use super::Hit;
use crate::geometry::Ray;
use crate::math::Vec3;

pub use embree3::Error as EmbreeError;
pub use embree3::Isa as EmbreeIsa;

/// Build settings of an [`EmbreeScene`].
#[derive(Clone, Copy, Debug, Default)]
pub struct EmbreeOptions {
    /// Build threads (Embree's device config `threads=`); 0 uses all
    /// hardware threads (Embree's default, through its own TBB pool).
    pub threads: u32,
    /// Build with `RTC_SCENE_FLAG_ROBUST` (watertight triangle test, no
    /// accuracy-reducing optimisations).
    pub robust: bool,
    /// Build with `RTC_SCENE_FLAG_COMPACT` (Embree's memory-saving layout:
    /// leaves index the vertex buffer instead of copying the vertices).
    pub compact: bool,
    /// Highest instruction set Embree may use (device config `max_isa=`);
    /// `None` lets it pick the best one the processor has.
    pub max_isa: Option<EmbreeIsa>,
}

/// An Embree scene holding one triangle mesh (a soup: three vertices per
/// triangle, `prim` is the index in the slice given to [`EmbreeScene::new`]).
pub struct EmbreeScene {
    scene: Scene<'static>,
    /// Bytes Embree holds on the device now (memory monitor callback).
    bytes: Arc<AtomicIsize>,
    /// Bytes the scene commit (the BVH build) added.
    bvh_bytes: isize,
    /// Wall time of `rtcCommitScene`.
    build_time: Duration,
}

impl EmbreeScene {
    /// Builds a scene over `triangles` with the default options (all
    /// threads, not robust).
    pub fn new(triangles: &[[Vec3; 3]]) -> Result<EmbreeScene, EmbreeError> {
        EmbreeScene::with_options(triangles, EmbreeOptions::default())
    }

    /// Builds a scene over `triangles` with `options`.
    ///
    /// The device is created on a short-lived thread: the binding sets the
    /// flush-to-zero and denormals-are-zero modes of the creating thread
    /// (Embree's recommendation), which would otherwise change the
    /// floating-point mode of the caller's thread, and with it the
    /// arithmetic of everything else it runs.
    pub fn with_options(triangles: &[[Vec3; 3]], options: EmbreeOptions) -> Result<EmbreeScene, EmbreeError> {
        let mut config = Config { threads: options.threads, ..Config::default() };
        if let Some(isa) = options.max_isa {
            config.max_isa = isa;
        }
        let device = std::thread::scope(|s| s.spawn(|| Device::with_config(config)).join())
            .map_err(|_| EmbreeError::UNKNOWN)??;
        let bytes = Arc::new(AtomicIsize::new(0));
        let counter = Arc::clone(&bytes);
        device.set_memory_monitor_function(move |delta, _post| {
            counter.fetch_add(delta, Ordering::Relaxed);
            true
        });

        let mut scene = device.create_scene()?;
        let mut flags = SceneFlags::NONE;
        if options.robust {
            flags |= SceneFlags::ROBUST;
        }
        if options.compact {
            flags |= SceneFlags::COMPACT;
        }
        if flags != SceneFlags::NONE {
            scene.set_flags(flags);
        }
        if !triangles.is_empty() {
            let n = triangles.len();
            let mut geometry = device.create_geometry(GeometryKind::TRIANGLE)?;
            {
                let mut v = geometry.set_new_buffer::<f32>(BufferUsage::VERTEX, 0, Format::FLOAT3, 12, 3 * n)?;
                for (dst, src) in v.chunks_exact_mut(3).zip(triangles.iter().flatten()) {
                    dst.copy_from_slice(&src.to_array());
                }
            }
            {
                let mut idx = geometry.set_new_buffer::<u32>(BufferUsage::INDEX, 0, Format::UINT3, 12, n)?;
                for (i, x) in idx.iter_mut().enumerate() {
                    *x = i as u32;
                }
            }
            let geometry = geometry.commit();
            scene.attach_geometry(&geometry);
        }
        let before = bytes.load(Ordering::Relaxed);
        let start = Instant::now();
        scene.commit();
        let build_time = start.elapsed();
        let bvh_bytes = bytes.load(Ordering::Relaxed) - before;
        match device.get_error() {
            EmbreeError::NONE => Ok(EmbreeScene { scene, bytes, bvh_bytes, build_time }),
            e => Err(e),
        }
    }

    /// Closest hit with `t` in `[0, t_max]` (`rtcIntersect1`, incoherent).
    #[inline]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        let mut rh = RayHit::from_ray(ERay::segment(ray.o.to_array(), ray.d.to_array(), 0.0, t_max));
        self.scene.intersect(&mut IntersectContext::incoherent(), &mut rh);
        (rh.hit.geomID != INVALID_ID).then_some(Hit { t: rh.ray.tfar, b1: rh.hit.u, b2: rh.hit.v, prim: rh.hit.primID })
    }

    /// True when any triangle is hit with `t` in `[0, t_max]`
    /// (`rtcOccluded1`, incoherent).
    #[inline]
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        let mut r = ERay::segment(ray.o.to_array(), ray.d.to_array(), 0.0, t_max);
        self.scene.occluded(&mut IntersectContext::incoherent(), &mut r)
    }

    /// Wall time of the scene commit (Embree's BVH build).
    pub fn build_time(&self) -> Duration {
        self.build_time
    }

    /// Bytes the scene commit allocated (BVH and its triangle copies), as
    /// reported by Embree's memory monitor.
    pub fn bvh_bytes(&self) -> usize {
        self.bvh_bytes.max(0) as usize
    }

    /// Bytes the device holds now, the scene's vertex and index buffers
    /// included.
    pub fn device_bytes(&self) -> usize {
        self.bytes.load(Ordering::Relaxed).max(0) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::Bvh;

    #[test]
    fn agrees_with_bvh_on_a_quad() {
        let q =
            [Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(1.0, 1.0, 1.0), Vec3::new(0.0, 1.0, 1.0)];
        let tris = [[q[0], q[1], q[2]], [q[0], q[2], q[3]]];
        let (bvh, em) = (Bvh::build(&tris), EmbreeScene::new(&tris).unwrap());
        for (x, y) in [(0.7, 0.2), (0.2, 0.7), (1.5, 0.5)] {
            let ray = Ray::new(Vec3::new(x, y, 0.0), Vec3::Z);
            let (a, b) = (bvh.intersect(&ray, f32::INFINITY), em.intersect(&ray, f32::INFINITY));
            assert_eq!(a.map(|h| h.prim), b.map(|h| h.prim));
            if let (Some(a), Some(b)) = (a, b) {
                assert!((a.t - b.t).abs() < 1e-6 && (a.b1 - b.b1).abs() < 1e-5 && (a.b2 - b.b2).abs() < 1e-5);
            }
            assert_eq!(bvh.occluded(&ray, 2.0), em.occluded(&ray, 2.0));
            assert!(!em.occluded(&ray, 0.5));
        }
        assert!(em.bvh_bytes() > 0);
        assert!(EmbreeScene::new(&[]).unwrap().intersect(&Ray::new(Vec3::ZERO, Vec3::Z), 1.0).is_none());
    }
}
