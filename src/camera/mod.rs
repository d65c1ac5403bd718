//! Cameras: map film positions to primary rays.

use crate::geometry::Ray;
use crate::math::{Vec2, Vec3};
use crate::scene::CameraDesc;

/// A pinhole perspective camera with pbrt-v4's conventions: the field of view
/// spans the shorter image axis; raster `(0,0)` is the top-left corner.
#[derive(Clone, Copy, Debug)]
pub struct PerspectiveCamera {
    origin: Vec3,
    /// World-space camera axes scaled to the screen window at z = 1.
    right: Vec3,
    up: Vec3,
    forward: Vec3,
    inv_width: f32,
    inv_height: f32,
    screen: [f32; 4],
}

impl PerspectiveCamera {
    /// Builds the camera for a full image of `resolution` pixels.
    pub fn new(desc: &CameraDesc, resolution: (u32, u32)) -> PerspectiveCamera {
        let m = desc.world_from_camera;
        let origin = m.transform_point3(Vec3::ZERO);
        let tan_half = (desc.fov_degrees.to_radians() * 0.5).tan();
        let aspect = resolution.0 as f32 / resolution.1.max(1) as f32;
        let screen = if aspect > 1.0 { [-aspect, aspect, -1.0, 1.0] } else { [-1.0, 1.0, -1.0 / aspect, 1.0 / aspect] };
        PerspectiveCamera {
            origin,
            right: m.transform_vector3(Vec3::X) * tan_half,
            up: m.transform_vector3(Vec3::Y) * tan_half,
            forward: m.transform_vector3(Vec3::Z),
            inv_width: 1.0 / resolution.0.max(1) as f32,
            inv_height: 1.0 / resolution.1.max(1) as f32,
            screen,
        }
    }

    /// The primary ray through raster position `p` (pixels, y down).
    #[inline]
    pub fn generate_ray(&self, p: Vec2) -> Ray {
        let [x0, x1, y0, y1] = self.screen;
        let sx = x0 + (x1 - x0) * (p.x * self.inv_width);
        let sy = y1 + (y0 - y1) * (p.y * self.inv_height);
        let d = (self.right * sx + self.up * sy + self.forward).normalize();
        Ray::new(self.origin, d)
    }

    /// Camera position in world space.
    pub fn origin(&self) -> Vec3 {
        self.origin
    }

    /// Unit viewing direction (camera +z) in world space.
    pub fn forward(&self) -> Vec3 {
        self.forward.normalize_or_zero()
    }

    /// Area of the screen window on the camera-space plane `z = 1` (pbrt-v4's
    /// `A` in the importance `We = 1 / (A cos⁴θ)`).
    fn film_area(&self) -> f32 {
        let [x0, x1, y0, y1] = self.screen;
        (x1 - x0) * (y1 - y0) * self.right.length() * self.up.length()
    }

    /// Raster position (pixels, y down) that world direction `d` from the
    /// camera projects to, or `None` when it is behind the camera or off the
    /// image.
    pub fn raster_of_direction(&self, d: Vec3) -> Option<Vec2> {
        let z = d.dot(self.forward) / self.forward.length_squared();
        if !(z > 0.0) {
            return None;
        }
        let sx = d.dot(self.right) / self.right.length_squared() / z;
        let sy = d.dot(self.up) / self.up.length_squared() / z;
        let [x0, x1, y0, y1] = self.screen;
        let p = Vec2::new((sx - x0) / (x1 - x0) / self.inv_width, (y1 - sy) / (y1 - y0) / self.inv_height);
        let (w, h) = (1.0 / self.inv_width, 1.0 / self.inv_height);
        (p.x >= 0.0 && p.x < w && p.y >= 0.0 && p.y < h && p.is_finite()).then_some(p)
    }

    /// Importance emitted along unit direction `w` leaving the pinhole:
    /// `(We, pdf_dir, raster)` with `We = 1/(A cos⁴θ)` and the solid-angle
    /// density `1/(A cos³θ)` with which [`generate_ray`](Self::generate_ray)
    /// at a uniformly random film position produces `w` (pbrt-v4
    /// `PerspectiveCamera::We`/`PDF_We`); `None` outside the image.
    pub fn importance(&self, w: Vec3) -> Option<(f32, f32, Vec2)> {
        let raster = self.raster_of_direction(w)?;
        let cos = w.dot(self.forward());
        let a = self.film_area();
        let cos3 = cos * cos * cos;
        Some((1.0 / (a * cos3 * cos), 1.0 / (a * cos3), raster))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Mat4;

    #[test]
    fn centre_ray_looks_forward_and_corners_span_fov() {
        let desc = CameraDesc { world_from_camera: Mat4::IDENTITY, fov_degrees: 90.0 };
        let cam = PerspectiveCamera::new(&desc, (200, 100));
        let c = cam.generate_ray(Vec2::new(100.0, 50.0));
        assert!((c.d - Vec3::Z).length() < 1e-6);
        // Shorter axis (y) spans 90°: top edge at 45° up.
        let top = cam.generate_ray(Vec2::new(100.0, 0.0)).d;
        assert!((top.y / top.z - 1.0).abs() < 1e-5);
        // Left of the image is camera -x.
        let left = cam.generate_ray(Vec2::new(0.0, 50.0)).d;
        assert!((left.x / left.z + 2.0).abs() < 1e-5);
    }

    #[test]
    fn raster_projection_inverts_generate_ray() {
        let desc = CameraDesc { world_from_camera: Mat4::from_rotation_y(0.4), fov_degrees: 35.0 };
        let cam = PerspectiveCamera::new(&desc, (64, 48));
        for &(x, y) in &[(0.5f32, 0.5f32), (31.2, 20.7), (63.9, 47.9), (10.0, 40.0)] {
            let d = cam.generate_ray(Vec2::new(x, y)).d;
            let p = cam.raster_of_direction(d).unwrap();
            assert!((p - Vec2::new(x, y)).length() < 1e-3, "{p:?} vs {x},{y}");
        }
        assert!(cam.raster_of_direction(-cam.forward()).is_none());
    }

    #[test]
    fn importance_pdf_integrates_to_one_over_the_film() {
        // ∫ pdf dω over the film = ∫ (1/(A cos³)) (cos³ dA / 1) = 1.
        let desc = CameraDesc { world_from_camera: Mat4::IDENTITY, fov_degrees: 50.0 };
        let cam = PerspectiveCamera::new(&desc, (40, 30));
        let n = 200;
        let mut sum = 0.0f64;
        for i in 0..n {
            for j in 0..n {
                let u = 2.0 * (i as f64 + 0.5) / n as f64 - 1.0;
                let v = 2.0 * (j as f64 + 0.5) / n as f64 - 1.0;
                let d = Vec3::new(u as f32, v as f32, 1.0);
                let len = d.length() as f64;
                let dw = (2.0 / n as f64).powi(2) / (len * len * len);
                if let Some((_, pdf, _)) = cam.importance(d.normalize()) {
                    sum += pdf as f64 * dw;
                }
            }
        }
        assert!((sum - 1.0).abs() < 0.01, "{sum}");
    }
}
