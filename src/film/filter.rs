//! Pixel reconstruction filters with pbrt-v4-style importance sampling.
//!
//! A camera sample is placed at `pixel centre + offset`, with the offset
//! drawn with density `pdf ∝ |f|` (exactly for box and triangle, by a
//! tabulated approximation for the Gaussian), and weighted by
//! `f(offset) / pdf(offset)`. The film then stores `Σ w L / Σ w`, so any
//! constant factor in the weights cancels.

use crate::math::Vec2;
use crate::scene::FilterDesc;
use std::hint::select_unpredictable;

/// Bins per axis of the tabulated distribution used to sample the Gaussian.
const GAUSSIAN_BINS: usize = 64;
/// Smallest radius / sigma accepted; smaller (or non-finite) values are clamped.
const MIN_EXTENT: f32 = 1e-3;

/// An importance-sampled filter offset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterSample {
    /// Offset from the pixel centre, in pixels, within the filter radius.
    pub offset: Vec2,
    /// `f(offset) / pdf(offset)`: finite and positive.
    pub weight: f32,
}

/// A piecewise-constant 1D distribution over `[min, max]`.
#[derive(Clone, Debug)]
struct Tabulated1D {
    min: f32,
    max: f32,
    /// Non-negative bin values.
    func: Vec<f32>,
    /// Normalised CDF at bin boundaries (`func.len() + 1` entries, last = 1).
    cdf: Vec<f32>,
    /// Integral of the piecewise-constant function.
    integral: f32,
}

impl Tabulated1D {
    fn new(min: f32, max: f32, func: Vec<f32>) -> Tabulated1D {
        let n = func.len();
        let dx = (max - min) / n as f32;
        let mut cdf = vec![0.0f32; n + 1];
        let mut acc = 0.0f64;
        for (i, &f) in func.iter().enumerate() {
            acc += f as f64 * dx as f64;
            cdf[i + 1] = acc as f32;
        }
        let integral = acc as f32;
        let (func, cdf) = if integral > 0.0 && integral.is_finite() {
            let cdf = cdf.iter().map(|&c| c / integral).collect();
            (func, cdf)
        } else {
            // Degenerate table: fall back to uniform.
            (vec![1.0; n], (0..=n).map(|i| i as f32 / n as f32).collect())
        };
        let integral = if integral > 0.0 && integral.is_finite() { integral } else { max - min };
        let mut cdf: Vec<f32> = cdf;
        cdf[n] = 1.0;
        Tabulated1D { min, max, func, cdf, integral }
    }

    /// Samples `x` for `u ∈ [0, 1)`; returns `(x, pdf(x), bin)`.
    fn sample(&self, u: f32) -> (f32, f32, usize) {
        let n = self.func.len();
        // Last boundary with cdf <= u, excluding the final one.
        let bin = self.cdf.partition_point(|&c| c <= u).saturating_sub(1).min(n - 1);
        let c0 = self.cdf[bin];
        let c1 = self.cdf[bin + 1];
        let du = if c1 > c0 { ((u - c0) / (c1 - c0)).clamp(0.0, 1.0) } else { 0.5 };
        let dx = (self.max - self.min) / n as f32;
        let x = (self.min + (bin as f32 + du) * dx).clamp(self.min, self.max);
        (x, self.func[bin] / self.integral, bin)
    }

    fn bin_center(&self, bin: usize) -> f32 {
        let dx = (self.max - self.min) / self.func.len() as f32;
        self.min + (bin as f32 + 0.5) * dx
    }
}

#[derive(Clone, Debug)]
enum Kind {
    Box,
    Triangle,
    Gaussian {
        sigma: f32,
        /// `g(radius)` per axis, subtracted so the filter reaches 0 at the radius.
        exp_at_radius: Vec2,
        x_dist: Tabulated1D,
        y_dist: Tabulated1D,
        /// Exact integral of the filter over its support.
        integral: f32,
    },
}

/// A reconstruction filter (box, triangle or truncated Gaussian) built from a
/// [`FilterDesc`].
#[derive(Clone, Debug)]
pub struct Filter {
    radius: Vec2,
    kind: Kind,
}

