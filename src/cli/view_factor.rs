//! `eclat view-factor`: shape-to-shape configuration factors with visibility,
//! for thermal engineers, with reciprocity and row-sum diagnostics.

use super::radiosity::MeshArgs;
use super::render::load_scene;
use super::Failure;
use clap::Args;
use eclat::radiosity::form_factor::FormFactors;
use eclat::radiosity::{RadiosityMesh, RowSource};
use rayon::prelude::*;

/// Arguments of `eclat view-factor`.
#[derive(Args, Debug)]
pub struct ViewFactorArgs {
    /// A pbrt-v4 scene file, or a built-in scene name.
    pub scene: String,
    /// Only these shapes (file order, from 0), e.g. 0,3,5.
    #[arg(long, value_delimiter = ',')]
    pub shapes: Option<Vec<usize>>,
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Shape-level factors of `shapes` (indices into the scene), returned as
/// `(areas, matrix over the selected shapes, row sums over all shapes)`.
pub fn shape_factors(
    mesh: &RadiosityMesh,
    rows: &dyn RowSource,
    n_shapes: usize,
    shapes: &[usize],
) -> (Vec<f64>, Vec<Vec<f64>>, Vec<f64>) {
    let shape_of: Vec<usize> = mesh.elements.iter().map(|e| mesh.patches[e.patch as usize].shape as usize).collect();
    let mut area = vec![0.0f64; n_shapes];
    for (e, &s) in mesh.elements.iter().zip(&shape_of) {
        area[s] += e.area as f64;
    }
    let per_shape: Vec<Vec<f64>> = shapes
        .par_iter()
        .map(|&s| {
            let mut acc = vec![0.0f64; n_shapes];
            let mut row = Vec::new();
            for (i, e) in mesh.elements.iter().enumerate() {
                if shape_of[i] != s {
                    continue;
                }
                rows.row(i, &mut row);
                for &(j, f) in &row {
                    acc[shape_of[j as usize]] += e.area as f64 * f as f64;
                }
            }
            let a = area[s].max(f64::MIN_POSITIVE);
            acc.iter_mut().for_each(|v| *v /= a);
            acc
        })
        .collect();
    let matrix = per_shape.iter().map(|r| shapes.iter().map(|&t| r[t]).collect()).collect();
    let sums = per_shape.iter().map(|r| r.iter().sum()).collect();
    (shapes.iter().map(|&s| area[s]).collect(), matrix, sums)
}

/// Runs `eclat view-factor`.
pub fn run(a: ViewFactorArgs) -> Result<(), Failure> {
    let (scene, _name) = load_scene(Some(&a.scene))?;
    // Shape numbers count instanced copies after the scene's own shapes.
    let scene = if scene.instances.is_empty() { scene } else { scene.flatten_instances() };
    let n_shapes = scene.shapes.len();
    let shapes: Vec<usize> = a.shapes.clone().unwrap_or_else(|| (0..n_shapes).collect());
    if let Some(&bad) = shapes.iter().find(|&&s| s >= n_shapes) {
        return Err(Failure::input(format!(
            "--shapes: shape {bad} does not exist (the scene has {n_shapes} shapes, 0..{})",
            n_shapes.saturating_sub(1)
        )));
    }
    let subdivision = a.mesh.subdivision()?;
    let method = a.mesh.method()?;
    let pool = super::thread_pool(a.threads)?;
    let (areas, matrix, sums) = pool.install(|| -> Result<_, Failure> {
        let mesh = RadiosityMesh::build(&scene, subdivision).map_err(|e| Failure::input(e.to_string()))?;
        let ff = FormFactors::new(&mesh, method, a.mesh.seed);
        Ok(shape_factors(&mesh, &ff, n_shapes, &shapes))
    })?;
    let material = |s: usize| scene.materials.get(scene.shapes[s].material).map(|m| m.name.clone()).unwrap_or_default();
    // Reciprocity: A_i F_ij = A_j F_ji, relative to the larger side.
    let mut recip = 0.0f64;
    for i in 0..shapes.len() {
        for j in 0..shapes.len() {
            let (x, y) = (areas[i] * matrix[i][j], areas[j] * matrix[j][i]);
            if x.max(y) > 1e-9 {
                recip = recip.max((x - y).abs() / x.max(y));
            }
        }
    }
    if a.json {
        let shapes_json: Vec<_> = shapes
            .iter()
            .zip(&areas)
            .map(|(&s, &ar)| serde_json::json!({ "index": s, "material": material(s), "area": ar }))
            .collect();
        let out = serde_json::json!({
            "shapes": shapes_json,
            "matrix": matrix,
            "row_sums": sums,
            "max_reciprocity_error": recip,
            "method": format!("{method:?}"),
        });
        println!("{out}");
        return Ok(());
    }
    println!("view factors ({method:?}): F[i][j] = fraction of the energy leaving shape i that reaches shape j");
    for (&s, &ar) in shapes.iter().zip(&areas) {
        println!("  shape {s:>3}  {:<20} area {ar:.6}", material(s));
    }
    print!("{:>9}", "i \\ j");
    for &t in &shapes {
        print!(" {t:>9}");
    }
    println!(" {:>9}", "sum(all)");
    for (r, &s) in shapes.iter().enumerate() {
        print!("{s:>9}");
        for v in &matrix[r] {
            print!(" {v:>9.6}");
        }
        println!(" {:>9.6}", sums[r]);
    }
    println!("max reciprocity error |AiFij - AjFji| / max: {recip:.3e}; row sums are 1 in a closed enclosure");
    Ok(())
}
