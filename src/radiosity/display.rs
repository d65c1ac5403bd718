//! Displaying a radiosity solution: ray-cast the element mesh from the scene
//! camera and show each surface point's radiance, either flat (the element's
//! value) or Gouraud-interpolated from the per-vertex values of
//! [`super::interpolate::vertex_radiance`].
//!
//! Because the radiosity solution is view-independent, an image costs one
//! closest-hit query per camera sample; the result is directly comparable
//! with the path tracer's image of the same scene (both are radiance).

use super::interpolate::vertex_radiance;
use super::mesh::{Element, RadiosityMesh};
use crate::accel::{Bvh, Hit};
use crate::camera::PerspectiveCamera;
use crate::film::{Film, Filter};
use crate::geometry::Ray;
use crate::image::RgbImage;
use crate::math::{Vec2, Vec3};
use crate::sampler::SampleStream;
use crate::scene::Scene;
use crate::spectrum::Rgb;
use rayon::prelude::*;
use std::collections::HashMap;

/// Marks an element without a coincident back-to-back partner.
const NO_TWIN: u32 = u32::MAX;

/// A radiosity solution prepared for ray queries: a BVH over the element
/// triangles ([`RadiosityMesh::triangles`]) plus element and vertex radiance.
///
/// Elements are one-sided: a ray reaching an element from behind sees black,
/// except where another element lies back-to-back on the same spot (the two
/// faces of a two-sided emitter), in which case that element is shown.
#[derive(Clone)]
pub struct SolutionView {
    bvh: Bvh,
    /// Element of each BVH triangle.
    owner: Vec<u32>,
    elements: Vec<Element>,
    /// Coincident element facing the other way, or [`NO_TWIN`].
    twin: Vec<u32>,
    /// Number of mesh vertices (length of `vertex_radiance`).
    n_vertices: usize,
    element_radiance: Vec<Rgb>,
    vertex_radiance: Vec<Rgb>,
}

impl SolutionView {
    /// Builds the view of `mesh` with per-element radiance `element` and
    /// per-vertex radiance `vertex` (see [`vertex_radiance`]).
    ///
    /// Panics if `element` or `vertex` does not have one value per element
    /// or vertex of `mesh`. An empty mesh gives a view in which every ray
    /// misses.
    pub fn new(mesh: &RadiosityMesh, element: &[Rgb], vertex: &[Rgb]) -> SolutionView {
        let (tris, owner) = mesh.triangles();
        let bvh = Bvh::build(&tris);
        let twin = find_twins(&mesh.elements);
        let mut view = SolutionView {
            bvh,
            owner,
            elements: mesh.elements.clone(),
            twin,
            n_vertices: mesh.vertices.len(),
            element_radiance: Vec::new(),
            vertex_radiance: Vec::new(),
        };
        view.check_vertex_ids();
        view.set_radiance(element, vertex);
        view
    }

    /// Like [`SolutionView::new`], computing the vertex radiance with
    /// [`vertex_radiance`].
    pub fn from_element_radiance(mesh: &RadiosityMesh, element: &[Rgb]) -> SolutionView {
        SolutionView::new(mesh, element, &vertex_radiance(mesh, element))
    }

    /// Panics if an element refers to a vertex that does not exist.
    fn check_vertex_ids(&self) {
        let n_vertices = self.n_vertices;
        for (i, e) in self.elements.iter().enumerate() {
            for &v in &e.vertex_ids[..e.n_corners as usize] {
                assert!((v as usize) < n_vertices, "element {i} uses vertex {v} of {n_vertices}");
            }
        }
    }

    /// Replaces the displayed radiance (e.g. after more solver iterations)
    /// without rebuilding the BVH. Panics on length mismatches, as
    /// [`SolutionView::new`].
    pub fn set_radiance(&mut self, element: &[Rgb], vertex: &[Rgb]) {
        assert_eq!(
            element.len(),
            self.elements.len(),
            "SolutionView: {} element values for {} elements",
            element.len(),
            self.elements.len()
        );
        let n_vertices = self.n_vertices;
        assert_eq!(vertex.len(), n_vertices, "SolutionView: {} vertex values for {n_vertices} vertices", vertex.len());
        self.element_radiance = element.to_vec();
        self.vertex_radiance = vertex.to_vec();
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.elements.len()
    }

