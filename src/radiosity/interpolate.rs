//! Element radiance → per-vertex radiance, for smooth (Gouraud) display and
//! lit-mesh export.
//!
//! A radiosity solution is constant per element; displaying it smoothly needs
//! a value at every element corner. Vertices belong to exactly one patch
//! ([`RadiosityMesh::vertices`] are not shared across patches), and values
//! are only ever combined within a patch, so creases between patches stay
//! sharp.
//!
//! * **Interior vertices** get the area-weighted average of the elements
//!   around them. On a regular grid the adjacent element centroids are placed
//!   symmetrically about the vertex, so this is exact for a linear field.
//! * **Boundary vertices of quad grids** are *extrapolated* (Cohen & Wallace,
//!   *Radiosity and Realistic Image Synthesis* §8; Ashdown's HELIOS): along
//!   each grid direction that ends at the vertex, the value is
//!   `1.5 · (row of elements touching the boundary) − 0.5 · (next row
//!   inward)`, the rows being area-weighted averages over the elements beside
//!   the vertex; corners extrapolate in both directions (the tensor product,
//!   weights `2.25, −0.75, −0.75, 0.25`). A plain average would pull boundary
//!   values toward the patch interior and visibly darken bright edges; the
//!   extrapolation is exact for a linear field. A direction with a single
//!   element row cannot be extrapolated and uses that row's value.
//! * **Boundary vertices of triangle grids** use the analogous rule on the
//!   barycentric grid: a linear least-squares fit `B ≈ c₀ + c₁ i + c₂ j` (grid
//!   coordinates) to the elements whose centroids lie within two grid steps
//!   of the vertex, evaluated at the vertex. Like the quad rule it
//!   extrapolates and reproduces linear fields exactly. (The triangle grid
//!   has no rows of elements centred on a boundary vertex, so the quad rule's
//!   `1.5/−0.5` weights have no direct counterpart.)
//! * A patch with a single element gives all its vertices that element's value.
//! * Results are clamped to be non-negative (extrapolation can overshoot
//!   below zero next to a sharp shadow boundary); NaN becomes 0.

use super::mesh::{Patch, PatchGrid, RadiosityMesh};
use crate::spectrum::Rgb;

/// Per-vertex radiance for a per-element field (one value per
/// [`RadiosityMesh::vertices`] entry), by the rules of the [module
/// documentation](self): area-weighted averages inside patches, linear
/// extrapolation on patch boundaries, clamped to `≥ 0`.
///
/// An empty mesh gives an empty vector; vertices not owned by any patch get
/// zero. Panics if `element.len()` differs from the number of elements.
pub fn vertex_radiance(mesh: &RadiosityMesh, element: &[Rgb]) -> Vec<Rgb> {
    assert_eq!(
        element.len(),
        mesh.elements.len(),
        "vertex_radiance: {} element values for {} elements",
        element.len(),
        mesh.elements.len()
    );
    let mut out = vec![Rgb::ZERO; mesh.vertices.len()];
    for patch in &mesh.patches {
        let (e, v) = (&patch.elements, &patch.vertices);
        let valid = e.start <= e.end
            && v.start <= v.end
            && e.end as usize <= mesh.elements.len()
            && v.end as usize <= mesh.vertices.len();
        if !valid || e.is_empty() || v.is_empty() {
            continue;
        }
        if e.len() == 1 {
            let value = element[e.start as usize];
            out[v.start as usize..v.end as usize].fill(value);
            continue;
        }
        let done = match patch.grid {
            PatchGrid::Quad { nu, nv } => quad_patch(mesh, patch, nu, nv, element, &mut out),
            PatchGrid::Triangle { n } => triangle_patch(mesh, patch, n, element, &mut out),
            PatchGrid::Adaptive => false,
        };
        if !done {
            average_patch(mesh, patch, element, &mut out);
        }
    }
    for v in &mut out {
        // `f32::max` returns the other operand for NaN, so NaN → 0 as well.
        *v = Rgb::new(v.r.max(0.0), v.g.max(0.0), v.b.max(0.0));
    }
    out
}

