//! Portable Float Map (PFM) output and input.

use super::{write_atomic, ImageError, RgbImage};
use crate::spectrum::Rgb;
use std::io::Write;
use std::path::Path;

/// Writes `img` as a colour PFM: header `PF`, size, scale `-1.0`
/// (little-endian), then f32 RGB rows from the bottom to the top.
/// Written atomically.
pub fn write_pfm(path: &Path, img: &RgbImage) -> Result<(), ImageError> {
    let w = img.width as usize;
    let mut bytes = Vec::with_capacity(32 + img.data.len() * 12);
    bytes.extend_from_slice(format!("PF\n{} {}\n-1.0\n", img.width, img.height).as_bytes());
    if w > 0 {
        for row in img.data.chunks(w).rev() {
            for p in row {
                for c in p.to_array() {
                    bytes.extend_from_slice(&c.to_le_bytes());
                }
            }
        }
    }
    write_atomic(path, |tmp| {
        let mut f = std::fs::File::create(tmp).map_err(|e| ImageError::io(path, e))?;
        f.write_all(&bytes).map_err(|e| ImageError::io(path, e))?;
        f.sync_all().map_err(|e| ImageError::io(path, e))
    })
}

/// Reads the next whitespace-delimited header token starting at `*pos`.
fn token<'a>(bytes: &'a [u8], pos: &mut usize) -> Option<&'a str> {
    while *pos < bytes.len() && bytes[*pos].is_ascii_whitespace() {
        *pos += 1;
    }
    let start = *pos;
    while *pos < bytes.len() && !bytes[*pos].is_ascii_whitespace() {
        *pos += 1;
    }
    if start == *pos {
        return None;
    }
    std::str::from_utf8(&bytes[start..*pos]).ok()
}

/// Reads a PFM file: colour (`PF`) or greyscale (`Pf`, replicated to RGB),
/// either byte order (negative scale = little-endian). Rows are returned top
/// first. Malformed or truncated files give an error.
pub fn read_pfm(path: &Path) -> Result<RgbImage, ImageError> {
    let bytes = std::fs::read(path).map_err(|e| ImageError::io(path, e))?;
    let bad = |m: &str| ImageError::format(path, format!("malformed PFM: {m}"));
    let mut pos = 0;
    let channels = match token(&bytes, &mut pos) {
        Some("PF") => 3,
        Some("Pf") => 1,
        _ => return Err(bad("missing PF/Pf magic")),
    };
    let mut number = |what: &str| token(&bytes, &mut pos).ok_or_else(|| bad(what));
    let width: u32 = number("width")?.parse().map_err(|_| bad("width"))?;
    let height: u32 = number("height")?.parse().map_err(|_| bad("height"))?;
    let scale: f32 = number("scale")?.parse().map_err(|_| bad("scale"))?;
    if !scale.is_finite() || scale == 0.0 {
        return Err(bad("scale must be finite and non-zero"));
    }
    // Exactly one whitespace byte separates the header from the raster.
    if pos >= bytes.len() || !bytes[pos].is_ascii_whitespace() {
        return Err(bad("truncated header"));
    }
    pos += 1;
    let little = scale < 0.0;
    let n = (width as usize)
        .checked_mul(height as usize)
        .and_then(|n| n.checked_mul(channels * 4))
        .ok_or_else(|| bad("size overflow"))?;
    let raster = &bytes[pos..];
    if raster.len() < n {
        return Err(bad(&format!("expected {n} bytes of pixel data, found {}", raster.len())));
    }
    let values: Vec<f32> = raster[..n]
        .chunks_exact(4)
        .map(|b| {
            let b = [b[0], b[1], b[2], b[3]];
            if little {
                f32::from_le_bytes(b)
            } else {
                f32::from_be_bytes(b)
            }
        })
        .collect();
    let (w, h) = (width as usize, height as usize);
    let mut data = Vec::with_capacity(w * h);
    for y in (0..h).rev() {
        let row = &values[y * w * channels..(y + 1) * w * channels];
        for p in row.chunks_exact(channels) {
            data.push(if channels == 3 { Rgb::new(p[0], p[1], p[2]) } else { Rgb::splat(p[0]) });
        }
    }
    Ok(RgbImage { width, height, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_pfm_round_trip_and_layout() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.pfm");
        let img = RgbImage::from_fn(3, 2, |x, y| Rgb::new(x as f32, y as f32, -1.5e-7));
        write_pfm(&path, &img).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert!(bytes.starts_with(b"PF\n3 2\n-1.0\n"));
        // The first stored pixel is the bottom-left one (y = 1).
        let first = f32::from_le_bytes(bytes[12 + 4..12 + 8].try_into().unwrap());
        assert_eq!(first, 1.0);
        assert_eq!(read_pfm(&path).unwrap(), img);
    }

    #[test]
    fn image_pfm_rejects_malformed() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b.pfm");
        for content in [&b"P6\n1 1\n255\n"[..], b"PF\n2 2\n-1.0\n\0\0\0\0", b"PF\nx 2\n-1\n", b""] {
            std::fs::write(&path, content).unwrap();
            let err = read_pfm(&path).unwrap_err();
            assert!(err.to_string().contains("b.pfm"));
        }
        // Big-endian greyscale.
        let mut bytes = b"Pf\n1 1\n1.0\n".to_vec();
        bytes.extend_from_slice(&2.5f32.to_be_bytes());
        std::fs::write(&path, bytes).unwrap();
        assert_eq!(read_pfm(&path).unwrap().get(0, 0), Rgb::splat(2.5));
    }
}