    /// True when there are no elements (every ray misses).
    pub fn is_empty(&self) -> bool {
        self.elements.is_empty()
    }

    /// Per-element radiance shown in flat mode.
    pub fn element_radiance(&self) -> &[Rgb] {
        &self.element_radiance
    }

    /// Per-vertex radiance used for Gouraud interpolation.
    pub fn vertex_radiance(&self) -> &[Rgb] {
        &self.vertex_radiance
    }

    /// Closest hit of `ray` with the element mesh, `t` in `(0, ∞)`;
    /// `hit.prim` indexes [`RadiosityMesh::triangles`].
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.bvh.intersect(ray, f32::INFINITY)
    }

    /// Element index of a hit's triangle.
    pub fn element_of(&self, hit: &Hit) -> Option<usize> {
        self.owner.get(hit.prim as usize).map(|&e| e as usize)
    }

    /// Radiance seen along `ray` at `hit` (from [`SolutionView::intersect`]):
    /// the element's value when `flat`, else the Gouraud interpolation of its
    /// corner values (bilinear over quads, barycentric over triangles). Black
    /// when the ray arrives from the element's back.
    pub fn radiance_at(&self, ray: &Ray, hit: &Hit, flat: bool) -> Rgb {
        let Some(mut e) = self.element_of(hit) else { return Rgb::ZERO };
        if ray.d.dot(self.elements[e].normal) >= 0.0 {
            match self.twin[e] {
                NO_TWIN => return Rgb::ZERO,
                t => e = t as usize,
            }
        }
        if flat {
            return self.element_radiance[e];
        }
        let el = &self.elements[e];
        let p = ray.at(hit.t);
        let v = |k: usize| self.vertex_radiance[el.vertex_ids[k] as usize];
        if el.n_corners == 4 {
            let (s, t) = inverse_bilinear(&el.corners, el.normal, p);
            v(0) * ((1.0 - s) * (1.0 - t)) + v(1) * (s * (1.0 - t)) + v(2) * (s * t) + v(3) * ((1.0 - s) * t)
        } else {
            let b = barycentric(&el.corners, el.normal, p);
            v(0) * b[0] + v(1) * b[1] + v(2) * b[2]
        }
    }

    /// Radiance seen along `ray`: [`SolutionView::radiance_at`] of the
    /// closest hit, black when the ray misses.
    pub fn radiance_along(&self, ray: &Ray, flat: bool) -> Rgb {
        self.intersect(ray).map(|hit| self.radiance_at(ray, &hit, flat)).unwrap_or(Rgb::ZERO)
    }
}

impl std::fmt::Debug for SolutionView {
    /// A summary (the per-element arrays are far too large to print).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SolutionView")
            .field("elements", &self.elements.len())
            .field("vertices", &self.n_vertices)
            .field("back_to_back", &self.twin.iter().filter(|&&t| t != NO_TWIN).count())
            .field("bvh", &self.bvh)
            .finish()
    }
}

/// Pairs up elements lying back-to-back on the same spot (equal centroid and
/// area within a small tolerance, opposite normals), found through a hash
/// grid of centroids.
fn find_twins(elements: &[Element]) -> Vec<u32> {
    let mut twin = vec![NO_TWIN; elements.len()];
    let tol = |e: &Element| 1e-3 * e.area.max(0.0).sqrt() + 1e-5 * e.center.abs().max_element();
    let ok = |e: &Element| e.center.is_finite() && e.area.is_finite() && e.area > 0.0;
    let cell = 2.0 * elements.iter().filter(|e| ok(e)).map(tol).fold(0.0f32, f32::max);
    if cell <= 0.0 || !cell.is_finite() {
        return twin;
    }
    let key = |p: Vec3| {
        let q = (p / cell).floor();
        (q.x as i64, q.y as i64, q.z as i64)
    };
    let mut grid: HashMap<(i64, i64, i64), Vec<u32>> = HashMap::new();
    for (i, e) in elements.iter().enumerate().filter(|(_, e)| ok(e)) {
        grid.entry(key(e.center)).or_default().push(i as u32);
    }
    for (i, e) in elements.iter().enumerate().filter(|(_, e)| ok(e)) {
        let (k, r) = (key(e.center), tol(e));
        let mut best: Option<(f32, u32)> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(list) = grid.get(&(k.0 + dx, k.1 + dy, k.2 + dz)) else { continue };
                    for &j in list {
                        let o = &elements[j as usize];
                        let d = (o.center - e.center).length();
                        if j as usize != i
                            && e.normal.dot(o.normal) < -0.999
                            && d <= r
                            && (o.area - e.area).abs() <= 1e-3 * e.area
                            && best.is_none_or(|(bd, _)| d < bd)
                        {
                            best = Some((d, j));
                        }
                    }
                }
            }
        }
        if let Some((_, j)) = best {
            twin[i] = j;
        }
    }
    twin
}

