//! The film: per-pixel accumulation of filtered camera samples, resolution
//! to images, and merging of partial films.
//!
//! Like pbrt-v4, every camera sample contributes only to the pixel it was
//! generated for: the sample position is `pixel centre + offset` with the
//! offset importance-sampled from the [`Filter`], and the sample carries the
//! weight `f / pdf`. A pixel's value is `Σ wᵢ Lᵢ / Σ wᵢ`. Pixels are therefore
//! independent, so crop tiles, sample ranges and thread counts do not change
//! the result, and partial films can be combined by adding accumulators
//! ([`Film::merge`], [`write_partial`], [`read_partial`]).

mod filter;
mod partial;
mod splat;

pub use crate::image::RgbImage;
pub use filter::{Filter, FilterSample};
pub use partial::{read_partial, write_partial, PartialMeta};
pub use splat::SplatBuffer;

use crate::image::ImageError;
use crate::scene::FilmSettings;
use crate::spectrum::Rgb;
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

/// Errors from merging, writing or reading films.
#[derive(Debug, thiserror::Error)]
pub enum FilmError {
    /// [`Film::merge`] was given no films.
    #[error("no films to merge")]
    NoParts,
    /// Parts of a merge belong to images of different sizes.
    #[error("full resolutions differ: {expected:?} vs {found:?}")]
    ResolutionMismatch {
        /// Resolution of the first part.
        expected: (u32, u32),
        /// The differing resolution.
        found: (u32, u32),
    },
    /// Parts of a merge have different layers.
    #[error("layer names differ: {expected:?} vs {found:?}")]
    LayerMismatch {
        /// Layers of the first part.
        expected: Vec<String>,
        /// The differing layers.
        found: Vec<String>,
    },
    /// The parts do not cover the rectangle spanned by their bounds.
    #[error("the parts do not cover their bounding rectangle {bounds:?}: pixel ({x}, {y}) is missing")]
    NotCovered {
        /// The union of the parts' bounds.
        bounds: PixelBounds,
        /// First missing pixel's column.
        x: u32,
        /// First missing pixel's row.
        y: u32,
    },
    /// The film cannot be stored (empty bounds, unusable layer names).
    #[error("{}: cannot write film: {message}", path.display())]
    Unwritable {
        /// The file concerned.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The file is an EXR but not an Eclat partial film.
    #[error("{}: not an Eclat partial film (no \"eclat.partial\" attribute); render with a partial output first", path.display())]
    NotPartial {
        /// The file concerned.
        path: PathBuf,
    },
    /// The file claims to be a partial film but its contents are inconsistent.
    #[error("{}: corrupt partial film: {message}", path.display())]
    CorruptPartial {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Reading or writing the underlying image failed.
    #[error(transparent)]
    Image(#[from] ImageError),
}

/// Integer pixel rectangle `[x0, x1) × [y0, y1)` in full-image coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelBounds {
    /// First column.
    pub x0: u32,
    /// One past the last column.
    pub x1: u32,
    /// First row (0 is the top).
    pub y0: u32,
    /// One past the last row.
    pub y1: u32,
}

impl PixelBounds {
    /// The whole image.
    pub fn full(full: (u32, u32)) -> PixelBounds {
        PixelBounds { x0: 0, x1: full.0, y0: 0, y1: full.1 }
    }

    /// Pixel bounds of a crop window `[x0, x1, y0, y1]` in NDC, as pbrt-v4
    /// computes them: the window is ordered and clamped to `[0, 1]`, then
    /// `x0 = ceil(W · cx0)`, `x1 = ceil(W · cx1)` (f32 arithmetic), same in y.
    /// A degenerate window still yields at least one pixel per axis (when the
    /// image has any).
    pub fn from_crop_window(full: (u32, u32), crop: [f32; 4]) -> PixelBounds {
        fn axis(n: u32, a: f32, b: f32) -> (u32, u32) {
            let clamp = |v: f32| if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
            let (a, b) = (clamp(a.min(b)), clamp(a.max(b)));
            let lo = ((n as f32 * a).ceil() as u32).min(n);
            let hi = ((n as f32 * b).ceil() as u32).min(n);
            if hi > lo {
                (lo, hi)
            } else if lo < n {
                (lo, lo + 1)
            } else {
                (n.saturating_sub(1), n)
            }
        }
        let (x0, x1) = axis(full.0, crop[0], crop[1]);
        let (y0, y1) = axis(full.1, crop[2], crop[3]);
        PixelBounds { x0, x1, y0, y1 }
    }

    /// Number of columns.
    pub fn width(&self) -> u32 {
        self.x1.saturating_sub(self.x0)
    }

    /// Number of rows.
    pub fn height(&self) -> u32 {
        self.y1.saturating_sub(self.y0)
    }

    /// Number of pixels.
    pub fn area(&self) -> usize {
        self.width() as usize * self.height() as usize
    }

    /// True when there are no pixels.
    pub fn is_empty(&self) -> bool {
        self.area() == 0
    }

    /// True when pixel `(x, y)` is inside.
    pub fn contains(&self, x: u32, y: u32) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }

    /// Smallest rectangle containing both.
    pub fn union(&self, other: &PixelBounds) -> PixelBounds {
        PixelBounds {
            x0: self.x0.min(other.x0),
            x1: self.x1.max(other.x1),
            y0: self.y0.min(other.y0),
            y1: self.y1.max(other.y1),
        }
    }
}

/// Accumulates filtered samples for the pixels inside [`PixelBounds`] of a
/// full image, with optional extra RGB layers that share the sample weights.
///
/// Per pixel it stores, in `f64`: `Σ w`, `Σ w L` (RGB) and `Σ w Lₖ` for every
/// layer `k`. Non-finite samples are dropped and counted
/// ([`Film::dropped_samples`]), so one NaN never poisons a pixel.
pub struct Film {
    full: (u32, u32),
    bounds: PixelBounds,
    layer_names: Vec<String>,
    /// Per pixel (row-major over `bounds`): `[Σw, ΣwR, ΣwG, ΣwB, layer 0 RGB, …]`.
    data: Vec<f64>,
    dropped: AtomicU64,
}

impl Clone for Film {
    fn clone(&self) -> Film {
        Film {
            full: self.full,
            bounds: self.bounds,
            layer_names: self.layer_names.clone(),
            data: self.data.clone(),
            dropped: AtomicU64::new(self.dropped_samples()),
        }
    }
}

impl std::fmt::Debug for Film {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Film")
            .field("full_resolution", &self.full)
            .field("bounds", &self.bounds)
            .field("layer_names", &self.layer_names)
            .field("dropped_samples", &self.dropped_samples())
            .finish_non_exhaustive()
    }
}

