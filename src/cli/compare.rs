//! `eclat compare`: error metrics of an image against a reference.

use super::Failure;
use clap::Args;
use eclat::image::{self, RgbImage};
use std::path::{Path, PathBuf};

/// Arguments of `eclat compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Image to test (.exr or .pfm, linear).
    pub image: PathBuf,
    /// Reference image (.exr or .pfm, linear); box-downsampled to the image's size if larger by an integer factor.
    pub reference: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

fn read(p: &Path) -> Result<RgbImage, Failure> {
    let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match ext.as_str() {
        "exr" => image::read_exr_rgb(p),
        "pfm" => image::read_pfm(p),
        _ => return Err(Failure::input(format!("{}: can only read .exr and .pfm", p.display()))),
    }
    .map_err(|e| Failure::input(e.to_string()))
}

/// Runs `eclat compare`.
pub fn run(a: CompareArgs) -> Result<(), Failure> {
    let img = read(&a.image)?;
    let mut reference = read(&a.reference)?;
    if reference.width != img.width || reference.height != img.height {
        let f = reference.width / img.width.max(1);
        if f == 0 || reference.width != f * img.width || reference.height != f * img.height {
            return Err(Failure::input(format!(
                "{}x{} and {}x{}: sizes must be equal or differ by an integer factor",
                img.width, img.height, reference.width, reference.height
            )));
        }
        reference = reference.downsample_box(f);
    }
    let m = img.mean();
    let r = reference.mean();
    let rel = image::relative_mse(&img, &reference);
    if a.json {
        println!("{}", serde_json::json!({ "mean": m, "reference_mean": r, "relative_mse": rel }));
    } else {
        for (c, name) in ["R", "G", "B"].iter().enumerate() {
            println!("mean {name}: {:.6} reference {:.6} ({:+.3} %)", m[c], r[c], 100.0 * (m[c] - r[c]) / r[c]);
        }
        println!("relative MSE: {rel:.6}");
    }
    Ok(())
}
