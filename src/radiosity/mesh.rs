//! Meshing for radiosity: scene triangles → planar patches → elements.
//!
//! Follows HELIOS's data model (Ashdown): each input polygon becomes a
//! [`Patch`] (a coplanar pair of triangles forming a convex quad stays a
//! quad), each patch is subdivided into [`Element`]s on a regular grid
//! (quads: `nu × nv` sub-quads; triangles: `n²` sub-triangles), and elements
//! of one patch share vertex indices so values can be interpolated
//! smoothly without blurring across creases between patches.

use super::RadiosityError;
use crate::math::Vec3;
use crate::scene::Scene;
use crate::spectrum::Rgb;
use std::collections::HashMap;
use std::ops::Range;

/// How finely to subdivide patches into elements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Subdivision {
    /// No element larger than this area (scene units²).
    MaxArea(f32),
    /// About this many elements in total (area-proportional).
    Elements(usize),
}

/// Shape of a patch's element grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PatchGrid {
    /// Quad patch with corners `c0 c1 c2 c3`, split into `nu` × `nv` quads
    /// (`u` along `c0→c1`, `v` along `c0→c3`); vertex `(i, j)` is `j (nu+1) + i`.
    Quad {
        /// Divisions along `c0→c1`.
        nu: u32,
        /// Divisions along `c0→c3`.
        nv: u32,
    },
    /// Triangle patch split into `n²` triangles on a barycentric grid.
    Triangle {
        /// Divisions per edge.
        n: u32,
    },
    /// Elements of an adaptive (hierarchical) subdivision: no grid; vertex
    /// values are area-weighted averages of the elements that share them.
    Adaptive,
}

/// [`Patch::instance`] of patches that are not part of an object instance.
pub const NO_INSTANCE: u32 = u32::MAX;

/// One oriented input polygon before meshing.
struct PolygonRecord {
    shape: u32,
    instance: u32,
    poly: Vec<Vec3>,
    normal: Vec3,
    area: f32,
    rho: Rgb,
    emission: Rgb,
}

/// An input polygon (triangle or planar convex quad) of one scene shape.
#[derive(Clone, Debug)]
pub struct Patch {
    /// Shape it comes from: an index into `Scene::shapes`, or for instanced
    /// geometry `scene.shapes.len()` plus the shape's position among all
    /// objects' shapes (the ids of [`crate::integrator::World`]).
    pub shape: u32,
    /// Index into `Scene::instances`, or [`NO_INSTANCE`].
    pub instance: u32,
    /// Corners in counter-clockwise order seen from the front (3 or 4 used).
    pub corners: [Vec3; 4],
    /// Number of corners (3 or 4).
    pub n_corners: u8,
    /// Unit front normal.
    pub normal: Vec3,
    /// Area.
    pub area: f32,
    /// Diffuse reflectance ρ.
    pub reflectance: Rgb,
    /// Emitted radiance `Le` (radiosity `E = π Le`; we solve in radiance units).
    pub emission: Rgb,
    /// Its elements, a range of [`RadiosityMesh::elements`].
    pub elements: Range<u32>,
    /// Its vertices, a range of [`RadiosityMesh::vertices`].
    pub vertices: Range<u32>,
    /// Element grid layout.
    pub grid: PatchGrid,
}

/// The unit of the radiosity solution: a planar triangle or quad of one patch.
#[derive(Clone, Copy, Debug)]
pub struct Element {
    /// Owning patch.
    pub patch: u32,
    /// Corners (counter-clockwise from the front); `corners[3]` unused for triangles.
    pub corners: [Vec3; 4],
    /// Indices of the corners in [`RadiosityMesh::vertices`].
    pub vertex_ids: [u32; 4],
    /// Number of corners (3 or 4).
    pub n_corners: u8,
    /// Centroid.
    pub center: Vec3,
    /// Unit front normal (the patch's).
    pub normal: Vec3,
    /// Area.
    pub area: f32,
}

impl Element {
    /// The corners actually used.
    #[inline]
    pub fn polygon(&self) -> &[Vec3] {
        &self.corners[..self.n_corners as usize]
    }

