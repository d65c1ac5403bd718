//! The plain scene description every loader produces and every solver borrows.

use crate::geometry::{Quadric, TriangleMesh};
use crate::material::Material;
use crate::math::{Mat4, Vec2};
use crate::spectrum::Rgb;
use crate::texture::Textures;

pub use crate::light::{EnvMapping, EnvironmentMap, LightDesc};

/// A whole scene: geometry, materials, emitters, camera and render settings.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Shapes in file order (the index is the shape number users see).
    pub shapes: Vec<Shape>,
    /// Materials referenced by [`Shape::material`].
    pub materials: Vec<NamedMaterial>,
    /// The camera.
    pub camera: CameraDesc,
    /// Film (output image) settings.
    pub film: FilmSettings,
    /// Sampler settings.
    pub sampler: SamplerSettings,
    /// Integrator settings.
    pub integrator: IntegratorSettings,
    /// Point, spot, distant and infinite lights (`LightSource`); area lights
    /// are [`Shape::emission`].
    pub lights: Vec<LightDesc>,
    /// Warnings produced while loading (`file:line:col: message`).
    pub warnings: Vec<String>,
    /// Textures referenced by materials.
    pub textures: Textures,
    /// Object definitions (pbrt `ObjectBegin`/`ObjectEnd`), shapes in object space.
    pub objects: Vec<ObjectDef>,
    /// Placed copies of [`Scene::objects`] (pbrt `ObjectInstance`).
    pub instances: Vec<Instance>,
}

/// A named group of shapes that can be instanced (pbrt `ObjectBegin`).
///
/// Its shapes are in the object's coordinate system (each already carries
/// the CTM it was declared under, as in pbrt-v4); an [`Instance`] places
/// them in the world. Object shapes never emit (pbrt-v4 ignores area lights
/// in instances).
#[derive(Clone, Debug)]
pub struct ObjectDef {
    /// Name given to `ObjectBegin`.
    pub name: String,
    /// Shapes in object space.
    pub shapes: Vec<Shape>,
}

/// One placement of an [`ObjectDef`] (pbrt `ObjectInstance`).
#[derive(Clone, Copy, Debug)]
pub struct Instance {
    /// Index into [`Scene::objects`].
    pub object: usize,
    /// Object-to-world transform (the CTM at `ObjectInstance`).
    pub world_from_object: Mat4,
}

/// The exact surface a shape stands for.
#[derive(Clone, Debug, PartialEq)]
pub enum Surface {
    /// The triangle mesh [`Shape::mesh`] itself.
    Mesh,
    /// An analytic sphere, disk or cylinder; [`Shape::mesh`] holds a
    /// tessellation of it for triangle-only consumers (radiosity, exports),
    /// while the path tracer intersects and samples the analytic surface.
    Analytic(Box<Quadric>),
}

/// A material with the name it was declared under (for reports).
#[derive(Clone, Debug)]
pub struct NamedMaterial {
    /// Name (`MakeNamedMaterial` name, or `"<type>#<n>"` for anonymous ones).
    pub name: String,
    /// The material.
    pub material: Material,
}

/// One shape: a world-space triangle mesh with a material and optional emission.
///
/// Orientation convention (baked in by loaders): the *front* of triangle
/// `[a, b, c]` is the side of the geometric normal `(b - a) × (c - a)`; when the
/// mesh has shading normals, the geometric normal is flipped to their side.
/// One-sided area emitters emit from the front only.
#[derive(Clone, Debug)]
pub struct Shape {
    /// Geometry in world space.
    pub mesh: TriangleMesh,
    /// Index into [`Scene::materials`].
    pub material: usize,
    /// Diffuse area emission, if this shape is a light.
    pub emission: Option<AreaEmission>,
    /// Where the shape was declared (`file:line:col`), for reports.
    pub origin: String,
    /// The exact surface ([`Surface::Mesh`] for meshes).
    pub surface: Surface,
    /// Constant opacity (pbrt `float alpha`): 1 opaque, 0 invisible to all
    /// rays, in between stochastically transparent.
    pub alpha: f32,
    /// Opacity texture (pbrt `texture alpha`, an index into the float
    /// textures of [`Scene::textures`]): evaluated per hit like `alpha`,
    /// for cut-outs such as leaves. Overrides `alpha` when set.
    pub alpha_texture: Option<u32>,
}

impl Shape {
    /// An opaque triangle-mesh shape.
    pub fn from_mesh(mesh: TriangleMesh, material: usize, emission: Option<AreaEmission>, origin: String) -> Shape {
        Shape { mesh, material, emission, origin, surface: Surface::Mesh, alpha: 1.0, alpha_texture: None }
    }

    /// True when every ray that reaches the shape stops there.
    pub fn is_opaque(&self) -> bool {
        self.alpha >= 1.0 && self.alpha_texture.is_none()
    }

