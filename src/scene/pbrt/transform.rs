//! pbrt's transformation directives as matrices (double precision).
//!
//! Matrices act on column vectors (`p' = M p`), so composing `ctm * T`
//! applies `T` first, as in pbrt.

use glam::{DMat3, DMat4, DVec3, DVec4};

/// `Translate dx dy dz`.
pub(crate) fn translate(d: [f64; 3]) -> DMat4 {
    DMat4::from_translation(DVec3::from(d))
}

/// `Scale sx sy sz`.
pub(crate) fn scale(s: [f64; 3]) -> DMat4 {
    DMat4::from_scale(DVec3::from(s))
}

/// `Rotate angle x y z`: `angle` degrees counter-clockwise about the axis
/// (right-hand rule), as pbrt's `Rotate()`.
pub(crate) fn rotate(angle_degrees: f64, axis: [f64; 3]) -> Result<DMat4, String> {
    let a = DVec3::from(axis);
    let len = a.length();
    if len == 0.0 || !len.is_finite() {
        return Err("Rotate axis must be a nonzero vector".to_string());
    }
    Ok(DMat4::from_axis_angle(a / len, angle_degrees.to_radians()))
}

/// `LookAt eye look up`: pbrt's camera-from-world look-at transform.
///
/// The camera looks down +z with +y up; +x is `up × dir` (pbrt's
/// left-handed camera space).
pub(crate) fn look_at(eye: [f64; 3], look: [f64; 3], up: [f64; 3]) -> Result<DMat4, String> {
    let (pos, look, up) = (DVec3::from(eye), DVec3::from(look), DVec3::from(up));
    let d = look - pos;
    if d.length() == 0.0 || !d.is_finite() {
        return Err("LookAt eye and look-at points must differ".to_string());
    }
    let dir = d.normalize();
    if up.length() == 0.0 {
        return Err("LookAt \"up\" vector must be nonzero".to_string());
    }
    let right = up.normalize().cross(dir);
    if right.length() == 0.0 || !right.is_finite() {
        return Err("LookAt \"up\" vector is parallel to the viewing direction".to_string());
    }
    let right = right.normalize();
    let new_up = dir.cross(right);
    let world_from_camera = DMat4::from_cols(right.extend(0.0), new_up.extend(0.0), dir.extend(0.0), pos.extend(1.0));
    inverse(&world_from_camera).ok_or_else(|| "LookAt transform is not invertible".to_string())
}

/// `Transform [m00 .. m33]` / `ConcatTransform`: pbrt reads the 16 numbers
/// row by row and transposes, i.e. they are the matrix in column-major order
/// (the last four hold the translation).
pub(crate) fn from_pbrt(m: [f64; 16]) -> DMat4 {
    DMat4::from_cols_array(&m)
}

/// The inverse, if the matrix is invertible with a finite result.
pub(crate) fn inverse(m: &DMat4) -> Option<DMat4> {
    let det = m.determinant();
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = m.inverse();
    inv.is_finite().then_some(inv)
}

/// True when the transform flips handedness (pbrt `SwapsHandedness`).
pub(crate) fn swaps_handedness(m: &DMat4) -> bool {
    DMat3::from_mat4(*m).determinant() < 0.0
}

/// Transforms a point with the homogeneous divide (pbrt `Transform::operator()(Point3f)`).
pub(crate) fn point(m: &DMat4, p: DVec3) -> DVec3 {
    let h = *m * DVec4::new(p.x, p.y, p.z, 1.0);
    if h.w == 1.0 {
        h.truncate()
    } else {
        h.truncate() / h.w
    }
}

/// The matrix that transforms normals: the inverse transpose of the upper 3×3.
pub(crate) fn normal_matrix(m: &DMat4) -> Option<DMat3> {
    let m3 = DMat3::from_mat4(*m);
    let det = m3.determinant();
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let n = m3.inverse().transpose();
    n.is_finite().then_some(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: DMat4, b: DMat4) -> bool {
        a.abs_diff_eq(b, 1e-9)
    }

    #[test]
    fn rotate_about_z_is_counter_clockwise() {
        let r = rotate(90.0, [0.0, 0.0, 2.0]).unwrap();
        assert!(point(&r, DVec3::X).abs_diff_eq(DVec3::Y, 1e-12));
        assert!(rotate(10.0, [0.0, 0.0, 0.0]).is_err());
    }

    #[test]
    fn rotate_matches_hand_computed_matrix() {
        // 90° about x: y -> z, z -> -y.
        let r = rotate(90.0, [1.0, 0.0, 0.0]).unwrap();
        let expect = DMat4::from_cols_array(&[1., 0., 0., 0., 0., 0., 1., 0., 0., -1., 0., 0., 0., 0., 0., 1.]);
        assert!(close(r, expect));
    }

    #[test]
    fn look_at_matches_pbrt() {
        // Camera at (0,0,5) looking at the origin, y up: camera +z is world -z,
        // camera +x is up × dir = y × -z = -x.
        let cfw = look_at([0.0, 0.0, 5.0], [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
        let wfc = cfw.inverse();
        assert!(point(&wfc, DVec3::ZERO).abs_diff_eq(DVec3::new(0.0, 0.0, 5.0), 1e-12));
        assert!(wfc.transform_vector3(DVec3::Z).abs_diff_eq(-DVec3::Z, 1e-12));
        assert!(wfc.transform_vector3(DVec3::X).abs_diff_eq(-DVec3::X, 1e-12));
        assert!(wfc.transform_vector3(DVec3::Y).abs_diff_eq(DVec3::Y, 1e-12));
        let expect = DMat4::from_cols_array(&[-1., 0., 0., 0., 0., 1., 0., 0., 0., 0., -1., 0., 0., 0., 5., 1.]);
        assert!(close(cfw, expect));
        assert!(look_at([1.0; 3], [1.0; 3], [0.0, 1.0, 0.0]).is_err());
        assert!(look_at([0.0; 3], [0.0, 1.0, 0.0], [0.0, 2.0, 0.0]).is_err());
    }

    #[test]
    fn transform_is_column_major() {
        let m = from_pbrt([1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 3., 4., 5., 1.]);
        assert!(point(&m, DVec3::ZERO).abs_diff_eq(DVec3::new(3.0, 4.0, 5.0), 0.0));
        assert!(!swaps_handedness(&m));
        assert!(swaps_handedness(&scale([1.0, -1.0, 1.0])));
    }

    #[test]
    fn normals_use_inverse_transpose() {
        let m = scale([2.0, 1.0, 1.0]);
        let n = normal_matrix(&m).unwrap() * DVec3::new(1.0, 1.0, 0.0);
        assert!(n.abs_diff_eq(DVec3::new(0.5, 1.0, 0.0), 1e-12));
        assert!(normal_matrix(&scale([0.0, 1.0, 1.0])).is_none());
    }
}
