//! `eclat render`: load, override, render, write, summarise.

use super::progress::Bar;
use super::Failure;
use clap::{Args, ValueEnum};
use eclat::accel::LeafLayout;
use eclat::film::{self, PartialMeta, PixelBounds};
use eclat::image;
use eclat::render::{self, RenderOptions};
use eclat::scene::{self, IntegratorKind, SamplerKind, Scene};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Integrator choice on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum IntegratorArg {
    /// Unbiased path tracing with NEE and MIS.
    Path,
    /// Direct lighting only (Le + R Le).
    Direct,
    /// Bidirectional path tracing.
    Bdpt,
}

/// Sampler choice on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SamplerArg {
    /// Owen-scrambled Sobol (default).
    Sobol,
    /// Independent uniform random numbers.
    Independent,
}

/// `--bvh`: leaf layout of the triangle BVHs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BvhArg {
    /// Vertices copied into the leaves (fastest).
    Vertices,
    /// Vertex indices into one copy of the meshes' vertices (about 20 bytes per triangle less).
    Indexed,
}

/// Arguments of `eclat render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// A scene file (pbrt-v4 `.pbrt`, Wavefront `.obj`, glTF `.gltf`/`.glb`), or a built-in scene name (default: cornell-box).
    pub scene: Option<String>,
    /// Samples per pixel (overrides the scene's `pixelsamples`).
    #[arg(long)]
    pub spp: Option<u32>,
    /// Maximum number of scattering events (pbrt `maxdepth`).
    #[arg(long)]
    pub max_depth: Option<u32>,
    /// Scattering events before Russian roulette may end a path (the scene's
    /// `rrdepth`, default 3; pbrt-v4's own roulette is 1).
    #[arg(long)]
    pub rr_depth: Option<u32>,
    /// Image size, e.g. 512x512 (overrides the film).
    #[arg(long, value_parser = parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Random seed (overrides the sampler's `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Light-transport algorithm.
    #[arg(long, value_enum)]
    pub integrator: Option<IntegratorArg>,
    /// Sample generator.
    #[arg(long, value_enum)]
    pub sampler: Option<SamplerArg>,
    /// Output file (.exr, .png or .pfm); an .exr also gets a .png preview beside it.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Exposure in stops for PNG output.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Render only this crop window x0,x1,y0,y1 in [0,1] (pbrt `cropwindow`); writes a partial film.
    #[arg(long, value_parser = parse_crop)]
    pub crop: Option<[f32; 4]>,
    /// Take only samples A..B of each pixel; writes a partial film.
    #[arg(long, value_parser = parse_range)]
    pub sample_range: Option<(u32, u32)>,
    /// Also write the Neumann-series terms Le, R Le, …, R^K Le (K = this value; the last layer holds all deeper terms) as EXR layers R0..RK.
    #[arg(long, value_name = "K")]
    pub neumann: Option<u32>,
    /// Leaf layout of the triangle BVHs: `vertices` (fastest) or `indexed` (vertex indices into the meshes: less memory, slower ray queries, the same image).
    #[arg(long, value_enum, default_value_t = BvhArg::Vertices)]
    pub bvh: BvhArg,
    /// Path tracer: one path at a time even where eight can run in SIMD lanes (diffuse triangle scenes on x86-64-v3 processors); the same image, for comparison.
    #[arg(long)]
    pub no_lanes: bool,
    /// Do not write the PNG preview beside an EXR.
    #[arg(long)]
    pub no_png: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn parse_resolution(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("expected WxH, got \"{s}\""))?;
    let w: u32 = w.trim().parse().map_err(|_| format!("bad width in \"{s}\""))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("bad height in \"{s}\""))?;
    if w == 0 || h == 0 || w > 65536 || h > 65536 {
        return Err(format!("resolution {w}x{h} out of range 1..65536"));
    }
    Ok((w, h))
}

fn parse_crop(s: &str) -> Result<[f32; 4], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|t| t.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("expected x0,x1,y0,y1, got \"{s}\""))?;
    if v.len() != 4 || v.iter().any(|x| !(0.0..=1.0).contains(x)) || v[0] >= v[1] || v[2] >= v[3] {
        return Err(format!("crop window must be 4 numbers in [0,1] with x0<x1, y0<y1, got \"{s}\""));
    }
    Ok([v[0], v[1], v[2], v[3]])
}

fn parse_range(s: &str) -> Result<(u32, u32), String> {
    let (a, b) = s.split_once("..").ok_or_else(|| format!("expected A..B, got \"{s}\""))?;
    let a: u32 = a.trim().parse().map_err(|_| format!("bad start in \"{s}\""))?;
    let b: u32 = b.trim().parse().map_err(|_| format!("bad end in \"{s}\""))?;
    if a >= b {
        return Err(format!("empty sample range \"{s}\""));
    }
    Ok((a, b))
}

/// Loads a scene file or built-in, printing its warnings.
pub fn load_scene(name: Option<&str>) -> Result<(Scene, String), Failure> {
    let name = name.unwrap_or("cornell-box");
    let scene = if !Path::new(name).exists() {
        match scene::builtin(name) {
            Some(r) => r,
            None => {
                return Err(Failure::input(format!(
                    "{name}: no such file, and not a built-in scene (built-ins: {})",
                    scene::builtin_names().join(", ")
                )))
            }
        }
    } else {
        scene::load(Path::new(name))
    }
    .map_err(|e| Failure::input(e.to_string()))?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    Ok((scene, name.to_string()))
}

