//! Partial films: lossless EXR storage of a film's accumulators, for
//! distributed rendering (crop tiles and sample ranges merged later with
//! [`Film::merge`]).
//!
//! File layout (one EXR part, data window = film bounds, display window =
//! full resolution):
//! - `R`, `G`, `B` and `<layer>.R/G/B`: resolved f32 previews, so the file can
//!   be viewed directly;
//! - the exact accumulators as the bit patterns of their `f64` values, split
//!   into two `u32` channels `…hi` / `…lo`: `weight.hi/lo`, `sum.R.hi/lo`,
//!   `sum.G…`, `sum.B…`, and `<layer>.sum.R.hi/lo` etc. for every layer;
//! - text attribute `eclat.partial`: [`PartialMeta`] as JSON;
//! - text attribute `eclat.film`: format version, layer names (in order) and
//!   the dropped-sample count, as JSON.
//!
//! Reading a partial back gives bit-identical accumulators.

use super::{Film, FilmError, PixelBounds};
use crate::image::{read_exr_data, write_exr_data, ExrChannel, ExrData, ExrSamples};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::path::Path;

/// Attribute holding the [`PartialMeta`] JSON.
const META_ATTRIBUTE: &str = "eclat.partial";
/// Attribute holding the [`FilmInfo`] JSON.
const FILM_ATTRIBUTE: &str = "eclat.film";
/// Version of the partial-film layout written by this code.
const FORMAT_VERSION: u32 = 1;
const RGB: [&str; 3] = ["R", "G", "B"];

/// What a partial film contains, stored beside its pixels.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PartialMeta {
    /// First sample index rendered (inclusive).
    pub sample_start: u32,
    /// One past the last sample index rendered.
    pub sample_end: u32,
    /// Sampler seed of the render.
    pub seed: u64,
    /// Scene the film belongs to (name or path), for sanity checks.
    pub scene: String,
}

/// Film structure stored in the [`FILM_ATTRIBUTE`] attribute.
#[derive(Serialize, Deserialize)]
struct FilmInfo {
    version: u32,
    layers: Vec<String>,
    dropped_samples: u64,
}

/// JSON with every non-ASCII character written as `\uXXXX` escapes (EXR text
/// attributes hold bytes, not UTF-8). Valid because serde_json only emits
/// non-ASCII characters inside string literals.
fn ascii_json<T: Serialize>(value: &T) -> String {
    let json = serde_json::to_string(value).unwrap_or_default();
    let mut out = String::with_capacity(json.len());
    for c in json.chars() {
        if c.is_ascii() {
            out.push(c);
        } else {
            let mut units = [0u16; 2];
            for u in c.encode_utf16(&mut units) {
                out.push_str(&format!("\\u{u:04x}"));
            }
        }
    }
    out
}

/// Names of the accumulator channels, in the order of [`Film::accumulators`]
/// within a pixel (without the `.hi` / `.lo` suffix).
fn accumulator_names(layers: &[String]) -> Vec<String> {
    let mut names = vec!["weight".to_string()];
    names.extend(RGB.iter().map(|c| format!("sum.{c}")));
    for l in layers {
        names.extend(RGB.iter().map(|c| format!("{l}.sum.{c}")));
    }
    names
}

/// Writes `film` and `meta` as a partial film (see the module docs),
/// atomically. Errors if the film has no pixels or its layer names are empty,
/// repeated or not representable in EXR.
pub fn write_partial(path: &Path, film: &Film, meta: &PartialMeta) -> Result<(), FilmError> {
    let unwritable = |message: String| FilmError::Unwritable { path: path.to_path_buf(), message };
    let b = film.bounds();
    if b.is_empty() {
        return Err(unwritable(format!("empty bounds {b:?}")));
    }
    let mut seen = HashSet::new();
    for l in film.layer_names() {
        if l.is_empty() || !seen.insert(l.as_str()) {
            return Err(unwritable(format!("empty or repeated layer name {l:?}")));
        }
    }
    let stride = film.stride();
    let acc = film.accumulators();
    let mut channels = Vec::with_capacity(3 * (1 + film.layer_names().len()) + 2 * stride);
    crate::image::push_rgb(&mut channels, "", &film.resolve());
    for (k, l) in film.layer_names().iter().enumerate() {
        crate::image::push_rgb(&mut channels, &format!("{l}."), &film.resolve_layer(k));
    }
    for (i, name) in accumulator_names(film.layer_names()).into_iter().enumerate() {
        let bits: Vec<u64> = acc.iter().skip(i).step_by(stride).map(|v| v.to_bits()).collect();
        let hi = bits.iter().map(|b| (b >> 32) as u32).collect();
        let lo = bits.iter().map(|&b| b as u32).collect();
        channels.push(ExrChannel { name: format!("{name}.hi"), samples: ExrSamples::U32(hi) });
        channels.push(ExrChannel { name: format!("{name}.lo"), samples: ExrSamples::U32(lo) });
    }
    let info = FilmInfo {
        version: FORMAT_VERSION,
        layers: film.layer_names().to_vec(),
        dropped_samples: film.dropped_samples(),
    };
    let mut text_attributes = BTreeMap::new();
    text_attributes.insert(META_ATTRIBUTE.to_string(), ascii_json(meta));
    text_attributes.insert(FILM_ATTRIBUTE.to_string(), ascii_json(&info));
    let data = ExrData {
        origin: (b.x0 as i32, b.y0 as i32),
        size: (b.width(), b.height()),
        full_resolution: film.full_resolution(),
        channels,
        text_attributes,
    };
    write_exr_data(path, &data)?;
    Ok(())
}

