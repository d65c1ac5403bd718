//! Film merging, partial films and image file I/O.

use eclat::film::{self, Film, FilmError, Filter, PartialMeta, PixelBounds};
use eclat::image::{
    read_exr_data, read_exr_rgb, read_pfm, write_atomic, write_exr, write_image, write_pfm, write_png, ImageError,
    RgbImage,
};
use eclat::math::Vec2;
use eclat::scene::FilterDesc;
use eclat::spectrum::Rgb;
use std::ops::Range;
use std::path::Path;

const FULL: (u32, u32) = (37, 23);

/// SplitMix64 hash of a pixel and sample index, as a value in [0, 1).
fn hash01(a: u64, b: u64, c: u64) -> f32 {
    let mut z = a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_mul(0xC2B2_AE3D_27D4_EB4F) ^ c;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32
}

/// A tiny deterministic "renderer": each sample depends only on its pixel and
/// sample index, like the real one, so tiles and sample ranges must agree.
fn render(bounds: PixelBounds, samples: Range<u32>, layers: &[String]) -> Film {
    let filter = Filter::new(&FilterDesc::Gaussian { radius: Vec2::splat(1.5), sigma: 0.5 });
    let mut film = Film::new(FULL, bounds, layers.to_vec());
    for y in bounds.y0..bounds.y1 {
        let mut row = film.row_mut(y);
        for x in row.x_range() {
            let pixel = (y * FULL.0 + x) as u64;
            for s in samples.clone() {
                let u = Vec2::new(hash01(pixel, s as u64, 1), hash01(pixel, s as u64, 2));
                let fs = filter.sample(u);
                let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + fs.offset;
                let l = Rgb::new((p.x * 0.37).sin().abs() * 3.0, hash01(pixel, s as u64, 3), p.y / 7.0);
                let extra: Vec<Rgb> = (0..layers.len()).map(|k| l * (k as f32 + 0.5)).collect();
                row.add_sample(x, fs.weight, l, &extra);
            }
        }
    }
    film
}

fn bits(f: &Film) -> Vec<u64> {
    f.accumulators().iter().map(|v| v.to_bits()).collect()
}

fn layers() -> Vec<String> {
    vec!["R0".to_string(), "albedo".to_string()]
}

fn crop_tiles() -> Vec<PixelBounds> {
    let (cx, cy) = (0.37, 0.61);
    [[0.0, cx, 0.0, cy], [cx, 1.0, 0.0, cy], [0.0, cx, cy, 1.0], [cx, 1.0, cy, 1.0]]
        .into_iter()
        .map(|c| PixelBounds::from_crop_window(FULL, c))
        .collect()
}

#[test]
fn crop_windows_tile_the_image() {
    let tiles = crop_tiles();
    let area: usize = tiles.iter().map(|b| b.area()).sum();
    assert_eq!(area, (FULL.0 * FULL.1) as usize);
    assert_eq!(tiles[0], PixelBounds { x0: 0, x1: 14, y0: 0, y1: 15 });
    assert_eq!(tiles[3], PixelBounds { x0: 14, x1: 37, y0: 15, y1: 23 });
}

#[test]
fn merge_of_four_crop_tiles_is_bit_exact() {
    let full = render(PixelBounds::full(FULL), 0..8, &layers());
    let parts: Vec<Film> = crop_tiles().into_iter().map(|b| render(b, 0..8, &layers())).collect();
    // Order does not matter for disjoint tiles.
    let merged = Film::merge(&[parts[2].clone(), parts[0].clone(), parts[3].clone(), parts[1].clone()]).unwrap();
    assert_eq!(merged.bounds(), full.bounds());
    assert_eq!(merged.layer_names(), full.layer_names());
    assert_eq!(bits(&merged), bits(&full));
    assert_eq!(merged.resolve(), full.resolve());
}

#[test]
fn merge_of_two_sample_ranges_matches_one_run() {
    let b = PixelBounds { x0: 3, x1: 30, y0: 2, y1: 20 };
    let full = render(b, 0..16, &layers());
    let merged = Film::merge(&[render(b, 0..5, &layers()), render(b, 5..16, &layers())]).unwrap();
    assert_eq!(merged.bounds(), b);
    for (m, f) in merged.accumulators().iter().zip(full.accumulators()) {
        assert!((m - f).abs() <= 1e-12 * f.abs(), "{m} vs {f}");
    }
    // Sample ranges that overlap crop tiles of another split still combine.
    let tiles = crop_tiles();
    let mut parts: Vec<Film> = tiles.iter().map(|&t| render(t, 0..3, &[])).collect();
    parts.push(render(PixelBounds::full(FULL), 3..6, &[]));
    let merged = Film::merge(&parts).unwrap();
    let one = render(PixelBounds::full(FULL), 0..6, &[]);
    for (m, f) in merged.accumulators().iter().zip(one.accumulators()) {
        assert!((m - f).abs() <= 1e-12 * f.abs(), "{m} vs {f}");
    }
}