/// Area-weighted average of `ids` (plain average when all areas are zero).
fn area_average(mesh: &RadiosityMesh, element: &[Rgb], ids: impl Iterator<Item = u32> + Clone) -> Rgb {
    let mut sum = Rgb::ZERO;
    let mut area = 0.0f32;
    for i in ids.clone() {
        let a = mesh.elements[i as usize].area;
        if a > 0.0 && a.is_finite() {
            sum += element[i as usize] * a;
            area += a;
        }
    }
    if area > 0.0 {
        return sum / area;
    }
    let (mut sum, mut count) = (Rgb::ZERO, 0u32);
    for i in ids {
        sum += element[i as usize];
        count += 1;
    }
    if count > 0 {
        sum / count as f32
    } else {
        Rgb::ZERO
    }
}

/// Fallback for patches whose element layout does not match their grid:
/// every vertex gets the area-weighted average of the elements using it.
fn average_patch(mesh: &RadiosityMesh, patch: &Patch, element: &[Rgb], out: &mut [Rgb]) {
    let v0 = patch.vertices.start;
    let nv = patch.vertices.len();
    let mut sum = vec![Rgb::ZERO; nv];
    let mut area = vec![0.0f32; nv];
    let mut count = vec![0u32; nv];
    let mut plain = vec![Rgb::ZERO; nv];
    for ei in patch.elements.clone() {
        let el = &mesh.elements[ei as usize];
        let a = if el.area > 0.0 && el.area.is_finite() { el.area } else { 0.0 };
        for &vid in &el.vertex_ids[..el.n_corners as usize] {
            let Some(l) = vid.checked_sub(v0).map(|l| l as usize).filter(|&l| l < nv) else { continue };
            sum[l] += element[ei as usize] * a;
            area[l] += a;
            plain[l] += element[ei as usize];
            count[l] += 1;
        }
    }
    for l in 0..nv {
        out[v0 as usize + l] = if area[l] > 0.0 {
            sum[l] / area[l]
        } else if count[l] > 0 {
            plain[l] / count[l] as f32
        } else {
            Rgb::ZERO
        };
    }
}

/// One term of a 1D stencil: `coef ×` the average over element rows `rows`.
#[derive(Clone, Copy)]
struct Term {
    coef: f32,
    rows: [u32; 2],
    len: usize,
}

impl Term {
    fn rows(&self) -> &[u32] {
        &self.rows[..self.len]
    }
}

/// The 1D rule at grid node `i` of `n ≥ 1` element rows: average of the two
/// rows beside an interior node, `1.5 · near − 0.5 · far` at an end, the only
/// row when `n = 1`. Returns the terms and how many are used.
fn stencil(i: u32, n: u32) -> ([Term; 2], usize) {
    let one = |coef, row| Term { coef, rows: [row, row], len: 1 };
    if n == 1 {
        ([one(1.0, 0), one(0.0, 0)], 1)
    } else if i == 0 {
        ([one(1.5, 0), one(-0.5, 1)], 2)
    } else if i >= n {
        ([one(1.5, n - 1), one(-0.5, n - 2)], 2)
    } else {
        ([Term { coef: 1.0, rows: [i - 1, i], len: 2 }, one(0.0, 0)], 1)
    }
}

/// Quad grid rule; returns false when the patch's elements do not form the
/// `nu × nv` grid its vertices describe.
fn quad_patch(mesh: &RadiosityMesh, patch: &Patch, nu: u32, nv: u32, element: &[Rgb], out: &mut [Rgb]) -> bool {
    let v0 = patch.vertices.start;
    let (nu_us, nv_us) = (nu as usize, nv as usize);
    if nu == 0 || nv == 0 || patch.elements.len() != nu_us * nv_us || patch.vertices.len() != (nu_us + 1) * (nv_us + 1)
    {
        return false;
    }
    // Element at grid cell (a, b), found from its first corner (a, b).
    let mut at = vec![u32::MAX; nu_us * nv_us];
    for ei in patch.elements.clone() {
        let el = &mesh.elements[ei as usize];
        let Some(l) = el.vertex_ids[0].checked_sub(v0) else { return false };
        let (a, b) = (l % (nu + 1), l / (nu + 1));
        if el.n_corners != 4 || a >= nu || b >= nv || at[(b * nu + a) as usize] != u32::MAX {
            return false;
        }
        at[(b * nu + a) as usize] = ei;
    }
    let at = &at;
    for j in 0..=nv {
        let (tv, nt_v) = stencil(j, nv);
        for i in 0..=nu {
            let (tu, nt_u) = stencil(i, nu);
            let mut value = Rgb::ZERO;
            for su in &tu[..nt_u] {
                for sv in &tv[..nt_v] {
                    let ids = su.rows().iter().flat_map(|&a| sv.rows().iter().map(move |&b| at[(b * nu + a) as usize]));
                    value += area_average(mesh, element, ids) * (su.coef * sv.coef);
                }
            }
            out[(v0 + j * (nu + 1) + i) as usize] = value;
        }
    }
    true
}

