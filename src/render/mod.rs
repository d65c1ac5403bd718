//! The parallel render driver: camera samples → integrator → film.
//!
//! Work is split by image rows (rayon); each pixel's samples come from
//! streams keyed by (seed, global pixel index, sample index), so the image is
//! the same for any thread count, tiling or crop.

use crate::camera::PerspectiveCamera;
use crate::film::{Film, FilmRow, Filter, PixelBounds, SplatBuffer};
#[cfg(target_arch = "x86_64")]
use crate::integrator::PathLanes;
use crate::integrator::{BdptScratch, Integrator, PathIntegrator, RayCounts, SplatTarget, World};
use crate::math::Vec2;
use crate::sampler::{PixelStreams, SampleStream};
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
    /// Leaf layout of the triangle BVHs [`render`] builds: the vertices
    /// (fastest) or indices into the meshes' vertices (less memory).
    pub leaf_layout: crate::accel::LeafLayout,
    /// Let the path tracer run eight paths at a time in SIMD lanes where the
    /// world supports it ([`World::supports_lanes`]); the same image either
    /// way, bit for bit. True by default; false forces one path at a time.
    pub lanes: bool,
}

impl RenderOptions {
    /// A full render of `scene` with its own sample count.
    pub fn full(scene: &Scene) -> RenderOptions {
        let full = (scene.film.xresolution, scene.film.yresolution);
        RenderOptions {
            samples: 0..scene.sampler.spp,
            bounds: PixelBounds::from_crop_window(full, scene.film.crop_window),
            neumann_layers: 0,
            leaf_layout: crate::accel::LeafLayout::Vertices,
            lanes: true,
        }
    }
}

/// Counters of a finished render.
#[derive(Clone, Copy, Debug)]
pub struct RenderStats {
    /// Wall time of the sampling loop (BVH build excluded).
    pub render_time: Duration,
    /// BVH and light set build time.
    pub build_time: Duration,
    /// Camera samples taken.
    pub samples: u64,
    /// Rays traced (closest-hit + shadow).
    pub rays: u64,
    /// Instruction set the sampling loop ran with.
    pub isa: Isa,
    /// The path tracer ran eight paths at a time in SIMD lanes
    /// (`integrator::lanes`; [`RenderOptions::lanes`]).
    pub lanes: bool,
    /// Bytes of the acceleration structures (set by [`render`], which builds
    /// them; 0 from [`render_world`]).
    pub accel_bytes: usize,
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
    let world = World::with_layout(scene, options.leaf_layout);
    let build_time = t0.elapsed();
    let (film, mut stats) = render_world(&world, options, progress);
    stats.build_time = build_time;
    stats.accel_bytes = world.accel_memory_bytes();
    (film, stats)
}

/// Renders with an already built [`World`] (reuse it across renders).
pub fn render_world(world: &World, options: &RenderOptions, progress: &dyn Progress) -> (Film, RenderStats) {
    let isa = if v3_enabled() { Isa::X86_64V3 } else { Isa::Baseline };
    render_world_isa(world, options, progress, isa)
}

