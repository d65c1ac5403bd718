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
use std::collections::HashSet;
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
                for ei in p.elements.clone() {
                    let e = mesh.elements.get(ei as usize).ok_or_else(|| format!("patch refers to element {ei}"))?;
                    let ids = &e.vertex_ids[..e.n_corners as usize];
                    if ids.iter().any(|v| !vertices.contains(v)) {
                        return Err(format!("element {ei} uses a vertex outside its shape's vertices"));
                    }
                    let b = clean(element[ei as usize]);
                    for t in split(e, ids) {
                        part.triangles.push(t);
                        part.triangle_radiance.push(b);
                    }
                    for c in 0..ids.len() {
                        let (u, v) = (ids[c], ids[(c + 1) % ids.len()]);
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

    /// Per-triangle values of a per-element field of `mesh`, in the
    /// triangle order of [`LitMesh::from_solution`] (each quad element gives
    /// two triangles). Panics if `element` is shorter than the mesh.
    pub fn expand_to_triangles(mesh: &RadiosityMesh, element: &[Rgb]) -> Vec<Rgb> {
        let mut out = Vec::with_capacity(mesh.elements.len() * 2);
        for p in &mesh.patches {
            for ei in p.elements.clone() {
                let b = clean(element[ei as usize]);
                out.push(b);
                if mesh.elements[ei as usize].n_corners == 4 {
                    out.push(b);
                }
            }
        }
        out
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
        assert_eq!(LitMesh::expand_to_triangles(&mesh, &b), lit.triangle_radiance());
        let (rm, eb) = lit.to_radiosity_mesh();
        assert_eq!(rm.len(), lit.triangle_count());
        assert_eq!(eb.len(), rm.len());
        assert!(LitMesh::from_solution(&scene, &mesh, &b[1..], &v).is_err());
    }
}
