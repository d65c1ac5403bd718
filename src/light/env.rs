//! Environment maps: the two parameterizations of the sphere (equirectangular
//! and pbrt-v4's equal-area octahedral square) and piecewise-constant 2D
//! importance sampling of an image over `[0,1]²`.

use std::f32::consts::PI;

use crate::math::{Vec2, Vec3};
use crate::spectrum::Rgb;

/// How an environment image covers the sphere (directions in light space, +z up).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EnvMapping {
    /// Equirectangular: `u = φ/2π`, `v = θ/π` with `θ` measured from +z.
    LatLong,
    /// pbrt-v4's equal-area octahedral square (Clarberg 2008).
    EqualArea,
}

/// An environment image (linear RGB, row by row from the top) and its mapping.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentMap {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` pixels, row by row from the top (`v = 0`).
    pub data: Vec<Rgb>,
    /// Parameterization of the sphere.
    pub mapping: EnvMapping,
}

/// pbrt-v4 `EqualAreaSquareToSphere`: maps `p ∈ [0,1]²` to a unit direction.
pub fn equal_area_square_to_sphere(p: Vec2) -> Vec3 {
    let u = 2.0 * p.x - 1.0;
    let v = 2.0 * p.y - 1.0;
    let (up, vp) = (u.abs(), v.abs());
    let signed_distance = 1.0 - (up + vp);
    let d = signed_distance.abs();
    let r = 1.0 - d;
    let phi = if r == 0.0 { 1.0 } else { (vp - up) / r + 1.0 } * PI / 4.0;
    let z = (1.0 - r * r).copysign(signed_distance);
    let cos_phi = phi.cos().copysign(u);
    let sin_phi = phi.sin().copysign(v);
    let s = r * (2.0 - r * r).max(0.0).sqrt();
    Vec3::new(cos_phi * s, sin_phi * s, z)
}

/// pbrt-v4 `EqualAreaSphereToSquare`: the inverse of [`equal_area_square_to_sphere`].
pub fn equal_area_sphere_to_square(d: Vec3) -> Vec2 {
    let (x, y, z) = (d.x.abs(), d.y.abs(), d.z.abs());
    let r = (1.0 - z).max(0.0).sqrt();
    let a = x.max(y);
    let b = if a == 0.0 { 0.0 } else { x.min(y) / a };
    let mut phi = b.atan() * 2.0 / PI;
    if x < y {
        phi = 1.0 - phi;
    }
    let mut v = phi * r;
    let mut u = r - v;
    if d.z < 0.0 {
        std::mem::swap(&mut u, &mut v);
        u = 1.0 - u;
        v = 1.0 - v;
    }
    u = u.copysign(d.x);
    v = v.copysign(d.y);
    Vec2::new(0.5 * (u + 1.0), 0.5 * (v + 1.0))
}

/// Direction (light space) of image coordinates `uv ∈ [0,1]²` for lat-long maps.
pub fn lat_long_to_sphere(uv: Vec2) -> Vec3 {
    let theta = uv.y * PI;
    let phi = uv.x * 2.0 * PI;
    let st = theta.sin();
    Vec3::new(st * phi.cos(), st * phi.sin(), theta.cos())
}

/// Image coordinates of a unit direction (light space) for lat-long maps.
pub fn sphere_to_lat_long(d: Vec3) -> Vec2 {
    let theta = d.z.clamp(-1.0, 1.0).acos();
    let mut phi = d.y.atan2(d.x);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    Vec2::new((phi / (2.0 * PI)).clamp(0.0, 1.0), (theta / PI).clamp(0.0, 1.0))
}

impl EnvironmentMap {
    /// Pixel containing image coordinates `uv` (clamped to the image).
    fn texel(&self, uv: Vec2) -> (usize, usize) {
        let x = ((uv.x * self.width as f32) as usize).min(self.width.max(1) as usize - 1);
        let y = ((uv.y * self.height as f32) as usize).min(self.height.max(1) as usize - 1);
        (x, y)
    }

    /// Radiance (before scaling) at image coordinates `uv` (piecewise constant).
    pub fn lookup(&self, uv: Vec2) -> Rgb {
        let (x, y) = self.texel(uv);
        self.data.get(y * self.width as usize + x).copied().unwrap_or(Rgb::ZERO)
    }

    /// Image coordinates of a light-space unit direction.
    pub fn dir_to_uv(&self, d: Vec3) -> Vec2 {
        match self.mapping {
            EnvMapping::LatLong => sphere_to_lat_long(d),
            EnvMapping::EqualArea => equal_area_sphere_to_square(d),
        }
    }

    /// Light-space unit direction of image coordinates `uv`.
    pub fn uv_to_dir(&self, uv: Vec2) -> Vec3 {
        match self.mapping {
            EnvMapping::LatLong => lat_long_to_sphere(uv),
            EnvMapping::EqualArea => equal_area_square_to_sphere(uv),
        }
    }

    /// Jacobian `dω / d(u,v)` at `uv`: `2π² sinθ` (lat-long) or `4π` (equal-area).
    pub fn jacobian(&self, uv: Vec2) -> f32 {
        match self.mapping {
            EnvMapping::LatLong => 2.0 * PI * PI * (uv.y * PI).sin(),
            EnvMapping::EqualArea => 4.0 * PI,
        }
    }