    /// Point at parametric coordinates `(s, t)` in `[0,1]²`: bilinear for
    /// quads, a uniform map of the square onto the triangle for triangles.
    #[inline]
    pub fn point_at(&self, s: f32, t: f32) -> Vec3 {
        let c = &self.corners;
        if self.n_corners == 4 {
            let a = c[0].lerp(c[1], s);
            let b = c[3].lerp(c[2], s);
            a.lerp(b, t)
        } else {
            // Square → triangle: (s, t) ↦ (1-√s, √s (1-t), √s t) barycentrics.
            let r = s.sqrt();
            c[0] * (1.0 - r) + c[1] * (r * (1.0 - t)) + c[2] * (r * t)
        }
    }
}

/// Radiosity geometry of a whole scene.
#[derive(Clone, Debug, Default)]
pub struct RadiosityMesh {
    /// Patches in shape order.
    pub patches: Vec<Patch>,
    /// Elements, grouped by patch.
    pub elements: Vec<Element>,
    /// Vertex positions, grouped by patch (not shared across patches).
    pub vertices: Vec<Vec3>,
    /// Warnings (non-diffuse materials approximated, degenerate input skipped).
    pub warnings: Vec<String>,
}

impl RadiosityMesh {
    /// Builds patches and elements for every shape of `scene`, instances
    /// included: each object's polygons and their orientation are worked out
    /// once (a template, at the object's first placement) and placed by
    /// every instance, whose patches carry the instance's index.
    pub fn build(scene: &Scene, subdivision: Subdivision) -> Result<RadiosityMesh, RadiosityError> {
        let mut out = RadiosityMesh::default();
        let mut polys: Vec<PolygonRecord> = Vec::new();
        let probe = Probe::new(scene);
        let (mut flipped, mut doubled) = (0usize, 0usize);
        let mut warned = std::collections::HashSet::new();
        // (global shape id, instance, shape, placement): the scene's own
        // shapes, then every instance's object shapes (ids as in `World`).
        let mut object_first = Vec::with_capacity(scene.objects.len());
        let mut acc = scene.shapes.len() as u32;
        for o in &scene.objects {
            object_first.push(acc);
            acc += o.shapes.len() as u32;
        }
        let own = scene.shapes.iter().enumerate().map(|(i, s)| (i as u32, NO_INSTANCE, s, None));
        let placed = scene.instances.iter().enumerate().flat_map(|(k, inst)| {
            let first = object_first.get(inst.object).copied().unwrap_or(0);
            let shapes = scene.objects.get(inst.object).map(|o| o.shapes.as_slice()).unwrap_or(&[]);
            shapes.iter().enumerate().map(move |(j, s)| (first + j as u32, k as u32, s, Some(inst.world_from_object)))
        });
        // Object shape id → its polygons in object space with their sides.
        let mut templates: HashMap<u32, Vec<(Vec<Vec3>, Vec3, Sides)>> = HashMap::new();
        for (si, instance, shape, placement) in own.chain(placed) {
            let named = scene.materials.get(shape.material).ok_or_else(|| RadiosityError::Invalid {
                message: format!("{}: material index {} out of range", shape.origin, shape.material),
            })?;
            let material = named.material;
            if !matches!(material, crate::material::Material::Diffuse { .. }) && warned.insert(shape.material) {
                out.warnings.push(format!(
                    "material \"{}\" ({}) is not diffuse: radiosity treats it as diffuse with its albedo",
                    named.name,
                    material.type_name()
                ));
            }
            let rho = scene.material_albedo(shape.material);
            // pbrt-v4 ignores area lights inside object instances.
            let emission =
                if placement.is_some() { Rgb::ZERO } else { shape.emission.map(|e| e.radiance).unwrap_or(Rgb::ZERO) };
            let two_sided = shape.emission.map(|e| e.two_sided).unwrap_or(false) && !emission.is_black();
            let place = |poly: &[Vec3], n: Vec3| -> (Vec<Vec3>, Vec3) {
                let Some(m) = placement else { return (poly.to_vec(), n) };
                let mut w: Vec<Vec3> = poly.iter().map(|&p| m.transform_point3(p)).collect();
                // A mirroring placement reverses the winding; keep the front side.
                if m.determinant() < 0.0 {
                    w.reverse();
                }
                let nm = crate::math::Mat3::from_mat4(m).inverse().transpose();
                (w, (nm * n).normalize_or_zero())
            };
            let mut degenerate = 0usize;
            let fresh = placement.is_none() || !templates.contains_key(&si);
            if fresh {
                let mut template = Vec::new();
                for (poly, n, _) in group_polygons(&shape.mesh, &mut degenerate) {
                    // Emitters keep the scene's sidedness; reflectors are oriented
                    // toward the rest of the scene (see `orient`).
                    let (wp, wn) = place(&poly, n);
                    let sides = if emission.is_black() {
                        orient(&probe, (si, instance), &wp, wn)
                    } else if two_sided {
                        Sides::Both
                    } else {
                        Sides::Front
                    };
                    match sides {
                        Sides::Back => flipped += 1,
                        Sides::Both if emission.is_black() => doubled += 1,
                        _ => {}
                    }
                    template.push((poly, n, sides));
                }
                if degenerate > 0 {
                    out.warnings.push(format!("{}: skipped {degenerate} zero-area triangles", shape.origin));
                }
                templates.insert(si, template);
            }
            let template = &templates[&si];
            for (poly, n, sides) in template {
                let (wp, wn) = place(poly, *n);
                let (area, _) = polygon_area_centroid(&wp);
                if !(area > 0.0) {
                    continue;
                }
                let rec = |p: Vec<Vec3>, n: Vec3| PolygonRecord {
                    shape: si,
                    instance,
                    poly: p,
                    normal: n,
                    area,
                    rho,
                    emission,
                };
                if matches!(sides, Sides::Back | Sides::Both) {
                    let mut back = wp.clone();
                    back.reverse();
                    polys.push(rec(back, -wn));
                }
                if matches!(sides, Sides::Front | Sides::Both) {
                    polys.push(rec(wp, wn));
                }
            }
            if placement.is_none() {
                templates.remove(&si);
            }
        }
        if flipped > 0 || doubled > 0 {
            out.warnings.push(format!(
                "radiosity elements are one-sided: {flipped} polygons turned to face the scene, {doubled} made two-sided (both sides see other surfaces)"
            ));
        }
        if polys.is_empty() {
            return Err(RadiosityError::Invalid { message: "scene has no surfaces with positive area".into() });
        }
        let max_area = match subdivision {
            Subdivision::MaxArea(a) if a > 0.0 && a.is_finite() => a,
            Subdivision::Elements(n) if n > 0 => {
                let total: f32 = polys.iter().map(|p| p.area).sum();
                total / n as f32
            }
            _ => return Err(RadiosityError::Invalid { message: "element size must be positive".into() }),
        };
        for p in polys {
            out.add_patch(&p, max_area);
        }
        Ok(out)
    }

