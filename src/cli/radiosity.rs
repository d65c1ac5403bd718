//! `eclat radiosity`: mesh, form factors, solve, then image + lit mesh + log.

use super::progress::Bar;
use super::render::{load_scene, write_outputs};
use super::Failure;
use clap::{Args, ValueEnum};
use eclat::radiosity::display::{render_solution, SolutionView};
use eclat::radiosity::export::{write_convergence_log, write_ply};
use eclat::radiosity::form_factor::{FormFactorMethod, FormFactors};
use eclat::radiosity::interpolate::vertex_radiance;
use eclat::radiosity::lit_mesh::LitMesh;
use eclat::radiosity::solve::{solve, SparseRows};
use eclat::radiosity::{RadiosityMesh, RowSource, SolveOptions, Solver, Subdivision};
use eclat::viewer::live::LiveState;
use eclat::viewer::server::ViewerContent;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Solver choice on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SolverArg {
    /// Jacobi iteration (gathering).
    Jacobi,
    /// Gauss–Seidel iteration (gathering).
    GaussSeidel,
    /// Southwell iteration (shooting).
    Southwell,
    /// Progressive refinement (shooting with ambient term, optional over-relaxation).
    Progressive,
}

/// Radiosity method on the command line.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum MethodArg {
    /// Uniform mesh, full form-factor matrix (or rows per shot), a linear solver.
    Classical,
    /// Hanrahan–Salzman–Aupperle hierarchical radiosity: adaptive quadtrees and links.
    Hierarchical,
}

/// Form-factor method on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum FormFactorArg {
    /// Exact point-to-polygon formula with shadow-ray visibility.
    Analytic,
    /// Cohen & Greenberg's hemicube (z-buffer).
    Hemicube,
    /// Gauss–Legendre cubature of the double area integral.
    Quadrature,
}