    /// Solid-angle average of the pixels' channel average (for light power).
    pub fn average(&self) -> f32 {
        let (w, h) = (self.width as usize, self.height as usize);
        if w == 0 || h == 0 || self.data.len() < w * h {
            return 0.0;
        }
        let (mut sum, mut wsum) = (0.0f64, 0.0f64);
        for y in 0..h {
            let weight = match self.mapping {
                EnvMapping::LatLong => (((y as f32 + 0.5) / h as f32) * PI).sin() as f64,
                EnvMapping::EqualArea => 1.0,
            };
            for x in 0..w {
                sum += weight * self.data[y * w + x].average() as f64;
                wsum += weight;
            }
        }
        if wsum > 0.0 {
            (sum / wsum) as f32
        } else {
            0.0
        }
    }
}

/// Piecewise-constant 1D distribution over `[0,1]` with `n` equal cells.
#[derive(Clone, Debug)]
struct Distribution1D {
    func: Vec<f32>,
    /// `n + 1` entries, `cdf[0] = 0`, `cdf[n] = 1`.
    cdf: Vec<f32>,
    /// Integral of `func` over `[0,1]`.
    integral: f32,
}

impl Distribution1D {
    fn new(func: Vec<f32>) -> Distribution1D {
        let n = func.len().max(1);
        let mut cdf = vec![0.0f32; n + 1];
        let mut acc = 0.0f64;
        for (i, &f) in func.iter().enumerate() {
            acc += f.max(0.0) as f64 / n as f64;
            cdf[i + 1] = acc as f32;
        }
        let integral = acc as f32;
        if integral > 0.0 {
            for c in cdf.iter_mut() {
                *c /= integral;
            }
        } else {
            for (i, c) in cdf.iter_mut().enumerate() {
                *c = i as f32 / n as f32;
            }
        }
        cdf[n] = 1.0;
        Distribution1D { func, cdf, integral }
    }

    fn count(&self) -> usize {
        self.func.len().max(1)
    }

    /// Density of cell `i` with respect to `[0,1]`.
    fn density(&self, i: usize) -> f32 {
        if self.integral > 0.0 {
            self.func.get(i).copied().unwrap_or(0.0).max(0.0) / self.integral
        } else {
            1.0
        }
    }

    /// Continuous sample in `[0,1)` and its cell.
    fn sample(&self, u: f32) -> (f32, usize) {
        let n = self.count();
        let i = (self.cdf.partition_point(|&c| c <= u).max(1) - 1).min(n - 1);
        let (c0, c1) = (self.cdf[i], self.cdf[i + 1]);
        let du = if c1 > c0 { ((u - c0) / (c1 - c0)).clamp(0.0, 1.0) } else { 0.5 };
        (((i as f32 + du) / n as f32).min(1.0 - f32::EPSILON), i)
    }
}

/// Piecewise-constant distribution over `[0,1]²`: marginal over rows,
/// conditional over columns within each row.
#[derive(Clone, Debug)]
pub struct Distribution2D {
    rows: Vec<Distribution1D>,
    marginal: Distribution1D,
}

impl Distribution2D {
    /// From `width × height` nonnegative values, row by row (rows are `v`).
    pub fn new(func: &[f32], width: usize, height: usize) -> Distribution2D {
        let (w, h) = (width.max(1), height.max(1));
        let rows: Vec<Distribution1D> = (0..h)
            .map(|y| Distribution1D::new((0..w).map(|x| func.get(y * w + x).copied().unwrap_or(0.0)).collect()))
            .collect();
        let marginal = Distribution1D::new(rows.iter().map(|r| r.integral).collect());
        Distribution2D { rows, marginal }
    }

    /// Integral of the function over `[0,1]²` (0 when it is all black).
    pub fn integral(&self) -> f32 {
        self.marginal.integral
    }

    /// Samples `(u, v)` and returns it with its density over `[0,1]²`.
    pub fn sample(&self, u: Vec2) -> (Vec2, f32) {
        let (v, row) = self.marginal.sample(u.y);
        let (x, col) = self.rows[row].sample(u.x);
        let pdf = self.marginal.density(row) * self.rows[row].density(col);
        (Vec2::new(x, v), pdf)
    }

    /// Density of `uv` over `[0,1]²`.
    pub fn pdf(&self, uv: Vec2) -> f32 {
        let h = self.marginal.count();
        let row = ((uv.y * h as f32) as usize).min(h - 1);
        let r = &self.rows[row];
        let col = ((uv.x * r.count() as f32) as usize).min(r.count() - 1);
        self.marginal.density(row) * r.density(col)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_area_round_trips_and_is_unit() {
        for j in 0..17 {
            for i in 0..17 {
                let p = Vec2::new((i as f32 + 0.3) / 17.0, (j as f32 + 0.6) / 17.0);
                let d = equal_area_square_to_sphere(p);
                assert!((d.length() - 1.0).abs() < 1e-4, "{p} -> {d}");
                let q = equal_area_sphere_to_square(d);
                assert!((p - q).length() < 1e-3, "{p} -> {d} -> {q}");
            }
        }
    }

    #[test]
    fn lat_long_round_trips() {
        let p = Vec2::new(0.3, 0.7);
        let q = sphere_to_lat_long(lat_long_to_sphere(p));
        assert!((p - q).length() < 1e-4);
    }

    #[test]
    fn distribution_pdf_matches_sample() {
        let f: Vec<f32> = (0..12).map(|i| (i % 5) as f32).collect();
        let d = Distribution2D::new(&f, 4, 3);
        for k in 0..50 {
            let u = Vec2::new((k as f32 * 0.618) % 1.0, (k as f32 * 0.377) % 1.0);
            let (uv, pdf) = d.sample(u);
            assert!((d.pdf(uv) - pdf).abs() < 1e-4 * pdf.max(1.0));
            assert!(pdf > 0.0);
        }
    }
}