impl Film {
    /// An empty film for `bounds` of a `full_resolution` image.
    /// Panics if `bounds` is not inside the image.
    pub fn new(full_resolution: (u32, u32), bounds: PixelBounds, layer_names: Vec<String>) -> Film {
        assert!(
            bounds.x0 <= bounds.x1
                && bounds.y0 <= bounds.y1
                && bounds.x1 <= full_resolution.0
                && bounds.y1 <= full_resolution.1,
            "film bounds {bounds:?} outside the {full_resolution:?} image"
        );
        let stride = 4 + 3 * layer_names.len();
        Film {
            full: full_resolution,
            bounds,
            layer_names,
            data: vec![0.0; bounds.area() * stride],
            dropped: AtomicU64::new(0),
        }
    }

    /// A film for the crop window of `settings` (see
    /// [`PixelBounds::from_crop_window`]).
    pub fn from_settings(settings: &FilmSettings, layer_names: Vec<String>) -> Film {
        let full = (settings.xresolution, settings.yresolution);
        Film::new(full, PixelBounds::from_crop_window(full, settings.crop_window), layer_names)
    }

    /// Full image resolution `(width, height)`.
    pub fn full_resolution(&self) -> (u32, u32) {
        self.full
    }

    /// The pixels this film covers.
    pub fn bounds(&self) -> PixelBounds {
        self.bounds
    }

