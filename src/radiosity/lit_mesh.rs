//! The lit mesh: a radiosity solution as triangles with per-vertex linear
//! radiance, grouped into parts named after the scene shapes they come from.
//!
//! It is what the glTF exporter ([`super::glb`]) writes and reads back, what
//! the browser viewer draws, and what `eclat render solution.glb` ray-casts
//! ([`LitMesh::to_radiosity_mesh`]). Vertices are in the solution's order
//! ([`RadiosityMesh::vertices`]), so a live viewer can replace the colours of
//! the whole mesh with one array.

use super::mesh::{Element, Patch, PatchGrid, RadiosityMesh};
use crate::math::Vec3;
use crate::scene::{CameraDesc, Scene};
use crate::spectrum::Rgb;
use std::collections::{HashMap, HashSet};
use std::ops::Range;

/// A contiguous run of the lit mesh that belongs to one scene shape.
#[derive(Clone, Debug, PartialEq)]
pub struct LitPart {
    /// Display name (shape index, material and where it was declared).
    pub name: String,
    /// Its vertices, a range of [`LitMesh::positions`].
    pub vertices: Range<u32>,
    /// Its triangles (indices into the whole mesh's vertices), counter-clockwise from the front.
    pub triangles: Vec<[u32; 3]>,
    /// Radiance of the element each triangle belongs to (flat display).
    pub triangle_radiance: Vec<Rgb>,
    /// Element edges (each once), for the wireframe view.
    pub edges: Vec<[u32; 2]>,
}

/// A radiosity solution ready for display and export.
#[derive(Clone, Debug, Default)]
pub struct LitMesh {
    /// Vertex positions (world space).
    pub positions: Vec<Vec3>,
    /// Unit front normal of each vertex's patch.
    pub normals: Vec<Vec3>,
    /// Linear radiance at each vertex (W·sr⁻¹·m⁻²), Gouraud-interpolated between.
    pub radiance: Vec<Rgb>,
    /// Parts, in vertex order, covering all vertices.
    pub parts: Vec<LitPart>,
    /// The scene camera and its image aspect ratio (width / height).
    pub camera: Option<(CameraDesc, f32)>,
    /// Solution element of each triangle, in part order (empty for a mesh read from a file).
    pub triangle_element: Vec<u32>,
}

