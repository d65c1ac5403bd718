//! Form factors `Fᵢⱼ`, three ways.
//!
//! `Fᵢⱼ` is the fraction of the energy leaving the (diffuse) element `i` that
//! arrives at element `j`:
//!
//! `Fᵢⱼ = 1/Aᵢ ∫_{Aᵢ} ∫_{Aⱼ} cos θᵢ cos θⱼ V(x, y) / (π r²) dAⱼ dAᵢ`.
//!
//! Elements are one-sided: only the front (the side of
//! [`Element::normal`](super::Element::normal)) emits and receives, so
//! `Fᵢⱼ = 0` when `j` lies behind `i`'s plane or `i` behind `j`'s, and
//! `Fᵢᵢ = 0` (planar elements). Every element is an occluder for every other
//! pair, from both of its sides.
//!
//! * [`FormFactorMethod::Analytic`] — the point–polygon contour integral
//!   ([`point_to_polygon`], Lambert/Nusselt) averaged over a few Gauss points
//!   on the emitter, times the unoccluded fraction of jittered shadow rays.
//! * [`FormFactorMethod::Hemicube`] — Cohen & Greenberg's hemicube at the
//!   emitter's centroid: every element is z-buffered onto the five faces and
//!   `Fᵢⱼ` is the sum of the delta form factors of the pixels `j` wins.
//! * [`FormFactorMethod::Quadrature`] — a Gauss–Legendre tensor rule on both
//!   elements with a shadow ray per point pair, subdividing near pairs.
//!
//! [`FormFactors`] computes rows on demand (it is a
//! [`RowSource`]), from many threads at once; [`group_factor`] sums element
//! rows into patch- or shape-level factors.

mod analytic;
mod hemicube;
mod quadrature;

pub use analytic::point_to_polygon;

use super::{RadiosityMesh, RowSource};
use crate::accel::Bvh;
use crate::geometry::spawn_ray_to;
use crate::sampler::mix64;
use glam::DVec3;

/// How form factors are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FormFactorMethod {
    /// Point–polygon contour integral averaged over Gauss points on the
    /// emitter, times the visible fraction of `visibility_rays` jittered
    /// shadow rays per pair (0: no visibility test, everything unoccluded).
    Analytic {
        /// Shadow rays per element pair (0 disables the visibility test).
        visibility_rays: u32,
    },
    /// Hemicube at the emitter's centroid with `resolution`² pixels on the
    /// top face and `resolution` × `resolution/2` on each side face
    /// (clamped to 2..=4096 and rounded up to even).
    Hemicube {
        /// Pixels along an edge of the top face.
        resolution: u32,
    },
    /// Gauss–Legendre tensor rule of `order` points per axis on both
    /// elements (clamped to 1..=8), a shadow ray per point pair, adaptive
    /// subdivision of near pairs (whose finest, touching sub-pairs take the
    /// inner integral exactly, by the contour integral).
    Quadrature {
        /// Gauss points per axis and element.
        order: u32,
    },
}

/// Cached geometry of one element, in `f64`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Geo {
    /// Corners (`corners[3]` unused for triangles).
    pub corners: [DVec3; 4],
    /// Number of corners (3 or 4).
    pub n: usize,
    /// Centroid.
    pub center: DVec3,
    /// Unit front normal.
    pub normal: DVec3,
    /// Area (0 for degenerate elements, which are skipped everywhere).
    pub area: f64,
    /// Diameter (longest distance between two corners).
    pub diam: f64,
}

impl Geo {
    fn new(e: &super::Element) -> Geo {
        let n = (e.n_corners as usize).clamp(3, 4);
        let corners = e.corners.map(|c| c.as_dvec3());
        let normal = e.normal.as_dvec3().normalize_or_zero();
        let mut diam = 0.0f64;
        for a in 0..n {
            for b in a + 1..n {
                diam = diam.max(corners[a].distance(corners[b]));
            }
        }
        let finite = corners[..n].iter().all(|c| c.is_finite());
        let area = e.area as f64;
        let ok = finite && area > 0.0 && area.is_finite() && normal != DVec3::ZERO && e.n_corners >= 3;
        Geo {
            corners,
            n,
            center: e.center.as_dvec3(),
            normal,
            area: if ok { area } else { 0.0 },
            diam: if ok { diam } else { 0.0 },
        }
    }

    /// The corners actually used.
    #[inline]
    pub fn polygon(&self) -> &[DVec3] {
        &self.corners[..self.n]
    }