/// Normalised 1D Gaussian of standard deviation `sigma` (pbrt's `Gaussian`).
#[inline]
fn gaussian(x: f32, sigma: f32) -> f32 {
    (-(x * x) / (2.0 * sigma * sigma)).exp() / (2.0 * std::f32::consts::PI * sigma * sigma).sqrt()
}

/// Sanitises a radius or sigma: finite and at least [`MIN_EXTENT`].
fn extent(v: f32) -> f32 {
    if v.is_finite() {
        v.max(MIN_EXTENT)
    } else {
        MIN_EXTENT
    }
}

/// Composite Simpson integral of `f` over `[a, b]` with `n` (even) intervals.
fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for i in 1..n {
        s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

/// Tent sample on `[-r, r]` with density `(r - |x|) / r²` (inverse CDF).
///
/// Written with selects (`select_unpredictable`, which the compiler keeps
/// branch-free) instead of a branch on `u < 0.5`, which a random `u`
/// mispredicts about every other time (cachegrind: 37 % of its executions);
/// the same operations on either side, so the same values.
#[inline]
fn sample_tent(u: f32, r: f32) -> f32 {
    let lower = u < 0.5;
    let w = select_unpredictable(lower, 2.0 * u, (2.0 * (1.0 - u)).max(0.0));
    let x = r * w.sqrt();
    select_unpredictable(lower, -r + x, r - x)
}

impl Filter {
    /// Builds the filter. Radii and sigma that are not finite or below
    /// `10⁻³` pixel are clamped to `10⁻³` (a near-delta filter).
    pub fn new(desc: &FilterDesc) -> Filter {
        let fix = |r: Vec2| Vec2::new(extent(r.x), extent(r.y));
        match *desc {
            FilterDesc::Box { radius } => Filter { radius: fix(radius), kind: Kind::Box },
            FilterDesc::Triangle { radius } => Filter { radius: fix(radius), kind: Kind::Triangle },
            FilterDesc::Gaussian { radius, sigma } => {
                let radius = fix(radius);
                let sigma = extent(sigma);
                let exp_at_radius = Vec2::new(gaussian(radius.x, sigma), gaussian(radius.y, sigma));
                let axis = |r: f32, e: f32| {
                    let dx = 2.0 * r / GAUSSIAN_BINS as f32;
                    let func = (0..GAUSSIAN_BINS)
                        .map(|i| (gaussian(-r + (i as f32 + 0.5) * dx, sigma) - e).max(0.0))
                        .collect();
                    let dist = Tabulated1D::new(-r, r, func);
                    let exact = simpson(|x| (gaussian(x as f32, sigma) - e).max(0.0) as f64, -r as f64, r as f64, 4096);
                    (dist, exact)
                };
                let (x_dist, ix) = axis(radius.x, exp_at_radius.x);
                let (y_dist, iy) = axis(radius.y, exp_at_radius.y);
                let kind = Kind::Gaussian { sigma, exp_at_radius, x_dist, y_dist, integral: (ix * iy) as f32 };
                Filter { radius, kind }
            }
        }
    }

    /// Half-widths of the support, in pixels.
    pub fn radius(&self) -> Vec2 {
        self.radius
    }

    /// The filter value at offset `p` from the pixel centre (pbrt-v4
    /// definitions; 0 outside the radius).
    pub fn evaluate(&self, p: Vec2) -> f32 {
        let r = self.radius;
        if p.x.abs() > r.x || p.y.abs() > r.y {
            return 0.0;
        }
        match &self.kind {
            Kind::Box => 1.0,
            Kind::Triangle => (r.x - p.x.abs()).max(0.0) * (r.y - p.y.abs()).max(0.0),
            Kind::Gaussian { sigma, exp_at_radius, .. } => {
                (gaussian(p.x, *sigma) - exp_at_radius.x).max(0.0) * (gaussian(p.y, *sigma) - exp_at_radius.y).max(0.0)
            }
        }
    }

    /// `∫ f dA` over the support (exact for box and triangle, numerically
    /// integrated for the Gaussian).
    pub fn integral(&self) -> f32 {
        let r = self.radius;
        match &self.kind {
            Kind::Box => 4.0 * r.x * r.y,
            Kind::Triangle => r.x * r.x * r.y * r.y,
            Kind::Gaussian { integral, .. } => *integral,
        }
    }

    /// Importance-samples an offset for `u ∈ [0, 1)²`; see the module docs.
    ///
    /// Box and triangle are sampled exactly, so their weight is the constant
    /// `∫ f`. The Gaussian uses a per-axis tabulated distribution and the
    /// weight `f / pdf` (it varies slightly around `∫ f`).
    #[inline(always)]
    pub fn sample(&self, u: Vec2) -> FilterSample {
        let r = self.radius;
        match &self.kind {
            Kind::Box => {
                let offset = Vec2::new((2.0 * u.x - 1.0) * r.x, (2.0 * u.y - 1.0) * r.y).clamp(-r, r);
                FilterSample { offset, weight: self.integral() }
            }
            Kind::Triangle => {
                let offset = Vec2::new(sample_tent(u.x, r.x), sample_tent(u.y, r.y)).clamp(-r, r);
                FilterSample { offset, weight: self.integral() }
            }
            Kind::Gaussian { sigma, exp_at_radius, x_dist, y_dist, .. } => {
                let axis = |dist: &Tabulated1D, u: f32, e: f32| {
                    let (mut x, pdf, bin) = dist.sample(u);
                    let mut f = (gaussian(x, *sigma) - e).max(0.0);
                    if f <= 0.0 {
                        // Only on a measure-zero set (the support's edge, u = 0):
                        // move inside the bin so the weight stays positive.
                        x = dist.bin_center(bin);
                        f = (gaussian(x, *sigma) - e).max(0.0);
                    }
                    (x, f / pdf)
                };
                let (x, wx) = axis(x_dist, u.x, exp_at_radius.x);
                let (y, wy) = axis(y_dist, u.y, exp_at_radius.y);
                let weight = wx * wy;
                // Guard against a degenerate (e.g. tiny-sigma) table.
                let weight =
                    if weight.is_finite() && weight > 0.0 { weight } else { self.integral().max(f32::MIN_POSITIVE) };
                FilterSample { offset: Vec2::new(x, y), weight }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Small deterministic generator (SplitMix64) for the tests.
    struct Rng(u64);
    impl Rng {
        fn next_f32(&mut self) -> f32 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    fn filters() -> Vec<Filter> {
        vec![
            Filter::new(&FilterDesc::Box { radius: Vec2::splat(0.5) }),
            Filter::new(&FilterDesc::Box { radius: Vec2::new(1.0, 0.25) }),
            Filter::new(&FilterDesc::Triangle { radius: Vec2::splat(2.0) }),
            Filter::new(&FilterDesc::Triangle { radius: Vec2::new(1.0, 1.5) }),
            Filter::new(&FilterDesc::Gaussian { radius: Vec2::splat(1.5), sigma: 0.5 }),
            Filter::new(&FilterDesc::Gaussian { radius: Vec2::new(2.0, 1.0), sigma: 0.7 }),
        ]
    }

    /// `∫ f` over a rectangle, by 2D Simpson on `evaluate`.
    fn integrate(f: &Filter, x0: f32, x1: f32, y0: f32, y1: f32) -> f64 {
        simpson(
            |y| simpson(|x| f.evaluate(Vec2::new(x as f32, y as f32)) as f64, x0 as f64, x1 as f64, 64),
            y0 as f64,
            y1 as f64,
            64,
        )
    }

    #[test]
    fn film_filter_evaluate_definitions() {
        let b = Filter::new(&FilterDesc::Box { radius: Vec2::splat(0.5) });
        assert_eq!(b.evaluate(Vec2::new(0.4, -0.4)), 1.0);
        assert_eq!(b.evaluate(Vec2::new(0.6, 0.0)), 0.0);
        let t = Filter::new(&FilterDesc::Triangle { radius: Vec2::splat(2.0) });
        assert_eq!(t.evaluate(Vec2::new(1.0, -0.5)), 1.0 * 1.5);
        assert_eq!(t.evaluate(Vec2::new(2.5, 0.0)), 0.0);
        let g = Filter::new(&FilterDesc::Gaussian { radius: Vec2::splat(1.5), sigma: 0.5 });
        let g1 = |x: f32| gaussian(x, 0.5) - gaussian(1.5, 0.5);
        assert!((g.evaluate(Vec2::new(0.3, 0.2)) - g1(0.3) * g1(0.2)).abs() < 1e-6);
        assert_eq!(g.evaluate(Vec2::new(1.5, 0.0)), 0.0);
        for f in filters() {
            let r = f.radius();
            let num = integrate(&f, -r.x, r.x, -r.y, r.y);
            assert!((num - f.integral() as f64).abs() < 2e-3 * num, "{num} vs {}", f.integral());
        }
    }

    #[test]
    fn film_filter_sampling_matches_filter_shape() {
        const N: usize = 400_000;
        const B: usize = 8;
        for f in filters() {
            let r = f.radius();
            let mut rng = Rng(12345);
            let mut count = vec![0.0f64; B * B];
            let mut wsum = vec![0.0f64; B * B];
            let mut total_w = 0.0f64;
            for _ in 0..N {
                let s = f.sample(Vec2::new(rng.next_f32(), rng.next_f32()));
                assert!(s.weight.is_finite() && s.weight > 0.0, "{:?}", s);
                assert!(s.offset.x.abs() <= r.x && s.offset.y.abs() <= r.y, "{:?}", s);
                let bx = (((s.offset.x + r.x) / (2.0 * r.x)) * B as f32).min(B as f32 - 1.0) as usize;
                let by = (((s.offset.y + r.y) / (2.0 * r.y)) * B as f32).min(B as f32 - 1.0) as usize;
                count[by * B + bx] += 1.0;
                wsum[by * B + bx] += s.weight as f64;
                total_w += s.weight as f64;
            }
            // E[w] = ∫ f.
            let mean_w = total_w / N as f64;
            assert!((mean_w - f.integral() as f64).abs() < 1e-2 * f.integral() as f64, "{mean_w}");
            let total = f.integral() as f64;
            let mut chi2 = 0.0;
            for by in 0..B {
                for bx in 0..B {
                    let cell = |i: usize, r: f32| -r + 2.0 * r * i as f32 / B as f32;
                    let expected = integrate(&f, cell(bx, r.x), cell(bx + 1, r.x), cell(by, r.y), cell(by + 1, r.y));
                    let p = expected / total;
                    let e = p * N as f64;
                    // The offsets' histogram follows f / ∫f ...
                    if e > 20.0 {
                        chi2 += (count[by * B + bx] - e).powi(2) / e;
                    }
                    // ... and the weighted histogram estimates ∫_cell f exactly.
                    let est = wsum[by * B + bx] / N as f64;
                    let tol = 5.0 * total * (p / N as f64).sqrt() + 0.01 * expected;
                    assert!((est - expected).abs() < tol, "{est} vs {expected}");
                }
            }
            // 64 cells: chi² with ~63 dof has mean 63; the tabulated Gaussian
            // adds a small systematic term, so allow a generous bound.
            assert!(chi2 < 200.0, "chi2 = {chi2} for {:?}", f);
        }
    }

    #[test]
    fn film_filter_edge_cases() {
        let g = Filter::new(&FilterDesc::Gaussian { radius: Vec2::splat(1.5), sigma: 0.5 });
        for u in [Vec2::ZERO, Vec2::splat(0.999_999_9), Vec2::new(0.0, 0.5)] {
            let s = g.sample(u);
            assert!(s.weight > 0.0 && s.weight.is_finite());
            assert!(s.offset.abs().cmple(g.radius()).all());
        }
        let t = Filter::new(&FilterDesc::Triangle { radius: Vec2::splat(2.0) });
        assert_eq!(t.sample(Vec2::splat(0.5)).offset, Vec2::ZERO);
        let degenerate = Filter::new(&FilterDesc::Gaussian { radius: Vec2::ZERO, sigma: f32::NAN });
        let s = degenerate.sample(Vec2::splat(0.3));
        assert!(s.weight > 0.0 && s.weight.is_finite());
    }
}
