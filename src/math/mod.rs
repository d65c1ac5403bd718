//! Vector maths (re-exported from `glam`), shading frames and sampling warps.

#[cfg(target_arch = "x86_64")]
pub mod lanes;
pub mod sampling;

use glam::Vec3A;
pub use glam::{Mat3, Mat4, Quat, Vec2, Vec3, Vec4};

/// An orthonormal basis around a normal `n`: local `z` is `n`.
///
/// Shading is done in this frame so BSDFs see `cos θ = w.z`.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    /// Local x axis.
    pub s: Vec3,
    /// Local y axis.
    pub t: Vec3,
    /// Local z axis (the normal).
    pub n: Vec3,
}

impl Frame {
    /// Builds a frame around the unit vector `n` (Duff et al. 2017, branchless).
    pub fn from_normal(n: Vec3) -> Frame {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t = Vec3::new(b, sign + n.y * n.y * a, -n.y);
        Frame { s, t, n }
    }
    /// World direction to local coordinates. (Scalar dots: a transposed
    /// SIMD copy of the basis saved 0.4 % of the Cornell profile, too little
    /// for derived state beside public fields that could drift from it.)
    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }
    /// Local direction to world coordinates.
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        // In SIMD lanes: the same operations as on `Vec3`.
        let a = |w: Vec3| Vec3A::from(w);
        (a(self.s) * v.x + a(self.t) * v.y + a(self.n) * v.z).into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn frame_is_orthonormal() {
        for n in [Vec3::Z, -Vec3::Z, Vec3::X, Vec3::new(0.3, -0.5, 0.8).normalize()] {
            let f = Frame::from_normal(n);
            assert!((f.s.length() - 1.0).abs() < 1e-5);
            assert!((f.t.length() - 1.0).abs() < 1e-5);
            assert!(f.s.dot(f.t).abs() < 1e-5 && f.s.dot(f.n).abs() < 1e-5);
            let v = Vec3::new(0.2, 0.4, -0.7);
            assert!((f.to_world(f.to_local(v)) - v).length() < 1e-5);
        }
    }
}
