//! Shared helpers for integration tests: analytic scenes and statistics.
#![allow(dead_code)]

use eclat::geometry::TriangleMesh;
use eclat::material::Material;
use eclat::math::{Mat4, Vec2, Vec3};
use eclat::scene::*;
use eclat::spectrum::Rgb;

/// A closed axis-aligned cube [-1,1]³ whose six faces (2 triangles each, or
/// `n`×`n` quads per face) face inward, are diffuse with reflectance `rho` and
/// emit `le` (one-sided, inward). The camera sits at the centre.
pub fn furnace_scene(rho: f32, le: f32, res: u32, spp: u32, max_depth: u32, n: u32) -> Scene {
    let mut mesh = TriangleMesh::default();
    let faces: [(Vec3, Vec3, Vec3); 6] = [
        (Vec3::X, Vec3::Y, Vec3::Z),
        (-Vec3::X, Vec3::Y, Vec3::Z),
        (Vec3::Y, Vec3::Z, Vec3::X),
        (-Vec3::Y, Vec3::Z, Vec3::X),
        (Vec3::Z, Vec3::X, Vec3::Y),
        (-Vec3::Z, Vec3::X, Vec3::Y),
    ];
    for (c, u, v) in faces {
        let base = mesh.positions.len() as u32;
        for j in 0..=n {
            for i in 0..=n {
                let s = -1.0 + 2.0 * i as f32 / n as f32;
                let t = -1.0 + 2.0 * j as f32 / n as f32;
                mesh.positions.push(c + u * s + v * t);
            }
        }
        for j in 0..n {
            for i in 0..n {
                let a = base + j * (n + 1) + i;
                let quad = [[a, a + 1, a + n + 2], [a, a + n + 2, a + n + 1]];
                for mut tri in quad {
                    let [p0, p1, p2] = tri.map(|k| mesh.positions[k as usize]);
                    // Front (geometric normal) must face the centre.
                    if (p1 - p0).cross(p2 - p0).dot(-p0) < 0.0 {
                        tri.swap(1, 2);
                    }
                    mesh.indices.push(tri);
                }
            }
        }
    }
    let shape = Shape {
        mesh,
        material: 0,
        emission: Some(AreaEmission { radiance: Rgb::splat(le), two_sided: false }),
        origin: "furnace".into(),
        surface: eclat::scene::Surface::Mesh,
        alpha: 1.0,
        alpha_texture: None,
    };
    Scene {
        shapes: vec![shape],
        materials: vec![NamedMaterial {
            name: "walls".into(),
            material: Material::Diffuse { reflectance: Rgb::splat(rho) },
        }],
        camera: CameraDesc { world_from_camera: Mat4::IDENTITY, fov_degrees: 90.0 },
        film: FilmSettings {
            xresolution: res,
            yresolution: res,
            filename: "furnace.exr".into(),
            crop_window: [0.0, 1.0, 0.0, 1.0],
            filter: FilterDesc::Box { radius: Vec2::splat(0.5) },
        },
        sampler: SamplerSettings { kind: SamplerKind::Sobol, spp, seed: 1 },
        integrator: IntegratorSettings { max_depth, ..Default::default() },
        lights: vec![],
        warnings: vec![],
        textures: Default::default(),
        objects: vec![],
        instances: vec![],
    }
}

/// Mean and standard error of the mean of per-pixel values of one channel.
pub fn mean_and_stderr(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// Path of a file in the shared scene folder beside the checkout, if present.
pub fn shared(path: &str) -> Option<std::path::PathBuf> {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes").join(path);
    p.exists().then_some(p)
}