    fn add_patch(&mut self, rec: &PolygonRecord, max_area: f32) {
        let (poly, normal, area) = (rec.poly.as_slice(), rec.normal, rec.area);
        let pi = self.patches.len() as u32;
        let e0 = self.elements.len() as u32;
        let v0 = self.vertices.len() as u32;
        let mut corners = [Vec3::ZERO; 4];
        corners[..poly.len()].copy_from_slice(poly);
        let grid = if poly.len() == 4 {
            let lu = (poly[1] - poly[0]).length().max((poly[2] - poly[3]).length());
            let lv = (poly[3] - poly[0]).length().max((poly[2] - poly[1]).length());
            // Square-ish elements of area ≤ max_area.
            let h = max_area.sqrt();
            let nu = ((lu / h).ceil() as u32).clamp(1, 4096);
            let nv = ((lv / h).ceil() as u32).clamp(1, 4096);
            for j in 0..=nv {
                for i in 0..=nu {
                    let (s, t) = (i as f32 / nu as f32, j as f32 / nv as f32);
                    let a = poly[0].lerp(poly[1], s);
                    let b = poly[3].lerp(poly[2], s);
                    self.vertices.push(a.lerp(b, t));
                }
            }
            for j in 0..nv {
                for i in 0..nu {
                    let id = |i: u32, j: u32| v0 + j * (nu + 1) + i;
                    let ids = [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)];
                    self.push_element(pi, ids, 4, normal);
                }
            }
            PatchGrid::Quad { nu, nv }
        } else {
            let n = (((area / max_area).sqrt()).ceil() as u32).clamp(1, 4096);
            // Vertex (i, j), i + j ≤ n, at poly[0] + i/n (p1-p0) + j/n (p2-p0).
            let mut starts = Vec::with_capacity(n as usize + 1);
            let mut acc = 0u32;
            for j in 0..=n {
                starts.push(acc);
                acc += n + 1 - j;
            }
            for j in 0..=n {
                for i in 0..=(n - j) {
                    let p = poly[0]
                        + (poly[1] - poly[0]) * (i as f32 / n as f32)
                        + (poly[2] - poly[0]) * (j as f32 / n as f32);
                    self.vertices.push(p);
                }
            }
            let id = |i: u32, j: u32| v0 + starts[j as usize] + i;
            for j in 0..n {
                for i in 0..(n - j) {
                    self.push_element(pi, [id(i, j), id(i + 1, j), id(i, j + 1), u32::MAX], 3, normal);
                    if i + j + 1 < n {
                        self.push_element(pi, [id(i + 1, j), id(i + 1, j + 1), id(i, j + 1), u32::MAX], 3, normal);
                    }
                }
            }
            PatchGrid::Triangle { n }
        };
        self.patches.push(Patch {
            shape: rec.shape,
            instance: rec.instance,
            corners,
            n_corners: poly.len() as u8,
            normal,
            area,
            reflectance: rec.rho,
            emission: rec.emission,
            elements: e0..self.elements.len() as u32,
            vertices: v0..self.vertices.len() as u32,
            grid,
        });
    }

    fn push_element(&mut self, patch: u32, ids: [u32; 4], n: u8, normal: Vec3) {
        let mut corners = [Vec3::ZERO; 4];
        for k in 0..n as usize {
            corners[k] = self.vertices[ids[k] as usize];
        }
        let (area, center) = polygon_area_centroid(&corners[..n as usize]);
        self.elements.push(Element { patch, corners, vertex_ids: ids, n_corners: n, center, normal, area });
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.elements.len()
    }

    /// True when there are no elements.
    pub fn is_empty(&self) -> bool {
        self.elements.is_empty()
    }

    /// Reflectance of element `i`.
    #[inline]
    pub fn reflectance(&self, i: usize) -> Rgb {
        self.patches[self.elements[i].patch as usize].reflectance
    }

    /// Emitted radiance of element `i`.
    #[inline]
    pub fn emission(&self, i: usize) -> Rgb {
        self.patches[self.elements[i].patch as usize].emission
    }

    /// Triangles of all elements (quads split in two) with the element index
    /// of each, for building a BVH over the radiosity mesh.
    pub fn triangles(&self) -> (Vec<[Vec3; 3]>, Vec<u32>) {
        let mut tris = Vec::with_capacity(self.elements.len() * 2);
        let mut owner = Vec::with_capacity(self.elements.len() * 2);
        for (i, e) in self.elements.iter().enumerate() {
            let c = &e.corners;
            tris.push([c[0], c[1], c[2]]);
            owner.push(i as u32);
            if e.n_corners == 4 {
                tris.push([c[0], c[2], c[3]]);
                owner.push(i as u32);
            }
        }
        (tris, owner)
    }
}

