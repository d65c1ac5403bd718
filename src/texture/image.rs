//! Image maps: decoding (PNG, TGA, JPEG through the `image` crate, OpenEXR,
//! PFM), pbrt-v4 colour encodings, wrap modes and point / bilinear lookup.

use std::path::Path;

use crate::spectrum::Rgb;

/// How 8- and 16-bit texel values map to linear values (pbrt `encoding`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Encoding {
    /// The sRGB transfer curve (pbrt's default for 8-bit images).
    Srgb,
    /// Values are already linear.
    Linear,
    /// `linear = encoded^gamma` (pbrt `"gamma g"`).
    Gamma(f32),
}

impl Encoding {
    /// Parses pbrt's `encoding` string: `sRGB`, `linear` or `gamma <g>`.
    pub fn parse(s: &str) -> Option<Encoding> {
        match s {
            "sRGB" => Some(Encoding::Srgb),
            "linear" => Some(Encoding::Linear),
            _ => {
                let g: f32 = s.strip_prefix("gamma ")?.trim().parse().ok()?;
                (g.is_finite() && g > 0.0).then_some(Encoding::Gamma(g))
            }
        }
    }

    /// Linear value of an encoded value in `[0, 1]`.
    #[inline]
    pub fn to_linear(self, v: f32) -> f32 {
        match self {
            Encoding::Linear => v,
            Encoding::Gamma(g) => v.max(0.0).powf(g),
            Encoding::Srgb => srgb_decode(v),
        }
    }
}

/// The inverse of the sRGB transfer curve (IEC 61966-2-1).
#[inline]
pub fn srgb_decode(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// What a lookup outside `[0, 1]²` sees (pbrt `wrap`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WrapMode {
    /// Tile the image.
    Repeat,
    /// Black outside.
    Black,
    /// Repeat the edge texels.
    Clamp,
}

impl WrapMode {
    /// Parses pbrt's `wrap` string (`octahedralsphere` is not supported).
    pub fn parse(s: &str) -> Option<WrapMode> {
        match s {
            "repeat" => Some(WrapMode::Repeat),
            "black" => Some(WrapMode::Black),
            "clamp" => Some(WrapMode::Clamp),
            _ => None,
        }
    }
}

/// Reconstruction used by lookups.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Filter {
    /// Nearest texel.
    Point,
    /// Bilinear interpolation of the four nearest texels.
    Bilinear,
}

/// A decoded image in linear values, row 0 at the top (`t = 0` after pbrt's
/// flip of `t`, i.e. `v = 1`).
#[derive(Clone, Debug, PartialEq)]
pub struct TexImage {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// 1 (grey) or 3 (RGB) channels.
    pub channels: u32,
    /// Texels, row-major, `channels` values each.
    pub data: Vec<f32>,
    /// The file it came from (for reports).
    pub path: String,
}

impl TexImage {
    /// Builds an image from RGB texels (row 0 at the top).
    pub fn from_rgb(width: u32, height: u32, texels: &[Rgb], path: &str) -> TexImage {
        let data = texels.iter().flat_map(|c| c.to_array()).collect();
        TexImage { width, height, channels: 3, data, path: path.to_string() }
    }

    /// Reads an image file; `encoding` applies to integer formats (EXR and
    /// PFM are linear floats). Errors are human-readable reasons.
    pub fn read(path: &Path, encoding: Encoding) -> Result<TexImage, String> {
        let shown = path.display().to_string();
        let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
        let float_rgb = |img: crate::image::RgbImage| {
            let texels: Vec<Rgb> =
                (0..img.height).flat_map(|y| (0..img.width).map(move |x| (x, y))).map(|(x, y)| img.get(x, y)).collect();
            TexImage::from_rgb(img.width, img.height, &texels, &shown)
        };
        let reason = |e: crate::image::ImageError| e.to_string();
        let img = match ext.as_str() {
            "exr" => float_rgb(crate::image::read_exr_rgb(path).map_err(reason)?),
            "pfm" => float_rgb(crate::image::read_pfm(path).map_err(reason)?),
            "png" | "tga" | "jpg" | "jpeg" => decode_ldr(path, encoding, &shown)?,
            other => return Err(format!("unsupported image format {other:?} (expected png, tga, jpg, exr or pfm)")),
        };
        if img.width == 0 || img.height == 0 {
            return Err("image is empty".into());
        }
        if img.data.iter().any(|v| !v.is_finite()) {
            return Err("image has non-finite texels".into());
        }
        Ok(img)
    }

    /// Bytes of texel storage.
    pub fn bytes(&self) -> usize {
        self.data.len() * std::mem::size_of::<f32>()
    }

    /// Texel `(x, y)` after wrapping, as RGB (grey is replicated).
    #[inline]
    pub fn texel(&self, x: i64, y: i64, wrap: WrapMode) -> Rgb {
        let (w, h) = (self.width as i64, self.height as i64);
        let (x, y) = match wrap {
            WrapMode::Repeat => (x.rem_euclid(w), y.rem_euclid(h)),
            WrapMode::Clamp => (x.clamp(0, w - 1), y.clamp(0, h - 1)),
            WrapMode::Black => {
                if x < 0 || y < 0 || x >= w || y >= h {
                    return Rgb::ZERO;
                }
                (x, y)
            }
        };
        let i = ((y * w + x) as usize) * self.channels as usize;
        if self.channels == 1 {
            Rgb::splat(self.data[i])
        } else {
            Rgb::new(self.data[i], self.data[i + 1], self.data[i + 2])
        }
    }