    /// Names of the extra layers, in order.
    pub fn layer_names(&self) -> &[String] {
        &self.layer_names
    }

    /// Number of `f64` accumulators per pixel: `4 + 3 · layers`.
    pub fn stride(&self) -> usize {
        4 + 3 * self.layer_names.len()
    }

    /// Number of samples dropped because they were not finite.
    pub fn dropped_samples(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// The raw accumulators: for each pixel of [`Film::bounds`] in row-major
    /// order, [`Film::stride`] values `[Σw, ΣwR, ΣwG, ΣwB, Σw·layer0 R, G, B, …]`.
    pub fn accumulators(&self) -> &[f64] {
        &self.data
    }

    /// Index of pixel `(x, y)` (full-image coordinates) in `data`.
    fn offset(&self, x: u32, y: u32) -> usize {
        assert!(self.bounds.contains(x, y), "pixel ({x}, {y}) outside film bounds {:?}", self.bounds);
        let b = self.bounds;
        ((y - b.y0) as usize * b.width() as usize + (x - b.x0) as usize) * self.stride()
    }

    /// `Σ w` of pixel `(x, y)`. Panics outside the bounds.
    pub fn weight_sum(&self, x: u32, y: u32) -> f64 {
        self.data[self.offset(x, y)]
    }

    /// `Σ w L` of pixel `(x, y)`. Panics outside the bounds.
    pub fn radiance_sum(&self, x: u32, y: u32) -> [f64; 3] {
        let i = self.offset(x, y) + 1;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// `Σ w Lₖ` of layer `k` at pixel `(x, y)`. Panics outside the bounds or
    /// if `k` is not a layer.
    pub fn layer_sum(&self, k: usize, x: u32, y: u32) -> [f64; 3] {
        assert!(k < self.layer_names.len(), "layer {k} does not exist");
        let i = self.offset(x, y) + 4 + 3 * k;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Parallel row access for rendering: one [`FilmRow`] per image row
    /// inside the bounds, top to bottom (none if the bounds are empty).
    pub fn par_rows_mut(&mut self) -> impl IndexedParallelIterator<Item = FilmRow<'_>> {
        let stride = self.stride();
        let b = self.bounds;
        let row_len = (b.width() as usize * stride).max(1);
        let dropped = &self.dropped;
        let layers = self.layer_names.len();
        self.data.par_chunks_mut(row_len).enumerate().map(move |(i, data)| FilmRow {
            y: b.y0 + i as u32,
            x0: b.x0,
            width: b.width(),
            layers,
            data,
            dropped,
        })
    }

    /// Serial access to row `y` (full-image coordinates). Panics if `y` is
    /// outside the bounds.
    pub fn row_mut(&mut self, y: u32) -> FilmRow<'_> {
        let b = self.bounds;
        assert!(y >= b.y0 && y < b.y1 && b.width() > 0, "row {y} outside film bounds {b:?}");
        let row_len = b.width() as usize * self.stride();
        let start = (y - b.y0) as usize * row_len;
        FilmRow {
            y,
            x0: b.x0,
            width: b.width(),
            layers: self.layer_names.len(),
            data: &mut self.data[start..start + row_len],
            dropped: &self.dropped,
        }
    }

    /// Adds one sample to pixel `(x, y)`; see [`FilmRow::add_sample`].
    pub fn add_sample(&mut self, x: u32, y: u32, weight: f32, radiance: Rgb, layers: &[Rgb]) {
        self.row_mut(y).add_sample(x, weight, radiance, layers);
    }

    /// Resolves accumulator channel `c` (offset within a pixel) to an image.
    fn resolve_at(&self, c: usize) -> RgbImage {
        let stride = self.stride();
        let data = self
            .data
            .chunks_exact(stride)
            .map(|p| {
                let w = p[0];
                if w == 0.0 {
                    Rgb::ZERO
                } else {
                    Rgb::new((p[c] / w) as f32, (p[c + 1] / w) as f32, (p[c + 2] / w) as f32)
                }
            })
            .collect();
        RgbImage { width: self.bounds.width(), height: self.bounds.height(), data }
    }

    /// The main image over the bounds: `Σ w L / Σ w` per pixel (0 where
    /// `Σ w = 0`).
    pub fn resolve(&self) -> RgbImage {
        self.resolve_at(1)
    }

    /// Layer `k` resolved like [`Film::resolve`]. Panics if `k` is not a layer.
    pub fn resolve_layer(&self, k: usize) -> RgbImage {
        assert!(k < self.layer_names.len(), "layer {k} does not exist");
        self.resolve_at(4 + 3 * k)
    }

    /// Combines partial films of the same render — crop tiles and/or sample
    /// ranges: per pixel, sums and weights add. The result covers the union
    /// of the parts' bounds, which must be entirely covered by them.
    ///
    /// Disjoint tiles merge bit-exactly. Where parts overlap (sample ranges)
    /// the result is the `f64` sum of the parts, which equals a single run
    /// with all samples up to the order of `f64` additions (~10⁻¹⁶ relative).
    /// Dropped-sample counts add. Errors if full resolutions or layer names
    /// differ, or the union is not covered.
    pub fn merge(parts: &[Film]) -> Result<Film, FilmError> {
        let first = parts.first().ok_or(FilmError::NoParts)?;
        for p in &parts[1..] {
            if p.full != first.full {
                return Err(FilmError::ResolutionMismatch { expected: first.full, found: p.full });
            }
            if p.layer_names != first.layer_names {
                return Err(FilmError::LayerMismatch {
                    expected: first.layer_names.clone(),
                    found: p.layer_names.clone(),
                });
            }
        }
        let parts: Vec<&Film> = parts.iter().filter(|p| !p.bounds.is_empty()).collect();
        let Some(nonempty) = parts.first() else {
            return Ok(first.clone());
        };
        let bounds = parts.iter().fold(nonempty.bounds, |acc, p| acc.union(&p.bounds));
        let mut out = Film::new(first.full, bounds, first.layer_names.clone());
        // Start from -0.0, the identity of f64 addition (-0.0 + x == x
        // bit for bit, including x = +0.0), so single-part pixels are copies.
        out.data.fill(-0.0);
        let mut covered = vec![false; bounds.area()];
        let stride = out.stride();
        let w = bounds.width() as usize;
        for p in &parts {
            let pw = p.bounds.width() as usize;
            for (j, src_row) in p.data.chunks_exact(pw * stride).enumerate() {
                let y = p.bounds.y0 as usize + j - bounds.y0 as usize;
                let x = p.bounds.x0 as usize - bounds.x0 as usize;
                let start = (y * w + x) * stride;
                let dst = &mut out.data[start..start + pw * stride];
                dst.iter_mut().zip(src_row).for_each(|(d, s)| *d += s);
                covered[y * w + x..y * w + x + pw].fill(true);
            }
            out.dropped.fetch_add(p.dropped_samples(), Ordering::Relaxed);
        }
        if let Some(i) = covered.iter().position(|c| !c) {
            let x = bounds.x0 + (i % w) as u32;
            let y = bounds.y0 + (i / w) as u32;
            return Err(FilmError::NotCovered { bounds, x, y });
        }
        Ok(out)
    }

    /// Builds a film from raw accumulators (layout of [`Film::accumulators`]).
    pub(crate) fn from_parts(
        full: (u32, u32),
        bounds: PixelBounds,
        layer_names: Vec<String>,
        data: Vec<f64>,
        dropped: u64,
    ) -> Film {
        let mut film = Film::new(full, bounds, layer_names);
        assert_eq!(film.data.len(), data.len(), "accumulator count mismatch");
        film.data = data;
        film.dropped = AtomicU64::new(dropped);
        film
    }
}

/// Mutable access to one row of a [`Film`], handed out by
/// [`Film::par_rows_mut`] and [`Film::row_mut`].
pub struct FilmRow<'a> {
    /// The row, in full-image coordinates.
    pub y: u32,
    x0: u32,
    width: u32,
    layers: usize,
    data: &'a mut [f64],
    dropped: &'a AtomicU64,
}

