//! Splats: contributions that land at arbitrary film positions (light paths
//! connected to the camera), accumulated deterministically.
//!
//! Several threads splat into the same pixels in an order that depends on
//! scheduling. Floating-point sums would then differ from run to run, so
//! splats are accumulated in **fixed point** (`i64`, 2⁻²⁴ units of radiance)
//! with atomic integer additions, which are associative: the same samples
//! give the same image for any thread count. The quantum (6·10⁻⁸) is far
//! below any visible radiance; a pixel overflows only beyond ~5·10¹¹
//! accumulated radiance.

use super::{Film, Filter};
use crate::math::Vec2;
use crate::spectrum::Rgb;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};

/// Fixed-point scale: units per unit of radiance.
const SCALE: f64 = (1u64 << 24) as f64;

/// A film-sized buffer of filtered splats, one RGB triple per pixel and per
/// layer, over the bounds of a [`Film`].
#[derive(Debug)]
pub struct SplatBuffer {
    x0: u32,
    y0: u32,
    width: u32,
    height: u32,
    /// RGB, then RGB per layer.
    stride: usize,
    data: Vec<AtomicI64>,
    dropped: AtomicU64,
}

impl SplatBuffer {
    /// An empty buffer covering `film`'s bounds and layers.
    pub fn for_film(film: &Film) -> SplatBuffer {
        let b = film.bounds();
        let stride = 3 * (1 + film.layer_names().len());
        let n = b.area() * stride;
        SplatBuffer {
            x0: b.x0,
            y0: b.y0,
            width: b.width(),
            height: b.height(),
            stride,
            data: (0..n).map(|_| AtomicI64::new(0)).collect(),
            dropped: AtomicU64::new(0),
        }
    }

    /// Adds `value` (and `layer`'s share, when the film has layers) at raster
    /// position `p`, spread over the pixels under `filter` with weights
    /// `f(centre − p) / ∫f`. Non-finite values are dropped and counted.
    pub fn add(&self, p: Vec2, value: Rgb, layer: Option<usize>, filter: &Filter) {
        if !value.is_finite() || !p.is_finite() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let r = filter.radius();
        let inv = 1.0 / filter.integral() as f64;
        let x_lo = ((p.x - r.x - 0.5).ceil().max(self.x0 as f32)) as u32;
        let y_lo = ((p.y - r.y - 0.5).ceil().max(self.y0 as f32)) as u32;
        let x_hi = ((p.x + r.x - 0.5).floor() as i64).min(self.x0 as i64 + self.width as i64 - 1);
        let y_hi = ((p.y + r.y - 0.5).floor() as i64).min(self.y0 as i64 + self.height as i64 - 1);
        let layers = self.stride / 3 - 1;
        for y in y_lo as i64..=y_hi {
            for x in x_lo as i64..=x_hi {
                let c = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let w = filter.evaluate(c - p) as f64 * inv;
                if w == 0.0 {
                    continue;
                }
                let i = ((y as u32 - self.y0) * self.width + (x as u32 - self.x0)) as usize * self.stride;
                let q = |v: f32| (v as f64 * w * SCALE).round() as i64;
                let (qr, qg, qb) = (q(value.r), q(value.g), q(value.b));
                self.data[i].fetch_add(qr, Ordering::Relaxed);
                self.data[i + 1].fetch_add(qg, Ordering::Relaxed);
                self.data[i + 2].fetch_add(qb, Ordering::Relaxed);
                if let Some(k) = layer.filter(|_| layers > 0) {
                    let j = i + 3 * (1 + k.min(layers - 1));
                    self.data[j].fetch_add(qr, Ordering::Relaxed);
                    self.data[j + 1].fetch_add(qg, Ordering::Relaxed);
                    self.data[j + 2].fetch_add(qb, Ordering::Relaxed);
                }
            }
        }
    }

    /// Number of dropped (non-finite) splats.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Splatted radiance sum at pixel `(x, y)` (full-image coordinates).
    pub fn sum(&self, x: u32, y: u32) -> [f64; 3] {
        let i = ((y - self.y0) * self.width + (x - self.x0)) as usize * self.stride;
        let v = |k: usize| self.data[i + k].load(Ordering::Relaxed) as f64 / SCALE;
        [v(0), v(1), v(2)]
    }

    /// Adds the splats, times `scale`, to `film` as radiance: each pixel's
    /// weighted sums grow by `scale · splat · Σw`, so the resolved value grows
    /// by `scale · splat` and merging partial films keeps weighting by samples.
    pub fn fold_into(&self, film: &mut Film, scale: f64) {
        let fstride = film.stride();
        for (px, acc) in film.data.chunks_exact_mut(fstride).zip(self.data.chunks_exact(self.stride)) {
            let w = px[0];
            for (k, a) in acc.iter().enumerate() {
                px[1 + k] += scale * w * (a.load(Ordering::Relaxed) as f64 / SCALE);
            }
        }
        film.dropped.fetch_add(self.dropped(), Ordering::Relaxed);
    }
}