    /// Point at parametric `(s, t)` in `[0,1]²` and the Jacobian `|∂x/∂s × ∂x/∂t|`:
    /// bilinear for quads, Duffy's collapsed square for triangles
    /// (barycentrics `(1-s, s(1-t), s t)`, Jacobian `2A s`).
    #[inline]
    pub fn map(&self, s: f64, t: f64) -> (DVec3, f64) {
        let c = &self.corners;
        if self.n == 4 {
            let p = (c[0] * (1.0 - s) + c[1] * s) * (1.0 - t) + (c[3] * (1.0 - s) + c[2] * s) * t;
            let ds = (c[1] - c[0]) * (1.0 - t) + (c[2] - c[3]) * t;
            let dt = (c[3] - c[0]) * (1.0 - s) + (c[2] - c[1]) * s;
            (p, ds.cross(dt).length())
        } else {
            let (e1, e2) = (c[1] - c[0], c[2] - c[0]);
            let p = c[0] + e1 * (s * (1.0 - t)) + e2 * (s * t);
            (p, e1.cross(e2).length() * s)
        }
    }

    /// Is any corner of `other` strictly in front of this element's plane
    /// (by more than the rounding error of `f32` positions, so coplanar
    /// elements far from the origin do not see each other)?
    #[inline]
    pub fn sees(&self, other: &Geo) -> bool {
        let eps = 1e-6 * (self.diam + other.diam) + 5e-7 * self.center.abs().max_element();
        other.polygon().iter().any(|&c| (c - self.center).dot(self.normal) > eps)
    }
}

/// Gauss–Legendre nodes and weights on `[0, 1]` (weights sum to 1).
pub(crate) fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let n = n.max(1);
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        // Newton on P_n from Tricomi's initial guess.
        let mut x = (std::f64::consts::PI * (k as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0f64, x);
            for m in 2..=n {
                let p2 = ((2 * m - 1) as f64 * x * p1 - (m - 1) as f64 * p0) / m as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 1 { x } else { p1 };
            let pm = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (x * pn - pm) / (x * x - 1.0);
            let dx = pn / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        out.push((0.5 * (1.0 - x), 0.5 * w));
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// A well-mixed 64-bit key for `(seed, a, b)`.
#[inline]
pub(crate) fn key(seed: u64, a: u64, b: u64) -> u64 {
    mix64(seed ^ mix64(a.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ mix64(b ^ 0x5851_f42d_4c95_7f2d)))
}

/// Uniform `[0, 1)` from a hash.
#[inline]
pub(crate) fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Computes form-factor rows on demand; implements [`RowSource`] (`Sync`:
/// rows may be computed from many threads at once, and a row depends only on
/// the mesh, the method, the seed and the row index — never on threads).
pub struct FormFactors<'a> {
    mesh: &'a RadiosityMesh,
    method: FormFactorMethod,
    seed: u64,
    bvh: Bvh,
    geo: Vec<Geo>,
    /// Gauss rule of the quadrature method (empty otherwise).
    gauss: Vec<(f64, f64)>,
    /// Delta-form-factor tables of the hemicube method.
    hemicube: Option<hemicube::Tables>,
    /// Index multiplier pairing the emitter's and receiver's lattice points
    /// of the analytic visibility rays (coprime with their number).
    lattice_mul: u32,
}

impl std::fmt::Debug for FormFactors<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FormFactors")
            .field("elements", &self.geo.len())
            .field("method", &self.method)
            .field("seed", &self.seed)
            .finish()
    }
}

fn gcd(mut a: u32, mut b: u32) -> u32 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

impl<'a> FormFactors<'a> {
    /// Form factors between the elements of `mesh`, with visibility through a
    /// BVH built here over [`RadiosityMesh::triangles`] (every element is an
    /// occluder). `seed` keys the jittered visibility rays (analytic) and the
    /// hemicube rotations deterministically, by a hash of the seed, the
    /// element indices and the ray index.
    pub fn new(mesh: &'a RadiosityMesh, method: FormFactorMethod, seed: u64) -> FormFactors<'a> {
        let method = match method {
            FormFactorMethod::Hemicube { resolution } => {
                let r = resolution.clamp(2, 4096);
                FormFactorMethod::Hemicube { resolution: r + (r & 1) }
            }
            FormFactorMethod::Quadrature { order } => FormFactorMethod::Quadrature { order: order.clamp(1, 8) },
            m => m,
        };
        let (tris, _) = mesh.triangles();
        let bvh = Bvh::build(&tris);
        let geo = mesh.elements.iter().map(Geo::new).collect();
        let gauss = match method {
            FormFactorMethod::Quadrature { order } => gauss_legendre(order as usize),
            _ => Vec::new(),
        };
        let hemicube = match method {
            FormFactorMethod::Hemicube { resolution } => Some(hemicube::Tables::new(resolution)),
            _ => None,
        };
        let lattice_mul = match method {
            FormFactorMethod::Analytic { visibility_rays: n } if n > 2 => {
                let mut a = ((n as f64 * 0.381_966) as u32) | 1;
                while gcd(a, n) != 1 {
                    a += 1;
                }
                a
            }
            _ => 1,
        };
        FormFactors { mesh, method, seed, bvh, geo, gauss, hemicube, lattice_mul }
    }

    /// The method (with its parameter clamped as documented).
    pub fn method(&self) -> FormFactorMethod {
        self.method
    }

    /// The mesh the factors are computed for.
    pub fn mesh(&self) -> &'a RadiosityMesh {
        self.mesh
    }