/// Runs `eclat render`.
pub fn run(a: RenderArgs) -> Result<(), Failure> {
    let t_start = Instant::now();
    if let Some(lit) = super::render_baked::baked(a.scene.as_deref()) {
        return super::render_baked::run(&a, lit);
    }
    let (mut scene, name) = load_scene(a.scene.as_deref())?;
    if let Some(spp) = a.spp {
        if spp == 0 {
            return Err(Failure::input("--spp must be at least 1"));
        }
        scene.sampler.spp = spp;
    }
    if let Some(d) = a.max_depth {
        scene.integrator.max_depth = d;
    }
    if let Some(d) = a.rr_depth {
        scene.integrator.rr_depth = d;
    }
    if let Some((w, h)) = a.resolution {
        scene.film.xresolution = w;
        scene.film.yresolution = h;
    }
    if let Some(s) = a.seed {
        scene.sampler.seed = s;
    }
    if let Some(i) = a.integrator {
        scene.integrator.kind = match i {
            IntegratorArg::Path => IntegratorKind::Path,
            IntegratorArg::Direct => IntegratorKind::Direct,
            IntegratorArg::Bdpt => IntegratorKind::Bdpt,
        };
    }
    if let Some(s) = a.sampler {
        scene.sampler.kind = match s {
            SamplerArg::Sobol => SamplerKind::Sobol,
            SamplerArg::Independent => SamplerKind::Independent,
        };
    }
    if let Some(c) = a.crop {
        scene.film.crop_window = c;
    }
    let mut options = RenderOptions::full(&scene);
    let partial = a.crop.is_some() || a.sample_range.is_some();
    if let Some((s0, s1)) = a.sample_range {
        options.samples = s0..s1;
    }
    options.neumann_layers = a.neumann.map(|k| k + 1).unwrap_or(0);
    options.leaf_layout = match a.bvh {
        BvhArg::Vertices => LeafLayout::Vertices,
        BvhArg::Indexed => LeafLayout::Indexed,
    };
    options.lanes = !a.no_lanes;
    let output = a.output.clone().unwrap_or_else(|| PathBuf::from(&scene.film.filename));
    let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if !matches!(ext.as_str(), "exr" | "png" | "pfm") {
        return Err(Failure::input(format!("{}: unknown output format (use .exr, .png or .pfm)", output.display())));
    }
    if (partial || options.neumann_layers > 0) && ext != "exr" {
        return Err(Failure::input(format!(
            "{}: partial films and Neumann layers need an .exr output",
            output.display()
        )));
    }

    let pool = super::thread_pool(a.threads)?;
    let threads = pool.current_num_threads();
    let bar = Bar::new(options.bounds.height() as u64, a.quiet);
    let (film, stats) = pool.install(|| render::render(&scene, &options, &bar));
    bar.finish();

    let write_err = |e: image::ImageError| Failure::runtime(e.to_string());
    let bounds: PixelBounds = film.bounds();
    if partial {
        let meta = PartialMeta {
            sample_start: options.samples.start,
            sample_end: options.samples.end,
            seed: scene.sampler.seed,
            scene: name.clone(),
        };
        film::write_partial(&output, &film, &meta).map_err(|e| Failure::runtime(e.to_string()))?;
    } else {
        write_outputs(&film, &output, a.exposure, !a.no_png).map_err(write_err)?;
    }
    eprintln!(
        "{name}: {}x{} px, {} spp, {} threads, {:?} maxdepth {} rrdepth {}: {:.2} s render ({:.2} s build, {:.2} s total), {:.3} M samples/s, {:.2} M rays/s ({} rays, {}{}; BVH {}{}) -> {}",
        bounds.width(),
        bounds.height(),
        options.samples.len(),
        threads,
        scene.integrator.kind,
        scene.integrator.max_depth,
        scene.integrator.rr_depth,
        stats.render_time.as_secs_f64(),
        stats.build_time.as_secs_f64(),
        t_start.elapsed().as_secs_f64(),
        stats.samples_per_second() / 1e6,
        stats.rays_per_second() / 1e6,
        stats.rays,
        stats.isa.name(),
        if stats.lanes { ", 8 paths per step" } else { "" },
        human_bytes(stats.accel_bytes),
        if a.bvh == BvhArg::Indexed { ", indexed leaves" } else { "" },
        output.display()
    );
    Ok(())
}

/// `n` bytes as B, KB or MB (decimal).
fn human_bytes(n: usize) -> String {
    match n {
        0..1_000 => format!("{n} B"),
        1_000..1_000_000 => format!("{:.1} KB", n as f64 / 1e3),
        _ => format!("{:.1} MB", n as f64 / 1e6),
    }
}

/// Writes a resolved film to `output` (by extension) with its layers, plus a
/// PNG preview beside an EXR when `png` is set.
pub fn write_outputs(film: &film::Film, output: &Path, exposure: f32, png: bool) -> Result<(), image::ImageError> {
    let main = film.resolve();
    let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext == "exr" {
        let layers: Vec<_> =
            film.layer_names().iter().enumerate().map(|(k, n)| (n.clone(), film.resolve_layer(k))).collect();
        let b = film.bounds();
        image::write_exr(output, &main, &layers, (b.x0, b.y0), film.full_resolution())?;
        if png {
            image::write_png(&output.with_extension("png"), &main, exposure)?;
        }
    } else {
        image::write_image(output, &main, exposure)?;
    }
    Ok(())
}
