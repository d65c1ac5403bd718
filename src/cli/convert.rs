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
    /// Read the EXR layer with this name (channels NAME.R, NAME.G, NAME.B), e.g. a Neumann layer R1.
    #[arg(long)]
    pub layer: Option<String>,
    /// Box-downsample by this integer factor first.
    #[arg(long, default_value_t = 1)]
    pub downsample: u32,
    /// Exposure in stops for PNG output.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
}

/// Runs `eclat convert`.
pub fn run(a: ConvertArgs) -> Result<(), Failure> {
    let ext = a.input.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let img = match (ext.as_str(), &a.layer) {
        ("exr", Some(layer)) => read_layer(&a.input, layer),
        (_, Some(_)) => return Err(Failure::input("--layer needs an .exr input")),
        ("exr", None) => image::read_exr_rgb(&a.input),
        ("pfm", None) => image::read_pfm(&a.input),
        _ => return Err(Failure::input(format!("{}: can only read .exr and .pfm", a.input.display()))),
    }
    .map_err(|e| Failure::input(e.to_string()))?;
    if a.downsample == 0 {
        return Err(Failure::input("--downsample must be at least 1"));
    }
    let img = if a.downsample > 1 { img.downsample_box(a.downsample) } else { img };
    image::write_image(&a.output, &img, a.exposure).map_err(|e| Failure::runtime(e.to_string()))?;
    Ok(())
}

/// Reads channels `layer.R/G/B` of an EXR into an image.
fn read_layer(path: &std::path::Path, layer: &str) -> Result<image::RgbImage, image::ImageError> {
    let data = image::read_exr_data(path)?;
    let find = |c: &str| {
        let name = format!("{layer}.{c}");
        data.channels.iter().find(|ch| ch.name == name).and_then(|ch| match &ch.samples {
            image::ExrSamples::F32(v) => Some(v.clone()),
            image::ExrSamples::U32(_) => None,
        })
    };
    let (Some(r), Some(g), Some(b)) = (find("R"), find("G"), find("B")) else {
        let names: Vec<&str> = data.channels.iter().map(|c| c.name.as_str()).collect();
        return Err(image::ImageError::Format {
            path: path.to_path_buf(),
            message: format!("no float layer \"{layer}\" (channels: {})", names.join(", ")),
        });
    };
    let (w, h) = data.size;
    Ok(image::RgbImage::from_fn(w, h, |x, y| {
        let i = (y * w + x) as usize;
        eclat::spectrum::Rgb::new(r[i], g[i], b[i])
    }))
}