/// [`render_world`] with the sampling loop compiled for `isa`; the baseline
/// loop when `isa` is not what [`Isa::detect`] chose for this process
/// (checked once, `v3_enabled`). For tests and benchmarks.
pub fn render_world_isa(
    world: &World,
    options: &RenderOptions,
    progress: &dyn Progress,
    isa: Isa,
) -> (Film, RenderStats) {
    let isa = if isa == Isa::X86_64V3 && v3_enabled() { isa } else { Isa::Baseline };
    let scene = world.scene;
    let full = (scene.film.xresolution, scene.film.yresolution);
    let mut film = Film::new(full, options.bounds, neumann_layer_names(options.neumann_layers));
    let camera = PerspectiveCamera::new(&scene.camera, full);
    let filter = Filter::new(&scene.film.filter);
    let mut integrator = Integrator::new(&scene.integrator);
    if let Integrator::Bdpt(b) = integrator {
        // Light subpaths start only on lights that can emit sampled rays.
        if !world.lights.supports_emission() {
            integrator = Integrator::Path(PathIntegrator { max_depth: b.max_depth, rr_depth: b.rr_depth });
        }
    }
    let splats = matches!(integrator, Integrator::Bdpt(_)).then(|| SplatBuffer::for_film(&film));
    let n_layers = options.neumann_layers as usize;
    let rays = AtomicU64::new(0);
    // The path tracer's lane kernel: x86-64-v3 copy only (see `render_row`).
    let lanes = isa == Isa::X86_64V3
        && options.lanes
        && n_layers == 0
        && matches!(integrator, Integrator::Path(_))
        && world.supports_lanes();
    let ctx = RowContext {
        world,
        camera: &camera,
        filter: &filter,
        integrator: &integrator,
        splats: splats.as_ref(),
        options,
        full,
        n_layers,
        lanes,
        rays: &rays,
    };
    let t0 = Instant::now();
    film.par_rows_mut().for_each(|row| {
        isa.render_row(&ctx, row);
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
    (
        film,
        RenderStats {
            render_time,
            build_time: Duration::ZERO,
            samples,
            rays: rays.load(Ordering::Relaxed),
            isa,
            lanes,
            accel_bytes: 0,
        },
    )
}

/// What every row of one render shares.
struct RowContext<'a> {
    world: &'a World<'a>,
    camera: &'a PerspectiveCamera,
    filter: &'a Filter,
    integrator: &'a Integrator,
    splats: Option<&'a SplatBuffer>,
    options: &'a RenderOptions,
    full: (u32, u32),
    n_layers: usize,
    /// Run the path tracer's lane kernel (with a [`LaneToken`]).
    lanes: bool,
    rays: &'a AtomicU64,
}

/// Renders every sample of one film row. Inlined into each [`Isa`]
/// variant, so the whole path-tracing (and direct-lighting) loop is
/// compiled once per instruction set; BDPT's subpath code stays baseline.
///
/// With `lanes` (only the x86-64-v3 copy passes it: the lane kernel's
/// 256-bit arithmetic is inlined only there) the path tracer runs eight
/// paths at a time where the world supports it.
#[inline(always)]
fn render_row(ctx: &RowContext, row: FilmRow, lanes: Option<LaneToken>) {
    #[cfg(target_arch = "x86_64")]
    if let (true, Integrator::Path(path), Some(t)) = (ctx.lanes, ctx.integrator, lanes) {
        return render_row_lanes(ctx, path, row, t);
    }
    let _ = lanes;
    render_row_paths(ctx, row)
}

/// What lets [`render_row`] use the lane kernel: the AVX2 token on x86-64,
/// a type with no values elsewhere.
#[cfg(target_arch = "x86_64")]
type LaneToken = crate::math::lanes::Avx2;
#[cfg(not(target_arch = "x86_64"))]
type LaneToken = std::convert::Infallible;

/// [`render_row`] one path at a time.
#[inline(always)]
fn render_row_paths(ctx: &RowContext, mut row: FilmRow) {
    let (world, scene) = (ctx.world, ctx.world.scene);
    let (kind, seed) = (scene.sampler.kind, scene.sampler.seed);
    let y = row.y;
    let mut counts = RayCounts::default();
    let mut layers = vec![Rgb::ZERO; ctx.n_layers];
    let mut scratch = BdptScratch::default();
    let target = ctx.splats.map(|splats| SplatTarget {
        camera: ctx.camera,
        filter: ctx.filter,
        splats,
        layers: ctx.n_layers > 0,
    });
    for x in row.x_range() {
        let pixel = PixelStreams::new(kind, seed, y as u64 * ctx.full.0 as u64 + x as u64);
        for s in ctx.options.samples.clone() {
            let mut stream = pixel.sample(s);
            let fs = ctx.filter.sample(stream.next_2d());
            let p_film = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + fs.offset;
            let ray = ctx.camera.generate_ray(p_film);
            layers.iter_mut().for_each(|c| *c = Rgb::ZERO);
            let l = match (ctx.integrator, &target) {
                (Integrator::Bdpt(b), Some(t)) => {
                    b.li(world, t, ray, &mut stream, &mut layers, &mut counts, &mut scratch)
                }
                _ => ctx.integrator.li(world, ray, &mut stream, &mut layers, &mut counts),
            };
            row.add_sample(x, fs.weight, l, &layers);
        }
    }
    ctx.rays.fetch_add(counts.total(), Ordering::Relaxed);
}

/// [`render_row`] with the path tracer's lane kernel: eight paths at a time
/// ([`PathIntegrator::bounce_lanes`]). A lane whose path ends takes the
/// row's next camera sample, so the lanes stay full; finished samples wait
/// until every earlier one is done and reach the film in the order of
/// [`render_row_paths`], so the pixels' sums are the same bit for bit.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn render_row_lanes(ctx: &RowContext, path: &PathIntegrator, mut row: FilmRow, t: LaneToken) {
    use crate::math::lanes::W;
    let (world, scene) = (ctx.world, ctx.world.scene);
    let (kind, seed) = (scene.sampler.kind, scene.sampler.seed);
    let y = row.y;
    let xs = row.x_range();
    let samples = ctx.options.samples.clone();
    let spp = samples.len();
    let n = xs.len() * spp;
    // (radiance, filter weight, done) of the samples from the oldest one not
    // yet on the film (sample `flushed`, pixel-major) to the newest started,
    // in a ring: a window of about eight paths' lifetimes, not the whole row.
    // A path that outlives the window holds back new samples until it ends.
    let ring_len = lane_ring();
    let mask = ring_len - 1;
    let mut ring = vec![(Rgb::ZERO, 0.0f32, false); ring_len];
    let mut flushed = 0usize;
    let mut counts = RayCounts::default();
    let mut lanes = PathLanes::default();
    let mut streams = [SampleStream::new(kind, seed, 0, 0); W];
    let mut slot = [0usize; W];
    let mut next = 0usize;
    let mut pixel = PixelStreams::new(kind, seed, 0);
    loop {
        let mut free = !lanes.active & ((1 << W) - 1);
        while free != 0 && next < n && next - flushed < ring_len {
            let i = free.trailing_zeros() as usize;
            free &= free - 1;
            let x = xs.start + (next / spp) as u32;
            let s = samples.start + (next % spp) as u32;
            if next.is_multiple_of(spp) {
                pixel = PixelStreams::new(kind, seed, y as u64 * ctx.full.0 as u64 + x as u64);
            }
            let mut stream = pixel.sample(s);
            let fs = ctx.filter.sample(stream.next_2d());
            let p_film = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + fs.offset;
            lanes.start(i, ctx.camera.generate_ray(p_film));
            streams[i] = stream;
            ring[next & mask] = (Rgb::ZERO, fs.weight, false);
            slot[i] = next;
            next += 1;
        }
        if lanes.active == 0 {
            break;
        }
        let mut ended = path.bounce_lanes(t, world, &mut lanes, &mut streams, &mut counts);
        while ended != 0 {
            let i = ended.trailing_zeros() as usize;
            ended &= ended - 1;
            let r = &mut ring[slot[i] & mask];
            (r.0, r.2) = (lanes.radiance(i), true);
        }
        // Finished samples to the film, in the one-path order, in batches:
        // when the ring is nearly full, and at the end.
        if next - flushed > ring_len - 2 * W || lanes.active == 0 {
            while flushed < next && ring[flushed & mask].2 {
                let (l, w, _) = ring[flushed & mask];
                row.add_sample(xs.start + (flushed / spp) as u32, w, l, &[]);
                flushed += 1;
            }
        }
    }
    debug_assert_eq!(flushed, n);
    ctx.rays.fetch_add(counts.total(), Ordering::Relaxed);
}