impl FilmRow<'_> {
    /// Columns of this row inside the film bounds (full-image coordinates).
    pub fn x_range(&self) -> std::ops::Range<u32> {
        self.x0..self.x0 + self.width
    }

    /// Adds one sample's weighted radiance to pixel `x` of this row;
    /// `layers[k]` adds to layer `k` with the same weight. `layers` must have
    /// one entry per film layer, or be empty (the layers then receive zero
    /// radiance, the weight still counts).
    ///
    /// A sample whose weight, radiance or layer values are not finite is
    /// dropped entirely and counted in [`Film::dropped_samples`].
    ///
    /// Panics if `x` is outside [`FilmRow::x_range`] or `layers` has the
    /// wrong length.
    #[inline(always)]
    pub fn add_sample(&mut self, x: u32, weight: f32, radiance: Rgb, layers: &[Rgb]) {
        assert!(
            layers.is_empty() || layers.len() == self.layers,
            "add_sample: {} layer values for a film with {} layers",
            layers.len(),
            self.layers
        );
        assert!(x >= self.x0 && x - self.x0 < self.width, "add_sample: column {x} outside {:?}", self.x_range());
        if !weight.is_finite() || !radiance.is_finite() || !layers.iter().all(Rgb::is_finite) {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let stride = 4 + 3 * self.layers;
        let i = (x - self.x0) as usize * stride;
        let px = &mut self.data[i..i + stride];
        let w = weight as f64;
        px[0] += w;
        // f32 × f32 products are exact in f64.
        px[1] += w * radiance.r as f64;
        px[2] += w * radiance.g as f64;
        px[3] += w * radiance.b as f64;
        for (acc, l) in px[4..].chunks_exact_mut(3).zip(layers) {
            acc[0] += w * l.r as f64;
            acc[1] += w * l.g as f64;
            acc[2] += w * l.b as f64;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn film_pixel_bounds_from_crop_window() {
        let full = (1000, 500);
        assert_eq!(PixelBounds::from_crop_window(full, [0.0, 1.0, 0.0, 1.0]), PixelBounds::full(full));
        let b = PixelBounds::from_crop_window(full, [0.25, 0.5, 0.1, 0.3]);
        assert_eq!(b, PixelBounds { x0: 250, x1: 500, y0: 50, y1: 150 });
        // pbrt rounds with ceil in f32: 0.3 * 1000 = 300 (f32), 0.2501 * 1000 → 251.
        let b = PixelBounds::from_crop_window(full, [0.2501, 0.3, 0.0, 0.0011]);
        assert_eq!((b.x0, b.x1, b.y0, b.y1), (251, 300, 0, 1));
        // Reversed and out-of-range windows are ordered and clamped.
        let b = PixelBounds::from_crop_window(full, [0.5, -1.0, 2.0, 0.5]);
        assert_eq!(b, PixelBounds { x0: 0, x1: 500, y0: 250, y1: 500 });
        // Degenerate windows keep one pixel.
        let b = PixelBounds::from_crop_window(full, [0.5, 0.5, 1.0, 1.0]);
        assert_eq!(b, PixelBounds { x0: 500, x1: 501, y0: 499, y1: 500 });
        assert_eq!((b.width(), b.height(), b.area()), (1, 1, 1));
        assert!(b.contains(500, 499) && !b.contains(501, 499) && !b.contains(500, 500));
    }

    #[test]
    fn film_add_and_resolve() {
        let mut film = Film::new((4, 3), PixelBounds { x0: 1, x1: 3, y0: 1, y1: 3 }, vec!["a".into()]);
        film.add_sample(1, 1, 1.0, Rgb::new(1.0, 2.0, 3.0), &[Rgb::splat(4.0)]);
        film.add_sample(1, 1, 3.0, Rgb::new(5.0, 6.0, 7.0), &[Rgb::splat(0.0)]);
        film.add_sample(2, 2, 0.5, Rgb::splat(2.0), &[]);
        film.add_sample(2, 2, 0.5, Rgb::splat(f32::NAN), &[]);
        film.add_sample(2, 2, f32::INFINITY, Rgb::splat(1.0), &[]);
        film.add_sample(2, 2, 1.0, Rgb::splat(1.0), &[Rgb::new(0.0, f32::NAN, 0.0)]);
        assert_eq!(film.dropped_samples(), 3);
        let img = film.resolve();
        assert_eq!((img.width, img.height), (2, 2));
        assert_eq!(img.get(0, 0), Rgb::new(4.0, 5.0, 6.0));
        assert_eq!(img.get(1, 1), Rgb::splat(2.0));
        assert_eq!(img.get(1, 0), Rgb::ZERO);
        let layer = film.resolve_layer(0);
        assert_eq!(layer.get(0, 0), Rgb::splat(1.0));
        assert_eq!(layer.get(1, 1), Rgb::ZERO);
        assert_eq!(film.weight_sum(1, 1), 4.0);
        assert_eq!(film.radiance_sum(1, 1), [16.0, 20.0, 24.0]);
        assert_eq!(film.layer_sum(0, 1, 1), [4.0; 3]);
    }

    #[test]
    fn film_par_rows_cover_bounds() {
        let b = PixelBounds { x0: 2, x1: 7, y0: 1, y1: 4 };
        let mut film = Film::new((8, 8), b, vec![]);
        let rows: Vec<(u32, std::ops::Range<u32>)> = film
            .par_rows_mut()
            .map(|mut row| {
                for x in row.x_range() {
                    row.add_sample(x, 1.0, Rgb::new(x as f32, row.y as f32, 0.0), &[]);
                }
                (row.y, row.x_range())
            })
            .collect();
        assert_eq!(rows, (1..4).map(|y| (y, 2..7)).collect::<Vec<_>>());
        let img = film.resolve();
        assert_eq!(img.get(4, 2), Rgb::new(6.0, 3.0, 0.0));
        let mut empty = Film::new((8, 8), PixelBounds { x0: 3, x1: 3, y0: 0, y1: 8 }, vec![]);
        assert_eq!(empty.par_rows_mut().count(), 0);
    }

    #[test]
    fn film_merge_errors() {
        let a = Film::new((4, 4), PixelBounds::full((4, 4)), vec![]);
        let b = Film::new((4, 5), PixelBounds::full((4, 4)), vec![]);
        assert!(matches!(Film::merge(&[a.clone(), b]), Err(FilmError::ResolutionMismatch { .. })));
        let c = Film::new((4, 4), PixelBounds::full((4, 4)), vec!["x".into()]);
        assert!(matches!(Film::merge(&[a, c]), Err(FilmError::LayerMismatch { .. })));
        assert!(matches!(Film::merge(&[]), Err(FilmError::NoParts)));
        let t0 = Film::new((4, 4), PixelBounds { x0: 0, x1: 2, y0: 0, y1: 2 }, vec![]);
        let t1 = Film::new((4, 4), PixelBounds { x0: 2, x1: 4, y0: 2, y1: 4 }, vec![]);
        let err = Film::merge(&[t0, t1]).unwrap_err();
        assert!(matches!(err, FilmError::NotCovered { x: 2, y: 0, .. }), "{err}");
    }
}
