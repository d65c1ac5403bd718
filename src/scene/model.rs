//! The plain scene description every loader produces and every solver borrows.

use crate::geometry::TriangleMesh;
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
}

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
        IntegratorSettings { kind: IntegratorKind::Path, max_depth: 5, light_sampler: LightSamplerKind::Bvh }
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

    /// Total number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.shapes.iter().map(|s| s.mesh.len()).sum()
    }
}
