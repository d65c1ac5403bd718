//! Exporting a radiosity solution: the lit mesh as PLY (view it in any mesh
//! viewer, or re-light it elsewhere from the linear values) and the solver's
//! convergence log as JSON.
//!
//! Both writers go through [`crate::image::write_atomic`]: the file appears
//! complete or not at all.

use super::mesh::RadiosityMesh;
use super::solve::ConvergenceRecord;
use crate::image::{srgb_encode, write_atomic, ImageError};
use crate::math::Vec3;
use crate::spectrum::Rgb;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Errors from the exporters. Every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// An operating-system I/O error while writing or renaming the file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The data cannot be exported (mismatched lengths, too many vertices).
    #[error("{}: cannot export: {message}", path.display())]
    Invalid {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The JSON encoder failed.
    #[error("{}: cannot encode JSON: {source}", path.display())]
    Json {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
}

impl ExportError {
    fn invalid(path: &Path, message: impl Into<String>) -> ExportError {
        ExportError::Invalid { path: path.to_path_buf(), message: message.into() }
    }

    /// Converts an error of [`write_atomic`] (always about `path`).
    fn from_image(path: &Path, e: ImageError) -> ExportError {
        match e {
            ImageError::Io { path, source } => ExportError::Io { path, source },
            other => ExportError::invalid(path, other.to_string()),
        }
    }
}

/// Writes `bytes` produced by `fill` to `path` atomically, buffered.
fn write_file(path: &Path, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<(), ExportError> {
    write_atomic(path, |tmp| {
        let io = |e| ImageError::Io { path: path.to_path_buf(), source: e };
        let file = std::fs::File::create(tmp).map_err(io)?;
        let mut w = std::io::BufWriter::new(file);
        fill(&mut w).map_err(io)?;
        w.flush().map_err(io)
    })
    .map_err(|e| ExportError::from_image(path, e))
}

/// Writes `bytes` to `path` atomically (temporary file, then rename).
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    write_file(path, |w| w.write_all(bytes))
}

/// 8-bit sRGB code of a linear value (clamped to `[0, 1]`, NaN → 0).
#[inline]
fn srgb_byte(linear: f32) -> u8 {
    (srgb_encode(linear) * 255.0 + 0.5).clamp(0.0, 255.0) as u8
}

/// Non-finite values become 0 (PLY readers choke on `NaN`/`inf`).
#[inline]
fn finite(v: f32) -> f32 {
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

/// Writes the lit radiosity mesh as a PLY file, ASCII (`binary = false`) or
/// `binary_little_endian`.
///
/// One PLY vertex per [`RadiosityMesh::vertices`] entry, with properties
/// `float x y z` (position), `float nx ny nz` (its patch's front normal),
/// `float radiance_r radiance_g radiance_b` (the linear radiance `vertex`,
/// e.g. from [`super::interpolate::vertex_radiance`]; non-finite values are
/// written as 0) and `uchar red green blue` (the same, clamped to `[0, 1]`
/// and sRGB-encoded, for ordinary viewers). One face per element with
/// `list uchar int vertex_indices` (its 3 or 4 corners, counter-clockwise
/// seen from the front). An empty mesh gives a valid file with no elements.
///
/// Errors if `vertex` does not have one value per mesh vertex, or the mesh
/// has more vertices than an `int` index can address.
pub fn write_ply(path: &Path, mesh: &RadiosityMesh, vertex: &[Rgb], binary: bool) -> Result<(), ExportError> {
    let nv = mesh.vertices.len();
    if vertex.len() != nv {
        return Err(ExportError::invalid(path, format!("{} vertex values for {nv} mesh vertices", vertex.len())));
    }
    if nv > i32::MAX as usize {
        return Err(ExportError::invalid(path, format!("{nv} vertices do not fit PLY int indices")));
    }
    if let Some((i, _)) = mesh
        .elements
        .iter()
        .enumerate()
        .find(|(_, e)| e.vertex_ids[..e.n_corners as usize].iter().any(|&v| v as usize >= nv))
    {
        return Err(ExportError::invalid(path, format!("element {i} refers to a vertex that does not exist")));
    }
    let mut normal = vec![Vec3::ZERO; nv];
    for p in &mesh.patches {
        let (a, b) = (p.vertices.start as usize, (p.vertices.end as usize).min(nv));
        if a < b {
            normal[a..b].fill(p.normal);
        }
    }
    let header = ply_header(nv, mesh.elements.len(), binary);
    write_file(path, |w| {
        w.write_all(header.as_bytes())?;
        for ((p, n), l) in mesh.vertices.iter().zip(&normal).zip(vertex) {
            let l = Rgb::new(finite(l.r), finite(l.g), finite(l.b));
            let floats = [p.x, p.y, p.z, n.x, n.y, n.z, l.r, l.g, l.b];
            let bytes = [srgb_byte(l.r), srgb_byte(l.g), srgb_byte(l.b)];
            if binary {
                for f in floats {
                    w.write_all(&f.to_le_bytes())?;
                }
                w.write_all(&bytes)?;
            } else {
                let [x, y, z, nx, ny, nz, r, g, b] = floats;
                let [cr, cg, cb] = bytes;
                writeln!(w, "{x} {y} {z} {nx} {ny} {nz} {r} {g} {b} {cr} {cg} {cb}")?;
            }
        }
        for e in &mesh.elements {
            let ids = &e.vertex_ids[..e.n_corners as usize];
            if binary {
                w.write_all(&[e.n_corners])?;
                for &v in ids {
                    w.write_all(&(v as i32).to_le_bytes())?;
                }
            } else {
                write!(w, "{}", e.n_corners)?;
                for &v in ids {
                    write!(w, " {v}")?;
                }
                writeln!(w)?;
            }
        }
        Ok(())
    })
}

/// The PLY header for `nv` vertices and `nf` faces.
fn ply_header(nv: usize, nf: usize, binary: bool) -> String {
    let format = if binary { "binary_little_endian" } else { "ascii" };
    let mut h = format!("ply\nformat {format} 1.0\n");
    h += "comment eclat radiosity solution\n";
    h += "comment radiance_*: linear radiance B/pi in W/(sr m^2); red/green/blue: sRGB 8-bit, clamped\n";
    h += &format!("element vertex {nv}\n");
    for p in ["x", "y", "z", "nx", "ny", "nz", "radiance_r", "radiance_g", "radiance_b"] {
        h += &format!("property float {p}\n");
    }
    for p in ["red", "green", "blue"] {
        h += &format!("property uchar {p}\n");
    }
    h += &format!("element face {nf}\nproperty list uchar int vertex_indices\nend_header\n");
    h
}

/// Writes a solver's convergence log as pretty-printed JSON:
/// `{ "meta": meta, "iterations": [ { "iteration": …, "residual": …,
/// "time": … }, … ] }` (`residual` relative to the emitted power, `time` in
/// seconds since the solve started; see [`ConvergenceRecord`]). `meta` is
/// free-form (scene, solver, element count, …). Written atomically.
pub fn write_convergence_log(
    path: &Path,
    log: &[ConvergenceRecord],
    meta: serde_json::Value,
) -> Result<(), ExportError> {
    let doc = serde_json::json!({ "meta": meta, "iterations": log });
    let mut bytes =
        serde_json::to_vec_pretty(&doc).map_err(|source| ExportError::Json { path: path.to_path_buf(), source })?;
    bytes.push(b'\n');
    write_file(path, |w| w.write_all(&bytes))
}

/// Writes any JSON document, pretty-printed, atomically (logs of solvers
/// whose records are not [`ConvergenceRecord`]s, such as hierarchical
/// radiosity's refinement passes).
pub fn write_json(path: &Path, doc: &serde_json::Value) -> Result<(), ExportError> {
    let mut bytes =
        serde_json::to_vec_pretty(doc).map_err(|source| ExportError::Json { path: path.to_path_buf(), source })?;
    bytes.push(b'\n');
    write_file(path, |w| w.write_all(&bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_bytes() {
        assert_eq!(srgb_byte(0.0), 0);
        assert_eq!(srgb_byte(1.0), 255);
        assert_eq!(srgb_byte(7.0), 255);
        assert_eq!(srgb_byte(0.5), 188);
        assert_eq!(srgb_byte(f32::NAN), 0);
    }

    #[test]
    fn empty_mesh_and_mismatch() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.ply");
        write_ply(&path, &RadiosityMesh::default(), &[], true).unwrap();
        let text = String::from_utf8_lossy(&std::fs::read(&path).unwrap()).into_owned();
        assert!(
            text.contains("element vertex 0\n") && text.contains("element face 0\n") && text.ends_with("end_header\n")
        );
        let bad = dir.path().join("bad.ply");
        let err = write_ply(&bad, &RadiosityMesh::default(), &[Rgb::ONE], false).unwrap_err();
        assert!(err.to_string().contains("bad.ply"), "{err}");
        assert!(!bad.exists());
    }

    #[test]
    fn io_error_names_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no-such-dir").join("log.json");
        let err = write_convergence_log(&path, &[], serde_json::json!({})).unwrap_err();
        assert!(matches!(err, ExportError::Io { .. }) && err.to_string().contains("log.json"), "{err}");
    }
}