/// The two coordinate axes to keep when projecting a plane with normal `n`.
fn projection_axes(n: Vec3) -> (usize, usize) {
    let a = n.abs();
    if a.x >= a.y && a.x >= a.z {
        (1, 2)
    } else if a.y >= a.z {
        (2, 0)
    } else {
        (0, 1)
    }
}

/// Clamped barycentric coordinates of `p` in triangle `c[0..3]` (plane normal `n`).
fn barycentric(c: &[Vec3; 4], n: Vec3, p: Vec3) -> [f32; 3] {
    let (ax, ay) = projection_axes(n);
    let q = |v: Vec3| [(v[ax] - c[0][ax]) as f64, (v[ay] - c[0][ay]) as f64];
    let (b, cc, pp) = (q(c[1]), q(c[2]), q(p));
    let det = b[0] * cc[1] - b[1] * cc[0];
    if det == 0.0 || !det.is_finite() {
        return [1.0 / 3.0; 3];
    }
    let b1 = ((pp[0] * cc[1] - pp[1] * cc[0]) / det).clamp(0.0, 1.0);
    let b2 = ((b[0] * pp[1] - b[1] * pp[0]) / det).clamp(0.0, 1.0);
    let (b1, b2) = if b1 + b2 > 1.0 { (b1 / (b1 + b2), b2 / (b1 + b2)) } else { (b1, b2) };
    [(1.0 - b1 - b2) as f32, b1 as f32, b2 as f32]
}

/// Parametric coordinates `(s, t) ∈ [0,1]²` of `p` in the bilinear quad
/// `c` (see [`Element::point_at`]), solving the quadratic of the inverse
/// bilinear map in the quad's plane.
fn inverse_bilinear(c: &[Vec3; 4], n: Vec3, p: Vec3) -> (f32, f32) {
    let (ax, ay) = projection_axes(n);
    let q = |v: Vec3| [(v[ax] - c[0][ax]) as f64, (v[ay] - c[0][ay]) as f64];
    let cross = |u: [f64; 2], v: [f64; 2]| u[0] * v[1] - u[1] * v[0];
    // P(s, t) = a + s e + t f + s t g, a = c0 (the origin here).
    let (e, f, c2, h) = (q(c[1]), q(c[3]), q(c[2]), q(p));
    let g = [c2[0] - e[0] - f[0], c2[1] - e[1] - f[1]];
    let (k2, k1, k0) = (cross(g, f), cross(e, f) + cross(h, g), cross(h, e));
    // Root nearest to [0, 1] of k2 t² + k1 t + k0 = 0.
    let dist = |t: f64| if t.is_finite() { (-t).max(t - 1.0).max(0.0) } else { f64::INFINITY };
    let t = if k2.abs() <= 1e-9 * k1.abs() {
        -k0 / k1
    } else {
        let disc = (k1 * k1 - 4.0 * k0 * k2).max(0.0).sqrt();
        let qq = -0.5 * (k1 + disc.copysign(k1));
        let (r1, r2) = (qq / k2, k0 / qq);
        if dist(r1) <= dist(r2) {
            r1
        } else {
            r2
        }
    };
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.5 };
    let d = [e[0] + g[0] * t, e[1] + g[1] * t];
    let s = if d[0].abs() >= d[1].abs() { (h[0] - f[0] * t) / d[0] } else { (h[1] - f[1] * t) / d[1] };
    let s = if s.is_finite() { s.clamp(0.0, 1.0) } else { 0.5 };
    (s as f32, t as f32)
}