    /// Looks up texture coordinates `(s, t)` with `t` already flipped
    /// (`t = 0` is the top row), as pbrt's `MIPMap` level 0.
    pub fn lookup(&self, s: f32, t: f32, filter: Filter, wrap: WrapMode) -> Rgb {
        let (w, h) = (self.width as f32, self.height as f32);
        match filter {
            Filter::Point => {
                let x = (s * w - 0.5).round();
                let y = (t * h - 0.5).round();
                self.texel(sat(x), sat(y), wrap)
            }
            Filter::Bilinear => {
                let (x, y) = (s * w - 0.5, t * h - 0.5);
                let (x0, y0) = (x.floor(), y.floor());
                let (dx, dy) = (x - x0, y - y0);
                let (xi, yi) = (sat(x0), sat(y0));
                self.texel(xi, yi, wrap) * ((1.0 - dx) * (1.0 - dy))
                    + self.texel(xi + 1, yi, wrap) * (dx * (1.0 - dy))
                    + self.texel(xi, yi + 1, wrap) * ((1.0 - dx) * dy)
                    + self.texel(xi + 1, yi + 1, wrap) * (dx * dy)
            }
        }
    }

    /// Mean texel value (for diffuse approximations).
    pub fn average(&self) -> Rgb {
        let n = (self.width as usize * self.height as usize).max(1);
        let c = self.channels as usize;
        let mut s = [0.0f64; 3];
        for px in self.data.chunks_exact(c) {
            for k in 0..3 {
                s[k] += px[k.min(c - 1)] as f64;
            }
        }
        Rgb::new((s[0] / n as f64) as f32, (s[1] / n as f64) as f32, (s[2] / n as f64) as f32)
    }
}

/// A float texel coordinate as an integer, saturating (NaN → 0).
#[inline]
fn sat(v: f32) -> i64 {
    if v.is_nan() {
        0
    } else {
        v.clamp(-1e15, 1e15) as i64
    }
}

/// Decodes PNG / TGA / JPEG with the `image` crate; grey stays one channel,
/// alpha is dropped.
fn decode_ldr(path: &Path, encoding: Encoding, shown: &str) -> Result<TexImage, String> {
    let bytes =
        std::fs::read(path).map_err(|e| e.to_string().split(" (os error").next().unwrap_or_default().to_string())?;
    // TGA has no magic number: take the format from the extension.
    decode_bytes(&bytes, ::image::ImageFormat::from_path(path).ok(), encoding, shown)
}

impl TexImage {
    /// Decodes an in-memory PNG, TGA or JPEG (format sniffed from the
    /// bytes); `shown` names it in reports.
    pub fn decode(bytes: &[u8], encoding: Encoding, shown: &str) -> Result<TexImage, String> {
        decode_bytes(bytes, None, encoding, shown)
    }
}

/// [`TexImage::decode`].
fn decode_bytes(
    bytes: &[u8],
    format: Option<::image::ImageFormat>,
    encoding: Encoding,
    shown: &str,
) -> Result<TexImage, String> {
    let img = match format {
        Some(f) => ::image::load_from_memory_with_format(bytes, f),
        None => ::image::load_from_memory(bytes),
    }
    .map_err(|e| e.to_string())?;
    let (width, height) = (img.width(), img.height());
    let grey = !img.color().has_color();
    let sixteen = img.color().bytes_per_pixel() / img.color().channel_count().max(1) as u8 >= 2;
    let data: Vec<f32> = if sixteen {
        let max = u16::MAX as f32;
        if grey {
            img.to_luma16().into_raw().iter().map(|&v| encoding.to_linear(v as f32 / max)).collect()
        } else {
            img.to_rgb16().into_raw().iter().map(|&v| encoding.to_linear(v as f32 / max)).collect()
        }
    } else {
        // A 256-entry table: 8-bit decoding is exact and cheap.
        let lut: Vec<f32> = (0..256).map(|v| encoding.to_linear(v as f32 / 255.0)).collect();
        if grey {
            img.to_luma8().into_raw().iter().map(|&v| lut[v as usize]).collect()
        } else {
            img.to_rgb8().into_raw().iter().map(|&v| lut[v as usize]).collect()
        }
    };
    Ok(TexImage { width, height, channels: if grey { 1 } else { 3 }, data, path: shown.to_string() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodings() {
        assert_eq!(Encoding::parse("sRGB"), Some(Encoding::Srgb));
        assert_eq!(Encoding::parse("gamma 2.2"), Some(Encoding::Gamma(2.2)));
        assert_eq!(Encoding::parse("gamma -1"), None);
        assert_eq!(Encoding::parse("srgb"), None);
        assert!((srgb_decode(1.0) - 1.0).abs() < 1e-6 && srgb_decode(0.0) == 0.0);
        assert!((srgb_decode(0.5) - 0.214_041).abs() < 1e-5);
    }

    #[test]
    fn wrap_and_filters() {
        let texels: Vec<Rgb> = (0..4).map(|i| Rgb::splat(i as f32)).collect();
        let img = TexImage::from_rgb(2, 2, &texels, "t");
        // Texel centres.
        assert_eq!(img.lookup(0.25, 0.25, Filter::Point, WrapMode::Repeat).r, 0.0);
        assert_eq!(img.lookup(0.75, 0.75, Filter::Bilinear, WrapMode::Repeat).r, 3.0);
        // Half-way between texels 0 and 1.
        assert!((img.lookup(0.5, 0.25, Filter::Bilinear, WrapMode::Clamp).r - 0.5).abs() < 1e-6);
        assert_eq!(img.texel(-1, 0, WrapMode::Repeat).r, 1.0);
        assert_eq!(img.texel(-1, 0, WrapMode::Black).r, 0.0);
        assert_eq!(img.texel(5, 5, WrapMode::Clamp).r, 3.0);
        assert_eq!(img.average().g, 1.5);
    }
}