#[test]
fn merge_rejects_mismatched_films() {
    let a = Film::new(FULL, PixelBounds::full(FULL), vec![]);
    let b = Film::new((FULL.0, FULL.1 + 1), PixelBounds::full(FULL), vec![]);
    let err = Film::merge(&[a.clone(), b]).unwrap_err();
    assert!(matches!(err, FilmError::ResolutionMismatch { .. }), "{err}");
    let c = Film::new(FULL, PixelBounds::full(FULL), vec!["x".into()]);
    assert!(matches!(Film::merge(&[a, c]), Err(FilmError::LayerMismatch { .. })));
    let tiles = crop_tiles();
    let gap = [Film::new(FULL, tiles[0], vec![]), Film::new(FULL, tiles[3], vec![])];
    assert!(matches!(Film::merge(&gap), Err(FilmError::NotCovered { .. })));
}

#[test]
fn partial_films_round_trip_and_merge_from_files() {
    let dir = tempfile::tempdir().unwrap();
    let full = render(PixelBounds::full(FULL), 0..4, &layers());
    let mut read_back = Vec::new();
    for (i, b) in crop_tiles().into_iter().enumerate() {
        let film = render(b, 0..4, &layers());
        let meta = PartialMeta { sample_start: 0, sample_end: 4, seed: 7, scene: "cornell-box".into() };
        let path = dir.path().join(format!("tile{i}.exr"));
        film::write_partial(&path, &film, &meta).unwrap();
        let (back, m) = film::read_partial(&path).unwrap();
        assert_eq!(m, meta);
        assert_eq!(back.bounds(), b);
        assert_eq!(bits(&back), bits(&film));
        // The preview channels are the resolved image at the crop position.
        let data = read_exr_data(&path).unwrap();
        assert_eq!(data.origin, (b.x0 as i32, b.y0 as i32));
        assert_eq!(data.full_resolution, FULL);
        assert_eq!(read_exr_rgb(&path).unwrap(), film.resolve());
        read_back.push(back);
    }
    let merged = Film::merge(&read_back).unwrap();
    assert_eq!(bits(&merged), bits(&full));
    // A merged film can be written as a partial again (hierarchical merges).
    let path = dir.path().join("merged.exr");
    let meta = PartialMeta { sample_start: 0, sample_end: 4, seed: 7, scene: "cornell-box".into() };
    film::write_partial(&path, &merged, &meta).unwrap();
    assert_eq!(bits(&film::read_partial(&path).unwrap().0), bits(&full));
}

#[test]
fn read_partial_rejects_plain_and_garbage_files() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain.exr");
    write_exr(&plain, &RgbImage::new(3, 2), &[], (0, 0), (3, 2)).unwrap();
    let err = film::read_partial(&plain).unwrap_err();
    assert!(matches!(err, FilmError::NotPartial { .. }), "{err}");
    assert!(err.to_string().contains("plain.exr"));
    let garbage = dir.path().join("garbage.exr");
    std::fs::write(&garbage, [0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0, 1, 2, 3]).unwrap();
    assert!(film::read_partial(&garbage).is_err());
    // A truncated partial is an error, not a panic.
    let part = dir.path().join("part.exr");
    let film = render(PixelBounds::full(FULL), 0..1, &[]);
    let meta = PartialMeta { sample_start: 0, sample_end: 1, seed: 0, scene: String::new() };
    film::write_partial(&part, &film, &meta).unwrap();
    let bytes = std::fs::read(&part).unwrap();
    std::fs::write(&part, &bytes[..bytes.len() / 2]).unwrap();
    assert!(film::read_partial(&part).is_err());
}

#[test]
fn exr_round_trip_of_main_image_keeps_crop_position() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("main.exr");
    let img = RgbImage::from_fn(5, 4, |x, y| Rgb::new(x as f32 * 0.25, y as f32 * 1e3, -1e-20));
    write_exr(&path, &img, &[], (10, 7), (20, 12)).unwrap();
    assert_eq!(read_exr_rgb(&path).unwrap(), img);
    let data = read_exr_data(&path).unwrap();
    assert_eq!((data.origin, data.size, data.full_resolution), ((10, 7), (5, 4), (20, 12)));
    // write_image dispatches .exr to a full-frame EXR.
    let path = dir.path().join("IMG.EXR");
    write_image(&path, &img, 3.0).unwrap();
    assert_eq!(read_exr_rgb(&path).unwrap(), img);
}

