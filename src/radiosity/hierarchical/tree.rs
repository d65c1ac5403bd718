//! The element hierarchy of hierarchical radiosity: every input patch is the
//! root of a quadtree (quads split at edge midpoints and the centre,
//! triangles at edge midpoints: four children each), refined on demand.

use crate::math::Vec3;
use crate::radiosity::mesh::polygon_area_centroid;
use crate::radiosity::RadiosityMesh;
use crate::spectrum::Rgb;

/// No child / no node.
pub(super) const NONE: u32 = u32::MAX;

/// One node of a patch quadtree.
#[derive(Clone, Copy, Debug)]
pub struct Node {
    /// Corners, counter-clockwise from the front (`corners[3]` unused for triangles).
    pub corners: [Vec3; 4],
    /// 3 or 4.
    pub n_corners: u8,
    /// Centroid.
    pub center: Vec3,
    /// Unit front normal (the patch's).
    pub normal: Vec3,
    /// Area.
    pub area: f32,
    /// Input patch (root) it belongs to.
    pub patch: u32,
    /// Index of the first of its four children, or `u32::MAX` for a leaf.
    pub first_child: u32,
    /// Depth below the patch (0 = the patch).
    pub level: u8,
}

impl Node {
    /// The used corners.
    #[inline]
    pub fn polygon(&self) -> &[Vec3] {
        &self.corners[..self.n_corners as usize]
    }

    /// True without children.
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.first_child == NONE
    }

    /// Point at `(s, t) ∈ [0,1]²`: bilinear on quads, a uniform map onto triangles.
    #[inline]
    pub fn point_at(&self, s: f32, t: f32) -> Vec3 {
        let c = &self.corners;
        if self.n_corners == 4 {
            c[0].lerp(c[1], s).lerp(c[3].lerp(c[2], s), t)
        } else {
            let r = s.sqrt();
            c[0] * (1.0 - r) + c[1] * (r * (1.0 - t)) + c[2] * (r * t)
        }
    }

    /// The four children's polygons.
    fn split(&self) -> [([Vec3; 4], u8); 4] {
        let c = &self.corners;
        let mid = |a: Vec3, b: Vec3| 0.5 * (a + b);
        if self.n_corners == 4 {
            let (m01, m12, m23, m30) = (mid(c[0], c[1]), mid(c[1], c[2]), mid(c[2], c[3]), mid(c[3], c[0]));
            let m = 0.25 * (c[0] + c[1] + c[2] + c[3]);
            [([c[0], m01, m, m30], 4), ([m01, c[1], m12, m], 4), ([m, m12, c[2], m23], 4), ([m30, m, m23, c[3]], 4)]
        } else {
            let (m01, m12, m20) = (mid(c[0], c[1]), mid(c[1], c[2]), mid(c[2], c[0]));
            let z = Vec3::ZERO;
            [([c[0], m01, m20, z], 3), ([m01, c[1], m12, z], 3), ([m20, m12, c[2], z], 3), ([m01, m12, m20, z], 3)]
        }
    }
}

/// All patch quadtrees, with per-patch optical properties.
#[derive(Clone, Debug, Default)]
pub struct Hierarchy {
    /// Nodes; the first `roots` are the patches, in patch order.
    pub nodes: Vec<Node>,
    /// Number of roots (input patches).
    pub roots: usize,
    /// Reflectance of each patch.
    pub reflectance: Vec<Rgb>,
    /// Emitted radiance of each patch.
    pub emission: Vec<Rgb>,
    /// Scene shape of each patch.
    pub shape: Vec<u32>,
    /// Instance of each patch (`NO_INSTANCE` outside instances).
    pub instance: Vec<u32>,
    /// Contact state of each node ([`Contact`]).
    pub contact: Vec<Contact>,
    /// The volume hierarchy above the patches (empty without clustering).
    pub clusters: super::cluster::Clusters,
}

/// Whether a node is covered by geometry lying on it (a box standing on
/// the floor covers the floor under it): such parts see nothing, receive
/// nothing and must not dilute the radiance a source shows to others.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Contact {
    /// Free: takes part in the solution.
    #[default]
    Free,
    /// Entirely covered: left out of links and of radiance averages.
    Covered,
    /// Partly covered: subdivided until its parts are free or covered.
    Mixed,
}

impl Hierarchy {
    /// One root per patch of `mesh` (its element subdivision is ignored).
    pub fn from_patches(mesh: &RadiosityMesh) -> Hierarchy {
        let mut h = Hierarchy::default();
        for (k, p) in mesh.patches.iter().enumerate() {
            let (area, center) = polygon_area_centroid(&p.corners[..p.n_corners as usize]);
            h.nodes.push(Node {
                corners: p.corners,
                n_corners: p.n_corners,
                center,
                normal: p.normal,
                area,
                patch: k as u32,
                first_child: NONE,
                level: 0,
            });
            h.reflectance.push(p.reflectance);
            h.emission.push(p.emission);
            h.shape.push(p.shape);
            h.instance.push(p.instance);
            h.contact.push(Contact::Free);
        }
        h.roots = h.nodes.len();
        h
    }

    /// Gives node `i` four children (no-op if it has them).
    pub fn subdivide(&mut self, i: u32) {
        let n = self.nodes[i as usize];
        if !n.is_leaf() {
            return;
        }
        let first = self.nodes.len() as u32;
        for (corners, n_corners) in n.split() {
            let (area, center) = polygon_area_centroid(&corners[..n_corners as usize]);
            self.nodes.push(Node {
                corners,
                n_corners,
                center,
                normal: n.normal,
                area,
                patch: n.patch,
                first_child: NONE,
                level: n.level.saturating_add(1),
            });
            self.contact.push(Contact::Free);
        }
        self.nodes[i as usize].first_child = first;
    }

    /// Children of node `i` (empty for a leaf).
    #[inline]
    pub fn children(&self, i: u32) -> std::ops::Range<u32> {
        let f = self.nodes[i as usize].first_child;
        if f == NONE {
            0..0
        } else {
            f..f + 4
        }
    }

    /// Leaves of each patch in depth-first order, patches in order.
    pub fn leaves(&self) -> Vec<u32> {
        let mut out = Vec::new();
        let mut stack = Vec::new();
        for r in 0..self.roots as u32 {
            stack.push(r);
            while let Some(i) = stack.pop() {
                if self.nodes[i as usize].is_leaf() {
                    out.push(i);
                } else {
                    stack.extend(self.children(i).rev());
                }
            }
        }
        out
    }

    /// Deepest level of any node.
    pub fn max_level(&self) -> u8 {
        self.nodes.iter().map(|n| n.level).max().unwrap_or(0)
    }
}
