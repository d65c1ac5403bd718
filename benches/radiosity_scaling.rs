//! Radiosity cost versus element count on the built-in Cornell box, for
//! each form-factor method: form-factor time, matrix memory, solve time.
//!
//! `cargo bench --bench radiosity_scaling` prints a Markdown table. Up to
//! `ECLAT_BENCH_FULL` elements (default 8000) the whole matrix is computed,
//! stored and solved (Gauss–Seidel, tolerance 1e-3); above it, up to
//! `ECLAT_BENCH_MAX` (default 100000), rows are timed on a sample of
//! elements and the full-matrix time is extrapolated (marked "est.").

use eclat::radiosity::form_factor::{FormFactorMethod, FormFactors};
use eclat::radiosity::solve::{solve, SparseRows};
use eclat::radiosity::{RadiosityMesh, RowSource, SolveOptions, Solver, Subdivision};
use rayon::prelude::*;
use std::time::Instant;

fn env(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn main() {
    // `cargo bench` passes `--bench`; ignore arguments.
    let full_max = env("ECLAT_BENCH_FULL", 8000);
    let max = env("ECLAT_BENCH_MAX", 100_000);
    let scene = eclat::scene::builtin("cornell-box").expect("built-in").expect("loads");
    let methods = [
        ("analytic (8 vis. rays)", FormFactorMethod::Analytic { visibility_rays: 8 }),
        ("hemicube (res 128)", FormFactorMethod::Hemicube { resolution: 128 }),
        ("quadrature (order 2)", FormFactorMethod::Quadrature { order: 2 }),
    ];
    println!("threads: {}", rayon::current_num_threads());
    println!("| elements | method | form factors | non-zeros | matrix memory | solve (Gauss–Seidel, 1e-3) |");
    println!("|---:|---|---:|---:|---:|---:|");
    for n in [1000usize, 2000, 4000, 8000, 16000, 32000, 100_000].into_iter().filter(|&n| n <= max) {
        let mesh = RadiosityMesh::build(&scene, Subdivision::Elements(n)).expect("mesh");
        let m = mesh.len();
        for (name, method) in methods {
            let ff = FormFactors::new(&mesh, method, 0);
            if m <= full_max {
                let t0 = Instant::now();
                let mut rows = SparseRows::from_source(&ff);
                rows.symmetrize(&mesh.elements.iter().map(|e| e.area).collect::<Vec<_>>());
                let t_ff = t0.elapsed().as_secs_f64();
                let t1 = Instant::now();
                let opts = SolveOptions {
                    solver: Solver::GaussSeidel,
                    tolerance: 1e-3,
                    max_iterations: 10_000,
                    overrelaxation: 1.0,
                };
                let sol = solve(&mesh, &rows, &opts, &mut |_, _| {});
                let t_solve = t1.elapsed().as_secs_f64();
                println!(
                    "| {m} | {name} | {t_ff:.2} s | {} | {:.1} MiB | {t_solve:.3} s ({} sweeps) |",
                    rows.entries.len(),
                    rows.memory_bytes() as f64 / 1048576.0,
                    sol.log.len()
                );
            } else {
                // Time a deterministic sample of rows, in parallel like the real thing.
                let k = 64.min(m);
                let t0 = Instant::now();
                let nnz: usize = (0..k)
                    .into_par_iter()
                    .map_init(Vec::new, |buf, s| {
                        ff.row(s * m / k, buf);
                        buf.len()
                    })
                    .sum();
                let per_row = t0.elapsed().as_secs_f64() / k as f64;
                let est_nnz = nnz as f64 / k as f64 * m as f64;
                println!(
                    "| {m} | {name} | {:.0} s (est.) | {:.2e} (est.) | {:.0} MiB (est.) | — (shooting computes rows on the fly) |",
                    per_row * m as f64,
                    est_nnz,
                    est_nnz * 8.0 / 1048576.0
                );
            }
        }
    }
}