    /// Is the open segment between surface points `x` on `i` and `y` on `j`
    /// free of occluders? (Both ends are offset off their own elements.)
    #[inline]
    pub(crate) fn visible(&self, x: DVec3, ni: DVec3, y: DVec3, nj: DVec3) -> bool {
        let (ray, t_max) = spawn_ray_to(x.as_vec3(), ni.as_vec3(), y.as_vec3(), nj.as_vec3());
        !self.bvh.occluded(&ray, t_max)
    }

    /// Does the pair `(i, j)` possibly exchange energy (distinct, non-degenerate,
    /// each partly in front of the other)?
    #[inline]
    pub(crate) fn pair_faces(&self, i: usize, j: usize) -> bool {
        let (gi, gj) = (&self.geo[i], &self.geo[j]);
        i != j && gj.area > 0.0 && gi.sees(gj) && gj.sees(gi)
    }
}

impl RowSource for FormFactors<'_> {
    fn len(&self) -> usize {
        self.geo.len()
    }

    fn row(&self, i: usize, out: &mut Vec<(u32, f32)>) {
        out.clear();
        if i >= self.geo.len() || self.geo[i].area <= 0.0 {
            return;
        }
        match self.method {
            FormFactorMethod::Analytic { visibility_rays } => analytic::row(self, i, visibility_rays, out),
            FormFactorMethod::Hemicube { .. } => {
                if let Some(t) = &self.hemicube {
                    hemicube::row(self, t, i, out)
                }
            }
            FormFactorMethod::Quadrature { .. } => quadrature::row(self, i, out),
        }
    }
}

/// Patch- or shape-level factor from element rows:
/// `F_{S→T} = Σ_{i∈S} Aᵢ Σ_{j∈T} Fᵢⱼ / Σ_{i∈S} Aᵢ` for the element index
/// sets `from` (S) and `to` (T). Rows are computed in parallel; the result
/// does not depend on the thread count. Returns 0 when S has no area;
/// out-of-range indices are ignored.
pub fn group_factor(mesh: &RadiosityMesh, rows: &dyn RowSource, from: &[u32], to: &[u32]) -> f64 {
    use rayon::prelude::*;
    let n = rows.len().min(mesh.len());
    let mut in_t = vec![false; n];
    for &j in to {
        if let Some(f) = in_t.get_mut(j as usize) {
            *f = true;
        }
    }
    let parts: Vec<(f64, f64)> = from
        .par_iter()
        .filter(|&&i| (i as usize) < n)
        .map_init(Vec::new, |buf, &i| {
            rows.row(i as usize, buf);
            let s: f64 = buf.iter().filter(|(j, _)| in_t.get(*j as usize) == Some(&true)).map(|e| e.1 as f64).sum();
            let a = mesh.elements[i as usize].area as f64;
            (a * s, a)
        })
        .collect();
    let (num, den) = parts.iter().fold((0.0, 0.0), |acc, p| (acc.0 + p.0, acc.1 + p.1));
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
}

