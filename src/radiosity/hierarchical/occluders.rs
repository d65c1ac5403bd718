//! What blocks the shadow rays of hierarchical radiosity: the patches
//! themselves in one BVH, or the scene through the renderer's two-level
//! acceleration, where every object instance shares its object's BVH — so
//! occluder memory grows with the distinct geometry, not with the copies.

use crate::accel::Bvh;
use crate::geometry::Ray;
use crate::integrator::World;
use crate::radiosity::RadiosityMesh;
use crate::scene::Scene;

/// A surface owner: (shape id, instance index or `NO_INSTANCE`), as in
/// [`crate::radiosity::Patch`].
pub type Owner = (u32, u32);

/// Visibility queries of the solver (thread-safe, no allocation per ray).
pub trait Occluders: Sync {
    /// True when something blocks `ray` within `(0, t_max)`.
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool;
    /// True when a surface not owned by `own` blocks `ray` within `(0, t_max)`.
    fn occluded_by_other(&self, ray: &Ray, t_max: f32, own: Owner) -> bool;
    /// Bytes held by the acceleration structures.
    fn memory_bytes(&self) -> usize;
}

/// The patches' own triangles in one BVH (world-space copies of everything).
pub struct PatchOccluders {
    bvh: Bvh,
    owner: Vec<Owner>,
}

impl PatchOccluders {
    /// Builds the BVH over every patch of `mesh`.
    pub fn new(mesh: &RadiosityMesh) -> PatchOccluders {
        let (tris, element) = mesh.triangles();
        let owner = element
            .iter()
            .map(|&e| {
                let p = &mesh.patches[mesh.elements[e as usize].patch as usize];
                (p.shape, p.instance)
            })
            .collect();
        PatchOccluders { bvh: Bvh::build(&tris), owner }
    }
}

impl Occluders for PatchOccluders {
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.bvh.occluded(ray, t_max)
    }
    fn occluded_by_other(&self, ray: &Ray, t_max: f32, own: Owner) -> bool {
        self.bvh.occluded_filtered(ray, t_max, |h| self.owner[h.prim as usize] != own)
    }
    fn memory_bytes(&self) -> usize {
        self.bvh.memory_bytes() + self.owner.len() * std::mem::size_of::<Owner>()
    }
}

/// The scene as the renderer traces it: one BVH per object shared by its
/// instances under a top-level BVH ([`World`]).
pub struct SceneOccluders<'a> {
    world: World<'a>,
}

impl<'a> SceneOccluders<'a> {
    /// Builds the renderer's acceleration structures for `scene`.
    pub fn new(scene: &'a Scene) -> SceneOccluders<'a> {
        SceneOccluders { world: World::new(scene) }
    }
}

impl Occluders for SceneOccluders<'_> {
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.world.occluded(ray, t_max)
    }
    fn occluded_by_other(&self, ray: &Ray, t_max: f32, own: Owner) -> bool {
        // Step through the hits in order (only short contact probes use
        // this), skipping the owner's own surfaces.
        let mut r = *ray;
        let mut left = t_max;
        for _ in 0..16 {
            let Some(h) = self.world.intersect(&r, left) else { return false };
            if (h.shape, h.instance) != own {
                return true;
            }
            let step = h.t + 1e-5 * (1.0 + h.p.abs().max_element()) / r.d.length().max(1e-20);
            left -= step;
            if !(left > 0.0) {
                return false;
            }
            r = Ray::new(r.o + r.d * step, r.d);
        }
        false
    }
    fn memory_bytes(&self) -> usize {
        self.world.accel_memory_bytes()
    }
}