#[test]
fn exr_layers_are_stored_as_named_channels() {
    use exr::math::Vec2 as V;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("layers.exr");
    let main = RgbImage::from_fn(4, 3, |x, _| Rgb::splat(x as f32));
    let l0 = RgbImage::from_fn(4, 3, |_, y| Rgb::new(y as f32, 0.5, 0.25));
    let l1 = RgbImage::from_fn(4, 3, |_, _| Rgb::splat(2.0));
    write_exr(&path, &main, &[("R0".into(), l0.clone()), ("albedo".into(), l1)], (1, 2), (8, 8)).unwrap();
    let image = exr::prelude::read_first_flat_layer_from_file(&path).unwrap();
    assert_eq!(image.layer_data.size, V(4, 3));
    assert_eq!(image.layer_data.attributes.layer_position, V(1, 2));
    assert_eq!(image.attributes.display_window.size, V(8, 8));
    let mut names: Vec<String> = image.layer_data.channel_data.list.iter().map(|c| c.name.to_string()).collect();
    names.sort();
    let expected = ["B", "G", "R", "R0.B", "R0.G", "R0.R", "albedo.B", "albedo.G", "albedo.R"];
    assert_eq!(names, expected);
    let r0g = image.layer_data.channel_data.list.iter().find(|c| c.name.to_string() == "R0.R").unwrap();
    let values: Vec<f32> = r0g.sample_data.values_as_f32().collect();
    assert_eq!(values, l0.data.iter().map(|p| p.r).collect::<Vec<_>>());
    // Mismatched layer sizes are rejected.
    let bad = [("x".to_string(), RgbImage::new(2, 2))];
    assert!(write_exr(&dir.path().join("bad.exr"), &main, &bad, (0, 0), (8, 8)).is_err());
}

fn png_pixels(path: &Path) -> Vec<u8> {
    image::open(path).unwrap().to_rgb8().into_raw()
}

#[test]
fn png_uses_the_srgb_curve_and_exposure() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.png");
    let img = RgbImage { width: 4, height: 1, data: vec![Rgb::ZERO, Rgb::ONE, Rgb::splat(0.5), Rgb::splat(0.25)] };
    write_png(&path, &img, 0.0).unwrap();
    assert_eq!(png_pixels(&path), [0, 0, 0, 255, 255, 255, 188, 188, 188, 137, 137, 137]);
    // Exposure +1 doubles the linear values: 0.25 → 0.5 → 188, 0.5 → 1 → 255.
    write_png(&path, &img, 1.0).unwrap();
    assert_eq!(png_pixels(&path), [0, 0, 0, 255, 255, 255, 255, 255, 255, 188, 188, 188]);
    // Via write_image too.
    let p2 = dir.path().join("b.png");
    write_image(&p2, &img, -1.0).unwrap();
    assert_eq!(png_pixels(&p2)[3..6], [188, 188, 188]);
    assert!(!dir.path().join("a.png.tmp").exists());
}

#[test]
fn pfm_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.pfm");
    let img = RgbImage::from_fn(6, 5, |x, y| Rgb::new(x as f32 / 3.0, -(y as f32), 1e30));
    write_pfm(&path, &img).unwrap();
    assert_eq!(read_pfm(&path).unwrap(), img);
    write_image(&dir.path().join("b.pfm"), &img, 0.0).unwrap();
    assert_eq!(read_pfm(&dir.path().join("b.pfm")).unwrap(), img);
}

#[test]
fn atomic_write_leaves_no_temporary_or_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.exr");
    let tmp = dir.path().join("out.exr.tmp");
    write_atomic(&path, |t| {
        assert_eq!(t, tmp.as_path());
        std::fs::write(t, b"complete").map_err(|e| ImageError::Io { path: t.to_path_buf(), source: e })
    })
    .unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), b"complete");
    assert!(!tmp.exists());
    // A failing writer leaves the old file untouched and removes the temporary.
    let err = write_atomic(&path, |t| {
        std::fs::write(t, b"trunc").unwrap();
        Err(ImageError::Format { path: path.clone(), message: "boom".into() })
    })
    .unwrap_err();
    assert!(err.to_string().contains("out.exr") && err.to_string().contains("boom"));
    assert_eq!(std::fs::read(&path).unwrap(), b"complete");
    assert!(!tmp.exists());
    // A failing writer with no previous file leaves nothing at all.
    let fresh = dir.path().join("fresh.png");
    let r = write_atomic(&fresh, |_| Err(ImageError::Format { path: fresh.clone(), message: "x".into() }));
    assert!(r.is_err());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    // Writers into a missing directory fail with an error naming the file.
    let missing = dir.path().join("no/such/dir/x.pfm");
    let err = write_pfm(&missing, &RgbImage::new(1, 1)).unwrap_err();
    assert!(err.to_string().contains("x.pfm"), "{err}");
}

#[test]
fn unknown_extension_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let err = write_image(&dir.path().join("x.tiff"), &RgbImage::new(1, 1), 0.0).unwrap_err();
    assert!(matches!(err, ImageError::UnsupportedExtension { ref ext, .. } if ext == "tiff"), "{err}");
    assert!(err.to_string().contains("tiff"));
}

#[test]
fn reads_the_tungsten_cornell_box_reference() {
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/scenes/cornell-box/TungstenRender.exr"));
    if !path.exists() {
        eprintln!("skipping: {} not found", path.display());
        return;
    }
    let img = read_exr_rgb(path).unwrap();
    assert_eq!((img.width, img.height), (1024, 1024));
    let mean = img.mean();
    assert!(mean.iter().all(|m| m.is_finite() && *m > 0.0), "{mean:?}");
    assert!(img.data.iter().all(|p| p.is_finite()));
    let small = img.downsample_box(4);
    assert_eq!((small.width, small.height), (256, 256));
    let m2 = small.mean();
    for c in 0..3 {
        assert!((m2[c] - mean[c]).abs() < 1e-5 * mean[c]);
    }
}
