//! `eclat convert`: re-encode an image (e.g. tone-map a linear EXR to PNG).

use super::Failure;
use clap::Args;
use eclat::image;
use std::path::PathBuf;

/// Arguments of `eclat convert`.
#[derive(Args, Debug)]
pub struct ConvertArgs {
    /// Input image (.exr or .pfm, linear).
    pub input: PathBuf,
    /// Output image (.exr, .png or .pfm).
    pub output: PathBuf,
    /// Exposure in stops for PNG output.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
}

/// Runs `eclat convert`.
pub fn run(a: ConvertArgs) -> Result<(), Failure> {
    let ext = a.input.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let img = match ext.as_str() {
        "exr" => image::read_exr_rgb(&a.input),
        "pfm" => image::read_pfm(&a.input),
        _ => return Err(Failure::input(format!("{}: can only read .exr and .pfm", a.input.display()))),
    }
    .map_err(|e| Failure::input(e.to_string()))?;
    image::write_image(&a.output, &img, a.exposure).map_err(|e| Failure::runtime(e.to_string()))?;
    Ok(())
}
