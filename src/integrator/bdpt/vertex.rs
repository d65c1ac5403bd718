//! Path vertices of bidirectional path tracing and the densities between them
//! (pbrt-v4 `Vertex`: `f`, `Pdf`, `PdfLight`, `PdfLightOrigin`, `ConvertDensity`).

use crate::camera::PerspectiveCamera;
use crate::integrator::World;
use crate::material::Bsdf;
use crate::math::{Frame, Vec3};
use crate::spectrum::Rgb;

/// What a vertex is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Kind {
    /// The pinhole.
    Camera,
    /// A point on a light (first vertex of a light subpath or an NEE sample).
    Light,
    /// A scattering point on a surface.
    Surface,
}

/// Which quantity a subpath carries: radiance (camera subpaths) or
/// importance (light subpaths). They differ where a BSDF is not symmetric:
/// refraction scales radiance by `1/η²` but not importance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Mode {
    Radiance,
    Importance,
}

/// One vertex of a camera or light subpath.
#[derive(Clone, Copy, Debug)]
pub(super) struct Vertex {
    pub kind: Kind,
    pub p: Vec3,
    /// Geometric normal (front side); zero for the camera and point lights,
    /// which are not on a surface.
    pub ng: Vec3,
    /// Shading normal on the side of `ng` (area lights: the light normal).
    pub ns: Vec3,
    /// Path throughput up to and including this vertex's sampling density.
    pub beta: Rgb,
    /// Area density of sampling this vertex from the previous one of its subpath.
    pub pdf_fwd: f32,
    /// Area density of sampling it from the next vertex (the reverse walk).
    pub pdf_rev: f32,
    /// Scattered by a Dirac lobe (no connection can reach it).
    pub delta: bool,
    /// Light vertex of a point or spot light.
    pub delta_light: bool,
    /// BSDF seen from the front (`ng` side) of the surface.
    pub bsdf: Bsdf,
    /// Light index: of the light (light vertices) or of the emitter the
    /// surface belongs to (`u32::MAX` if none).
    pub light: u32,
}

impl Vertex {
    /// The camera vertex.
    pub fn camera(p: Vec3, beta: Rgb) -> Vertex {
        Vertex {
            kind: Kind::Camera,
            p,
            ng: Vec3::ZERO,
            ns: Vec3::ZERO,
            beta,
            pdf_fwd: 0.0,
            pdf_rev: 0.0,
            delta: false,
            delta_light: false,
            bsdf: Bsdf::Diffuse { reflectance: Rgb::ZERO },
            light: u32::MAX,
        }
    }

    /// A light vertex at `p` with normal `n` (zero for point and spot lights).
    pub fn light(light: u32, p: Vec3, n: Vec3, beta: Rgb, pdf_fwd: f32, delta_light: bool) -> Vertex {
        Vertex {
            kind: Kind::Light,
            p,
            ng: n,
            ns: n,
            beta,
            pdf_fwd,
            pdf_rev: 0.0,
            delta: false,
            delta_light,
            bsdf: Bsdf::Diffuse { reflectance: Rgb::ZERO },
            light,
        }
    }

    /// True when the vertex lies on a surface (area densities get a cosine).
    #[inline]
    pub fn on_surface(&self) -> bool {
        self.ng != Vec3::ZERO
    }

    /// True when a connection can end here (not a purely specular surface).
    #[inline]
    pub fn connectible(&self) -> bool {
        match self.kind {
            Kind::Camera | Kind::Light => true,
            Kind::Surface => self.bsdf.flags().is_non_specular(),
        }
    }

    /// True for an emitting surface vertex (light subpaths of length 0 end here).
    #[inline]
    pub fn is_emitter(&self) -> bool {
        self.kind == Kind::Surface && self.light != u32::MAX
    }

    /// The BSDF and shading frame oriented so that `wo` is on the `+z` side
    /// (as the integrators' BSDFs expect), plus the oriented geometric normal.
    #[inline]
    fn oriented(&self, wo: Vec3) -> (Bsdf, Frame, Vec3) {
        if self.ng.dot(wo) < 0.0 {
            (self.bsdf.flipped(), Frame::from_normal(-self.ns), -self.ng)
        } else {
            (self.bsdf, Frame::from_normal(self.ns), self.ng)
        }
    }

