//! Linear solvers for `B = E + ρ F B`: gathering (Jacobi, Gauss–Seidel) and
//! shooting (Southwell, progressive refinement with ambient term and
//! over-relaxation, Cohen et al. 1988).
//!
//! All solvers track the same convergence measure — the power of the
//! residual `r = E + ρFB − B` (for shooting: the unshot power), relative to
//! the emitted power — so their stopping tolerances mean the same thing and
//! they converge to the same `B`.

use super::RadiosityMesh;
use crate::spectrum::Rgb;
use std::time::Instant;

/// Access to form-factor rows: `Fᵢⱼ` for all `j` with `Fᵢⱼ > 0`.
///
/// Implemented by a stored sparse matrix and by on-the-fly computation
/// (shooting needs only the shooter's row, so huge meshes need no matrix).
pub trait RowSource: Sync {
    /// Number of elements.
    fn len(&self) -> usize;
    /// True when there are no elements.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Clears `out` and fills it with the non-zero `(j, Fᵢⱼ)` of row `i`.
    fn row(&self, i: usize, out: &mut Vec<(u32, f32)>);
}

/// Which linear solver to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Solver {
    /// Jacobi iteration (gathering, all elements from the previous sweep).
    Jacobi,
    /// Gauss–Seidel iteration (gathering, in place).
    GaussSeidel,
    /// Southwell iteration (shooting the element with the most unshot power).
    Southwell,
    /// Progressive refinement: Southwell + ambient display term + optional over-relaxation.
    Progressive,
}

impl Solver {
    /// True for the shooting solvers (they need only one row at a time).
    pub fn is_shooting(&self) -> bool {
        matches!(self, Solver::Southwell | Solver::Progressive)
    }
    /// Command-line name.
    pub fn name(&self) -> &'static str {
        match self {
            Solver::Jacobi => "jacobi",
            Solver::GaussSeidel => "gauss-seidel",
            Solver::Southwell => "southwell",
            Solver::Progressive => "progressive",
        }
    }
}

/// Solver settings.
#[derive(Clone, Copy, Debug)]
pub struct SolveOptions {
    /// Algorithm.
    pub solver: Solver,
    /// Stop when residual (unshot) power / emitted power falls below this.
    pub tolerance: f64,
    /// Iteration cap: sweeps for gathering, shots for shooting.
    pub max_iterations: usize,
    /// Over-relaxation factor ω for progressive refinement (1 = none; 1–2 overshoots).
    pub overrelaxation: f32,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions { solver: Solver::Progressive, tolerance: 1e-3, max_iterations: usize::MAX, overrelaxation: 1.0 }
    }
}

/// One line of the convergence log.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct ConvergenceRecord {
    /// Sweep (gathering) or shot (shooting) number, from 1.
    pub iteration: usize,
    /// Residual / unshot power relative to the emitted power.
    pub residual: f64,
    /// Seconds since the solve started.
    pub time: f64,
}

/// A radiosity solution: per-element radiance `B/π`.
#[derive(Clone, Debug)]
pub struct Solution {
    /// Element radiance (linear RGB, W·sr⁻¹·m⁻²).
    pub radiance: Vec<Rgb>,
    /// Unshot radiance still to distribute (zero for converged gathering).
    pub unshot: Vec<Rgb>,
    /// Convergence history.
    pub log: Vec<ConvergenceRecord>,
    /// True when the tolerance was reached.
    pub converged: bool,
}

impl Solution {
    /// Radiance for display: for progressive refinement, adds Cohen's ambient
    /// term `ρᵢ · A` (the unshot energy spread uniformly, with an estimate of
    /// its interreflection), which makes early images look right on average.
    pub fn display_radiance(&self, mesh: &RadiosityMesh, ambient: bool) -> Vec<Rgb> {
        if !ambient {
            return self.radiance.clone();
        }
        let total_area: f64 = mesh.elements.iter().map(|e| e.area as f64).sum();
        let mut unshot = [0.0f64; 3];
        let mut rho_avg = [0.0f64; 3];
        for (i, e) in mesh.elements.iter().enumerate() {
            let a = e.area as f64;
            let u = self.unshot[i].to_array();
            let r = mesh.reflectance(i).to_array();
            for c in 0..3 {
                unshot[c] += u[c] as f64 * a;
                rho_avg[c] += r[c] as f64 * a;
            }
        }
        let amb: Vec<f32> = (0..3)
            .map(|c| {
                let ra = rho_avg[c] / total_area;
                (unshot[c] / total_area / (1.0 - ra).max(1e-3)) as f32
            })
            .collect();
        let amb = Rgb::new(amb[0], amb[1], amb[2]);
        self.radiance.iter().enumerate().map(|(i, b)| *b + mesh.reflectance(i) * amb).collect()
    }
}

