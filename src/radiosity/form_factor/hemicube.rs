//! The hemicube (Cohen & Greenberg 1985).
//!
//! A unit hemicube sits on the emitter's centroid: a top face at distance 1
//! along the normal (`res × res` pixels over `[-1,1]²`) and four half side
//! faces (`res × res/2` pixels over `[-1,1] × [0,1]`). Every other element
//! is clipped to each face's frustum (near plane `z > ε`), perspective
//! projected and scan-converted at pixel centres into a z-buffer that keeps
//! the nearest element per pixel. `Fᵢⱼ` is the sum of the delta form factors
//! of the pixels `j` wins:
//!
//! * top: `ΔF = ΔA / (π (x² + y² + 1)²)`;
//! * side: `ΔF = z ΔA / (π (y² + z² + 1)²)`,
//!
//! normalised so the whole hemicube sums to exactly 1. Visibility is the
//! z-buffer's. Elements whose back faces the centroid are drawn with the id
//! `u32::MAX` (they are solid: they hide what is behind them but receive
//! nothing). The hemicube is rotated about the normal by a per-element angle
//! hashed from the seed, which decorrelates aliasing between elements.

use super::{key, unit, FormFactors};
use crate::math::Frame;
use glam::DVec3;
use std::cell::RefCell;

/// Pixel id of empty pixels and of back-facing occluders.
const NONE: u32 = u32::MAX;
/// Largest vertex count after clipping a quad against 5 planes.
const MAX_CLIP: usize = 12;

/// Delta form factors of one resolution.
#[derive(Clone, Debug)]
pub(super) struct Tables {
    /// Pixels along an edge of the top face (even).
    res: usize,
    /// `res × res`, row-major from `y = -1`.
    top: Vec<f64>,
    /// `res × res/2`, row-major from the horizon `z = 0`.
    side: Vec<f64>,
}

impl Tables {
    /// Tables for `res` (even, ≥ 2) pixels along the top face.
    pub(super) fn new(res: u32) -> Tables {
        let res = res as usize;
        let rows = res / 2;
        let d = 2.0 / res as f64;
        let pi = std::f64::consts::PI;
        let mut top = Vec::with_capacity(res * res);
        for py in 0..res {
            for px in 0..res {
                let (x, y) = (-1.0 + (px as f64 + 0.5) * d, -1.0 + (py as f64 + 0.5) * d);
                let q = x * x + y * y + 1.0;
                top.push(d * d / (pi * q * q));
            }
        }
        let mut side = Vec::with_capacity(res * rows);
        for py in 0..rows {
            for px in 0..res {
                let (y, z) = (-1.0 + (px as f64 + 0.5) * d, (py as f64 + 0.5) * d);
                let q = y * y + z * z + 1.0;
                side.push(z * d * d / (pi * q * q));
            }
        }
        let total = top.iter().sum::<f64>() + 4.0 * side.iter().sum::<f64>();
        top.iter_mut().chain(side.iter_mut()).for_each(|v| *v /= total);
        Tables { res, top, side }
    }
}

/// An element seen from the hemicube centre, in the hemicube frame.
#[derive(Clone, Copy, Debug)]
struct Local {
    /// Corners relative to the centre, in `(s, t, n)` coordinates.
    v: [DVec3; 4],
    /// Number of corners.
    n: usize,
    /// Unit normal in the same frame.
    m: DVec3,
    /// Signed distance of the centre's plane offset: `(v₀ − c)·nⱼ` (< 0: front faces the centre).
    k: f64,
    /// Element id, or [`NONE`] for back-facing occluders.
    id: u32,
}

/// Per-thread reusable buffers.
#[derive(Default)]
struct Buffers {
    depth: Vec<f32>,
    ids: Vec<u32>,
    acc: Vec<f64>,
    touched: Vec<u32>,
    polys: Vec<Local>,
}

thread_local! {
    static BUFFERS: RefCell<Buffers> = RefCell::new(Buffers::default());
}

/// Local `(u, v, w)` → face coordinates `(right, up, depth)`.
#[inline(always)]
fn to_face(face: usize, p: DVec3) -> DVec3 {
    match face {
        0 => p,
        1 => DVec3::new(p.y, p.z, p.x),
        2 => DVec3::new(-p.y, p.z, -p.x),
        3 => DVec3::new(-p.x, p.z, p.y),
        _ => DVec3::new(p.x, p.z, -p.y),
    }
}

