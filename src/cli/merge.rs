//! `eclat merge`: combine partial films written by `render --crop/--sample-range`.

use super::Failure;
use clap::Args;
use eclat::film::{self, Film, PartialMeta};
use std::path::PathBuf;

/// Arguments of `eclat merge`.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Partial films (EXR) to combine.
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
    /// Output image (.exr, .png, .pfm).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Write the result as a partial film again (to merge hierarchically).
    #[arg(long)]
    pub partial: bool,
    /// Exposure in stops for PNG output.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Do not write the PNG preview beside an EXR.
    #[arg(long)]
    pub no_png: bool,
}

/// Runs `eclat merge`.
pub fn run(a: MergeArgs) -> Result<(), Failure> {
    let mut films: Vec<Film> = Vec::with_capacity(a.parts.len());
    let mut metas: Vec<PartialMeta> = Vec::new();
    for p in &a.parts {
        let (f, m) = film::read_partial(p).map_err(|e| Failure::input(e.to_string()))?;
        films.push(f);
        metas.push(m);
    }
    let merged = Film::merge(&films).map_err(|e| Failure::input(e.to_string()))?;
    if a.partial {
        let meta = PartialMeta {
            sample_start: metas.iter().map(|m| m.sample_start).min().unwrap_or(0),
            sample_end: metas.iter().map(|m| m.sample_end).max().unwrap_or(0),
            seed: metas.first().map(|m| m.seed).unwrap_or(0),
            scene: metas.first().map(|m| m.scene.clone()).unwrap_or_default(),
        };
        film::write_partial(&a.output, &merged, &meta).map_err(|e| Failure::runtime(e.to_string()))?;
    } else {
        super::render::write_outputs(&merged, &a.output, a.exposure, !a.no_png)
            .map_err(|e| Failure::runtime(e.to_string()))?;
    }
    let b = merged.bounds();
    eprintln!("merged {} parts -> {} ({}x{} px)", a.parts.len(), a.output.display(), b.width(), b.height());
    Ok(())
}