/// Reads a partial film written by [`write_partial`], with bit-identical
/// accumulators. A plain EXR (without the partial-film attributes) gives
/// [`FilmError::NotPartial`]; inconsistent contents give
/// [`FilmError::CorruptPartial`].
pub fn read_partial(path: &Path) -> Result<(Film, PartialMeta), FilmError> {
    let data = read_exr_data(path)?;
    let corrupt = |message: String| FilmError::CorruptPartial { path: path.to_path_buf(), message };
    let meta_json =
        data.text_attributes.get(META_ATTRIBUTE).ok_or_else(|| FilmError::NotPartial { path: path.to_path_buf() })?;
    let meta: PartialMeta =
        serde_json::from_str(meta_json).map_err(|e| corrupt(format!("bad {META_ATTRIBUTE} attribute: {e}")))?;
    let info_json = data
        .text_attributes
        .get(FILM_ATTRIBUTE)
        .ok_or_else(|| corrupt(format!("missing {FILM_ATTRIBUTE} attribute")))?;
    let info: FilmInfo =
        serde_json::from_str(info_json).map_err(|e| corrupt(format!("bad {FILM_ATTRIBUTE} attribute: {e}")))?;
    if info.version != FORMAT_VERSION {
        return Err(corrupt(format!("format version {} (this build reads version {FORMAT_VERSION})", info.version)));
    }
    let (ox, oy) = data.origin;
    let (w, h) = data.size;
    let full = data.full_resolution;
    let (Ok(x0), Ok(y0)) = (u32::try_from(ox), u32::try_from(oy)) else {
        return Err(corrupt(format!("data window origin ({ox}, {oy}) outside the image")));
    };
    let bounds = PixelBounds { x0, x1: x0.saturating_add(w), y0, y1: y0.saturating_add(h) };
    if bounds.x1 > full.0 || bounds.y1 > full.1 {
        return Err(corrupt(format!("data window {bounds:?} outside the {full:?} image")));
    }
    let names = accumulator_names(&info.layers);
    let stride = names.len();
    let area = bounds.area();
    let mut acc = vec![0.0f64; area * stride];
    for (i, name) in names.iter().enumerate() {
        let get = |suffix: &str| {
            let n = format!("{name}.{suffix}");
            data.u32_channel(&n).ok_or_else(|| corrupt(format!("missing u32 channel {n:?}")))
        };
        let (hi, lo) = (get("hi")?, get("lo")?);
        for (p, (&hi, &lo)) in hi.iter().zip(lo).enumerate() {
            acc[p * stride + i] = f64::from_bits(((hi as u64) << 32) | lo as u64);
        }
    }
    let film = Film::from_parts(full, bounds, info.layers, acc, info.dropped_samples);
    Ok((film, meta))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectrum::Rgb;

    #[test]
    fn film_partial_round_trip_is_bit_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.exr");
        let layers = vec!["R0".to_string(), "a_rather_long_layer_name_beyond_31_bytes".to_string()];
        let mut film = Film::new((7, 5), PixelBounds { x0: 1, x1: 6, y0: 2, y1: 5 }, layers);
        for y in 2..5 {
            for x in 1..6 {
                for s in 0..3 {
                    let v = (x * 7 + y * 3 + s) as f32 * 0.1f32.sqrt();
                    film.add_sample(
                        x,
                        y,
                        0.3 + s as f32 * 0.77,
                        Rgb::new(v, -v, 1e-30),
                        &[Rgb::splat(v), Rgb::splat(0.1)],
                    );
                }
            }
        }
        film.add_sample(1, 2, 1.0, Rgb::splat(f32::NAN), &[]);
        let meta = PartialMeta { sample_start: 4, sample_end: 9, seed: u64::MAX, scene: "scènes/☃.pbrt".into() };
        write_partial(&path, &film, &meta).unwrap();
        let (back, m) = read_partial(&path).unwrap();
        assert_eq!(m, meta);
        assert_eq!(back.bounds(), film.bounds());
        assert_eq!(back.full_resolution(), film.full_resolution());
        assert_eq!(back.layer_names(), film.layer_names());
        assert_eq!(back.dropped_samples(), 1);
        let bits = |f: &Film| f.accumulators().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&film));
    }

    #[test]
    fn film_partial_rejects_plain_exr() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plain.exr");
        crate::image::write_exr(&path, &crate::image::RgbImage::new(2, 2), &[], (0, 0), (2, 2)).unwrap();
        let err = read_partial(&path).unwrap_err();
        assert!(matches!(err, FilmError::NotPartial { .. }));
        assert!(err.to_string().contains("plain.exr"), "{err}");
        let empty = Film::new((2, 2), PixelBounds { x0: 1, x1: 1, y0: 0, y1: 2 }, vec![]);
        let meta = PartialMeta { sample_start: 0, sample_end: 1, seed: 0, scene: String::new() };
        assert!(write_partial(&dir.path().join("e.exr"), &empty, &meta).is_err());
    }
}