    /// A copy transformed by `m` (an instance placement): the mesh, and the
    /// analytic surface's transform; emission is dropped (pbrt-v4 ignores
    /// area lights in instances).
    pub fn transformed(&self, m: &Mat4) -> Shape {
        let mut mesh = self.mesh.clone();
        for p in &mut mesh.positions {
            *p = m.transform_point3(*p);
        }
        let nm = crate::math::Mat3::from_mat4(*m).inverse().transpose();
        for n in &mut mesh.normals {
            *n = (nm * *n).normalize_or_zero();
        }
        // A mirroring placement reverses the winding; keep the front side.
        if m.determinant() < 0.0 && mesh.normals.is_empty() {
            for t in &mut mesh.indices {
                t.swap(1, 2);
            }
        }
        let surface = match &self.surface {
            Surface::Mesh => Surface::Mesh,
            Surface::Analytic(q) => {
                let w = m.as_dmat4() * q.world_from_object;
                match Quadric::new(q.kind, w, false) {
                    Some(mut nq) => {
                        nq.flip_normal = q.flip_normal;
                        Surface::Analytic(Box::new(nq))
                    }
                    None => Surface::Mesh,
                }
            }
        };
        Shape { mesh, surface, emission: None, origin: self.origin.clone(), ..*self }
    }
}

/// Diffuse area emission (pbrt `AreaLightSource "diffuse"`).
#[derive(Clone, Copy, Debug)]
pub struct AreaEmission {
    /// Emitted radiance (already multiplied by `scale`).
    pub radiance: Rgb,
    /// Emits from both sides when true, else from the front only.
    pub two_sided: bool,
}

/// Perspective camera (pbrt `Camera "perspective"`).
#[derive(Clone, Copy, Debug)]
pub struct CameraDesc {
    /// Camera-to-world transform. Camera space looks down +z, +y up, +x right
    /// in the image (pbrt's convention).
    pub world_from_camera: Mat4,
    /// Full field of view in degrees, spanning the shorter image axis.
    pub fov_degrees: f32,
}

/// Reconstruction filter (pbrt `PixelFilter`), radii in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FilterDesc {
    /// Box of half-widths `radius` (pbrt default 0.5).
    Box {
        /// Half-widths.
        radius: Vec2,
    },
    /// Tent of half-widths `radius` (pbrt default 2).
    Triangle {
        /// Half-widths.
        radius: Vec2,
    },
    /// Truncated Gaussian, offset so it reaches 0 at `radius` (pbrt default 1.5, sigma 0.5).
    Gaussian {
        /// Half-widths.
        radius: Vec2,
        /// Standard deviation in pixels.
        sigma: f32,
    },
}

/// Output image settings (pbrt `Film "rgb"`).
#[derive(Clone, Debug)]
pub struct FilmSettings {
    /// Full image width in pixels.
    pub xresolution: u32,
    /// Full image height in pixels.
    pub yresolution: u32,
    /// Output file name (pbrt `filename`), relative to the working directory.
    pub filename: String,
    /// Crop window in NDC `[x0, x1, y0, y1]` (pbrt `cropwindow`), default `[0,1,0,1]`.
    pub crop_window: [f32; 4],
    /// Pixel reconstruction filter.
    pub filter: FilterDesc,
}

/// Which sample generator drives the integrator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplerKind {
    /// Owen-scrambled Sobol (low discrepancy), the default.
    Sobol,
    /// Independent uniform random numbers.
    Independent,
}

/// Sampler settings (pbrt `Sampler`).
#[derive(Clone, Copy, Debug)]
pub struct SamplerSettings {
    /// Generator.
    pub kind: SamplerKind,
    /// Samples per pixel (pbrt `pixelsamples`).
    pub spp: u32,
    /// Seed (pbrt `seed`).
    pub seed: u64,
}

/// Which light-transport algorithm renders the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntegratorKind {
    /// Unbiased path tracing with NEE and MIS.
    Path,
    /// Direct lighting only (one reflection of emitted light, plus emission).
    Direct,
    /// Bidirectional path tracing (camera and light subpaths, all connections, MIS).
    Bdpt,
}

/// Integrator settings (pbrt `Integrator`).
#[derive(Clone, Copy, Debug)]
pub struct IntegratorSettings {
    /// Algorithm.
    pub kind: IntegratorKind,
    /// Maximum number of scattering events (pbrt `maxdepth`, default 5).
    pub max_depth: u32,
    /// How next-event estimation picks a light (pbrt `lightsampler`).
    pub light_sampler: LightSamplerKind,
    /// Scattering events a path tracer's path makes before Russian roulette
    /// may end it (Eclat's `rrdepth`, Mitsuba's `rr_depth`; default
    /// [`DEFAULT_RR_DEPTH`]). pbrt-v4 roulettes from the second event on,
    /// which is `1` here.
    pub rr_depth: u32,
}

