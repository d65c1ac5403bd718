//! Subcommands and exit-code policy: 0 ok, 1 runtime failure, 2 bad input/usage.

mod compare;
mod convert;
mod export;
mod info;
mod merge;
mod progress;
mod radiosity;
mod radiosity_hierarchical;
mod render;
mod render_baked;
mod view;
mod view_factor;

use clap::{Parser, Subcommand};

/// Eclat: physically based global illumination (path tracing; radiosity to come).
#[derive(Parser, Debug)]
#[command(name = "eclat", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a pbrt-v4 scene (or a built-in one) with a Monte-Carlo integrator.
    Render(render::RenderArgs),
    /// Combine partial films (crop tiles, sample ranges) into one image.
    Merge(merge::MergeArgs),
    /// Convert an image between formats (tone-maps linear EXR/PFM to PNG).
    Convert(convert::ConvertArgs),
    /// Compare an image with a reference: per-channel means and relative MSE.
    Compare(compare::CompareArgs),
    /// Solve diffuse interreflection by radiosity; write image, lit mesh and log.
    Radiosity(radiosity::RadiosityArgs),
    /// Shape-to-shape view (configuration) factors with visibility.
    ViewFactor(view_factor::ViewFactorArgs),
    /// Convert a saved radiosity solution (.glb) to glTF, PLY or the static browser viewer.
    Export(export::ExportArgs),
    /// Walk through a radiosity solution in the browser (a .glb, or a scene solved live).
    View(view::ViewArgs),
    /// Describe a scene: shapes, triangles, materials, lights, camera, settings, warnings.
    Info(info::InfoArgs),
}

/// A failure with the exit code it maps to.
pub struct Failure {
    /// 1 = runtime failure, 2 = bad input.
    pub code: i32,
    /// One-line message.
    pub message: String,
}

/// The rayon pool for `--threads` (all cores when `None` or 0).
pub fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool, Failure> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Failure::runtime(format!("cannot start threads: {e}")))
}

impl Failure {
    /// Bad input or usage (exit 2).
    pub fn input(message: impl Into<String>) -> Failure {
        Failure { code: 2, message: message.into() }
    }
    /// Runtime failure (exit 1).
    pub fn runtime(message: impl Into<String>) -> Failure {
        Failure { code: 1, message: message.into() }
    }
}

/// Parses the command line, runs the subcommand, returns the exit code.
pub fn run() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    let result = match cli.command {
        Command::Render(a) => render::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Convert(a) => convert::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Radiosity(a) => radiosity::run(a),
        Command::ViewFactor(a) => view_factor::run(a),
        Command::Info(a) => info::run(a),
        Command::Export(a) => export::run(a),
        Command::View(a) => view::run(a),
    };
    match result {
        Ok(()) => 0,
        Err(f) => {
            eprintln!("error: {}", f.message);
            f.code
        }
    }
}