/// Triangle grid rule; returns false when the patch's elements do not form
/// the `n²`-triangle barycentric grid its vertices describe.
fn triangle_patch(mesh: &RadiosityMesh, patch: &Patch, n: u32, element: &[Rgb], out: &mut [Rgb]) -> bool {
    let v0 = patch.vertices.start;
    let nn = n as usize;
    if n == 0 || patch.elements.len() != nn * nn || patch.vertices.len() != (nn + 1) * (nn + 2) / 2 {
        return false;
    }
    // Grid coordinates (i, j) of each local vertex, in the mesh's order.
    let mut grid = Vec::with_capacity(patch.vertices.len());
    for j in 0..=n {
        for i in 0..=(n - j) {
            grid.push((i as i64, j as i64));
        }
    }
    // Element lookup by 3 × centroid in grid coordinates: "up" triangles
    // (a, b), (a+1, b), (a, b+1) sit at (3a+1, 3b+1), "down" ones at (3a+2, 3b+2).
    let mut up = vec![u32::MAX; nn * nn];
    let mut down = vec![u32::MAX; nn * nn];
    for ei in patch.elements.clone() {
        let el = &mesh.elements[ei as usize];
        if el.n_corners != 3 {
            return false;
        }
        let (mut si, mut sj) = (0i64, 0i64);
        for &vid in &el.vertex_ids[..3] {
            let Some(&(i, j)) = vid.checked_sub(v0).and_then(|l| grid.get(l as usize)) else { return false };
            si += i;
            sj += j;
        }
        let (table, a, b) = match (si.rem_euclid(3), sj.rem_euclid(3)) {
            (1, 1) => (&mut up, si / 3, sj / 3),
            (2, 2) => (&mut down, si / 3, sj / 3),
            _ => return false,
        };
        let slot = &mut table[(b * n as i64 + a) as usize];
        if *slot != u32::MAX {
            return false;
        }
        *slot = ei;
    }
    // Vertex → adjacent elements, for the interior rule.
    let mut adjacent: Vec<Vec<u32>> = vec![Vec::new(); grid.len()];
    for ei in patch.elements.clone() {
        for &vid in &mesh.elements[ei as usize].vertex_ids[..3] {
            adjacent[(vid - v0) as usize].push(ei);
        }
    }
    let n = n as i64;
    let mut near: Vec<(u32, f64, f64)> = Vec::new();
    for (l, &(i, j)) in grid.iter().enumerate() {
        let interior = i > 0 && j > 0 && i + j < n;
        let value = if interior {
            None
        } else {
            // Elements within two grid steps (hexagonal distance on the
            // barycentric grid), offsets ×3 to stay in integers.
            near.clear();
            for b in (j - 3).max(0)..=(j + 2).min(n - 1) {
                for a in (i - 3).max(0)..=(i + 2).min(n - 1 - b) {
                    for (table, off, valid) in [(&up, 1, a + b < n), (&down, 2, a + b + 1 < n)] {
                        let e = table[(b * n + a) as usize];
                        let (dx, dy) = (3 * (a - i) + off, 3 * (b - j) + off);
                        if valid && e != u32::MAX && dx.abs().max(dy.abs()).max((dx + dy).abs()) <= 6 {
                            near.push((e, dx as f64 / 3.0, dy as f64 / 3.0));
                        }
                    }
                }
            }
            least_squares_at_origin(&near, element)
        };
        out[v0 as usize + l] = value.unwrap_or_else(|| area_average(mesh, element, adjacent[l].iter().copied()));
    }
    true
}

