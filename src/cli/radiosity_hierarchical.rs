//! `eclat radiosity --method hierarchical`: the same outputs as the
//! classical path (image, lit mesh, JSON log, snapshots), from a
//! hierarchical solve.

use super::radiosity::RadiosityArgs;
use super::render::write_outputs;
use super::Failure;
use eclat::radiosity::display::{render_solution, SolutionView};
use eclat::radiosity::export::{write_json, write_ply};
use eclat::radiosity::hierarchical::{
    patch_diagonal, solve_hierarchical_in, HierarchicalOptions, HierarchicalSolution, Occluders, PatchOccluders,
    RefinementRecord, SceneOccluders,
};
use eclat::radiosity::interpolate::vertex_radiance;
use eclat::radiosity::lit_mesh::LitMesh;
use eclat::radiosity::{RadiosityMesh, Subdivision};
use eclat::scene::Scene;
use eclat::viewer::live::LiveState;
use eclat::viewer::server::ViewerContent;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// Runs the hierarchical solver for `eclat radiosity` (arguments already
/// validated by the caller, except the hierarchical ones).
pub fn run(
    a: &RadiosityArgs,
    scene: &Scene,
    name: &str,
    output: &Path,
    log_path: &Path,
    t_start: Instant,
) -> Result<(), Failure> {
    if !(a.bf_epsilon > 0.0 && a.bf_epsilon.is_finite()) {
        return Err(Failure::input(format!("--bf-epsilon must be positive, got {}", a.bf_epsilon)));
    }
    if let Some(m) = a.min_area {
        if !(m > 0.0 && m.is_finite()) {
            return Err(Failure::input(format!("--min-area must be positive, got {m}")));
        }
    }
    let pool = super::thread_pool(a.threads)?;
    pool.install(|| -> Result<(), Failure> {
        let t0 = Instant::now();
        // The patches; their uniform subdivision is not used.
        let patches =
            RadiosityMesh::build(scene, Subdivision::MaxArea(f32::MAX)).map_err(|e| Failure::input(e.to_string()))?;
        for w in &patches.warnings {
            eprintln!("warning: {w}");
        }
        let diag = patch_diagonal(&patches);
        let opts = HierarchicalOptions {
            bf_epsilon: a.bf_epsilon,
            min_area: a.min_area.unwrap_or(1e-5 * diag * diag),
            visibility_rays: a.mesh.visibility_rays,
            tolerance: a.tolerance.min(1e-3),
            max_refinements: a.max_iterations.unwrap_or(64),
            seed: a.mesh.seed,
            bf_plain: a.bf_plain,
            clustering: a.clustering,
        };
        eprintln!(
            "{name}: {} patches; hierarchical{}, bf-epsilon {}, min-area {:.3e}",
            patches.patches.len(),
            if opts.clustering { " with clustering" } else { "" },
            opts.bf_epsilon,
            opts.min_area
        );
        // Live viewer: the patches lit by their emitters, then every
        // refinement pass's mesh (the hierarchy changes shape between passes).
        let mut live = None;
        if a.lit.serve {
            let e: Vec<eclat::spectrum::Rgb> = (0..patches.len()).map(|i| patches.emission(i)).collect();
            let v = vertex_radiance(&patches, &e);
            let lit = LitMesh::from_solution(scene, &patches, &e, &v)
                .map_err(|m| Failure::runtime(format!("lit mesh: {m}")))?;
            let glb = eclat::radiosity::glb::glb_bytes(&lit).map_err(Failure::runtime)?;
            let state =
                Arc::new(LiveState::new("hierarchical", patches.len(), &lit.radiance, &lit.triangle_radiance()));
            let server =
                super::view::serve(&a.lit.addr(), ViewerContent { glb: Arc::new(glb), live: Some(state.clone()) })?;
            live = Some((state, server));
        }
        let live_state = live.as_ref().map(|(s, _)| s.clone());
        let snapshot_every = a.snapshot_every.filter(|&k| k > 0);
        let mut snapshot_err: Option<Failure> = None;
        let mut observer = |rec: &RefinementRecord, sol: &HierarchicalSolution| {
            eprintln!(
                "  pass {:>2}: {:>9} leaves {:>10} links ({} with clusters), {:>3} gather iterations, {:.2} s",
                rec.pass, rec.leaves, rec.links, rec.cluster_links, rec.iterations, rec.time
            );
            if let Some(state) = &live_state {
                let (mesh, b) = sol.leaf_mesh();
                let v = vertex_radiance(&mesh, &b);
                match LitMesh::from_solution(scene, &mesh, &b, &v)
                    .and_then(|lit| Ok((eclat::radiosity::glb::glb_bytes(&lit)?, lit)))
                {
                    Ok((glb, lit)) => state.publish_mesh(
                        glb,
                        mesh.len(),
                        rec.pass,
                        rec.time,
                        false,
                        &lit.radiance,
                        &lit.triangle_radiance(),
                    ),
                    Err(m) => eprintln!("warning: live viewer: pass {}: {m}", rec.pass),
                }
            }
            let Some(k) = snapshot_every else { return };
            if !rec.pass.is_multiple_of(k) || snapshot_err.is_some() {
                return;
            }
            let (mesh, b) = sol.leaf_mesh();
            let v = vertex_radiance(&mesh, &b);
            let film = render_solution(scene, &SolutionView::new(&mesh, &b, &v), a.flat, 1);
            let stem = output.file_stem().and_then(|s| s.to_str()).unwrap_or("radiosity");
            let snap = output.with_file_name(format!("{stem}-pass{:03}.png", rec.pass));
            if let Err(e) = eclat::image::write_png(&snap, &film.resolve(), a.exposure) {
                snapshot_err = Some(Failure::runtime(e.to_string()));
            }
        };
        // Instances are traced through their shared object BVHs, when every
        // surface is an opaque triangle mesh (the patches are the meshes; an
        // exact quadric would shadow its own tessellation).
        let meshes_only = scene
            .shapes
            .iter()
            .chain(scene.objects.iter().flat_map(|o| o.shapes.iter()))
            .all(|s| matches!(s.surface, eclat::scene::Surface::Mesh) && s.is_opaque());
        let occluders: Box<dyn Occluders> = if scene.instances.is_empty() || !meshes_only {
            Box::new(PatchOccluders::new(&patches))
        } else {
            Box::new(SceneOccluders::new(scene))
        };
        let sol = solve_hierarchical_in(&patches, occluders.as_ref(), &opts, &mut observer)
            .map_err(|e| Failure::input(e.to_string()))?;
        if let Some(e) = snapshot_err {
            return Err(e);
        }
        let solve_time = t0.elapsed().as_secs_f64();
        let (mesh, b) = sol.leaf_mesh();
        eprintln!(
            "solve (hierarchical): {} passes, {} leaves, {} links, {} levels, {:.1} MiB solution + {:.1} MiB occluders{}, {:.2} s",
            sol.log.len(),
            mesh.len(),
            sol.links.len(),
            sol.hierarchy.max_level() as u32 + 1,
            sol.memory_bytes() as f64 / 1048576.0,
            occluders.memory_bytes() as f64 / 1048576.0,
            if scene.instances.is_empty() || !meshes_only { "" } else { " (instanced)" },
            solve_time
        );
        let t3 = Instant::now();
        let v = vertex_radiance(&mesh, &b);
        let view = SolutionView::new(&mesh, &b, &v);
        if !a.no_image {
            let film = render_solution(scene, &view, a.flat, a.spp);
            write_outputs(&film, output, a.exposure, true).map_err(|e| Failure::runtime(e.to_string()))?;
        }
        let lit = if a.lit.glb.is_some() || a.lit.html.is_some() || a.lit.serve {
            let t = Instant::now();
            let lit =
                LitMesh::from_solution(scene, &mesh, &b, &v).map_err(|m| Failure::runtime(format!("lit mesh: {m}")))?;
            a.lit.write(&lit)?;
            eprintln!("lit mesh: {} triangles, {:.2} s", lit.triangle_count(), t.elapsed().as_secs_f64());
            Some(lit)
        } else {
            None
        };
        if let Some(p) = &a.ply {
            write_ply(p, &mesh, &v, !a.ply_ascii).map_err(|e| Failure::runtime(e.to_string()))?;
        }
        let doc = serde_json::json!({
            "meta": {
                "scene": name,
                "method": "hierarchical",
                "patches": patches.patches.len(),
                "leaves": mesh.len(),
                "links": sol.links.len(),
                "levels": sol.hierarchy.max_level() as u32 + 1,
                "bf_epsilon": opts.bf_epsilon,
                "min_area": opts.min_area,
                "clustering": opts.clustering,
                "clusters": sol.hierarchy.clusters.clusters.len(),
                "visibility_rays": opts.visibility_rays,
                "memory_bytes": sol.memory_bytes(),
                "occluder_bytes": occluders.memory_bytes(),
                "instances": scene.instances.len(),
                "solve_seconds": solve_time,
            },
            "passes": sol.log,
        });
        if !a.no_image || a.log.is_some() {
            write_json(log_path, &doc).map_err(|e| Failure::runtime(e.to_string()))?;
        }
        eprintln!(
            "{name}: hierarchical radiosity, {} leaves: {:.2} s total ({:.2} s image) -> {}{}, log {}",
            mesh.len(),
            t_start.elapsed().as_secs_f64(),
            t3.elapsed().as_secs_f64(),
            if a.no_image { "no image".to_string() } else { output.display().to_string() },
            a.ply.as_ref().map(|p| format!(", mesh {}", p.display())).unwrap_or_default(),
            if a.no_image && a.log.is_none() { "none".to_string() } else { log_path.display().to_string() }
        );
        if let (Some((state, server)), Some(lit)) = (live, lit) {
            let glb = eclat::radiosity::glb::glb_bytes(&lit).map_err(Failure::runtime)?;
            let (v, t) = (lit.radiance.clone(), lit.triangle_radiance());
            state.publish_mesh(glb, mesh.len(), sol.log.len(), solve_time, true, &v, &t);
            eprintln!("viewer: solve finished; still serving {}", server.url());
            server.wait();
        }
        Ok(())
    })
}