impl LitMesh {
    /// Builds the lit mesh of `mesh` (with `element` radiance per element and
    /// `vertex` radiance per vertex, e.g. from
    /// [`super::interpolate::vertex_radiance`]); `scene` names the parts and
    /// gives the camera. Consecutive patches of one shape form one part.
    ///
    /// Errors (naming what is wrong) when the lengths do not match the mesh
    /// or an element refers to a vertex outside its patch.
    pub fn from_solution(
        scene: &Scene,
        mesh: &RadiosityMesh,
        element: &[Rgb],
        vertex: &[Rgb],
    ) -> Result<LitMesh, String> {
        let nv = mesh.vertices.len();
        if element.len() != mesh.elements.len() || vertex.len() != nv {
            return Err(format!(
                "{} element and {} vertex values for {} elements and {nv} vertices",
                element.len(),
                vertex.len(),
                mesh.elements.len()
            ));
        }
        if nv > u32::MAX as usize / 2 {
            return Err(format!("{nv} vertices are too many"));
        }
        let mut out = LitMesh {
            positions: mesh.vertices.clone(),
            normals: vec![Vec3::Z; nv],
            radiance: vertex.iter().copied().map(clean).collect(),
            parts: Vec::new(),
            camera: Some((scene.camera, scene.film.xresolution.max(1) as f32 / scene.film.yresolution.max(1) as f32)),
            triangle_element: Vec::new(),
        };
        let mut k = 0;
        while k < mesh.patches.len() {
            let shape = mesh.patches[k].shape;
            let start = k;
            while k < mesh.patches.len() && mesh.patches[k].shape == shape {
                k += 1;
            }
            let group = &mesh.patches[start..k];
            let vertices = group[0].vertices.start..group[group.len() - 1].vertices.end;
            let mut part = LitPart {
                name: shape_name(scene, shape as usize),
                vertices: vertices.clone(),
                triangles: Vec::new(),
                triangle_radiance: Vec::new(),
                edges: Vec::new(),
            };
            let mut seen = HashSet::new();
            for p in group {
                let (a, b) = (p.vertices.start.min(nv as u32) as usize, p.vertices.end.min(nv as u32) as usize);
                out.normals[a..b.max(a)].fill(p.normal);
                // Adaptive meshes have T-junctions: vertices of finer neighbours
                // on an element's edges (at dyadic points: quadtree children
                // split edges at `0.5 * (a + b)`). They become polygon corners,
                // so the triangles share edges and leave no cracks.
                let by_position: HashMap<[u32; 3], u32> = if p.grid == PatchGrid::Adaptive {
                    (a..b).map(|v| (bits(mesh.vertices[v]), v as u32)).collect()
                } else {
                    HashMap::new()
                };
                let mut polygon = Vec::new();
                for ei in p.elements.clone() {
                    let e = mesh.elements.get(ei as usize).ok_or_else(|| format!("patch refers to element {ei}"))?;
                    let ids = &e.vertex_ids[..e.n_corners as usize];
                    if ids.iter().any(|v| !vertices.contains(v)) {
                        return Err(format!("element {ei} uses a vertex outside its shape's vertices"));
                    }
                    polygon.clear();
                    for c in 0..ids.len() {
                        polygon.push(ids[c]);
                        if !by_position.is_empty() {
                            hanging(&mesh.vertices, &by_position, ids[c], ids[(c + 1) % ids.len()], 0, &mut polygon);
                        }
                    }
                    let b = clean(element[ei as usize]);
                    let triangles =
                        if polygon.len() == ids.len() { split(e, ids) } else { clip_ears(&polygon, &mesh.vertices) };
                    for t in triangles {
                        part.triangles.push(t);
                        part.triangle_radiance.push(b);
                        out.triangle_element.push(ei);
                    }
                    for c in 0..polygon.len() {
                        let (u, v) = (polygon[c], polygon[(c + 1) % polygon.len()]);
                        if seen.insert((u.min(v), u.max(v))) {
                            part.edges.push([u.min(v), u.max(v)]);
                        }
                    }
                }
            }
            out.parts.push(part);
        }
        Ok(out)
    }

    /// The lit mesh of a PLY file written by `eclat radiosity --ply`
    /// (`radiance_r/g/b` per vertex), as one part named `name`. PLY keeps no
    /// element values, shapes or camera: each triangle's flat value is the
    /// average of its corners, the wireframe shows the triangles' edges and
    /// there is no camera. Errors when the file has no radiance.
    pub fn from_ply(ply: &crate::scene::ply::PlyMesh, name: &str) -> Result<LitMesh, String> {
        let n = ply.positions.len();
        if ply.radiance.len() != n || n == 0 {
            return Err("no per-vertex radiance_r/radiance_g/radiance_b (not written by eclat radiosity --ply?)".into());
        }
        let radiance: Vec<Rgb> = ply.radiance.iter().map(|c| clean(Rgb::new(c.x, c.y, c.z))).collect();
        let normals = if ply.normals.len() == n { ply.normals.clone() } else { vec![Vec3::Z; n] };
        let triangles = ply.indices.clone();
        let triangle_radiance = triangles
            .iter()
            .map(|t| (radiance[t[0] as usize] + radiance[t[1] as usize] + radiance[t[2] as usize]) / 3.0)
            .collect();
        let mut seen = HashSet::new();
        let edges = triangles
            .iter()
            .flat_map(|t| [[t[0], t[1]], [t[1], t[2]], [t[2], t[0]]])
            .map(|[a, b]| [a.min(b), a.max(b)])
            .filter(|e| seen.insert(*e))
            .collect();
        let part = LitPart { name: name.to_string(), vertices: 0..n as u32, triangles, triangle_radiance, edges };
        Ok(LitMesh {
            positions: ply.positions.clone(),
            normals,
            radiance,
            parts: vec![part],
            camera: None,
            triangle_element: Vec::new(),
        })
    }