/// Default [`IntegratorSettings::rr_depth`]. Roulette ends paths early to
/// save rays, but every path it ends adds variance. Measured on the shared
/// Cornell box at equal render time (`README.md`, "Russian roulette"):
/// relative MSE against the reference 0.00413 with 3, against 0.00436 with
/// pbrt-v4's 1 and 0.00448 with 5 at a 1 s budget; 0.00134 with 3, against
/// 0.00144 with 1 and 0.00132 with 5 at 5 s. Three is the best or close to
/// it at both.
pub const DEFAULT_RR_DEPTH: u32 = 3;

/// Light selection for next-event estimation (pbrt `lightsampler`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LightSamplerKind {
    /// Light BVH: by importance from the shading point (pbrt `bvh`, the default).
    #[default]
    Bvh,
    /// In proportion to emitted power, independent of the point (pbrt `power`).
    Power,
}

impl Default for FilmSettings {
    fn default() -> Self {
        FilmSettings {
            xresolution: 1280,
            yresolution: 720,
            filename: "pbrt.exr".into(),
            crop_window: [0.0, 1.0, 0.0, 1.0],
            filter: FilterDesc::Gaussian { radius: Vec2::splat(1.5), sigma: 0.5 },
        }
    }
}

impl Default for SamplerSettings {
    fn default() -> Self {
        SamplerSettings { kind: SamplerKind::Sobol, spp: 16, seed: 0 }
    }
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        IntegratorSettings {
            kind: IntegratorKind::Path,
            max_depth: 5,
            light_sampler: LightSamplerKind::Bvh,
            rr_depth: DEFAULT_RR_DEPTH,
        }
    }
}

impl Default for CameraDesc {
    fn default() -> Self {
        CameraDesc { world_from_camera: Mat4::IDENTITY, fov_degrees: 90.0 }
    }
}

impl Default for Scene {
    /// An empty scene with pbrt's default camera, film, sampler and integrator.
    fn default() -> Self {
        Scene {
            shapes: Vec::new(),
            materials: Vec::new(),
            camera: CameraDesc::default(),
            film: FilmSettings::default(),
            sampler: SamplerSettings::default(),
            integrator: IntegratorSettings::default(),
            lights: Vec::new(),
            warnings: Vec::new(),
            textures: Textures::default(),
            objects: Vec::new(),
            instances: Vec::new(),
        }
    }
}

impl Scene {
    /// Diffuse approximation of material `index` (radiosity): textures at
    /// their mean, a `mix` as the `amount`-weighted blend of its materials
    /// (nested mixes deeper than 16 count as black).
    pub fn material_albedo(&self, index: usize) -> Rgb {
        fn go(scene: &Scene, index: usize, depth: u32) -> Rgb {
            let Some(m) = scene.materials.get(index) else { return Rgb::ZERO };
            match m.material {
                Material::Mix { materials: [a, b], amount } if depth < 16 => {
                    let t = scene.textures.average(amount).clamp(0.0, 1.0);
                    go(scene, a as usize, depth + 1) * (1.0 - t) + go(scene, b as usize, depth + 1) * t
                }
                ref m => m.albedo_with(&scene.textures),
            }
        }
        go(self, index, 0)
    }

    /// Total number of triangles of [`Scene::shapes`] (instances not included;
    /// see [`Scene::instanced_triangle_count`]).
    pub fn triangle_count(&self) -> usize {
        self.shapes.iter().map(|s| s.mesh.len()).sum()
    }

    /// Number of triangles the instances place in the world (each instance
    /// counts its object's triangles once more).
    pub fn instanced_triangle_count(&self) -> usize {
        self.instances
            .iter()
            .filter_map(|i| self.objects.get(i.object))
            .map(|o| o.shapes.iter().map(|s| s.mesh.len()).sum::<usize>())
            .sum()
    }

    /// World-space shapes of all instances, in instance order (object shapes
    /// transformed by the instance placement); for consumers that need a
    /// flat list (radiosity, exports, triangle counts).
    pub fn instance_shapes(&self) -> Vec<Shape> {
        let mut out = Vec::new();
        for inst in &self.instances {
            if let Some(obj) = self.objects.get(inst.object) {
                out.extend(obj.shapes.iter().map(|s| s.transformed(&inst.world_from_object)));
            }
        }
        out
    }

    /// A copy with every instance replaced by world-space copies of its
    /// object's shapes (appended after [`Scene::shapes`]); no objects or
    /// instances remain. Renders the same image as `self` up to the float
    /// rounding of the instance transforms (tested).
    pub fn flatten_instances(&self) -> Scene {
        let mut flat = Scene { objects: Vec::new(), instances: Vec::new(), ..self.clone() };
        flat.shapes.extend(self.instance_shapes());
        flat
    }
}