/// Capacity of [`render_row_lanes`]'s ring of finished samples (a power of
/// two above `2 W`; unit tests make it small to reach its limit).
#[cfg(all(target_arch = "x86_64", not(test)))]
#[inline(always)]
fn lane_ring() -> usize {
    1024
}
#[cfg(all(target_arch = "x86_64", test))]
static TEST_LANE_RING: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(1024);
#[cfg(all(target_arch = "x86_64", test))]
fn lane_ring() -> usize {
    TEST_LANE_RING.load(Ordering::Relaxed)
}

/// True when [`Isa::detect`] chooses x86-64-v3 (checked once per process):
/// the BVH traversal then runs its copy compiled for it.
pub(crate) fn v3_enabled() -> bool {
    static ENABLED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ENABLED.get_or_init(|| Isa::detect() == Isa::X86_64V3)
}

/// Instruction set the render loop runs with, detected once per process
/// (`v3_enabled`).
///
/// The portable build targets baseline x86-64 (SSE2). On a processor with
/// the x86-64-v3 level (AVX2, FMA, BMI1/2, LZCNT, MOVBE: every x86 CPU since
/// about 2015) the row loop runs in a copy compiled for it, which takes 17 %
/// fewer instructions on the Cornell box. No fused multiply-adds are formed
/// implicitly and IEEE operations round the same either way, so both give
/// bit-identical images (a test checks). `ECLAT_ISA=baseline` forces the
/// portable loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// Baseline code of the build target.
    Baseline,
    /// x86-64-v3 (AVX2, FMA, BMI1/2, LZCNT, MOVBE).
    X86_64V3,
}