/// Area and centroid of a planar polygon.
pub fn polygon_area_centroid(p: &[Vec3]) -> (f32, Vec3) {
    let mut area = 0.0f32;
    let mut c = Vec3::ZERO;
    for k in 1..p.len().saturating_sub(1) {
        let a = 0.5 * (p[k] - p[0]).cross(p[k + 1] - p[0]).length();
        area += a;
        c += a * (p[0] + p[k] + p[k + 1]) / 3.0;
    }
    let center = if area > 0.0 { c / area } else { p.iter().copied().sum::<Vec3>() / p.len().max(1) as f32 };
    (area, center)
}

/// Groups a shape's triangles into polygons: a triangle and its neighbour
/// across its longest edge merge into a quad when coplanar and convex.
/// Returns (polygon corners CCW from the front, front normal, area).
fn group_polygons(mesh: &crate::geometry::TriangleMesh, degenerate: &mut usize) -> Vec<(Vec<Vec3>, Vec3, f32)> {
    let n = mesh.len();
    let mut info = Vec::with_capacity(n);
    for i in 0..n {
        let (nrm, area) = mesh.front_normal(i);
        // Corner order CCW about the front normal.
        let [a, b, c] = mesh.indices[i];
        let (pa, pb, pc) = (mesh.positions[a as usize], mesh.positions[b as usize], mesh.positions[c as usize]);
        let ccw = (pb - pa).cross(pc - pa).dot(nrm) >= 0.0;
        let ids = if ccw { [a, b, c] } else { [a, c, b] };
        let ok = area > 0.0 && area.is_finite() && nrm != Vec3::ZERO;
        if !ok {
            *degenerate += 1;
        }
        info.push((ids, nrm, area, ok));
    }
    // Directed edge (u, v) → triangle that has it.
    let mut edges: HashMap<(u32, u32), usize> = HashMap::with_capacity(3 * n);
    for (t, (ids, _, _, ok)) in info.iter().enumerate() {
        if *ok {
            for k in 0..3 {
                edges.insert((ids[k], ids[(k + 1) % 3]), t);
            }
        }
    }
    let pos = |i: u32| mesh.positions[i as usize];
    let mut used = vec![false; n];
    let mut out = Vec::with_capacity(n);
    for t in 0..n {
        let (ids, nrm, area, ok) = info[t];
        if !ok || used[t] {
            continue;
        }
        used[t] = true;
        // Longest edge k: (ids[k], ids[k+1]); opposite corner ids[k+2].
        let k = (0..3)
            .max_by(|&x, &y| {
                let lx = (pos(ids[x]) - pos(ids[(x + 1) % 3])).length_squared();
                let ly = (pos(ids[y]) - pos(ids[(y + 1) % 3])).length_squared();
                lx.total_cmp(&ly)
            })
            .unwrap_or(0);
        let (u, v, w) = (ids[k], ids[(k + 1) % 3], ids[(k + 2) % 3]);
        let mut merged = false;
        if let Some(&o) = edges.get(&(v, u)) {
            let (oids, onrm, oarea, _) = info[o];
            if !used[o] && o != t && onrm.dot(nrm) > 0.9999 {
                let x = oids.iter().copied().find(|&q| q != u && q != v).unwrap_or(u);
                // Quad u, x, v, w must be convex and planar.
                let quad = [pos(u), pos(x), pos(v), pos(w)];
                let planar = (pos(x) - pos(u)).dot(nrm).abs() <= 1e-4 * (pos(v) - pos(u)).length();
                if planar && is_convex(&quad, nrm) {
                    used[o] = true;
                    merged = true;
                    out.push((quad.to_vec(), nrm, area + oarea));
                }
            }
        }
        if !merged {
            out.push((vec![pos(ids[0]), pos(ids[1]), pos(ids[2])], nrm, area));
        }
    }
    out
}

