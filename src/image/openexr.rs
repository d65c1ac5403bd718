//! OpenEXR reading and writing on top of the `exr` crate.
//!
//! [`ExrData`] is a flat, single-part view of a file (named channels over one
//! data window plus text attributes); [`write_exr`] and [`read_exr_rgb`] are
//! the RGB conveniences, and the film's partial files are built on the same
//! primitives.

use super::{write_atomic, ImageError, RgbImage};
use crate::spectrum::Rgb;
use ::exr::prelude::{
    AnyChannel, AnyChannels, AttributeValue, Encoding, FlatSamples, Image, ImageAttributes, IntegerBounds, Layer,
    LayerAttributes, SmallVec, Text,
};
use std::collections::{BTreeMap, HashSet};
use std::path::Path;

/// The samples of one EXR channel, row-major over the data window.
#[derive(Clone, Debug, PartialEq)]
pub enum ExrSamples {
    /// 32-bit float samples (16-bit half channels are widened to this when read).
    F32(Vec<f32>),
    /// 32-bit unsigned integer samples.
    U32(Vec<u32>),
}

impl ExrSamples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        match self {
            ExrSamples::F32(v) => v.len(),
            ExrSamples::U32(v) => v.len(),
        }
    }
    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One named EXR channel.
#[derive(Clone, Debug, PartialEq)]
pub struct ExrChannel {
    /// Channel name, e.g. `R` or `albedo.G`.
    pub name: String,
    /// The samples.
    pub samples: ExrSamples,
}

/// A single-part EXR image: channels over one data window inside a display
/// window that starts at `(0, 0)`.
#[derive(Clone, Debug, PartialEq)]
pub struct ExrData {
    /// Top-left corner of the data window relative to the display window.
    pub origin: (i32, i32),
    /// Data window size `(width, height)`.
    pub size: (u32, u32),
    /// Display window size (the full image).
    pub full_resolution: (u32, u32),
    /// The channels, each with `size.0 * size.1` samples.
    pub channels: Vec<ExrChannel>,
    /// Custom text attributes (name → value).
    pub text_attributes: BTreeMap<String, String>,
}

impl ExrData {
    /// The channel called `name`, if present.
    pub fn channel(&self, name: &str) -> Option<&ExrChannel> {
        self.channels.iter().find(|c| c.name == name)
    }

    /// The float samples of channel `name` (`None` if missing or not float).
    pub fn f32_channel(&self, name: &str) -> Option<&[f32]> {
        match &self.channel(name)?.samples {
            ExrSamples::F32(v) => Some(v),
            ExrSamples::U32(_) => None,
        }
    }

    /// The integer samples of channel `name` (`None` if missing or not u32).
    pub fn u32_channel(&self, name: &str) -> Option<&[u32]> {
        match &self.channel(name)?.samples {
            ExrSamples::U32(v) => Some(v),
            ExrSamples::F32(_) => None,
        }
    }

    /// Channels `<prefix>R`, `<prefix>G`, `<prefix>B` as an image of the data
    /// window, if all three are present and float.
    pub fn rgb(&self, prefix: &str) -> Option<RgbImage> {
        let r = self.f32_channel(&format!("{prefix}R"))?;
        let g = self.f32_channel(&format!("{prefix}G"))?;
        let b = self.f32_channel(&format!("{prefix}B"))?;
        let data = r.iter().zip(g).zip(b).map(|((&r, &g), &b)| Rgb::new(r, g, b)).collect();
        Some(RgbImage { width: self.size.0, height: self.size.1, data })
    }
}

fn text(path: &Path, what: &str, s: &str) -> Result<Text, ImageError> {
    Text::new_or_none(s).ok_or_else(|| ImageError::format(path, format!("{what} {s:?} is not representable in EXR")))
}