    /// Per-triangle values of a per-element field of the solution this
    /// mesh was built from ([`LitMesh::triangle_element`]), e.g. the
    /// solver's radiance after more iterations. Panics if `element` is
    /// shorter than that solution.
    pub fn per_triangle(&self, element: &[Rgb]) -> Vec<Rgb> {
        self.triangle_element.iter().map(|&e| clean(element[e as usize])).collect()
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.parts.iter().map(|p| p.triangles.len()).sum()
    }

    /// Per-triangle radiance of all parts, in part order (what the live
    /// viewer's flat mode shows).
    pub fn triangle_radiance(&self) -> Vec<Rgb> {
        self.parts.iter().flat_map(|p| p.triangle_radiance.iter().copied()).collect()
    }

    /// A radiosity mesh with one triangular element per lit triangle and one
    /// [`PatchGrid::Adaptive`] patch per part, for ray-casting the lit mesh
    /// with [`super::display::SolutionView`] (vertex values are used as they
    /// are; nothing is re-interpolated). Returns the mesh and the
    /// per-element radiance.
    pub fn to_radiosity_mesh(&self) -> (RadiosityMesh, Vec<Rgb>) {
        let mut mesh = RadiosityMesh { vertices: self.positions.clone(), ..Default::default() };
        let mut element = Vec::with_capacity(self.triangle_count());
        for (pi, part) in self.parts.iter().enumerate() {
            let e0 = mesh.elements.len() as u32;
            let mut area_sum = 0.0f32;
            let mut normal = Vec3::Z;
            for (t, &b) in part.triangles.iter().zip(&part.triangle_radiance) {
                let c = t.map(|v| self.positions[v as usize]);
                let cross = (c[1] - c[0]).cross(c[2] - c[0]);
                let area = 0.5 * cross.length();
                normal = cross.normalize_or(normal);
                area_sum += area;
                mesh.elements.push(Element {
                    patch: pi as u32,
                    corners: [c[0], c[1], c[2], c[2]],
                    vertex_ids: [t[0], t[1], t[2], t[2]],
                    n_corners: 3,
                    center: (c[0] + c[1] + c[2]) / 3.0,
                    normal,
                    area,
                });
                element.push(b);
            }
            let first = part.triangles.first().map(|t| t.map(|v| self.positions[v as usize]));
            let corners = first.map(|c| [c[0], c[1], c[2], c[2]]).unwrap_or([Vec3::ZERO; 4]);
            mesh.patches.push(Patch {
                shape: pi as u32,
                instance: crate::radiosity::NO_INSTANCE,
                corners,
                n_corners: 3,
                normal,
                area: area_sum,
                reflectance: Rgb::ZERO,
                emission: Rgb::ZERO,
                elements: e0..mesh.elements.len() as u32,
                vertices: part.vertices.clone(),
                grid: PatchGrid::Adaptive,
            });
        }
        (mesh, element)
    }

    /// Checks the internal consistency a reader must guarantee: one normal
    /// and radiance per vertex, parts inside the vertex range, triangles and
    /// edges inside their part. Returns what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        let nv = self.positions.len();
        if self.normals.len() != nv || self.radiance.len() != nv {
            return Err(format!("{nv} positions, {} normals, {} colours", self.normals.len(), self.radiance.len()));
        }
        for p in &self.parts {
            if p.vertices.start > p.vertices.end || p.vertices.end as usize > nv {
                return Err(format!("part \"{}\": vertex range outside the mesh", p.name));
            }
            if p.triangle_radiance.len() != p.triangles.len() {
                return Err(format!(
                    "part \"{}\": {} triangle colours for {} triangles",
                    p.name,
                    p.triangle_radiance.len(),
                    p.triangles.len()
                ));
            }
            let inside = |v: &u32| p.vertices.contains(v);
            if !p.triangles.iter().flatten().all(inside) || !p.edges.iter().flatten().all(inside) {
                return Err(format!("part \"{}\": an index lies outside the part's vertices", p.name));
            }
        }
        Ok(())
    }
}