fn is_convex(q: &[Vec3; 4], n: Vec3) -> bool {
    (0..4).all(|k| {
        let a = q[k];
        let b = q[(k + 1) % 4];
        let c = q[(k + 2) % 4];
        (b - a).cross(c - b).dot(n) > 0.0
    })
}

/// Which sides of a reflecting polygon become radiosity patches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Sides {
    Front,
    Back,
    Both,
}

/// Probe rays per polygon side: a K × K stratified set.
const K: u32 = 6;

/// Ray probe over the scene, to see what each side of a polygon faces: the
/// scene's triangles in one BVH, or with instances the renderer's two-level
/// [`crate::integrator::World`] (shared object BVHs).
enum Probe<'a> {
    Flat { bvh: Box<crate::accel::Bvh>, shape_of: Vec<u32> },
    Instanced(Box<crate::integrator::World<'a>>),
}

impl<'a> Probe<'a> {
    fn new(scene: &'a Scene) -> Probe<'a> {
        if !scene.instances.is_empty() {
            return Probe::Instanced(Box::new(crate::integrator::World::new(scene)));
        }
        let mut tris = Vec::with_capacity(scene.triangle_count());
        let mut shape_of = Vec::with_capacity(scene.triangle_count());
        for (si, shape) in scene.shapes.iter().enumerate() {
            for t in 0..shape.mesh.len() {
                tris.push(shape.mesh.triangle(t));
                shape_of.push(si as u32);
            }
        }
        Probe::Flat { bvh: Box::new(crate::accel::Bvh::build(&tris)), shape_of }
    }

    /// What the ray hits first: `None`, or whether it is (shape, instance) `own`.
    fn hit_is_own(&self, ray: &crate::geometry::Ray, own: (u32, u32)) -> Option<bool> {
        match self {
            Probe::Flat { bvh, shape_of } => {
                bvh.intersect(ray, f32::INFINITY).map(|h| shape_of[h.prim as usize] == own.0)
            }
            Probe::Instanced(w) => w.intersect(ray, f32::INFINITY).map(|h| (h.shape, h.instance) == own),
        }
    }

    /// Counts (rays that hit anything, rays that hit another shape) out of a
    /// fixed stratified set leaving `poly` on the side of `n`.
    fn sees(&self, own: (u32, u32), poly: &[Vec3], n: Vec3) -> (u32, u32) {
        use crate::geometry::{intersect::offset_ray_origin, Ray};
        use crate::math::sampling::cosine_hemisphere;
        let frame = crate::math::Frame::from_normal(n);
        let (_, c) = polygon_area_centroid(poly);
        let (mut any, mut other) = (0, 0);
        for k in 0..K * K {
            // Origins spread over the polygon (pulled 20 % toward its centre).
            let corner = poly[(k as usize) % poly.len()];
            let o = c.lerp(corner, 0.8 * ((k / poly.len() as u32) % 3) as f32 / 2.0);
            let u = crate::math::Vec2::new(((k % K) as f32 + 0.5) / K as f32, ((k / K) as f32 + 0.5) / K as f32);
            let d = frame.to_world(cosine_hemisphere(u));
            let ray = Ray::new(offset_ray_origin(o, n, d), d);
            if let Some(is_own) = self.hit_is_own(&ray, own) {
                any += 1;
                if !is_own {
                    other += 1;
                }
            }
        }
        (any, other)
    }
}

/// Radiosity elements are one-sided, but scene files orient reflectors
/// arbitrarily (pbrt's diffuse surfaces reflect on both sides; the Cornell
/// box's walls face outward, closed meshes may be wound inward). A side
/// faces the scene when it sees *other* shapes: keep the side that does (not
/// one that sees only its own shape, the inside of a closed box), both when
/// both do (a free-standing panel).
fn orient(probe: &Probe, own: (u32, u32), poly: &[Vec3], n: Vec3) -> Sides {
    let (front_any, front_other) = probe.sees(own, poly, n);
    let mut back_poly = poly.to_vec();
    back_poly.reverse();
    let (back_any, back_other) = probe.sees(own, &back_poly, -n);
    // Half a side's rays must reach other shapes for it to count as facing
    // them: a few grazing hits on a coplanar neighbour (a box standing on the
    // floor) do not count.
    let (front_out, back_out) = (2 * front_other >= K * K, 2 * back_other >= K * K);
    match (front_out, back_out) {
        (true, true) => Sides::Both,
        (false, true) => Sides::Back,
        (true, false) => Sides::Front,
        // Neither side sees much of other shapes (a closed room, a lone
        // object): keep the side that sees anything.
        (false, false) if front_any == 0 && back_any > 0 => Sides::Back,
        (false, false) => Sides::Front,
    }
}