/// Element size and form-factor flags shared by `radiosity` and `view-factor`.
#[derive(Args, Debug, Clone)]
pub struct MeshArgs {
    /// Target number of elements (area-proportional subdivision).
    #[arg(long, conflicts_with = "max_element_area")]
    pub elements: Option<usize>,
    /// Largest element area (scene units²).
    #[arg(long)]
    pub max_element_area: Option<f32>,
    /// Form-factor method.
    #[arg(long = "form-factor", value_enum, default_value = "analytic")]
    pub form_factor: FormFactorArg,
    /// Shadow rays per element pair (analytic).
    #[arg(long, default_value_t = 8)]
    pub visibility_rays: u32,
    /// Hemicube top-face resolution (hemicube).
    #[arg(long, default_value_t = 256)]
    pub hemicube_res: u32,
    /// Gauss–Legendre points per axis (quadrature).
    #[arg(long, default_value_t = 3)]
    pub quadrature_order: u32,
    /// Seed of the visibility rays.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

impl MeshArgs {
    /// The subdivision these flags ask for (default: 4000 elements).
    pub fn subdivision(&self) -> Result<Subdivision, Failure> {
        match (self.elements, self.max_element_area) {
            (Some(0), _) => Err(Failure::input("--elements must be at least 1")),
            (Some(n), _) => Ok(Subdivision::Elements(n)),
            (None, Some(a)) if a > 0.0 && a.is_finite() => Ok(Subdivision::MaxArea(a)),
            (None, Some(a)) => Err(Failure::input(format!("--max-element-area must be positive, got {a}"))),
            (None, None) => Ok(Subdivision::Elements(4000)),
        }
    }
    /// The form-factor method these flags ask for.
    pub fn method(&self) -> Result<FormFactorMethod, Failure> {
        Ok(match self.form_factor {
            FormFactorArg::Analytic => FormFactorMethod::Analytic { visibility_rays: self.visibility_rays },
            FormFactorArg::Hemicube => {
                if !(8..=4096).contains(&self.hemicube_res) {
                    return Err(Failure::input("--hemicube-res must be in 8..=4096"));
                }
                FormFactorMethod::Hemicube { resolution: self.hemicube_res }
            }
            FormFactorArg::Quadrature => {
                if !(1..=16).contains(&self.quadrature_order) {
                    return Err(Failure::input("--quadrature-order must be in 1..=16"));
                }
                FormFactorMethod::Quadrature { order: self.quadrature_order }
            }
        })
    }
}

/// Arguments of `eclat radiosity`.
#[derive(Args, Debug)]
pub struct RadiosityArgs {
    /// A pbrt-v4 scene file, or a built-in scene name (default: cornell-box).
    pub scene: Option<String>,
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// Classical (uniform mesh, matrix) or hierarchical radiosity.
    #[arg(long, value_enum, default_value = "classical")]
    pub method: MethodArg,
    /// Hierarchical: refine links whose estimated radiance error exceeds this
    /// fraction of the scene's mean radiance.
    #[arg(long, default_value_t = 0.01)]
    pub bf_epsilon: f32,
    /// Hierarchical: do not subdivide elements of this area or less (scene
    /// units²; default: 1e-5 × the squared scene diagonal).
    #[arg(long)]
    pub min_area: Option<f32>,
    /// Hierarchical: also refine on Hanrahan's plain B·F product (more links).
    #[arg(long)]
    pub bf_plain: bool,
    /// Hierarchical: cluster the patches in a volume hierarchy and start
    /// from one root self-link (initial linking ~ s log s, not s²).
    #[arg(long)]
    pub clustering: bool,
    /// Linear solver.
    #[arg(long, value_enum, default_value = "progressive")]
    pub solver: SolverArg,
    /// Stop when the residual (unshot) power falls below this fraction of the emitted power.
    #[arg(long, default_value_t = 1e-3)]
    pub tolerance: f64,
    /// Iteration cap (sweeps for gathering, shots for shooting).
    #[arg(long)]
    pub max_iterations: Option<usize>,
    /// Over-relaxation factor for progressive refinement (1 = none, up to 2).
    #[arg(long, default_value_t = 1.0)]
    pub overrelax: f32,
    /// Largest form-factor matrix to store, in MiB; above it shooting computes rows on the fly.
    #[arg(long, default_value_t = 4096)]
    pub matrix_memory: usize,
    /// Keep the computed form factors as they are instead of enforcing reciprocity
    /// (by default each pair's two estimates of A_i F_ij are averaged).
    #[arg(long)]
    pub no_symmetrize: bool,
    /// Output image (.exr + .png preview, .png or .pfm); default: <scene film name>-radiosity.exr.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Image size, e.g. 512x512 (overrides the film).
    #[arg(long, value_parser = super::render::parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    /// Camera samples per pixel for the image (antialiasing only).
    #[arg(long, default_value_t = 4)]
    pub spp: u32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write the lit mesh (per-vertex radiance) as PLY.
    #[arg(long)]
    pub ply: Option<PathBuf>,
    /// Write the PLY as ASCII instead of binary.
    #[arg(long)]
    pub ply_ascii: bool,
    /// Convergence log (JSON); default: beside the image, `.json`.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Write an image every K iterations (shots or sweeps) beside the output.
    #[arg(long, value_name = "K")]
    pub snapshot_every: Option<usize>,
    /// Show raw elements instead of smooth (Gouraud) vertex interpolation.
    #[arg(long)]
    pub flat: bool,
    /// Exposure in stops for PNG output.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Lit-mesh outputs: glTF, static viewer, live browser viewer.
    #[command(flatten)]
    pub lit: super::view::LitArgs,
    /// Do not write the image (nor the log unless --log is given).
    #[arg(long)]
    pub no_image: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

fn solver_of(s: SolverArg) -> Solver {
    match s {
        SolverArg::Jacobi => Solver::Jacobi,
        SolverArg::GaussSeidel => Solver::GaussSeidel,
        SolverArg::Southwell => Solver::Southwell,
        SolverArg::Progressive => Solver::Progressive,
    }
}

/// Runs `eclat radiosity`.
pub fn run(a: RadiosityArgs) -> Result<(), Failure> {
    let t_start = Instant::now();
    let (scene, name) = load_scene(a.scene.as_deref())?;
    // Classical radiosity meshes world-space triangles: instances become
    // copies. The hierarchical solver keeps them (shared object BVHs).
    let flatten = !scene.instances.is_empty() && a.method != MethodArg::Hierarchical;
    let mut scene = if flatten { scene.flatten_instances() } else { scene };
    if let Some((w, h)) = a.resolution {
        scene.film.xresolution = w;
        scene.film.yresolution = h;
    }
    if a.spp == 0 {
        return Err(Failure::input("--spp must be at least 1"));
    }
    if a.tolerance.is_nan() || a.tolerance <= 0.0 {
        return Err(Failure::input("--tolerance must be positive"));
    }
    if a.overrelax.is_nan() || a.overrelax <= 0.0 || a.overrelax >= 2.0 {
        return Err(Failure::input("--overrelax must be in (0, 2)"));
    }
    let subdivision = a.mesh.subdivision()?;
    let method = a.mesh.method()?;
    let solver = solver_of(a.solver);
    let output = a.output.clone().unwrap_or_else(|| {
        let stem =
            Path::new(&scene.film.filename).file_stem().and_then(|s| s.to_str()).unwrap_or("radiosity").to_string();
        PathBuf::from(format!("{stem}-radiosity.exr"))
    });
    let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if !matches!(ext.as_str(), "exr" | "png" | "pfm") {
        return Err(Failure::input(format!("{}: unknown output format (use .exr, .png or .pfm)", output.display())));
    }
    let log_path = a.log.clone().unwrap_or_else(|| output.with_extension("json"));
    if a.method == MethodArg::Hierarchical {
        return super::radiosity_hierarchical::run(&a, &scene, &name, &output, &log_path, t_start);
    }

    let pool = super::thread_pool(a.threads)?;
    pool.install(|| -> Result<(), Failure> {
        let t0 = Instant::now();
        let mesh = RadiosityMesh::build(&scene, subdivision).map_err(|e| Failure::input(e.to_string()))?;
        for w in &mesh.warnings {
            eprintln!("warning: {w}");
        }
        if mesh.patches.iter().all(|p| p.emission.is_black()) {
            eprintln!("warning: scene has no emitters: the radiosity solution is black");
        }
        let n = mesh.len();
        let mesh_time = t0.elapsed().as_secs_f64();
        eprintln!("{name}: {} patches, {n} elements ({:.2} s)", mesh.patches.len(), mesh_time);

        // Live viewer, up while form factors are computed: the mesh lit by its
        // emitters, then updates while the solver runs.
        let mut live: Option<(Arc<LiveState>, eclat::viewer::server::ViewerServer, LitMesh)> = None;
        if a.lit.serve {
            let e: Vec<eclat::spectrum::Rgb> = (0..n).map(|i| mesh.emission(i)).collect();
            let v = vertex_radiance(&mesh, &e);
            let lit = LitMesh::from_solution(&scene, &mesh, &e, &v).map_err(|m| Failure::runtime(format!("lit mesh: {m}")))?;
            let glb = eclat::radiosity::glb::glb_bytes(&lit).map_err(Failure::runtime)?;
            let state = Arc::new(LiveState::new(solver.name(), n, &v, &lit.triangle_radiance()));
            let server = super::view::serve(&a.lit.addr(), ViewerContent { glb: Arc::new(glb), live: Some(state.clone()) })?;
            live = Some((state, server, lit));
        }
        let t1 = Instant::now();
        let ff = FormFactors::new(&mesh, method, a.mesh.seed);
        let dense_bytes = (n as f64) * (n as f64) * 8.0;
        let store = !solver.is_shooting() || dense_bytes <= a.matrix_memory as f64 * 1048576.0;
        if !solver.is_shooting() && dense_bytes > a.matrix_memory as f64 * 1048576.0 {
            eprintln!(
                "warning: the form-factor matrix may need up to {:.0} MiB (above --matrix-memory {}); gathering needs it stored",
                dense_bytes / 1048576.0,
                a.matrix_memory
            );
        }
        let stored = if store {
            let bar = Bar::new(n as u64, a.quiet);
            let mut m = SparseRows::from_source_with_progress(&ff, &|k| eclat::render::Progress::advance(&bar, k));
            bar.finish();
            if !a.no_symmetrize {
                let area: Vec<f32> = mesh.elements.iter().map(|e| e.area).collect();
                m.symmetrize(&area);
            }
            Some(m)
        } else {
            None
        };
        let ff_time = t1.elapsed().as_secs_f64();
        if let Some(m) = &stored {
            eprintln!("form factors ({:?}): {:.2} s, {} non-zeros, {:.1} MiB", method, ff_time, m.entries.len(), m.memory_bytes() as f64 / 1048576.0);
        } else {
            eprintln!("form factors ({:?}): computed per shot (matrix too large to store)", method);
        }
        let rows: &dyn RowSource = match &stored {
            Some(m) => m,
            None => &ff,
        };

        let opts = SolveOptions {
            solver,
            tolerance: a.tolerance,
            max_iterations: a.max_iterations.unwrap_or(if solver.is_shooting() { 100 * n.max(1) } else { 10_000 }),
            overrelaxation: a.overrelax,
        };
        let live_state = live.as_ref().map(|(s, _, lit)| (s.clone(), lit));
        let mut last_publish = Instant::now();
        let t2 = Instant::now();
        let mut view_cache: Option<SolutionView> = None;
        let mut snapshot_err: Option<Failure> = None;
        let snapshot_every = a.snapshot_every.filter(|&k| k > 0);
        let mut observer = |it: usize, sol: &eclat::radiosity::Solution| {
            if let Some((state, lit)) = &live_state {
                if last_publish.elapsed().as_secs_f64() >= 0.1 {
                    let v = vertex_radiance(&mesh, &sol.radiance);
                    let t = lit.per_triangle(&sol.radiance);
                    let r = sol.log.last().map(|r| r.residual).unwrap_or(1.0);
                    state.publish(it, Some(r), t2.elapsed().as_secs_f64(), false, &v, &t);
                    last_publish = Instant::now();
                }
            }
            let Some(k) = snapshot_every else { return };
            if !it.is_multiple_of(k) || snapshot_err.is_some() {
                return;
            }
            let b = sol.display_radiance(&mesh, solver == Solver::Progressive);
            let v = vertex_radiance(&mesh, &b);
            let view = match view_cache.take() {
                Some(mut old) => {
                    old.set_radiance(&b, &v);
                    old
                }
                None => SolutionView::new(&mesh, &b, &v),
            };
            let film = render_solution(&scene, &view, a.flat, 1);
            let stem = output.file_stem().and_then(|s| s.to_str()).unwrap_or("radiosity");
            let snap = output.with_file_name(format!("{stem}-{it:06}.png"));
            if let Err(e) = eclat::image::write_png(&snap, &film.resolve(), a.exposure) {
                snapshot_err = Some(Failure::runtime(e.to_string()));
            }
            view_cache = Some(view);
        };
        let sol = solve(&mesh, rows, &opts, &mut observer);
        if let Some(e) = snapshot_err {
            return Err(e);
        }
        let solve_time = t2.elapsed().as_secs_f64();
        let last = sol.log.last().map(|r| r.residual).unwrap_or(0.0);
        eprintln!(
            "solve ({}): {} iterations, residual {:.3e}, {:.2} s{}",
            solver.name(),
            sol.log.len(),
            last,
            solve_time,
            if sol.converged { "" } else { " (NOT converged: iteration cap)" }
        );

        let t3 = Instant::now();
        let b = sol.display_radiance(&mesh, false);
        let v = vertex_radiance(&mesh, &b);
        let view = SolutionView::new(&mesh, &b, &v);
        if let Some((state, lit)) = &live_state {
            let t = lit.per_triangle(&b);
            state.publish(sol.log.len(), Some(last), solve_time, true, &v, &t);
        }
        if !a.no_image {
            let film = render_solution(&scene, &view, a.flat, a.spp);
            write_outputs(&film, &output, a.exposure, true).map_err(|e| Failure::runtime(e.to_string()))?;
        }
        if a.lit.glb.is_some() || a.lit.html.is_some() {
            let lit = LitMesh::from_solution(&scene, &mesh, &b, &v).map_err(|m| Failure::runtime(format!("lit mesh: {m}")))?;
            a.lit.write(&lit)?;
        }
        if let Some(p) = &a.ply {
            write_ply(p, &mesh, &v, !a.ply_ascii).map_err(|e| Failure::runtime(e.to_string()))?;
        }
        let meta = serde_json::json!({
            "scene": name,
            "elements": n,
            "patches": mesh.patches.len(),
            "solver": solver.name(),
            "form_factor": format!("{:?}", method),
            "tolerance": a.tolerance,
            "converged": sol.converged,
            "mesh_seconds": mesh_time,
            "form_factor_seconds": ff_time,
            "solve_seconds": solve_time,
        });
        if !a.no_image || a.log.is_some() {
            write_convergence_log(&log_path, &sol.log, meta).map_err(|e| Failure::runtime(e.to_string()))?;
        }
        eprintln!(
            "{name}: radiosity {n} elements: {:.2} s total ({:.2} s image) -> {}{}, log {}",
            t_start.elapsed().as_secs_f64(),
            t3.elapsed().as_secs_f64(),
            if a.no_image { "no image".to_string() } else { output.display().to_string() },
            a.ply.as_ref().map(|p| format!(", mesh {}", p.display())).unwrap_or_default(),
            if a.no_image && a.log.is_none() { "none".to_string() } else { log_path.display().to_string() }
        );
        if let Some((_, server, _)) = live {
            eprintln!("viewer: solve finished; still serving {}", server.url());
            server.wait();
        }
        Ok(())
    })
}