impl Isa {
    /// Short name, as printed by `eclat render`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::X86_64V3 => "x86-64-v3",
        }
    }

    /// The best variant this processor runs (respecting `ECLAT_ISA=baseline`).
    pub fn detect() -> Isa {
        if std::env::var("ECLAT_ISA").is_ok_and(|v| v == "baseline") {
            return Isa::Baseline;
        }
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
                && std::arch::is_x86_feature_detected!("bmi1")
                && std::arch::is_x86_feature_detected!("bmi2")
                && std::arch::is_x86_feature_detected!("lzcnt")
                && std::arch::is_x86_feature_detected!("movbe")
                && std::arch::is_x86_feature_detected!("popcnt")
            {
                return Isa::X86_64V3;
            }
        }
        Isa::Baseline
    }

    /// Renders one row with this instruction set.
    #[allow(unsafe_code)]
    fn render_row(self, ctx: &RowContext, row: FilmRow) {
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the only caller, `render_world_isa`, passes
            // `X86_64V3` only when `v3_enabled` holds, that is after checking
            // that the processor has every feature the variant is compiled
            // with.
            Isa::X86_64V3 => unsafe { render_row_x86_64_v3(ctx, row) },
            _ => render_row(ctx, row, None),
        }
    }
}

/// [`render_row`] compiled for x86-64-v3.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,movbe,popcnt")]
fn render_row_x86_64_v3(ctx: &RowContext, row: FilmRow) {
    render_row(ctx, row, LaneToken::detect())
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;

    /// Samples that finish out of order wait in the lane loop's ring; when
    /// the ring is full, new samples wait for the oldest path. With a ring
    /// of 16 both happen all the time, and the image must still be the
    /// one-path image bit for bit.
    #[test]
    fn lane_ring_limit_keeps_the_sample_order() {
        if Isa::detect() != Isa::X86_64V3 {
            return;
        }
        let mut scene = crate::scene::builtin("cornell-box").expect("built-in").expect("loads");
        (scene.film.xresolution, scene.film.yresolution, scene.sampler.spp) = (16, 4, 64);
        (scene.integrator.max_depth, scene.integrator.rr_depth) = (40, 40);
        let world = World::new(&scene);
        let on = RenderOptions::full(&scene);
        let off = RenderOptions { lanes: false, ..on.clone() };
        TEST_LANE_RING.store(16, Ordering::Relaxed);
        let (a, sa) = render_world_isa(&world, &on, &NoProgress, Isa::X86_64V3);
        TEST_LANE_RING.store(1024, Ordering::Relaxed);
        let (b, _) = render_world_isa(&world, &off, &NoProgress, Isa::X86_64V3);
        assert!(sa.lanes);
        let bits =
            |f: &Film| f.resolve().data.iter().flat_map(|c| [c.r, c.g, c.b].map(f32::to_bits)).collect::<Vec<_>>();
        assert!(bits(&a) == bits(&b), "the lane kernel with a full ring changed the image");
    }
}
