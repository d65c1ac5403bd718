//! `eclat export SOLUTION`: convert a saved radiosity solution (a `.glb`
//! written by `eclat radiosity --glb`, or a `.ply` written by `--ply`) to
//! glTF, PLY or the static viewer.

use super::view::LitArgs;
use super::Failure;
use clap::Args;
use eclat::radiosity::export::write_ply;
use eclat::radiosity::glb::read_lit_gltf;
use eclat::radiosity::lit_mesh::LitMesh;
use std::path::{Path, PathBuf};

/// Arguments of `eclat export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The solution: a glTF file (`eclat radiosity --glb`) or a PLY file (`eclat radiosity --ply`) with per-vertex radiance.
    pub solution: PathBuf,
    /// Write it again as glTF 2.0 binary.
    #[arg(long)]
    pub glb: Option<PathBuf>,
    /// Write the browser viewer with the solution into this folder (opens from disk).
    #[arg(long, value_name = "DIR")]
    pub html: Option<PathBuf>,
    /// Write it as PLY with linear radiance and 8-bit sRGB vertex colours.
    #[arg(long)]
    pub ply: Option<PathBuf>,
    /// Write the PLY as ASCII instead of binary.
    #[arg(long)]
    pub ply_ascii: bool,
}

/// Runs `eclat export`.
pub fn run(a: ExportArgs) -> Result<(), Failure> {
    if a.glb.is_none() && a.html.is_none() && a.ply.is_none() {
        return Err(Failure::input("nothing to do: give --glb FILE, --ply FILE and/or --html DIR"));
    }
    let name = a.solution.display().to_string();
    let ext = a.solution.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if !matches!(ext.as_str(), "glb" | "gltf" | "ply") {
        return Err(Failure::input(format!(
            "{name}: expected a .glb/.gltf or .ply solution written by `eclat radiosity --glb` or `--ply`"
        )));
    }
    if !Path::new(&a.solution).exists() {
        return Err(Failure::input(format!("{name}: no such file")));
    }
    let lit = if ext == "ply" {
        let ply = eclat::scene::ply::read_ply(&a.solution).map_err(|e| Failure::input(e.to_string()))?;
        LitMesh::from_ply(&ply, &name).map_err(|m| Failure::input(format!("{name}: {m}")))?
    } else {
        match read_lit_gltf(&a.solution) {
            Ok(Some(lit)) => lit,
            Ok(None) => {
                return Err(Failure::input(format!(
                    "{name}: not a radiosity solution (no COLOR_0 with an unlit material)"
                )))
            }
            Err(e) => return Err(Failure::input(e)),
        }
    };
    let out = LitArgs { glb: a.glb.clone(), html: a.html.clone(), serve: false, port: 0, bind: String::new() };
    out.write(&lit)?;
    if let Some(p) = &a.ply {
        let (mesh, _) = lit.to_radiosity_mesh();
        write_ply(p, &mesh, &lit.radiance, !a.ply_ascii).map_err(|e| Failure::runtime(e.to_string()))?;
        eprintln!("lit mesh (PLY): {}", p.display());
    }
    eprintln!(
        "{name}: {} vertices, {} triangles, {} parts",
        lit.positions.len(),
        lit.triangle_count(),
        lit.parts.len()
    );
    Ok(())
}
