//! 8-bit sRGB PNG output.

use super::{write_atomic, ImageError, RgbImage};
use std::path::Path;

/// The sRGB opto-electronic transfer function (IEC 61966-2-1, the piecewise
/// curve) of a linear value; the input is clamped to `[0, 1]` (NaN → 0).
#[inline]
pub fn srgb_encode(linear: f32) -> f32 {
    if linear.is_nan() || linear <= 0.0 {
        return 0.0;
    }
    let v = linear.min(1.0);
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// Quantises a linear value, scaled by `scale`, to an 8-bit sRGB code.
#[inline]
fn to_byte(linear: f32, scale: f32) -> u8 {
    (srgb_encode(linear * scale) * 255.0 + 0.5).clamp(0.0, 255.0) as u8
}

/// Writes `img` as an 8-bit sRGB PNG: each channel is multiplied by
/// `2^exposure`, clamped to `[0, 1]` and encoded with the sRGB curve.
/// Written atomically.
pub fn write_png(path: &Path, img: &RgbImage, exposure: f32) -> Result<(), ImageError> {
    if img.width == 0 || img.height == 0 {
        return Err(ImageError::format(path, "cannot write an empty PNG"));
    }
    let scale = exposure.exp2();
    let mut bytes = Vec::with_capacity(img.data.len() * 3);
    for p in &img.data {
        bytes.extend_from_slice(&[to_byte(p.r, scale), to_byte(p.g, scale), to_byte(p.b, scale)]);
    }
    let buffer = ::image::RgbImage::from_raw(img.width, img.height, bytes)
        .ok_or_else(|| ImageError::format(path, "pixel count does not match the image size"))?;
    write_atomic(path, |tmp| {
        buffer
            .save_with_format(tmp, ::image::ImageFormat::Png)
            .map_err(|source| ImageError::Png { path: path.to_path_buf(), source })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_srgb_curve_known_values() {
        assert_eq!(to_byte(0.0, 1.0), 0);
        assert_eq!(to_byte(1.0, 1.0), 255);
        assert_eq!(to_byte(0.5, 1.0), 188);
        assert_eq!(to_byte(0.25, 2.0), 188);
        assert_eq!(to_byte(f32::NAN, 1.0), 0);
        assert_eq!(to_byte(f32::INFINITY, 1.0), 255);
        assert_eq!(to_byte(-3.0, 1.0), 0);
        // Continuity at the linear/power break point.
        let b = 0.003_130_8f32;
        assert!((12.92 * b - (1.055 * b.powf(1.0 / 2.4) - 0.055)).abs() < 1e-6);
    }
}
