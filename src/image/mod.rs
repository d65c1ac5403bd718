//! Images in memory ([`RgbImage`]) and on disk: OpenEXR, PNG and PFM writers
//! and readers, atomic file replacement and image-comparison metrics.
//!
//! Every writer goes through [`write_atomic`], so an interrupted or failed run
//! never leaves a truncated image behind: the data is written to
//! `<path>.tmp` in the same directory and renamed over `path` only once it is
//! complete.

mod ldr;
mod openexr;
mod pfm;

pub use ldr::{srgb_encode, write_png};
pub(crate) use openexr::push_rgb;
pub use openexr::{read_exr_data, read_exr_rgb, write_exr, write_exr_data, ExrChannel, ExrData, ExrSamples};
pub use pfm::{read_pfm, write_pfm};

use crate::spectrum::Rgb;
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// Errors from writing or reading images. Every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// An operating-system I/O error.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The OpenEXR library rejected the file or the data.
    #[error("{}: OpenEXR error: {source}", path.display())]
    Exr {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: ::exr::error::Error,
    },
    /// The PNG encoder failed.
    #[error("{}: PNG error: {source}", path.display())]
    Png {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: ::image::ImageError,
    },
    /// The file is malformed, or the data cannot be stored in the format.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// [`write_image`] does not know the file extension.
    #[error("{}: unsupported image extension {ext:?} (expected .exr, .png or .pfm)", path.display())]
    UnsupportedExtension {
        /// The file concerned.
        path: PathBuf,
        /// The extension found (empty when there is none).
        ext: String,
    },
}

impl ImageError {
    /// Builds a [`ImageError::Format`] error.
    pub(crate) fn format(path: &Path, message: impl Into<String>) -> ImageError {
        ImageError::Format { path: path.to_path_buf(), message: message.into() }
    }
    /// Builds a [`ImageError::Io`] error.
    pub(crate) fn io(path: &Path, source: std::io::Error) -> ImageError {
        ImageError::Io { path: path.to_path_buf(), source }
    }
}

/// A linear RGB image, row-major with the top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` pixels, row by row from the top.
    pub data: Vec<Rgb>,
}

impl RgbImage {
    /// A black image.
    pub fn new(width: u32, height: u32) -> RgbImage {
        RgbImage { width, height, data: vec![Rgb::ZERO; width as usize * height as usize] }
    }

    /// An image whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn(width: u32, height: u32, mut f: impl FnMut(u32, u32) -> Rgb) -> RgbImage {
        let mut data = Vec::with_capacity(width as usize * height as usize);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        RgbImage { width, height, data }
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// True when the image has no pixels.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    #[inline]
    fn index(&self, x: u32, y: u32) -> usize {
        assert!(x < self.width && y < self.height, "pixel ({x}, {y}) outside {}x{} image", self.width, self.height);
        y as usize * self.width as usize + x as usize
    }

    /// Pixel `(x, y)` (`y = 0` is the top row). Panics when out of bounds.
    #[inline]
    pub fn get(&self, x: u32, y: u32) -> Rgb {
        self.data[self.index(x, y)]
    }

    /// Sets pixel `(x, y)`. Panics when out of bounds.
    #[inline]
    pub fn set(&mut self, x: u32, y: u32, value: Rgb) {
        let i = self.index(x, y);
        self.data[i] = value;
    }

    /// Mean of each channel over all pixels, accumulated in `f64`
    /// (zeros for an empty image).
    pub fn mean(&self) -> [f64; 3] {
        if self.data.is_empty() {
            return [0.0; 3];
        }
        let mut s = [0.0f64; 3];
        for p in &self.data {
            s[0] += p.r as f64;
            s[1] += p.g as f64;
            s[2] += p.b as f64;
        }
        let n = self.data.len() as f64;
        [s[0] / n, s[1] / n, s[2] / n]
    }