/// Sutherland–Hodgman against `plane · (a, b, c) + offset ≥ 0`, in place.
fn clip(poly: &mut [DVec3; MAX_CLIP], len: &mut usize, plane: DVec3, offset: f64) {
    let mut out = [DVec3::ZERO; MAX_CLIP];
    let mut n = 0usize;
    for k in 0..*len {
        let (a, b) = (poly[k], poly[(k + 1) % *len]);
        let (da, db) = (plane.dot(a) + offset, plane.dot(b) + offset);
        if da >= 0.0 && n < MAX_CLIP {
            out[n] = a;
            n += 1;
        }
        if (da >= 0.0) != (db >= 0.0) && n < MAX_CLIP {
            out[n] = a + (b - a) * (da / (da - db));
            n += 1;
        }
    }
    *poly = out;
    *len = n;
}

/// Row `i` by the hemicube.
pub(super) fn row(ff: &FormFactors, tables: &Tables, i: usize, out: &mut Vec<(u32, f32)>) {
    BUFFERS.with(|b| match b.try_borrow_mut() {
        Ok(mut b) => row_with(ff, tables, i, out, &mut b),
        // Re-entrant call (not expected): use fresh buffers.
        Err(_) => row_with(ff, tables, i, out, &mut Buffers::default()),
    })
}

fn row_with(ff: &FormFactors, tables: &Tables, i: usize, out: &mut Vec<(u32, f32)>, b: &mut Buffers) {
    let gi = &ff.geo[i];
    let n = ff.geo.len();
    let c = gi.center;
    let frame = Frame::from_normal(gi.normal.as_vec3());
    let (s0, t0) = (frame.s.as_dvec3(), frame.t.as_dvec3());
    let phi = std::f64::consts::TAU * unit(key(ff.seed, i as u64, 0x4845_4d49_4355_4245));
    let (sin, cos) = phi.sin_cos();
    let (s, t, nn) = (s0 * cos + t0 * sin, t0 * cos - s0 * sin, gi.normal);
    let local = |p: DVec3| DVec3::new(p.dot(s), p.dot(t), p.dot(nn));
    let eps = 1e-5 * gi.diam;

    b.polys.clear();
    for (j, gj) in ff.geo.iter().enumerate() {
        if j == i || gj.area <= 0.0 {
            continue;
        }
        let mut v = [DVec3::ZERO; 4];
        let mut above = false;
        for (lv, &w) in v.iter_mut().zip(gj.polygon()) {
            *lv = local(w - c);
            above |= lv.z > 0.0;
        }
        if !above {
            continue;
        }
        let k = (gj.corners[0] - c).dot(gj.normal);
        // Edge-on (coplanar with the centre): covers no pixel.
        if k.abs() <= 1e-7 * ((gj.corners[0] - c).length() + gj.diam) {
            continue;
        }
        let id = if k < 0.0 { j as u32 } else { NONE };
        b.polys.push(Local { v, n: gj.n, m: local(gj.normal), k, id });
    }

    let res = tables.res;
    let half = res as f64 * 0.5;
    b.depth.resize(res * res, 0.0);
    b.ids.resize(res * res, NONE);
    // The accumulator is all zeros between rows (entries are taken back
    // below); a row interrupted by a panic may have left some touched.
    for &j in &b.touched {
        if let Some(a) = b.acc.get_mut(j as usize) {
            *a = 0.0;
        }
    }
    b.touched.clear();
    b.acc.resize(n, 0.0);
    for face in 0..5 {
        let (h, y_off, table) = if face == 0 { (res, 1.0, &tables.top) } else { (res / 2, 0.0, &tables.side) };
        let pixels = res * h;
        b.depth[..pixels].fill(0.0);
        b.ids[..pixels].fill(NONE);
        for p in &b.polys {
            draw(face, p, eps, res, h, half, y_off, &mut b.depth[..pixels], &mut b.ids[..pixels]);
        }
        for (&id, &df) in b.ids[..pixels].iter().zip(table) {
            if id != NONE {
                let a = &mut b.acc[id as usize];
                if *a == 0.0 {
                    b.touched.push(id);
                }
                *a += df;
            }
        }
    }
    b.touched.sort_unstable();
    for &j in &b.touched {
        let f = std::mem::take(&mut b.acc[j as usize]);
        out.push((j, f as f32));
    }
    b.touched.clear();
}

