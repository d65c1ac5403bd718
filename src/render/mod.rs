//! The parallel render driver: camera samples → integrator → film.
//!
//! Work is split by image rows (rayon); each pixel's samples come from
//! streams keyed by (seed, global pixel index, sample index), so the image is
//! the same for any thread count, tiling or crop.

use crate::camera::PerspectiveCamera;
use crate::film::{Film, Filter, PixelBounds, SplatBuffer};
use crate::integrator::{BdptScratch, Integrator, PathIntegrator, RayCounts, SplatTarget, World};
use crate::math::Vec2;
use crate::sampler::SampleStream;
use crate::scene::Scene;
use crate::spectrum::Rgb;
use rayon::prelude::*;
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// What to render beyond what the scene file says.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    /// Sample indices to take per pixel (`0..spp` for a full render).
    pub samples: Range<u32>,
    /// Pixel rectangle to render (full image for a full render).
    pub bounds: PixelBounds,
    /// Number of Neumann-series layers (`R0 = Le`, `R1 = R Le`, …); the last
    /// one collects all deeper terms. 0 = no layers.
    pub neumann_layers: u32,
}

impl RenderOptions {
    /// A full render of `scene` with its own sample count.
    pub fn full(scene: &Scene) -> RenderOptions {
        let full = (scene.film.xresolution, scene.film.yresolution);
        RenderOptions {
            samples: 0..scene.sampler.spp,
            bounds: PixelBounds::from_crop_window(full, scene.film.crop_window),
            neumann_layers: 0,
        }
    }
}

/// Counters of a finished render.
#[derive(Clone, Copy, Debug, Default)]
pub struct RenderStats {
    /// Wall time of the sampling loop (BVH build excluded).
    pub render_time: Duration,
    /// BVH and light set build time.
    pub build_time: Duration,
    /// Camera samples taken.
    pub samples: u64,
    /// Rays traced (closest-hit + shadow).
    pub rays: u64,
}

impl RenderStats {
    /// Camera samples per second.
    pub fn samples_per_second(&self) -> f64 {
        self.samples as f64 / self.render_time.as_secs_f64().max(1e-9)
    }
    /// Rays per second.
    pub fn rays_per_second(&self) -> f64 {
        self.rays as f64 / self.render_time.as_secs_f64().max(1e-9)
    }
}

/// Receives progress (rows done out of total); implemented by the CLI's bar.
pub trait Progress: Sync {
    /// Called after each finished row.
    fn advance(&self, rows: u64);
}

/// A progress sink that ignores everything.
pub struct NoProgress;
impl Progress for NoProgress {
    fn advance(&self, _rows: u64) {}
}

/// Layer names for `n` Neumann layers: `R0`, `R1`, … (`R0` = emitted light).
pub fn neumann_layer_names(n: u32) -> Vec<String> {
    (0..n).map(|k| format!("R{k}")).collect()
}

/// Renders `scene` into a new film. Runs on the current rayon pool.
pub fn render(scene: &Scene, options: &RenderOptions, progress: &dyn Progress) -> (Film, RenderStats) {
    let t0 = Instant::now();
    let world = World::new(scene);
    let build_time = t0.elapsed();
    let (film, mut stats) = render_world(&world, options, progress);
    stats.build_time = build_time;
    (film, stats)
}

/// Renders with an already built [`World`] (reuse it across renders).
pub fn render_world(world: &World, options: &RenderOptions, progress: &dyn Progress) -> (Film, RenderStats) {
    let scene = world.scene;
    let full = (scene.film.xresolution, scene.film.yresolution);
    let mut film = Film::new(full, options.bounds, neumann_layer_names(options.neumann_layers));
    let camera = PerspectiveCamera::new(&scene.camera, full);
    let filter = Filter::new(&scene.film.filter);
    let mut integrator = Integrator::new(&scene.integrator);
    if let Integrator::Bdpt(b) = integrator {
        // Light subpaths start only on lights that can emit sampled rays.
        if !world.lights.supports_emission() {
            integrator = Integrator::Path(PathIntegrator { max_depth: b.max_depth });
        }
    }
    let splats = matches!(integrator, Integrator::Bdpt(_)).then(|| SplatBuffer::for_film(&film));
    let kind = scene.sampler.kind;
    let seed = scene.sampler.seed;
    let n_layers = options.neumann_layers as usize;
    let rays = AtomicU64::new(0);
    let t0 = Instant::now();
    film.par_rows_mut().for_each(|mut row| {
        let y = row.y;
        let mut counts = RayCounts::default();
        let mut layers = vec![Rgb::ZERO; n_layers];
        let mut scratch = BdptScratch::default();
        let target = splats.as_ref().map(|splats| SplatTarget {
            camera: &camera,
            filter: &filter,
            splats,
            layers: n_layers > 0,
        });
        for x in row.x_range() {
            let pixel = y as u64 * full.0 as u64 + x as u64;
            for s in options.samples.clone() {
                let mut stream = SampleStream::new(kind, seed, pixel, s);
                let fs = filter.sample(stream.next_2d());
                let p_film = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + fs.offset;
                let ray = camera.generate_ray(p_film);
                layers.iter_mut().for_each(|c| *c = Rgb::ZERO);
                let l = match (&integrator, &target) {
                    (Integrator::Bdpt(b), Some(t)) => {
                        b.li(world, t, ray, &mut stream, &mut layers, &mut counts, &mut scratch)
                    }
                    _ => integrator.li(world, ray, &mut stream, &mut layers, &mut counts),
                };
                row.add_sample(x, fs.weight, l, &layers);
            }
        }
        rays.fetch_add(counts.total(), Ordering::Relaxed);
        progress.advance(1);
    });
    let samples = options.bounds.area() as u64 * (options.samples.end.saturating_sub(options.samples.start)) as u64;
    if let Some(splats) = &splats {
        // Every camera sample traced one light subpath; a splat estimates the
        // whole film's measurement, so each pixel gets (pixels / paths) of it.
        let pixels = full.0 as f64 * full.1 as f64;
        splats.fold_into(&mut film, pixels / samples.max(1) as f64);
    }
    let render_time = t0.elapsed();
    (film, RenderStats { render_time, build_time: Duration::ZERO, samples, rays: rays.load(Ordering::Relaxed) })
}