/// Bit pattern of a position (exact matching of computed midpoints).
fn bits(p: Vec3) -> [u32; 3] {
    [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
}

/// Appends, in order from `u` to `v`, the vertices of `by_position` that lie
/// at dyadic points of the edge `u`–`v` (found by recursive midpoints).
fn hanging(pos: &[Vec3], by_position: &HashMap<[u32; 3], u32>, u: u32, v: u32, depth: u32, out: &mut Vec<u32>) {
    if depth > 24 {
        return;
    }
    let m = 0.5 * (pos[u as usize] + pos[v as usize]);
    if let Some(&w) = by_position.get(&bits(m)) {
        if w != u && w != v {
            hanging(pos, by_position, u, w, depth + 1, out);
            out.push(w);
            hanging(pos, by_position, w, v, depth + 1, out);
        }
    }
}

/// Triangulates a convex polygon whose sides may carry extra collinear
/// vertices, using every vertex and no new ones: clips, one at a time, a
/// vertex that makes a proper (non-degenerate) triangle with its neighbours.
/// Keeps the winding.
fn clip_ears(polygon: &[u32], pos: &[Vec3]) -> Vec<[u32; 3]> {
    let mut ring = polygon.to_vec();
    let mut out = Vec::with_capacity(ring.len().saturating_sub(2));
    'clip: while ring.len() >= 3 {
        let n = ring.len();
        for i in 0..n {
            let (a, b, c) = (ring[(i + n - 1) % n], ring[i], ring[(i + 1) % n]);
            let (pa, pb, pc) = (pos[a as usize], pos[b as usize], pos[c as usize]);
            let (e1, e2) = (pb - pa, pc - pb);
            if e1.cross(e2).length() > 1e-6 * e1.length() * e2.length() {
                out.push([a, b, c]);
                ring.remove(i);
                continue 'clip;
            }
        }
        break; // only collinear vertices left
    }
    out
}

/// The triangles of element `e` (vertex ids `ids`). A quad is split along
/// the diagonal through its lexicographically smallest corner, so the two
/// faces of a two-sided panel (the same corners in reverse order) split
/// alike and stay back-to-back twins triangle by triangle.
fn split(e: &Element, ids: &[u32]) -> Vec<[u32; 3]> {
    if ids.len() < 4 {
        return vec![[ids[0], ids[1], ids[2]]];
    }
    let c = &e.corners;
    let lex = |a: &Vec3, b: &Vec3| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)).then(a.z.total_cmp(&b.z));
    let k = (0..4).min_by(|&i, &j| lex(&c[i], &c[j])).unwrap_or(0);
    if k % 2 == 0 {
        vec![[ids[0], ids[1], ids[2]], [ids[0], ids[2], ids[3]]]
    } else {
        vec![[ids[1], ids[2], ids[3]], [ids[1], ids[3], ids[0]]]
    }
}

/// Name of scene shape `i`: index, material and declaration place.
fn shape_name(scene: &Scene, i: usize) -> String {
    match scene.shapes.get(i) {
        Some(s) => {
            let material = scene.materials.get(s.material).map(|m| m.name.as_str()).unwrap_or("?");
            let light = if s.emission.is_some() { ", light" } else { "" };
            format!("shape {i} ({material}{light}) {}", s.origin)
        }
        None => format!("shape {i}"),
    }
}