/// Clips `p` to `face`'s frustum, projects and z-buffers it.
#[allow(clippy::too_many_arguments)]
fn draw(
    face: usize,
    p: &Local,
    eps: f64,
    w: usize,
    h: usize,
    half: f64,
    y_off: f64,
    depth: &mut [f32],
    ids: &mut [u32],
) {
    let mut poly = [DVec3::ZERO; MAX_CLIP];
    let mut len = p.n;
    for (q, &v) in poly.iter_mut().zip(&p.v[..p.n]) {
        *q = to_face(face, v);
    }
    // Near plane, then the four sides of the frustum.
    clip(&mut poly, &mut len, DVec3::Z, -eps);
    clip(&mut poly, &mut len, DVec3::new(-1.0, 0.0, 1.0), 0.0);
    clip(&mut poly, &mut len, DVec3::new(1.0, 0.0, 1.0), 0.0);
    clip(&mut poly, &mut len, DVec3::new(0.0, -1.0, 1.0), 0.0);
    let bottom = if face == 0 { DVec3::new(0.0, 1.0, 1.0) } else { DVec3::Y };
    clip(&mut poly, &mut len, bottom, 0.0);
    if len < 3 {
        return;
    }
    // Pixel coordinates: X = (a/c + 1) h, Y = (b/c + y_off) h with h = res/2.
    let mut xy = [(0.0f64, 0.0f64); MAX_CLIP];
    let (mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..len {
        let q = poly[k];
        let (x, y) = ((q.x / q.z + 1.0) * half, (q.y / q.z + y_off) * half);
        xy[k] = (x, y);
        ymin = ymin.min(y);
        ymax = ymax.max(y);
    }
    // 1/c = (m · (x, y, 1)) / k is affine in (X, Y).
    let m = to_face(face, p.m);
    let alpha = m.x / (half * p.k);
    let beta = m.y / (half * p.k);
    let gamma = (m.z - m.x - m.y * y_off) / p.k;
    let py0 = ((ymin - 0.5).ceil().max(0.0) as usize).min(h);
    let py1 = ((ymax - 0.5).ceil().max(0.0) as usize).min(h);
    for py in py0..py1 {
        let yc = py as f64 + 0.5;
        let (mut xl, mut xr) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in 0..len {
            let (a, b) = (xy[k], xy[(k + 1) % len]);
            // Endpoints in a fixed order: a shared edge gives identical spans.
            let (lo, hi) = if (a.1, a.0) < (b.1, b.0) { (a, b) } else { (b, a) };
            if lo.1 <= yc && yc < hi.1 {
                let x = lo.0 + (yc - lo.1) * (hi.0 - lo.0) / (hi.1 - lo.1);
                xl = xl.min(x);
                xr = xr.max(x);
            }
        }
        // (Also skips NaN spans.)
        if xl.partial_cmp(&xr) != Some(std::cmp::Ordering::Less) {
            continue;
        }
        let px0 = ((xl - 0.5).ceil().max(0.0) as usize).min(w);
        let px1 = ((xr - 0.5).ceil().max(0.0) as usize).min(w);
        let row = py * w;
        let base = beta * yc + gamma;
        for px in px0..px1 {
            let z = (alpha * (px as f64 + 0.5) + base) as f32;
            let d = &mut depth[row + px];
            if z > *d {
                *d = z;
                ids[row + px] = p.id;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_sum_to_one_and_match_the_analytic_face_shares() {
        let t = Tables::new(256);
        let top: f64 = t.top.iter().sum();
        let side: f64 = t.side.iter().sum();
        assert!((top + 4.0 * side - 1.0).abs() < 1e-12);
        // The top face is the polygon [-1,1]² at height 1: F = 4 × corner(1,1,1)
        // = 2/π (1/√2 atan(1/√2)) × 2 ≈ 0.5541; the midpoint rule is within 1e-4.
        let exact = 4.0 * (2.0 / 2f64.sqrt() * (1.0 / 2f64.sqrt()).atan()) / (2.0 * std::f64::consts::PI);
        assert!((top - exact).abs() < 1e-4, "{top} vs {exact}");
        assert!(t.top.iter().chain(&t.side).all(|&v| v > 0.0));
    }

    #[test]
    fn face_maps_are_rotations() {
        let (a, b) = (DVec3::new(0.3, -0.7, 0.2), DVec3::new(-0.1, 0.4, 0.9));
        for face in 0..5 {
            let (fa, fb) = (to_face(face, a), to_face(face, b));
            assert!((fa.dot(fb) - a.dot(b)).abs() < 1e-15);
            assert!((fa.cross(fb) - to_face(face, a.cross(b))).length() < 1e-15, "face {face} is a reflection");
        }
        // Each side face looks along a distinct horizontal axis; up is the normal.
        let dirs: Vec<DVec3> = (1..5)
            .map(|f| {
                let e = [DVec3::X, DVec3::Y, DVec3::Z].map(|v| to_face(f, v));
                DVec3::new(e[0].z, e[1].z, e[2].z)
            })
            .collect();
        assert_eq!(dirs, vec![DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y]);
        assert!((1..5).all(|f| to_face(f, DVec3::Z) == DVec3::Y));
    }
}
