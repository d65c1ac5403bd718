//! `eclat info`: what a scene contains (shapes, materials, lights, camera,
//! film, sampler, integrator, mesh memory, warnings), as text or JSON.

use std::collections::BTreeMap;

use super::render::load_scene;
use super::Failure;
use clap::Args;
use eclat::geometry::TriangleMesh;
use eclat::light::LightSet;
use eclat::math::Vec3;
use eclat::scene::{Scene, Shape, Surface};

/// Arguments of `eclat info`.
#[derive(Args, Debug)]
pub struct InfoArgs {
    /// A pbrt-v4 scene file, or a built-in scene name.
    pub scene: String,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Approximate heap bytes of a mesh's vertex and index arrays.
fn mesh_bytes(m: &TriangleMesh) -> usize {
    use std::mem::size_of_val;
    size_of_val(m.positions.as_slice())
        + size_of_val(m.normals.as_slice())
        + size_of_val(m.uvs.as_slice())
        + size_of_val(m.indices.as_slice())
}

/// Human-readable byte count.
fn human(bytes: usize) -> String {
    let b = bytes as f64;
    if b >= 1024.0 * 1024.0 {
        format!("{:.1} MiB", b / (1024.0 * 1024.0))
    } else if b >= 1024.0 {
        format!("{:.1} KiB", b / 1024.0)
    } else {
        format!("{bytes} B")
    }
}

/// Everything `info` reports, computed once for both output forms.
struct Summary {
    materials_by_type: BTreeMap<&'static str, usize>,
    /// `LightSource` lights by type (point, spot, distant, infinite).
    other_lights: BTreeMap<&'static str, usize>,
    lights: usize,
    power: f32,
    camera_position: Vec3,
    memory: usize,
    /// Textures by class (float and spectrum together).
    textures_by_class: BTreeMap<&'static str, usize>,
    /// Distinct images of image textures, and their texel bytes.
    images: usize,
    image_memory: usize,
    /// Triangles of all object definitions (stored once).
    object_triangles: usize,
    /// Mesh bytes of all object definitions (stored once, shared by instances).
    object_memory: usize,
}

/// `"mesh"`, or the analytic shape's pbrt name.
fn surface_name(s: &Shape) -> &'static str {
    match &s.surface {
        Surface::Mesh => "mesh",
        Surface::Analytic(q) => q.kind.name(),
    }
}

fn summarise(scene: &Scene) -> Summary {
    let mut materials_by_type = BTreeMap::new();
    for m in &scene.materials {
        *materials_by_type.entry(m.material.type_name()).or_insert(0) += 1;
    }
    let lights = scene.shapes.iter().filter(|s| s.emission.is_some()).count();
    let mut other_lights = BTreeMap::new();
    for l in &scene.lights {
        let kind = match l {
            eclat::scene::LightDesc::Point { .. } => "point",
            eclat::scene::LightDesc::Spot { .. } => "spot",
            eclat::scene::LightDesc::Distant { .. } => "distant",
            eclat::scene::LightDesc::Infinite { .. } => "infinite",
        };
        *other_lights.entry(kind).or_insert(0) += 1;
    }
    // `max` also turns the empty sum's -0.0 into 0.
    let power = LightSet::from_scene(scene).0.total_power().max(0.0);
    let camera_position = scene.camera.world_from_camera.transform_point3(Vec3::ZERO);
    let memory = scene.shapes.iter().map(|s| mesh_bytes(&s.mesh)).sum();
    let textures_by_class = scene.textures.count_by_class();
    let images = scene.textures.images();
    let image_memory = images.iter().map(|i| i.bytes()).sum();
    let object_shapes = || scene.objects.iter().flat_map(|o| o.shapes.iter());
    let object_triangles = object_shapes().map(|s| s.mesh.len()).sum();
    let object_memory = object_shapes().map(|s| mesh_bytes(&s.mesh)).sum();
    Summary {
        materials_by_type,
        other_lights,
        lights,
        power,
        camera_position,
        memory,
        textures_by_class,
        images: images.len(),
        image_memory,
        object_triangles,
        object_memory,
    }
}

fn material_name(scene: &Scene, i: usize) -> String {
    scene.materials.get(i).map(|m| m.name.clone()).unwrap_or_default()
}