/// Negative and non-finite channels become 0.
fn clean(c: Rgb) -> Rgb {
    let f = |v: f32| if v.is_finite() { v.max(0.0) } else { 0.0 };
    Rgb::new(f(c.r), f(c.g), f(c.b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::radiosity::interpolate::vertex_radiance;
    use crate::radiosity::Subdivision;
    use std::collections::HashMap;

    #[test]
    fn cornell_parts_cover_the_mesh() {
        let scene = crate::scene::builtin("cornell-box").unwrap().unwrap();
        let mesh = RadiosityMesh::build(&scene, Subdivision::Elements(300)).unwrap();
        let b: Vec<Rgb> = (0..mesh.len()).map(|i| Rgb::splat(i as f32)).collect();
        let v = vertex_radiance(&mesh, &b);
        let lit = LitMesh::from_solution(&scene, &mesh, &b, &v).unwrap();
        lit.validate().unwrap();
        assert_eq!(lit.parts.first().unwrap().vertices.start, 0);
        assert_eq!(lit.parts.last().unwrap().vertices.end as usize, mesh.vertices.len());
        for w in lit.parts.windows(2) {
            assert_eq!(w[0].vertices.end, w[1].vertices.start);
        }
        let quads = mesh.elements.iter().filter(|e| e.n_corners == 4).count();
        assert_eq!(lit.triangle_count(), mesh.len() + quads);
        assert_eq!(lit.per_triangle(&b), lit.triangle_radiance());
        let (rm, eb) = lit.to_radiosity_mesh();
        assert_eq!(rm.len(), lit.triangle_count());
        assert_eq!(eb.len(), rm.len());
        assert!(LitMesh::from_solution(&scene, &mesh, &b[1..], &v).is_err());
    }

    #[test]
    fn t_junctions_become_shared_edges() {
        // A coarse unit quad with two half-height quads on its right: the
        // vertex (1, 0.5) hangs on the coarse quad's right edge.
        let v = |x: f32, y: f32| Vec3::new(x, y, 0.0);
        let vertices = vec![v(0., 0.), v(1., 0.), v(1., 1.), v(0., 1.), v(2., 0.), v(2., 0.5), v(1., 0.5), v(2., 1.)];
        let quad = |ids: [u32; 4]| {
            let corners = ids.map(|i| vertices[i as usize]);
            let (area, center) = crate::radiosity::mesh::polygon_area_centroid(&corners);
            Element { patch: 0, corners, vertex_ids: ids, n_corners: 4, center, normal: Vec3::Z, area }
        };
        let elements = vec![quad([0, 1, 2, 3]), quad([1, 4, 5, 6]), quad([6, 5, 7, 2])];
        let patch = Patch {
            shape: 0,
            instance: crate::radiosity::NO_INSTANCE,
            corners: [v(0., 0.), v(2., 0.), v(2., 1.), v(0., 1.)],
            n_corners: 4,
            normal: Vec3::Z,
            area: 2.0,
            reflectance: Rgb::splat(0.5),
            emission: Rgb::ZERO,
            elements: 0..3,
            vertices: 0..8,
            grid: PatchGrid::Adaptive,
        };
        let mesh = RadiosityMesh { patches: vec![patch], elements, vertices, warnings: Vec::new() };
        let scene = crate::scene::builtin("cornell-box").unwrap().unwrap();
        let b = vec![Rgb::ONE; 3];
        let lit = LitMesh::from_solution(&scene, &mesh, &b, &[Rgb::ONE; 8]).unwrap();
        let tris = &lit.parts[0].triangles;
        assert_eq!(tris.len(), 3 + 2 + 2, "{tris:?}");
        assert!(tris.iter().take(3).any(|t| t.contains(&6)), "{tris:?}");
        assert_eq!(lit.triangle_element, vec![0, 0, 0, 1, 1, 2, 2]);
        let area: f32 = tris
            .iter()
            .map(|t| {
                let p = t.map(|i| lit.positions[i as usize]);
                let c = (p[1] - p[0]).cross(p[2] - p[0]);
                assert!(c.z > 0.0, "winding kept");
                0.5 * c.length()
            })
            .sum();
        assert!((area - 2.0).abs() < 1e-6);
        // Watertight: every edge is used once in each direction (interior) or once (boundary).
        let mut uses: HashMap<(u32, u32), i32> = HashMap::new();
        for t in tris {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *uses.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
            }
        }
        let boundary = uses.values().filter(|&&u| u != 0).count();
        assert_eq!(boundary, 7, "{uses:?}");
        assert!(lit.parts[0].edges.contains(&[2, 6]) && lit.parts[0].edges.contains(&[1, 6]));
    }
}
