//! `eclat render solution.glb`: a baked radiosity solution (vertex colours
//! = linear radiance, unlit material) is shown as what it is, an emitter of
//! its vertex colours, by ray casting the lit mesh from the file's camera
//! (the same display as `eclat radiosity`'s image), not path traced.

use super::render::{write_outputs, RenderArgs};
use super::Failure;
use eclat::radiosity::display::{render_solution, SolutionView};
use eclat::radiosity::lit_mesh::LitMesh;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The lit mesh of `scene` when it names an existing glTF file holding a
/// baked solution; `None` otherwise (also for unreadable files, which the
/// ordinary loader then reports).
pub fn baked(scene: Option<&str>) -> Option<LitMesh> {
    let path = Path::new(scene?);
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if (ext != "glb" && ext != "gltf") || !path.is_file() {
        return None;
    }
    eclat::radiosity::glb::read_lit_gltf(path).ok().flatten()
}

/// Renders a baked solution with the file's camera and the command line's
/// resolution, spp and output.
pub fn run(a: &RenderArgs, lit: LitMesh) -> Result<(), Failure> {
    let t0 = Instant::now();
    let name = a.scene.clone().unwrap_or_default();
    if a.crop.is_some() || a.sample_range.is_some() || a.neumann.is_some() {
        return Err(Failure::input(format!(
            "{name}: a baked solution renders whole images only (no --crop, --sample-range, --neumann)"
        )));
    }
    // Camera, film and sampler settings as the glTF loader derives them.
    let mut scene = eclat::scene::load(Path::new(&name)).map_err(|e| Failure::input(e.to_string()))?;
    if let Some((w, h)) = a.resolution {
        scene.film.xresolution = w;
        scene.film.yresolution = h;
    }
    let spp = match a.spp {
        Some(0) => return Err(Failure::input("--spp must be at least 1")),
        Some(s) => s,
        None => 16,
    };
    let output = a.output.clone().unwrap_or_else(|| PathBuf::from(&scene.film.filename));
    let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if !matches!(ext.as_str(), "exr" | "png" | "pfm") {
        return Err(Failure::input(format!("{}: unknown output format (use .exr, .png or .pfm)", output.display())));
    }
    let pool = super::thread_pool(a.threads)?;
    let film = pool.install(|| {
        let (mesh, element) = lit.to_radiosity_mesh();
        let view = SolutionView::new(&mesh, &element, &lit.radiance);
        render_solution(&scene, &view, false, spp)
    });
    write_outputs(&film, &output, a.exposure, !a.no_png).map_err(|e| Failure::runtime(e.to_string()))?;
    eprintln!(
        "{name}: baked radiosity solution ({} triangles), ray cast at {}x{}, {spp} spp: {:.2} s -> {}",
        lit.triangle_count(),
        scene.film.xresolution,
        scene.film.yresolution,
        t0.elapsed().as_secs_f64(),
        output.display()
    );
    Ok(())
}