fn print_json(scene: &Scene, name: &str, s: &Summary) {
    let shapes: Vec<_> = scene
        .shapes
        .iter()
        .enumerate()
        .map(|(i, sh)| {
            serde_json::json!({
                "index": i,
                "origin": sh.origin,
                "triangles": sh.mesh.len(),
                "vertices": sh.mesh.positions.len(),
                "material": material_name(scene, sh.material),
                "emissive": sh.emission.is_some(),
                "surface": surface_name(sh),
                "alpha": sh.alpha,
            })
        })
        .collect();
    let p = s.camera_position;
    let out = serde_json::json!({
        "scene": name,
        "shapes": scene.shapes.len(),
        "triangles": scene.triangle_count(),
        "per_shape": shapes,
        "objects": scene.objects.iter().map(|o| serde_json::json!({
            "name": o.name,
            "shapes": o.shapes.len(),
            "triangles": o.shapes.iter().map(|s| s.mesh.len()).sum::<usize>(),
        })).collect::<Vec<_>>(),
        "instances": scene.instances.len(),
        "object_triangles": s.object_triangles,
        "instanced_triangles": scene.instanced_triangle_count(),
        "object_mesh_memory_bytes": s.object_memory,
        "materials": scene.materials.len(),
        "materials_by_type": s.materials_by_type,
        "area_lights": { "count": s.lights, "total_power": s.power },
        "lights_by_type": s.other_lights,
        "camera": { "position": [p.x, p.y, p.z], "fov_degrees": scene.camera.fov_degrees },
        "film": {
            "xresolution": scene.film.xresolution,
            "yresolution": scene.film.yresolution,
            "filename": scene.film.filename,
            "crop_window": scene.film.crop_window,
        },
        "sampler": {
            "kind": format!("{:?}", scene.sampler.kind),
            "spp": scene.sampler.spp,
            "seed": scene.sampler.seed,
        },
        "integrator": {
            "kind": format!("{:?}", scene.integrator.kind),
            "max_depth": scene.integrator.max_depth,
            "rr_depth": scene.integrator.rr_depth,
        },
        "mesh_memory_bytes": s.memory,
        "textures": {
            "float": scene.textures.float.len(),
            "spectrum": scene.textures.spectrum.len(),
            "by_class": s.textures_by_class,
            "images": s.images,
            "image_memory_bytes": s.image_memory,
        },
        "warnings": scene.warnings,
    });
    println!("{out}");
}

fn print_text(scene: &Scene, name: &str, s: &Summary) {
    println!("scene: {name}");
    println!("shapes: {} ({} triangles)", scene.shapes.len(), scene.triangle_count());
    for (i, sh) in scene.shapes.iter().enumerate() {
        let light = if sh.emission.is_some() { ", emissive" } else { "" };
        let kind = match surface_name(sh) {
            "mesh" => String::new(),
            k => format!(" ({k})"),
        };
        println!(
            "  {i:>4}  {:>9} triangles  {:<16} {}{kind}{light}",
            sh.mesh.len(),
            material_name(scene, sh.material),
            sh.origin
        );
    }
    if !scene.objects.is_empty() || !scene.instances.is_empty() {
        println!(
            "objects: {} ({} triangles, {} stored once); instances: {} ({} instanced triangles)",
            scene.objects.len(),
            s.object_triangles,
            human(s.object_memory),
            scene.instances.len(),
            scene.instanced_triangle_count()
        );
    }
    let by_type: Vec<String> = s.materials_by_type.iter().map(|(t, n)| format!("{t} {n}")).collect();
    println!("materials: {} ({})", scene.materials.len(), by_type.join(", "));
    println!("area lights: {} shape(s), total power {:.6} W", s.lights, s.power);
    if !s.other_lights.is_empty() {
        let by_type: Vec<String> = s.other_lights.iter().map(|(t, n)| format!("{t} {n}")).collect();
        println!("other lights: {} ({})", scene.lights.len(), by_type.join(", "));
    }
    let p = s.camera_position;
    println!("camera: perspective at ({:.4}, {:.4}, {:.4}), fov {} deg", p.x, p.y, p.z, scene.camera.fov_degrees);
    let f = &scene.film;
    println!(
        "film: {}x{} -> {}, crop [{}, {}, {}, {}]",
        f.xresolution,
        f.yresolution,
        f.filename,
        f.crop_window[0],
        f.crop_window[1],
        f.crop_window[2],
        f.crop_window[3]
    );
    println!("sampler: {:?}, {} spp, seed {}", scene.sampler.kind, scene.sampler.spp, scene.sampler.seed);
    println!(
        "integrator: {:?}, maxdepth {}, rrdepth {}",
        scene.integrator.kind, scene.integrator.max_depth, scene.integrator.rr_depth
    );
    println!("mesh memory: {} (approx.)", human(s.memory));
    if !scene.textures.is_empty() {
        let by_class: Vec<String> = s.textures_by_class.iter().map(|(t, n)| format!("{t} {n}")).collect();
        println!(
            "textures: {} ({} float, {} spectrum: {}); {} image(s), {}",
            scene.textures.len(),
            scene.textures.float.len(),
            scene.textures.spectrum.len(),
            by_class.join(", "),
            s.images,
            human(s.image_memory)
        );
    }
    println!("warnings: {}", scene.warnings.len());
    for w in &scene.warnings {
        println!("  {w}");
    }
}

/// Runs `eclat info`.
pub fn run(a: InfoArgs) -> Result<(), Failure> {
    let (scene, name) = load_scene(Some(&a.scene))?;
    let summary = summarise(&scene);
    if a.json {
        print_json(&scene, &name, &summary);
    } else {
        print_text(&scene, &name, &summary);
    }
    Ok(())
}
