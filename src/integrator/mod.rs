//! Light-transport integrators: estimate the radiance arriving along a camera ray.
//!
//! Both integrators can split their estimate by the number of reflections a
//! path made before reaching the eye — the terms of the Neumann series
//! `L = Le + R Le + R² Le + …` — into caller-provided layers.

mod bdpt;
mod blas;
mod direct;
#[cfg(target_arch = "x86_64")]
mod lanes;
mod path;
mod world;

pub use bdpt::{BdptIntegrator, BdptScratch, SplatTarget};
pub use direct::DirectIntegrator;
#[cfg(target_arch = "x86_64")]
pub(crate) use lanes::PathLanes;
pub use path::PathIntegrator;
pub use world::{alpha_hash, SurfaceHit, World};

use crate::geometry::Ray;
use crate::sampler::SampleStream;
use crate::scene::{IntegratorKind, IntegratorSettings};
use crate::spectrum::Rgb;

/// Per-sample counters for the summary line.
#[derive(Clone, Copy, Debug, Default)]
pub struct RayCounts {
    /// Closest-hit queries.
    pub closest: u64,
    /// Shadow (any-hit) queries.
    pub shadow: u64,
}

impl RayCounts {
    /// All rays.
    pub fn total(&self) -> u64 {
        self.closest + self.shadow
    }
}

/// Adds `c` to the Neumann layer of `depth` reflections (the last layer
/// collects every deeper term). No-op without layers.
#[inline]
pub(crate) fn add_layer(layers: &mut [Rgb], depth: u32, c: Rgb) {
    if let Some(last) = layers.len().checked_sub(1) {
        layers[(depth as usize).min(last)] += c;
    }
}

/// The integrators, as a closed set (enum dispatch).
#[derive(Clone, Copy, Debug)]
pub enum Integrator {
    /// Unbiased path tracing.
    Path(PathIntegrator),
    /// Direct lighting only.
    Direct(DirectIntegrator),
    /// Bidirectional path tracing (needs a [`SplatTarget`]; see [`Integrator::li`]).
    Bdpt(BdptIntegrator),
}

impl Integrator {
    /// Builds the integrator the settings ask for.
    pub fn new(settings: &IntegratorSettings) -> Integrator {
        match settings.kind {
            IntegratorKind::Path => {
                Integrator::Path(PathIntegrator { max_depth: settings.max_depth, rr_depth: settings.rr_depth })
            }
            IntegratorKind::Direct => Integrator::Direct(DirectIntegrator),
            IntegratorKind::Bdpt => {
                Integrator::Bdpt(BdptIntegrator { max_depth: settings.max_depth, rr_depth: settings.rr_depth })
            }
        }
    }

    /// Radiance arriving at the camera along `ray` (from direction `-ray.d`).
    /// `layers`, if not empty, receives the same estimate split by reflection count.
    ///
    /// Bidirectional path tracing splats part of its estimate onto the film,
    /// which needs the render driver ([`crate::render::render_world`] calls
    /// [`BdptIntegrator::li`]); without a film it is estimated here by path
    /// tracing with the same depth (the same converged value). Always
    /// inlined, with the integrators' own `li`, into the render loop.
    #[inline(always)]
    pub fn li(
        &self,
        world: &World,
        ray: Ray,
        stream: &mut SampleStream,
        layers: &mut [Rgb],
        rays: &mut RayCounts,
    ) -> Rgb {
        match self {
            Integrator::Path(p) => p.li(world, ray, stream, layers, rays),
            Integrator::Direct(d) => d.li(world, ray, stream, layers, rays),
            Integrator::Bdpt(b) => {
                PathIntegrator { max_depth: b.max_depth, rr_depth: b.rr_depth }.li(world, ray, stream, layers, rays)
            }
        }
    }

    /// Largest number of reflections a path can have (for sizing layers).
    pub fn max_depth(&self) -> u32 {
        match self {
            Integrator::Path(p) => p.max_depth,
            Integrator::Direct(_) => 1,
            Integrator::Bdpt(b) => b.max_depth,
        }
    }
}