    /// Averages `factor × factor` blocks into one pixel. The result is
    /// `ceil(width / factor) × ceil(height / factor)`; blocks cut by the right
    /// or bottom edge average the pixels they contain. Panics if `factor` is 0.
    pub fn downsample_box(&self, factor: u32) -> RgbImage {
        assert!(factor > 0, "downsample factor must be at least 1");
        if factor == 1 {
            return self.clone();
        }
        let w = self.width.div_ceil(factor);
        let h = self.height.div_ceil(factor);
        RgbImage::from_fn(w, h, |bx, by| {
            let (x0, y0) = (bx * factor, by * factor);
            let (x1, y1) = ((x0 + factor).min(self.width), (y0 + factor).min(self.height));
            let mut s = [0.0f64; 3];
            for y in y0..y1 {
                for x in x0..x1 {
                    let p = self.get(x, y);
                    s[0] += p.r as f64;
                    s[1] += p.g as f64;
                    s[2] += p.b as f64;
                }
            }
            let n = ((x1 - x0) * (y1 - y0)) as f64;
            Rgb::new((s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32)
        })
    }
}

/// Writes a file atomically: `write` receives `<path>.tmp` (same directory)
/// and must create it; on success the temporary file is renamed over `path`.
/// On any error the temporary file is removed and `path` is left untouched.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<(), ImageError>) -> Result<(), ImageError> {
    let mut tmp = OsString::from(path.as_os_str());
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let result = write(&tmp).and_then(|()| std::fs::rename(&tmp, path).map_err(|e| ImageError::io(path, e)));
    if result.is_err() {
        // The temporary file may not exist (the writer failed early); either
        // way nothing useful can be done about a failed clean-up.
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `img` in the format given by the extension of `path` (case
/// insensitive): `.exr` (linear f32, full-image data window), `.png` (sRGB,
/// scaled by `2^exposure`) or `.pfm` (linear f32). `exposure` only affects PNG.
pub fn write_image(path: &Path, img: &RgbImage, exposure: f32) -> Result<(), ImageError> {
    let ext = path.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
    match ext.as_str() {
        "exr" => write_exr(path, img, &[], (0, 0), (img.width, img.height)),
        "png" => write_png(path, img, exposure),
        "pfm" => write_pfm(path, img),
        _ => Err(ImageError::UnsupportedExtension { path: path.to_path_buf(), ext }),
    }
}

/// Relative mean squared error of `a` against `reference`: the mean over
/// pixels and channels of `(a - b)² / (b² + 10⁻²)`. Panics if the sizes differ.
pub fn relative_mse(a: &RgbImage, reference: &RgbImage) -> f64 {
    assert_eq!((a.width, a.height), (reference.width, reference.height), "relative_mse: image sizes differ");
    if a.data.is_empty() {
        return 0.0;
    }
    let mut sum = 0.0f64;
    for (p, q) in a.data.iter().zip(&reference.data) {
        for (x, y) in p.to_array().into_iter().zip(q.to_array()) {
            let (x, y) = (x as f64, y as f64);
            sum += (x - y) * (x - y) / (y * y + 1e-2);
        }
    }
    sum / (3.0 * a.data.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_mean_and_downsample() {
        let img = RgbImage::from_fn(4, 3, |x, y| Rgb::new(x as f32, y as f32, 1.0));
        let m = img.mean();
        assert!((m[0] - 1.5).abs() < 1e-12 && (m[1] - 1.0).abs() < 1e-12 && m[2] == 1.0);
        let d = img.downsample_box(2);
        assert_eq!((d.width, d.height), (2, 2));
        assert_eq!(d.get(0, 0), Rgb::new(0.5, 0.5, 1.0));
        assert_eq!(d.get(1, 1), Rgb::new(2.5, 2.0, 1.0));
        assert_eq!(img.downsample_box(1), img);
    }

    #[test]
    fn image_relative_mse() {
        let a = RgbImage::from_fn(2, 2, |_, _| Rgb::splat(1.0));
        assert_eq!(relative_mse(&a, &a), 0.0);
        let b = RgbImage::from_fn(2, 2, |_, _| Rgb::splat(0.0));
        assert!((relative_mse(&a, &b) - 100.0).abs() < 1e-9);
    }

    #[test]
    fn image_write_image_rejects_unknown_extension() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bmp");
        let err = write_image(&path, &RgbImage::new(1, 1), 0.0).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("bmp") && msg.contains("out.bmp"), "{msg}");
        assert!(!path.exists());
    }
}
