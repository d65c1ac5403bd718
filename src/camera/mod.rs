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
}