/// Writes `data` as a single-part, ZIP-compressed (lossless) EXR, atomically.
///
/// Errors if the data window is empty or not inside the display window, a
/// channel has the wrong number of samples, names repeat or cannot be stored.
pub fn write_exr_data(path: &Path, data: &ExrData) -> Result<(), ImageError> {
    let (w, h) = data.size;
    let (fw, fh) = data.full_resolution;
    if w == 0 || h == 0 {
        return Err(ImageError::format(path, "cannot write an EXR with an empty data window"));
    }
    let (ox, oy) = data.origin;
    if ox < 0 || oy < 0 || ox as u64 + w as u64 > fw as u64 || oy as u64 + h as u64 > fh as u64 {
        return Err(ImageError::format(
            path,
            format!("data window {w}x{h} at ({ox}, {oy}) is not inside the {fw}x{fh} image"),
        ));
    }
    if i32::try_from(fw).is_err() || i32::try_from(fh).is_err() {
        return Err(ImageError::format(path, "image too large for EXR"));
    }
    let area = w as usize * h as usize;
    let mut seen = HashSet::new();
    let mut list = Vec::with_capacity(data.channels.len());
    for c in &data.channels {
        if c.name.is_empty() || !seen.insert(c.name.as_str()) {
            return Err(ImageError::format(path, format!("empty or repeated channel name {:?}", c.name)));
        }
        if c.samples.len() != area {
            return Err(ImageError::format(
                path,
                format!("channel {:?} has {} samples, expected {area}", c.name, c.samples.len()),
            ));
        }
        let samples = match &c.samples {
            ExrSamples::F32(v) => FlatSamples::F32(v.clone()),
            ExrSamples::U32(v) => FlatSamples::U32(v.clone()),
        };
        list.push(AnyChannel::new(text(path, "channel name", &c.name)?, samples));
    }
    if list.is_empty() {
        return Err(ImageError::format(path, "cannot write an EXR without channels"));
    }
    let mut attributes = LayerAttributes { layer_position: ::exr::math::Vec2(ox, oy), ..LayerAttributes::default() };
    for (k, v) in &data.text_attributes {
        let value = AttributeValue::Text(text(path, "attribute value", v)?);
        attributes.other.insert(text(path, "attribute name", k)?, value);
    }
    let layer = Layer::new(
        (w as usize, h as usize),
        attributes,
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(list)),
    );
    let display = IntegerBounds::new((0, 0), (fw as usize, fh as usize));
    let image = Image::new(ImageAttributes::new(display), layer);
    write_atomic(path, |tmp| {
        use ::exr::prelude::WritableImage;
        image.write().to_file(tmp).map_err(|source| ImageError::Exr { path: path.to_path_buf(), source })
    })
}

/// Reads the first valid part of an EXR file with all its channels (half
/// channels widened to f32) and custom text attributes. The origin is given
/// relative to the display window.
pub fn read_exr_data(path: &Path) -> Result<ExrData, ImageError> {
    let image = ::exr::prelude::read_first_flat_layer_from_file(path).map_err(|source| match source {
        ::exr::error::Error::Io(e) => ImageError::io(path, e),
        source => ImageError::Exr { path: path.to_path_buf(), source },
    })?;
    let display = image.attributes.display_window;
    let layer = image.layer_data;
    let (w, h) = (layer.size.0, layer.size.1);
    let (Ok(w32), Ok(h32)) = (u32::try_from(w), u32::try_from(h)) else {
        return Err(ImageError::format(path, "data window too large"));
    };
    let (Ok(fw), Ok(fh)) = (u32::try_from(display.size.0), u32::try_from(display.size.1)) else {
        return Err(ImageError::format(path, "display window too large"));
    };
    let pos = layer.attributes.layer_position;
    let origin = (pos.0.checked_sub(display.position.0), pos.1.checked_sub(display.position.1));
    let (Some(ox), Some(oy)) = origin else {
        return Err(ImageError::format(path, "data window position out of range"));
    };
    let area = w * h;
    let mut channels = Vec::with_capacity(layer.channel_data.list.len());
    for c in &layer.channel_data.list {
        let name = c.name.to_string();
        if c.sample_data.len() != area {
            return Err(ImageError::format(path, format!("channel {name:?} is subsampled, which is not supported")));
        }
        let samples = match &c.sample_data {
            FlatSamples::F16(v) => ExrSamples::F32(v.iter().map(|x| x.to_f32()).collect()),
            FlatSamples::F32(v) => ExrSamples::F32(v.clone()),
            FlatSamples::U32(v) => ExrSamples::U32(v.clone()),
        };
        channels.push(ExrChannel { name, samples });
    }
    let mut text_attributes = BTreeMap::new();
    for (k, v) in &layer.attributes.other {
        if let AttributeValue::Text(t) = v {
            text_attributes.insert(k.to_string(), t.to_string());
        }
    }
    Ok(ExrData { origin: (ox, oy), size: (w32, h32), full_resolution: (fw, fh), channels, text_attributes })
}