/// Element indices of all patches of scene shape `shape` (a convenience for
/// [`group_factor`]).
pub fn shape_elements(mesh: &RadiosityMesh, shape: u32) -> Vec<u32> {
    mesh.patches.iter().filter(|p| p.shape == shape).flat_map(|p| p.elements.clone()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_rules_integrate_polynomials_exactly() {
        for n in 1..=8usize {
            let g = gauss_legendre(n);
            assert_eq!(g.len(), n);
            // Exact to degree 2n-1: ∫₀¹ x^k = 1/(k+1).
            for k in 0..2 * n {
                let q: f64 = g.iter().map(|&(x, w)| w * x.powi(k as i32)).sum();
                assert!((q - 1.0 / (k as f64 + 1.0)).abs() < 1e-13, "n={n} k={k} q={q}");
            }
            assert!(g.iter().all(|&(x, w)| x > 0.0 && x < 1.0 && w > 0.0));
        }
    }

    /// Two unit squares facing each other one apart, plus a zero-area
    /// element and a triangle, built by hand.
    fn tiny_mesh() -> RadiosityMesh {
        use crate::math::Vec3;
        use crate::radiosity::Element;
        let el = |c: [Vec3; 4], n: u8, normal: Vec3| {
            let (area, center) = crate::radiosity::mesh::polygon_area_centroid(&c[..n as usize]);
            Element { patch: 0, corners: c, vertex_ids: [0; 4], n_corners: n, center, normal, area }
        };
        let (o, x, y) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        let z = Vec3::Z;
        RadiosityMesh {
            elements: vec![
                el([o, x, x + y, y], 4, z),
                el([z, z + y, z + x + y, z + x], 4, -z),
                el([o + 0.5 * z; 4], 4, z),
                el([z * 0.9, z * 0.9 + y * 0.1, z * 0.9 + x * 0.1, Vec3::ZERO], 3, -z),
            ],
            ..RadiosityMesh::default()
        }
    }

    #[test]
    fn degenerate_elements_give_empty_rows_and_are_never_targets() {
        let m = tiny_mesh();
        for method in [
            FormFactorMethod::Analytic { visibility_rays: 4 },
            FormFactorMethod::Analytic { visibility_rays: 0 },
            FormFactorMethod::Hemicube { resolution: 33 },
            FormFactorMethod::Quadrature { order: 0 },
        ] {
            let ff = FormFactors::new(&m, method, 5);
            let mut row = vec![(7, 1.0)];
            ff.row(2, &mut row);
            assert!(row.is_empty(), "{method:?}");
            for i in [0, 1, 3] {
                ff.row(i, &mut row);
                assert!(
                    row.iter().all(|&(j, f)| j != 2 && j as usize != i && f > 0.0 && f <= 1.0),
                    "{method:?} {row:?}"
                );
            }
            // Square 0 sees square 1 and the small triangle (0.9 up, facing down).
            ff.row(0, &mut row);
            assert_eq!(row.iter().map(|e| e.0).collect::<Vec<_>>(), vec![1, 3], "{method:?}");
        }
        // Clamping.
        let ff = FormFactors::new(&m, FormFactorMethod::Hemicube { resolution: 33 }, 0);
        assert_eq!(ff.method(), FormFactorMethod::Hemicube { resolution: 34 });
        let ff = FormFactors::new(&m, FormFactorMethod::Quadrature { order: 99 }, 0);
        assert_eq!(ff.method(), FormFactorMethod::Quadrature { order: 8 });
    }

    #[test]
    fn parametric_maps_have_the_element_area() {
        let quad = Geo {
            corners: [DVec3::ZERO, DVec3::new(2.0, 0.0, 0.0), DVec3::new(2.5, 1.0, 0.0), DVec3::new(0.0, 1.0, 0.0)],
            n: 4,
            center: DVec3::ZERO,
            normal: DVec3::Z,
            area: 2.25,
            diam: 2.7,
        };
        let tri = Geo { n: 3, area: 1.0, ..quad };
        let g = gauss_legendre(3);
        for e in [quad, tri] {
            let a: f64 = g.iter().flat_map(|&(s, ws)| g.iter().map(move |&(t, wt)| ws * wt * e.map(s, t).1)).sum();
            assert!((a - e.area).abs() < 1e-12, "{a} vs {}", e.area);
        }
    }
}

/// Rows longer than this are split over rayon tasks (shooting computes one
/// row at a time on large meshes; stored matrices are already parallel over rows).
const PARALLEL_ROW: usize = 8192;

/// Pushes `(j, f(j))` for every `j` in `0..n` where `f` gives a factor, in
/// increasing `j` (so the row is the same for any thread count).
fn for_each_target(n: usize, out: &mut Vec<(u32, f32)>, f: impl Fn(usize) -> Option<f32> + Sync) {
    if n < PARALLEL_ROW {
        out.extend((0..n).filter_map(|j| f(j).map(|v| (j as u32, v))));
        return;
    }
    use rayon::prelude::*;
    let chunks: Vec<Vec<(u32, f32)>> = (0..n)
        .into_par_iter()
        .chunks(2048)
        .map(|js| js.into_iter().filter_map(|j| f(j).map(|v| (j as u32, v))).collect())
        .collect();
    for c in chunks {
        out.extend_from_slice(&c);
    }
}

#[cfg(test)]
mod row_split_tests {
    use super::*;

    #[test]
    fn parallel_rows_equal_sequential_ones() {
        let f = |j: usize| if j.is_multiple_of(3) { Some(j as f32 * 0.5) } else { None };
        let expected: Vec<(u32, f32)> = (0..20_000).filter_map(|j| f(j).map(|v| (j as u32, v))).collect();
        let mut out = Vec::new();
        for_each_target(20_000, &mut out, f);
        assert_eq!(out, expected);
        let mut small = Vec::new();
        for_each_target(10, &mut small, f);
        assert_eq!(small, expected[..4].to_vec());
    }
}