/// Power-weighted size of a residual vector (channel average × area).
fn residual_power(mesh: &RadiosityMesh, r: &[Rgb]) -> f64 {
    mesh.elements.iter().zip(r).map(|(e, v)| (v.r.abs() + v.g.abs() + v.b.abs()) as f64 / 3.0 * e.area as f64).sum()
}

/// Called with the current solution every iteration (snapshots, live display).
pub type Observer<'a> = dyn FnMut(usize, &Solution) + 'a;

/// Solves `B = E + ρ F B` on `mesh` with form factors from `rows`.
///
/// `observer` is called after every iteration (sweep or shot).
pub fn solve(mesh: &RadiosityMesh, rows: &dyn RowSource, opts: &SolveOptions, observer: &mut Observer) -> Solution {
    let n = mesh.len();
    let emission: Vec<Rgb> = (0..n).map(|i| mesh.emission(i)).collect();
    let rho: Vec<Rgb> = (0..n).map(|i| mesh.reflectance(i)).collect();
    let emitted = residual_power(mesh, &emission);
    let t0 = Instant::now();
    let mut sol = Solution { radiance: emission.clone(), unshot: emission.clone(), log: Vec::new(), converged: false };
    if emitted <= 0.0 || n == 0 {
        sol.converged = true;
        sol.unshot = vec![Rgb::ZERO; n];
        return sol;
    }
    let mut row = Vec::new();
    match opts.solver {
        Solver::Jacobi | Solver::GaussSeidel => {
            // One read of each row per sweep: it gives both the gather from
            // the iterate entering the sweep (hence that iterate's exact
            // residual r = E + ρFB − B) and, for Gauss–Seidel, the gather from
            // the values already updated in this sweep. The logged residual is
            // that of the iterate entering the sweep; the returned one, a sweep
            // further, is at least as converged (the iteration contracts).
            let gauss_seidel = opts.solver == Solver::GaussSeidel;
            let mut prev = sol.radiance.clone();
            for it in 1..=opts.max_iterations {
                for i in 0..n {
                    rows.row(i, &mut row);
                    let (mut g_prev, mut g_cur) = (Rgb::ZERO, Rgb::ZERO);
                    for &(j, f) in &row {
                        g_prev += prev[j as usize] * f;
                        if gauss_seidel {
                            g_cur += sol.radiance[j as usize] * f;
                        }
                    }
                    sol.unshot[i] = emission[i] + rho[i] * g_prev - prev[i];
                    sol.radiance[i] = emission[i] + rho[i] * if gauss_seidel { g_cur } else { g_prev };
                }
                prev.copy_from_slice(&sol.radiance);
                let rel = residual_power(mesh, &sol.unshot) / emitted;
                sol.log.push(ConvergenceRecord { iteration: it, residual: rel, time: t0.elapsed().as_secs_f64() });
                observer(it, &sol);
                if rel < opts.tolerance {
                    sol.converged = true;
                    break;
                }
            }
        }
        Solver::Southwell | Solver::Progressive => {
            let omega = if opts.solver == Solver::Progressive { opts.overrelaxation } else { 1.0 };
            let area: Vec<f32> = mesh.elements.iter().map(|e| e.area).collect();
            for it in 1..=opts.max_iterations {
                // Shooter: the element with the most unshot power.
                let (i, _) = sol
                    .unshot
                    .iter()
                    .zip(&area)
                    .map(|(u, a)| (u.r.abs() + u.g.abs() + u.b.abs()) * a)
                    .enumerate()
                    .fold((0usize, -1.0f32), |best, (k, p)| if p > best.1 { (k, p) } else { best });
                let shot = sol.unshot[i] * omega;
                rows.row(i, &mut row);
                // Reciprocity: F_ji = F_ij A_i / A_j.
                for &(j, f) in &row {
                    let j = j as usize;
                    let d = rho[j] * shot * (f * area[i] / area[j]);
                    sol.radiance[j] += d;
                    sol.unshot[j] += d;
                }
                // Over-relaxation leaves (1-ω) of the shooter's residual; its B
                // (which already includes its unshot part) is unchanged.
                sol.unshot[i] *= 1.0 - omega;
                // Exact total: O(n), no more than the shot itself.
                let rel = residual_power(mesh, &sol.unshot) / emitted;
                sol.log.push(ConvergenceRecord { iteration: it, residual: rel, time: t0.elapsed().as_secs_f64() });
                observer(it, &sol);
                if rel < opts.tolerance {
                    sol.converged = true;
                    break;
                }
            }
            sol.unshot.iter_mut().for_each(|u| {
                if !u.is_finite() {
                    *u = Rgb::ZERO
                }
            });
        }
    }
    sol
}