/// Value at `(0, 0)` of the least-squares plane `c₀ + c₁ x + c₂ y` through
/// `(x, y, element[e])`; `None` when the points do not determine a plane.
fn least_squares_at_origin(points: &[(u32, f64, f64)], element: &[Rgb]) -> Option<Rgb> {
    if points.len() < 3 {
        return None;
    }
    // Normal matrix M = Σ a aᵀ with a = (1, x, y); solve M w = (1, 0, 0):
    // the fit's value at the origin is Σ (w · aₖ) eₖ.
    let mut m = [[0.0f64; 3]; 3];
    for &(_, x, y) in points {
        let a = [1.0, x, y];
        for r in 0..3 {
            for c in 0..3 {
                m[r][c] += a[r] * a[c];
            }
        }
    }
    let cof = |r0: usize, r1: usize, c0: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let det = m[0][0] * cof(1, 2, 1, 2) - m[0][1] * cof(1, 2, 0, 2) + m[0][2] * cof(1, 2, 0, 1);
    let scale = m[0][0] * m[1][1].max(1e-12) * m[2][2].max(1e-12);
    if det.is_nan() || det.abs() <= 1e-9 * scale {
        return None;
    }
    // First column of M⁻¹ (M is symmetric): cofactors of the first row / det.
    let w = [cof(1, 2, 1, 2) / det, -cof(1, 2, 0, 2) / det, cof(1, 2, 0, 1) / det];
    let mut acc = [0.0f64; 3];
    for &(e, x, y) in points {
        let lambda = w[0] + w[1] * x + w[2] * y;
        let v = element[e as usize];
        acc[0] += lambda * v.r as f64;
        acc[1] += lambda * v.g as f64;
        acc[2] += lambda * v.b as f64;
    }
    Some(Rgb::new(acc[0] as f32, acc[1] as f32, acc[2] as f32))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

    /// A mesh of one patch built by hand through the public builder: a
    /// scene with one quad or triangle.
    fn mesh_of(poly: &[Vec3], max_area: f32) -> RadiosityMesh {
        use crate::geometry::TriangleMesh;
        use crate::material::Material;
        use crate::scene::*;
        let indices = if poly.len() == 4 { vec![[0, 1, 2], [0, 2, 3]] } else { vec![[0, 1, 2]] };
        let mesh = TriangleMesh { positions: poly.to_vec(), indices, ..Default::default() };
        let scene = Scene {
            shapes: vec![Shape {
                mesh,
                material: 0,
                emission: None,
                origin: "test".into(),
                surface: crate::scene::Surface::Mesh,
                alpha: 1.0,
                alpha_texture: None,
            }],
            materials: vec![NamedMaterial {
                name: "m".into(),
                material: Material::Diffuse { reflectance: Rgb::splat(0.5) },
            }],
            camera: CameraDesc::default(),
            film: FilmSettings::default(),
            sampler: SamplerSettings::default(),
            integrator: IntegratorSettings::default(),
            lights: vec![],
            warnings: vec![],
            textures: Default::default(),
            objects: vec![],
            instances: vec![],
        };
        RadiosityMesh::build(&scene, crate::radiosity::Subdivision::MaxArea(max_area)).unwrap()
    }

    fn linear(p: Vec3) -> Rgb {
        Rgb::new(2.0 + 0.5 * p.x - 0.25 * p.y, 1.0 + 0.1 * p.y, 3.0 - 0.3 * p.x)
    }

    fn assert_close(a: Rgb, b: Rgb, tol: f32, what: &str) {
        let d = (a - b).to_array().iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(d <= tol, "{what}: {a:?} vs {b:?}");
    }

    #[test]
    fn linear_field_exact_on_quad_grid() {
        let quad =
            [Vec3::new(0.0, 0.0, 0.0), Vec3::new(3.0, 0.0, 0.0), Vec3::new(3.0, 2.0, 0.0), Vec3::new(0.0, 2.0, 0.0)];
        let mesh = mesh_of(&quad, 0.2);
        assert_eq!(mesh.patches.len(), 1);
        assert!(matches!(mesh.patches[0].grid, PatchGrid::Quad { nu, nv } if nu > 2 && nv > 2));
        let field: Vec<Rgb> = mesh.elements.iter().map(|e| linear(e.center)).collect();
        let v = vertex_radiance(&mesh, &field);
        assert_eq!(v.len(), mesh.vertices.len());
        for (p, value) in mesh.vertices.iter().zip(&v) {
            assert_close(*value, linear(*p), 1e-5, &format!("vertex {p}"));
        }
    }

    #[test]
    fn linear_field_exact_on_triangle_grid() {
        let tri = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(2.0, 0.2, 0.0), Vec3::new(0.5, 1.7, 0.0)];
        for max_area in [10.0, 0.7, 0.3, 0.05] {
            let mesh = mesh_of(&tri, max_area);
            let field: Vec<Rgb> = mesh.elements.iter().map(|e| linear(e.center)).collect();
            let v = vertex_radiance(&mesh, &field);
            if mesh.elements.len() == 1 {
                assert!(v.iter().all(|x| *x == field[0]));
                continue;
            }
            for (p, value) in mesh.vertices.iter().zip(&v) {
                assert_close(*value, linear(*p), 1e-4, &format!("vertex {p} (max area {max_area})"));
            }
        }
    }

    #[test]
    fn single_row_and_constant_fields() {
        // One row of elements: no extrapolation across it, constant fields stay constant.
        let strip =
            [Vec3::new(0.0, 0.0, 0.0), Vec3::new(4.0, 0.0, 0.0), Vec3::new(4.0, 0.5, 0.0), Vec3::new(0.0, 0.5, 0.0)];
        let mesh = mesh_of(&strip, 0.5);
        assert!(matches!(mesh.patches[0].grid, PatchGrid::Quad { nu, nv } if nu.min(nv) == 1 && nu.max(nv) == 6));
        let c = Rgb::new(0.3, 0.7, 1.1);
        for value in vertex_radiance(&mesh, &vec![c; mesh.len()]) {
            assert_close(value, c, 1e-6, "constant");
        }
        let field: Vec<Rgb> = mesh.elements.iter().map(|e| Rgb::splat(1.0 + e.center.x)).collect();
        for (p, value) in mesh.vertices.iter().zip(vertex_radiance(&mesh, &field)) {
            assert_close(value, Rgb::splat(1.0 + p.x), 1e-5, "strip");
        }
    }

    #[test]
    fn extrapolation_is_clamped_at_zero() {
        let quad =
            [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
        let mesh = mesh_of(&quad, 0.01);
        // Dark boundary row next to a bright interior: 1.5·0 − 0.5·1 < 0.
        let field: Vec<Rgb> =
            mesh.elements.iter().map(|e| Rgb::splat(if e.center.x < 0.1 { 0.0 } else { 1.0 })).collect();
        let v = vertex_radiance(&mesh, &field);
        assert!(v.iter().all(|x| x.r >= 0.0 && x.g >= 0.0 && x.b >= 0.0));
        assert!(v.iter().any(|x| x.r == 0.0));
        let tri = mesh_of(&[Vec3::ZERO, Vec3::X, Vec3::Y], 0.005);
        let field: Vec<Rgb> =
            tri.elements.iter().map(|e| Rgb::splat(if e.center.x < 0.1 { 0.0 } else { 5.0 })).collect();
        assert!(vertex_radiance(&tri, &field).iter().all(|x| x.r >= 0.0));
    }

    #[test]
    fn empty_mesh_gives_no_vertices() {
        assert!(vertex_radiance(&RadiosityMesh::default(), &[]).is_empty());
    }

    #[test]
    fn least_squares_degenerate_is_none() {
        let pts = [(0u32, 1.0, 0.0), (0, 2.0, 0.0), (0, 3.0, 0.0)];
        assert!(least_squares_at_origin(&pts, &[Rgb::ONE]).is_none());
        let pts = [(0u32, 1.0, 0.0), (0, 0.0, 1.0), (0, 1.0, 1.0)];
        assert_close(least_squares_at_origin(&pts, &[Rgb::ONE]).unwrap(), Rgb::ONE, 1e-9, "plane");
    }
}