    /// `f(wo, wi)` of a surface vertex for world directions `wo` (toward the
    /// previous vertex of the subpath) and `wi` (toward the connection),
    /// in transport `mode`. Zero where shading and geometric normals disagree.
    pub fn f(&self, wo: Vec3, wi: Vec3, mode: Mode) -> Rgb {
        let (bsdf, frame, ng) = self.oriented(wo);
        let (lo, li) = (frame.to_local(wo), frame.to_local(wi));
        if (wi.dot(ng) > 0.0) != (li.z > 0.0) || lo.z <= 0.0 {
            return Rgb::ZERO;
        }
        let f = bsdf.eval(lo, li);
        if mode == Mode::Importance && li.z < 0.0 {
            if let Bsdf::Dielectric(d) = bsdf {
                return f * (d.eta * d.eta);
            }
        }
        f
    }

    /// Solid-angle density of the BSDF sampling `wi` given `wo`.
    pub fn bsdf_pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let (bsdf, frame, _) = self.oriented(wo);
        let lo = frame.to_local(wo);
        if lo.z <= 0.0 {
            return 0.0;
        }
        bsdf.pdf(lo, frame.to_local(wi))
    }

    /// Converts a solid-angle density at this vertex into an area density at `next`.
    #[inline]
    pub fn convert_density(&self, pdf: f32, next: &Vertex) -> f32 {
        let w = next.p - self.p;
        let d2 = w.length_squared();
        if !(d2 > 0.0) {
            return 0.0;
        }
        let mut pdf = pdf / d2;
        if next.on_surface() {
            pdf *= next.ng.dot(w).abs() / d2.sqrt();
        }
        pdf
    }

    /// Area density at `next` of sampling it from this vertex, which was
    /// reached from `prev` (pbrt `Vertex::Pdf`).
    pub fn pdf(&self, world: &World, camera: &PerspectiveCamera, prev: Option<&Vertex>, next: &Vertex) -> f32 {
        if self.kind == Kind::Light {
            return self.pdf_light(world, next);
        }
        let wn = (next.p - self.p).normalize_or_zero();
        if wn == Vec3::ZERO {
            return 0.0;
        }
        let pdf = match self.kind {
            Kind::Camera => camera.importance(wn).map_or(0.0, |(_, pdf, _)| pdf),
            _ => {
                let Some(prev) = prev else { return 0.0 };
                let wp = (prev.p - self.p).normalize_or_zero();
                self.bsdf_pdf(wp, wn)
            }
        };
        self.convert_density(pdf, next)
    }

    /// Area density at `next` of a light subpath leaving this light or
    /// emitter vertex toward it (pbrt `Vertex::PdfLight`).
    pub fn pdf_light(&self, world: &World, next: &Vertex) -> f32 {
        let w = next.p - self.p;
        let d2 = w.length_squared();
        if !(d2 > 0.0) {
            return 0.0;
        }
        let w = w / d2.sqrt();
        let (_, pdf_dir) = world.lights.pdf_emission(self.light, w);
        let mut pdf = pdf_dir / d2;
        if next.on_surface() {
            pdf *= next.ng.dot(w).abs();
        }
        pdf
    }

    /// Density of choosing this light or emitter vertex as the origin of a
    /// light subpath (selection probability × positional density).
    pub fn pdf_light_origin(&self, world: &World, next: &Vertex) -> f32 {
        let w = (next.p - self.p).normalize_or_zero();
        world.lights.pdf_emission(self.light, w).0
    }

    /// Radiance emitted by this emitter vertex toward `toward`.
    pub fn le(&self, world: &World, toward: &Vertex) -> Rgb {
        if !self.is_emitter() {
            return Rgb::ZERO;
        }
        let w = (toward.p - self.p).normalize_or_zero();
        world.lights.emitted(self.light, self.ng, w)
    }
}