/// Writes a linear f32 EXR: `R`, `G`, `B` from `main` and, for every
/// `(name, image)` in `layers`, channels `<name>.R`, `<name>.G`, `<name>.B`,
/// all in one part. The data window is `main`'s size placed at
/// `data_window_origin`; the display window is `full_resolution`, so crop
/// renders keep their position. Written atomically.
pub fn write_exr(
    path: &Path,
    main: &RgbImage,
    layers: &[(String, RgbImage)],
    data_window_origin: (u32, u32),
    full_resolution: (u32, u32),
) -> Result<(), ImageError> {
    let mut channels = Vec::with_capacity(3 * (1 + layers.len()));
    push_rgb(&mut channels, "", main);
    for (name, img) in layers {
        if (img.width, img.height) != (main.width, main.height) {
            return Err(ImageError::format(
                path,
                format!(
                    "layer {name:?} is {}x{} but the main image is {}x{}",
                    img.width, img.height, main.width, main.height
                ),
            ));
        }
        if name.is_empty() {
            return Err(ImageError::format(path, "layer names must not be empty"));
        }
        push_rgb(&mut channels, &format!("{name}."), img);
    }
    let (Ok(ox), Ok(oy)) = (i32::try_from(data_window_origin.0), i32::try_from(data_window_origin.1)) else {
        return Err(ImageError::format(path, "data window origin out of range"));
    };
    let data = ExrData {
        origin: (ox, oy),
        size: (main.width, main.height),
        full_resolution,
        channels,
        text_attributes: BTreeMap::new(),
    };
    write_exr_data(path, &data)
}

/// Appends float channels `<prefix>R`, `<prefix>G`, `<prefix>B` from `img`.
pub(crate) fn push_rgb(channels: &mut Vec<ExrChannel>, prefix: &str, img: &RgbImage) {
    let pick = |f: fn(&Rgb) -> f32| ExrSamples::F32(img.data.iter().map(f).collect());
    channels.push(ExrChannel { name: format!("{prefix}R"), samples: pick(|p| p.r) });
    channels.push(ExrChannel { name: format!("{prefix}G"), samples: pick(|p| p.g) });
    channels.push(ExrChannel { name: format!("{prefix}B"), samples: pick(|p| p.b) });
}

/// Reads the RGB image of the first part of an EXR file, as an image of its
/// data window (whatever its position). Uses channels `R`, `G`, `B`; when
/// those are absent, the first `<layer>.R/G/B` triple in channel order.
pub fn read_exr_rgb(path: &Path) -> Result<RgbImage, ImageError> {
    let data = read_exr_data(path)?;
    if let Some(img) = data.rgb("") {
        return Ok(img);
    }
    for c in &data.channels {
        if let Some(prefix) = c.name.strip_suffix(".R") {
            if let Some(img) = data.rgb(&format!("{prefix}.")) {
                return Ok(img);
            }
        }
    }
    Err(ImageError::format(path, "no R, G, B float channels found"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_exr_data_round_trip_with_offset_and_attributes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.exr");
        let mut text_attributes = BTreeMap::new();
        text_attributes.insert("eclat.test".to_string(), "{\"a\":1}".to_string());
        let data = ExrData {
            origin: (3, 2),
            size: (4, 3),
            full_resolution: (10, 8),
            channels: vec![
                ExrChannel { name: "A".into(), samples: ExrSamples::F32((0..12).map(|i| i as f32 * 0.5).collect()) },
                ExrChannel { name: "Z.hi".into(), samples: ExrSamples::U32((0..12).map(|i| u32::MAX - i).collect()) },
            ],
            text_attributes,
        };
        write_exr_data(&path, &data).unwrap();
        let back = read_exr_data(&path).unwrap();
        assert_eq!(back, data);
    }

    #[test]
    fn image_exr_rejects_bad_input() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.exr");
        let img = RgbImage::new(4, 4);
        assert!(write_exr(&path, &img, &[], (8, 0), (10, 10)).is_err());
        assert!(write_exr(&path, &RgbImage::new(0, 0), &[], (0, 0), (10, 10)).is_err());
        assert!(!path.exists());
        std::fs::write(&path, b"not an exr file").unwrap();
        let err = read_exr_rgb(&path).unwrap_err();
        assert!(err.to_string().contains("bad.exr"), "{err}");
        let missing = dir.path().join("missing.exr");
        assert!(matches!(read_exr_rgb(&missing), Err(ImageError::Io { .. })));
    }
}