/// Renders the radiosity solution from the scene's camera into a film of the
/// scene's resolution and crop window, reconstructed with the scene's pixel
/// filter: `spp` samples per pixel (at least 1), placed by deterministic
/// [`SampleStream`]s keyed like the path tracer's (scene sampler kind and
/// seed, global pixel index, sample index), so the image is independent of
/// the thread count. `flat` shows element values instead of the Gouraud
/// interpolation. Rows are rendered in parallel on the current rayon pool.
pub fn render_solution(scene: &Scene, view: &SolutionView, flat: bool, spp: u32) -> Film {
    let full = (scene.film.xresolution, scene.film.yresolution);
    let mut film = Film::from_settings(&scene.film, Vec::new());
    let camera = PerspectiveCamera::new(&scene.camera, full);
    let filter = Filter::new(&scene.film.filter);
    let (kind, seed) = (scene.sampler.kind, scene.sampler.seed);
    let spp = spp.max(1);
    film.par_rows_mut().for_each(|mut row| {
        let y = row.y;
        for x in row.x_range() {
            let pixel = y as u64 * full.0 as u64 + x as u64;
            for s in 0..spp {
                let mut stream = SampleStream::new(kind, seed, pixel, s);
                let fs = filter.sample(stream.next_2d());
                let p_film = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + fs.offset;
                let ray = camera.generate_ray(p_film);
                row.add_sample(x, fs.weight, view.radiance_along(&ray, flat), &[]);
            }
        }
    });
    film
}

/// [`render_solution`] resolved to an image of the film's bounds.
pub fn render_solution_image(scene: &Scene, view: &SolutionView, flat: bool, spp: u32) -> RgbImage {
    render_solution(scene, view, flat, spp).resolve()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_bilinear_round_trips() {
        let n = Vec3::Z;
        let quads = [
            [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
            [Vec3::ZERO, Vec3::new(2.0, 0.0, 0.0), Vec3::new(1.5, 1.0, 0.0), Vec3::new(0.3, 0.8, 0.0)],
            [Vec3::new(5.0, 5.0, 1.0), Vec3::new(7.0, 5.5, 1.0), Vec3::new(7.2, 8.0, 1.0), Vec3::new(4.0, 7.0, 1.0)],
        ];
        for c in quads {
            let el = Element {
                patch: 0,
                corners: c,
                vertex_ids: [0, 1, 2, 3],
                n_corners: 4,
                center: Vec3::ZERO,
                normal: n,
                area: 1.0,
            };
            for (s, t) in [(0.0, 0.0), (1.0, 1.0), (0.25, 0.75), (0.9, 0.1), (0.5, 0.5), (1.0, 0.0)] {
                let (s2, t2) = inverse_bilinear(&c, n, el.point_at(s, t));
                assert!((s2 - s).abs() < 1e-4 && (t2 - t).abs() < 1e-4, "{c:?}: ({s}, {t}) → ({s2}, {t2})");
            }
        }
    }

    #[test]
    fn barycentric_round_trips() {
        let c = [Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, 2.0, 1.5), Vec3::new(0.0, 0.5, 3.0), Vec3::ZERO];
        let n = (c[1] - c[0]).cross(c[2] - c[0]).normalize();
        let p = c[0] * 0.2 + c[1] * 0.3 + c[2] * 0.5;
        let b = barycentric(&c, n, p);
        assert!((b[0] - 0.2).abs() < 1e-5 && (b[1] - 0.3).abs() < 1e-5 && (b[2] - 0.5).abs() < 1e-5, "{b:?}");
    }

    #[test]
    fn empty_view_misses() {
        let view = SolutionView::new(&RadiosityMesh::default(), &[], &[]);
        assert!(view.is_empty());
        assert_eq!(view.radiance_along(&Ray::new(Vec3::ZERO, Vec3::Z), false), Rgb::ZERO);
    }
}