/// A stored sparse form-factor matrix (CSR), for gathering solvers and for
/// shooting when it fits in memory.
#[derive(Clone, Debug, Default)]
pub struct SparseRows {
    /// Start of each row in `entries` (len = n + 1).
    pub offsets: Vec<usize>,
    /// `(j, Fᵢⱼ)` of all rows.
    pub entries: Vec<(u32, f32)>,
}

impl SparseRows {
    /// Stores every row of `source` (rows computed in parallel).
    pub fn from_source(source: &dyn RowSource) -> SparseRows {
        Self::from_source_with_progress(source, &|_| {})
    }

    /// Like [`SparseRows::from_source`], calling `progress(k)` as rows finish.
    pub fn from_source_with_progress(source: &dyn RowSource, progress: &(dyn Fn(u64) + Sync)) -> SparseRows {
        use rayon::prelude::*;
        let rows: Vec<Vec<(u32, f32)>> = (0..source.len())
            .into_par_iter()
            .map_init(Vec::new, |buf, i| {
                source.row(i, buf);
                progress(1);
                buf.clone()
            })
            .collect();
        let mut offsets = Vec::with_capacity(rows.len() + 1);
        offsets.push(0);
        let mut entries = Vec::with_capacity(rows.iter().map(|r| r.len()).sum());
        for r in rows {
            entries.extend_from_slice(&r);
            offsets.push(entries.len());
        }
        SparseRows { offsets, entries }
    }

    /// Bytes used by the stored matrix.
    pub fn memory_bytes(&self) -> usize {
        self.offsets.len() * std::mem::size_of::<usize>() + self.entries.len() * std::mem::size_of::<(u32, f32)>()
    }

    /// Row sum `Σⱼ Fᵢⱼ` (1 in a closed enclosure).
    pub fn row_sum(&self, i: usize) -> f64 {
        self.entries[self.offsets[i]..self.offsets[i + 1]].iter().map(|e| e.1 as f64).sum()
    }
}

impl RowSource for SparseRows {
    fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
    fn row(&self, i: usize, out: &mut Vec<(u32, f32)>) {
        out.clear();
        out.extend_from_slice(&self.entries[self.offsets[i]..self.offsets[i + 1]]);
    }
}

impl SparseRows {
    /// Enforces reciprocity `Aᵢ Fᵢⱼ = Aⱼ Fⱼᵢ` by averaging each pair's two
    /// estimates of the symmetric kernel `Aᵢ Fᵢⱼ`.
    ///
    /// Computed factors violate reciprocity by their integration error; the
    /// average is a better estimate of both, and it makes gathering (which
    /// reads rows) and shooting (which reads rows through reciprocity) solve
    /// exactly the same linear system, so all solvers converge to the same B.
    pub fn symmetrize(&mut self, area: &[f32]) {
        let n = self.len();
        // Transpose: for each column j, the (i, A_i F_ij) entries.
        let mut count = vec![0usize; n + 1];
        for &(j, _) in &self.entries {
            count[j as usize + 1] += 1;
        }
        for k in 0..n {
            count[k + 1] += count[k];
        }
        let mut fill = count.clone();
        let mut t = vec![(0u32, 0.0f64); self.entries.len()];
        for (i, &a) in area.iter().enumerate().take(n) {
            for &(j, f) in &self.entries[self.offsets[i]..self.offsets[i + 1]] {
                t[fill[j as usize]] = (i as u32, a as f64 * f as f64);
                fill[j as usize] += 1;
            }
        }
        // Row i of the symmetric kernel = (row i of G + column i of G) / 2, merged by j.
        let mut offsets = Vec::with_capacity(n + 1);
        let mut entries = Vec::with_capacity(self.entries.len());
        offsets.push(0);
        let mut acc: Vec<(u32, f64)> = Vec::new();
        #[allow(clippy::needless_range_loop)]
        for i in 0..n {
            acc.clear();
            for &(j, f) in &self.entries[self.offsets[i]..self.offsets[i + 1]] {
                acc.push((j, 0.5 * area[i] as f64 * f as f64));
            }
            for &(j, g) in &t[count[i]..count[i + 1]] {
                acc.push((j, 0.5 * g));
            }
            acc.sort_unstable_by_key(|e| e.0);
            let inv = 1.0 / (area[i] as f64).max(f64::MIN_POSITIVE);
            let mut k = 0;
            while k < acc.len() {
                let j = acc[k].0;
                let mut g = 0.0;
                while k < acc.len() && acc[k].0 == j {
                    g += acc[k].1;
                    k += 1;
                }
                if g > 0.0 {
                    entries.push((j, (g * inv) as f32));
                }
            }
            offsets.push(entries.len());
        }
        self.offsets = offsets;
        self.entries = entries;
    }
}
