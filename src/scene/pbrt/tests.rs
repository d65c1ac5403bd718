//! Loader tests: options, materials, lights, blocks, includes, warnings.

use std::fs;
use std::path::Path;

use crate::material::Material;
use crate::math::{Vec2, Vec3};
use crate::scene::{builtin, load, load_str, FilterDesc, IntegratorKind, SamplerKind, Scene, SceneError};
use crate::spectrum::Rgb;

const TRI: &str = "Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0]\n";

fn load_t(s: &str) -> Result<Scene, SceneError> {
    load_str(s, "t.pbrt", Path::new("."))
}

fn ok(s: &str) -> Scene {
    match load_t(s) {
        Ok(scene) => scene,
        Err(e) => panic!("unexpected error: {e}\n--- source:\n{s}"),
    }
}

fn err(s: &str) -> String {
    match load_t(s) {
        Ok(_) => panic!("expected an error for:\n{s}"),
        Err(e) => e.to_string(),
    }
}

/// `options` before WorldBegin, `world` after it.
fn scene(options: &str, world: &str) -> String {
    format!("{options}\nWorldBegin\n{world}")
}

fn has_warning(s: &Scene, needle: &str) -> bool {
    s.warnings.iter().any(|w| w.contains(needle))
}

#[test]
fn cornell_box_loads_with_its_settings() {
    let s = builtin("cornell-box").unwrap().unwrap();
    assert_eq!(s.shapes.len(), 8);
    assert_eq!(s.materials.len(), 8);
    let emitters: Vec<_> = s.shapes.iter().filter_map(|sh| sh.emission).collect();
    assert_eq!(emitters.len(), 1);
    assert_eq!(emitters[0].radiance, Rgb::new(17.0, 12.0, 4.0));
    assert!(!emitters[0].two_sided);
    let eye = s.camera.world_from_camera.transform_point3(Vec3::ZERO);
    assert!(eye.abs_diff_eq(Vec3::new(0.0, 1.0, 6.8), 1e-5), "{eye}");
    let fwd = s.camera.world_from_camera.transform_vector3(Vec3::Z);
    assert!(fwd.abs_diff_eq(-Vec3::Z, 1e-6), "{fwd}");
    assert_eq!(s.camera.fov_degrees, 19.5);
    assert_eq!((s.film.xresolution, s.film.yresolution), (1024, 1024));
    assert_eq!(s.film.filename, "cornell-box.exr");
    assert_eq!(s.film.filter, FilterDesc::Triangle { radius: Vec2::splat(1.0) });
    assert_eq!(s.integrator.max_depth, 65);
    assert_eq!(s.integrator.kind, IntegratorKind::Path);
    assert_eq!(s.sampler.kind, SamplerKind::Sobol);
    assert_eq!(s.sampler.spp, 64);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert_eq!(s.materials[0].name, "Floor");
    assert_eq!(s.shapes[0].origin, "cornell-box.pbrt:44:1");
    let light = s.shapes.iter().find(|sh| sh.emission.is_some()).unwrap();
    assert_eq!(s.materials[light.material].material, Material::Diffuse { reflectance: Rgb::ZERO });
}

#[test]
fn defaults_follow_pbrt() {
    let s = ok(&scene("", TRI));
    assert_eq!((s.film.xresolution, s.film.yresolution), (1280, 720));
    assert_eq!(s.film.filename, "pbrt.exr");
    assert_eq!(s.film.crop_window, [0.0, 1.0, 0.0, 1.0]);
    assert_eq!(s.film.filter, FilterDesc::Gaussian { radius: Vec2::splat(1.5), sigma: 0.5 });
    assert_eq!((s.sampler.kind, s.sampler.spp, s.sampler.seed), (SamplerKind::Sobol, 16, 0));
    assert_eq!((s.integrator.kind, s.integrator.max_depth), (IntegratorKind::Path, 5));
    assert_eq!(s.camera.fov_degrees, 90.0);
    assert_eq!(s.materials.len(), 1);
    assert_eq!(s.materials[0].name, "diffuse#0");
    assert_eq!(s.materials[0].material, Material::Diffuse { reflectance: Rgb::splat(0.5) });
    assert_eq!(s.warnings, vec!["t.pbrt: scene has no light sources; the image will be black".to_string()]);
}

#[test]
fn light_sampler_choice() {
    let s = ok(&scene("Integrator \"path\" \"string lightsampler\" \"power\"\n", TRI));
    assert_eq!(s.integrator.light_sampler, crate::scene::LightSamplerKind::Power);
    assert_eq!(ok(&scene("", TRI)).integrator.light_sampler, crate::scene::LightSamplerKind::Bvh);
    assert!(err(&scene("Integrator \"path\" \"string lightsampler\" \"exhaustive\"\n", TRI))
        .contains("unknown light sampler \"exhaustive\""));
}

#[test]
fn bdpt_integrator() {
    let s = ok(&scene("Integrator \"bdpt\" \"integer maxdepth\" 4 \"bool visualizestrategies\" false\n", TRI));
    assert_eq!((s.integrator.kind, s.integrator.max_depth), (IntegratorKind::Bdpt, 4));
    assert!(!has_warning(&s, "unused"), "{:?}", s.warnings);
}

#[test]
fn roulette_depth_parameter() {
    assert_eq!(ok(&scene("", TRI)).integrator.rr_depth, crate::scene::DEFAULT_RR_DEPTH);
    let s = ok(&scene("Integrator \"path\" \"integer rrdepth\" 1\n", TRI));
    assert_eq!(s.integrator.rr_depth, 1);
    assert!(!has_warning(&s, "unused"), "{:?}", s.warnings);
    let e = err(&scene("Integrator \"path\" \"integer rrdepth\" -2\n", TRI));
    assert!(e.contains("t.pbrt:1:") && e.contains("\"rrdepth\" must not be negative, got -2"), "{e}");
}

#[test]
fn film_sampler_integrator_filter() {
    let s = ok(&scene(
        "Film \"rgb\" \"integer xresolution\" 64 \"integer yresolution\" [32] \"string filename\" \"o.exr\"\n\
         \"float cropwindow\" [0.5 0.25 -1 2] \"float iso\" 400\n\
         Sampler \"halton\" \"integer pixelsamples\" 8 \"integer seed\" -1\n\
         Integrator \"volpath\" \"integer maxdepth\" 3\n\
         PixelFilter \"box\" \"float xradius\" 1",
        TRI,
    ));
    assert_eq!((s.film.xresolution, s.film.yresolution, s.film.filename.as_str()), (64, 32, "o.exr"));
    assert_eq!(s.film.crop_window, [0.25, 0.5, 0.0, 1.0]);
    assert_eq!((s.sampler.kind, s.sampler.spp, s.sampler.seed), (SamplerKind::Sobol, 8, u64::MAX));
    assert_eq!((s.integrator.kind, s.integrator.max_depth), (IntegratorKind::Path, 3));
    assert_eq!(s.film.filter, FilterDesc::Box { radius: Vec2::new(1.0, 0.5) });
    assert!(has_warning(&s, "t.pbrt:3:1: sampler \"halton\" rendered with Owen-scrambled Sobol"));
    assert!(has_warning(&s, "t.pbrt:4:1: integrator \"volpath\" is rendered with \"path\" (same converged image)"));
    assert!(has_warning(&s, "t.pbrt:2:36: film \"iso\""));
    assert!(!has_warning(&s, "unused"), "{:?}", s.warnings);

    let s = ok(&scene("Sampler \"stratified\" \"integer xsamples\" 2 \"integer ysamples\" 3", TRI));
    assert_eq!(s.sampler.spp, 6);
    let s = ok(&scene("Sampler \"independent\"\nIntegrator \"direct\"\nPixelFilter \"triangle\"", TRI));
    assert_eq!(s.sampler.kind, SamplerKind::Independent);
    assert_eq!(s.integrator.kind, IntegratorKind::Direct);
    assert_eq!(s.film.filter, FilterDesc::Triangle { radius: Vec2::splat(2.0) });
    assert!(!has_warning(&s, "sampler"));
    let s = ok(&scene("PixelFilter \"mitchell\" \"float B\" 0.3\nFilm \"gbuffer\"", TRI));
    assert_eq!(s.film.filter, FilterDesc::Gaussian { radius: Vec2::splat(1.5), sigma: 0.5 });
    assert!(has_warning(&s, "filter \"mitchell\" is rendered with a gaussian filter"));
    assert!(has_warning(&s, "film \"gbuffer\" is rendered as \"rgb\""));
    let s = ok(&scene("Integrator \"path\" \"bool regularize\" true", TRI));
    assert!(has_warning(&s, "t.pbrt:1:19: \"regularize\" is not supported"));

    assert_eq!(
        err(&scene("Integrator \"ambientocclusion\"", TRI)),
        "t.pbrt:1:1: unsupported integrator \"ambientocclusion\""
    );
    assert_eq!(err(&scene("Camera \"orthographic\"", TRI)), "t.pbrt:1:1: unsupported camera \"orthographic\"");
    assert_eq!(err(&scene("Sampler \"nope\"", TRI)), "t.pbrt:1:1: unknown sampler \"nope\"");
    assert_eq!(
        err(&scene("Film \"rgb\" \"integer xresolution\" 0", TRI)),
        "t.pbrt:1:12: \"xresolution\" must be a positive integer, got 0"
    );
    assert_eq!(
        err(&scene("Camera \"perspective\" \"float fov\" 180", TRI)),
        "t.pbrt:1:22: \"fov\" must be between 0 and 180 degrees, got 180"
    );
}

#[test]
fn camera_params_warn() {
    let s = ok(&scene(
        "Camera \"perspective\" \"float fov\" 45 \"float lensradius\" 0.1 \"float focaldistance\" 3 \"float frameaspectratio\" 2",
        TRI,
    ));
    assert_eq!(s.camera.fov_degrees, 45.0);
    assert!(has_warning(&s, "t.pbrt:1:37: depth of field is not supported yet"));
    assert!(has_warning(&s, "\"frameaspectratio\" is not supported"));
    let s = ok(&scene("Camera \"perspective\" \"float fov\" 45 \"float lensradius\" 0", TRI));
    assert!(!has_warning(&s, "depth of field"));
}

#[test]
fn unused_parameters_warn() {
    let s = ok(&scene("Camera \"perspective\" \"float fob\" 45", TRI));
    assert!(has_warning(&s, "t.pbrt:1:22: unused parameter \"float fob\""), "{:?}", s.warnings);
    assert_eq!(s.camera.fov_degrees, 90.0);
}

#[test]
fn conductors_dielectrics_and_transmitters() {
    // Default conductor: copper, smooth; Fresnel at normal incidence from eta, k.
    let s = ok(&scene("", &format!("Material \"conductor\"\n{TRI}")));
    let Material::Conductor(c) = s.materials[0].material else { panic!() };
    let f0 = |e: f32, k: f32| ((e - 1.0).powi(2) + k * k) / ((e + 1.0).powi(2) + k * k);
    let r = c.fresnel(1.0);
    assert!((r.r - f0(0.2004, 3.9129)).abs() < 1e-4 && (r.b - f0(1.1022, 2.1421)).abs() < 1e-4, "{r:?}");
    assert!(c.distrib.effectively_smooth());
    assert_eq!(s.materials[0].name, "conductor#0");
    // rgb eta/k, rough and anisotropic with and without remapping.
    let s = ok(&scene(
        "",
        &format!("Material \"conductor\" \"rgb eta\" [1.5 1.5 1.5] \"rgb k\" [0 0 0] \"float roughness\" 0.25\n{TRI}"),
    ));
    let Material::Conductor(c) = s.materials[0].material else { panic!() };
    assert!((c.fresnel(1.0).g - 0.04).abs() < 1e-5);
    assert!((c.distrib.alpha_x - 0.5).abs() < 1e-6);
    let w = format!(
        "Material \"conductor\" \"float uroughness\" 0.1 \"float vroughness\" 0.3 \"bool remaproughness\" false\n{TRI}"
    );
    let Material::Conductor(c) = ok(&scene("", &w)).materials[0].material else { panic!() };
    assert!((c.distrib.alpha_x - 0.1).abs() < 1e-6 && (c.distrib.alpha_y - 0.3).abs() < 1e-6);
    // Named metal spectra.
    let w = format!("Material \"conductor\" \"spectrum eta\" \"metal-Au-eta\" \"spectrum k\" \"metal-Au-k\"\n{TRI}");
    assert!(matches!(ok(&scene("", &w)).materials[0].material, Material::Conductor(_)));
    let w = format!("Material \"conductor\" \"spectrum eta\" \"metal-Unobtainium-eta\"\n{TRI}");
    assert!(err(&scene("", &w)).contains("\"metal-Unobtainium-eta\" for parameter \"eta\" is not supported"));
    let w = format!("Material \"conductor\" \"rgb reflectance\" [0.9 0.8 1] \"rgb eta\" [1 1 1]\n{TRI}");
    assert!(err(&scene("", &w)).contains("cannot have both"));
    // Dielectrics: float eta, named glass, roughness; thin dielectric; diffuse transmission.
    let w = format!("Material \"dielectric\" \"float eta\" 1.33 \"float roughness\" 0.01\n{TRI}");
    let Material::Dielectric(d) = ok(&scene("", &w)).materials[0].material else { panic!() };
    assert!((d.eta - 1.33).abs() < 1e-6 && (d.distrib.alpha_x - 0.1).abs() < 1e-6);
    let w = format!("Material \"dielectric\" \"spectrum eta\" \"glass-BK7\"\n{TRI}");
    let Material::Dielectric(d) = ok(&scene("", &w)).materials[0].material else { panic!() };
    assert!((d.eta - 1.5168).abs() < 1e-4);
    let w = format!("Material \"dielectric\" \"float eta\" -1\n{TRI}");
    assert!(err(&scene("", &w)).contains("must be positive"));
    let w = format!("Material \"thindielectric\"\n{TRI}");
    assert!(matches!(ok(&scene("", &w)).materials[0].material, Material::ThinDielectric(_)));
    let w = format!("Material \"diffusetransmission\" \"rgb transmittance\" [0.5 0.5 0.5]\n{TRI}");
    let Material::DiffuseTransmission(t) = ok(&scene("", &w)).materials[0].material else { panic!() };
    assert!((t.t.g - 0.5).abs() < 1e-6 && (t.r.g - 0.25).abs() < 1e-6);
}

#[test]
fn layered_mix_and_interface_materials() {
    use crate::material::{ConductorSpec, LayerBase};
    use crate::texture::Param;
    let w = format!("Material \"coateddiffuse\"\n{TRI}");
    let Material::CoatedDiffuse(c) = ok(&scene("", &w)).materials[0].material else { panic!() };
    assert_eq!((c.eta, c.max_depth, c.n_samples), (1.5, 10, 1));
    assert_eq!((c.reflectance, c.albedo), (Param::Const(Rgb::splat(0.5)), Param::Const(Rgb::ZERO)));
    assert_eq!((c.thickness, c.g, c.roughness.u), (Param::Const(0.01), Param::Const(0.0), Param::Const(0.0)));
    assert!(c.is_constant());
    let w = format!(
        "Material \"coatedconductor\" \"float interface.eta\" 2 \"float conductor.roughness\" 0.25 \
         \"rgb conductor.eta\" [2 2 2] \"rgb conductor.k\" [4 4 4] \"bool remaproughness\" false\n{TRI}"
    );
    let s = ok(&scene("", &w));
    let m = s.materials[0].material;
    assert_eq!(m.type_name(), "coatedconductor");
    let Some(crate::material::Bsdf::Layered(b)) = m.constant_bsdf() else { panic!("{m:?}") };
    let LayerBase::Conductor(c) = b.base else { panic!() };
    // pbrt-v4: the conductor's index is relative to the coat.
    assert_eq!((c.eta.g, c.k.g, c.distrib.alpha_x, b.coat.eta), (1.0, 2.0, 0.25, 2.0));
    let w = format!("Material \"coatedconductor\" \"rgb reflectance\" [0.5 0.5 0.5]\n{TRI}");
    let Material::CoatedConductor(c) = ok(&scene("", &w)).materials[0].material else { panic!() };
    assert!(matches!(c.conductor, ConductorSpec::Reflectance(_)));
    let w = "Material \"coatedconductor\" \"rgb reflectance\" [0.5 0.5 0.5] \"rgb conductor.eta\" [1 1 1]\n";
    assert!(err(&scene("", w)).contains("cannot have both \"reflectance\" and \"conductor.eta\"/\"conductor.k\""));
    let w = "Material \"coateddiffuse\" \"float g\" 1\n";
    assert_eq!(err(&scene("", w)), "t.pbrt:3:26: \"g\" must be in (-1, 1), got 1");
    let w = "Material \"coateddiffuse\" \"integer nsamples\" 0\n";
    assert_eq!(err(&scene("", w)), "t.pbrt:3:26: \"nsamples\" must be between 1 and 10000, got 0");
    for name in ["interface", "none", ""] {
        let w = format!("Material \"{name}\"\n{TRI}");
        assert!(matches!(ok(&scene("", &w)).materials[0].material, Material::Interface), "{name:?}");
    }
    // Mix materials are stored after the mix, in order of use; shapes use the mix.
    let w = format!(
        "MakeNamedMaterial \"a\" \"string type\" \"diffuse\"\nMakeNamedMaterial \"b\" \"string type\" \"conductor\"\n\
         Material \"mix\" \"string materials\" [\"b\" \"a\"] \"float amount\" 0.25\n{TRI}"
    );
    let s = ok(&scene("", &w));
    let names: Vec<&str> = s.materials.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["mix#0", "b", "a"]);
    assert!(
        matches!(s.materials[0].material, Material::Mix { materials: [1, 2], amount: Param::Const(a) } if a == 0.25)
    );
    assert_eq!(s.shapes[0].material, 0);
    // Radiosity's albedo of the mix: the amount-weighted blend.
    let want = s.material_albedo(1) * 0.75 + s.material_albedo(2) * 0.25;
    assert!((s.material_albedo(0).g - want.g).abs() < 1e-6);
}

#[test]
fn material_errors() {
    let w = "Material \"measured\"\n";
    assert_eq!(err(&scene("", w)), "t.pbrt:3:1: material \"measured\" is not supported yet");
    assert_eq!(err(&scene("", "Material \"plastic\"\n")), "t.pbrt:3:1: unknown material \"plastic\"");
    let w = "Material \"diffuse\" \"texture reflectance\" \"checks\"\n";
    assert_eq!(err(&scene("", w)), "t.pbrt:3:20: unknown spectrum texture \"checks\" for parameter \"reflectance\"");
    let w = "Material \"diffuse\" \"spectrum reflectance\" [400 0.5 700 0.5]\n";
    assert_eq!(err(&scene("", w)), "t.pbrt:3:20: spectrum parameter \"reflectance\" is not supported yet (use rgb)");
    let w = "Material \"diffuse\" \"rgb reflectance\" [1.5 0 0]\n";
    assert_eq!(err(&scene("", w)), "t.pbrt:3:20: rgb parameter \"reflectance\" has a component greater than 1");
    let w = "Material \"diffuse\" \"float reflectance\" 0.5\n";
    assert_eq!(
        err(&scene("", w)),
        "t.pbrt:3:20: parameter \"reflectance\" has type float; expected rgb, spectrum, blackbody or texture"
    );
    let w = "MakeNamedMaterial \"a\" \"rgb reflectance\" [0.5 0.5 0.5]\n";
    assert_eq!(err(&scene("", w)), "t.pbrt:3:1: named material \"a\" has no \"string type\" parameter");
    let w =
        "MakeNamedMaterial \"a\" \"string type\" \"diffuse\"\nMakeNamedMaterial \"a\" \"string type\" \"diffuse\"\n";
    assert_eq!(err(&scene("", w)), "t.pbrt:4:1: named material \"a\" redefined");
    assert_eq!(
        err(&scene("", "Texture \"t\" \"color\" \"checkerboard\"\n")),
        "t.pbrt:3:1: texture type \"color\" unknown; expected \"float\" or \"spectrum\""
    );
}

#[test]
fn materials_are_stored_once_in_order_of_use() {
    let w = format!(
        "MakeNamedMaterial \"red\" \"string type\" \"diffuse\" \"rgb reflectance\" [0.8 0 0]\n\
         MakeNamedMaterial \"unused\" \"string type\" \"diffuse\"\n\
         Material \"diffuse\" \"rgb reflectance\" [0.1 0.2 0.3]\n{TRI}\
         NamedMaterial \"red\"\n{TRI}{TRI}\
         Material \"diffuse\"\n{TRI}"
    );
    let s = ok(&scene("", &w));
    let names: Vec<&str> = s.materials.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["diffuse#0", "red", "diffuse#2"]);
    let used: Vec<usize> = s.shapes.iter().map(|sh| sh.material).collect();
    assert_eq!(used, [0, 1, 1, 2]);
    assert_eq!(s.materials[0].material, Material::Diffuse { reflectance: Rgb::new(0.1, 0.2, 0.3) });
    assert_eq!(s.materials[2].material, Material::Diffuse { reflectance: Rgb::splat(0.5) });

    // Named materials resolve at the end, like pbrt.
    let w = format!("NamedMaterial \"late\"\n{TRI}MakeNamedMaterial \"late\" \"string type\" \"diffuse\"\n");
    assert_eq!(ok(&scene("", &w)).materials[0].name, "late");
}

#[test]
fn attribute_defaults_apply() {
    let w = format!(
        "AttributeBegin\nAttribute \"material\" \"rgb reflectance\" [0.2 0.2 0.2]\nMaterial \"diffuse\"\n{TRI}AttributeEnd\n\
         Material \"diffuse\"\n{TRI}\
         Attribute \"shape\" \"float alpha\" 0.5\n{TRI}"
    );
    let s = ok(&scene("", &w));
    assert_eq!(s.materials[0].material, Material::Diffuse { reflectance: Rgb::splat(0.2) });
    assert_eq!(s.materials[1].material, Material::Diffuse { reflectance: Rgb::splat(0.5) });
    assert_eq!(s.shapes[2].alpha, 0.5, "Attribute \"shape\" alpha applies");
    assert_eq!(s.shapes[1].alpha, 1.0);
    let s = ok(&scene("", &format!("Attribute \"medium\" \"float sigma\" 1\n{TRI}")));
    assert!(has_warning(&s, "Attribute \"medium\" is ignored"));
    assert!(err(&scene("", "Attribute \"camera\" \"float x\" 1\n"))
        .starts_with("t.pbrt:3:1: unknown Attribute target \"camera\""));
}

#[test]
fn area_lights() {
    let w = format!(
        "AttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [1 2 3] \"float scale\" 2 \"bool twosided\" true\n{TRI}AttributeEnd\n{TRI}\
         AttributeBegin\nAreaLightSource \"diffuse\"\n{TRI}AttributeEnd\n\
         AttributeBegin\nAttribute \"light\" \"float scale\" 3\nAreaLightSource \"diffuse\" \"bool twosided\" \"false\"\n{TRI}AttributeEnd\n"
    );
    let s = ok(&scene("", &w));
    let e: Vec<_> = s.shapes.iter().map(|sh| sh.emission.map(|e| (e.radiance, e.two_sided))).collect();
    assert_eq!(
        e,
        [Some((Rgb::new(2.0, 4.0, 6.0), true)), None, Some((Rgb::ONE, false)), Some((Rgb::splat(3.0), false))]
    );
    assert!(!has_warning(&s, "no light sources"));
    let w = "AreaLightSource \"diffuse\" \"blackbody L\" 5500\n";
    assert_eq!(err(&scene("", w)), "t.pbrt:3:27: blackbody parameter \"L\" is not supported yet (use rgb)");
    let w = "AreaLightSource \"diffuse\" \"spectrum L\" \"stdillum-D65\"\n";
    assert_eq!(
        err(&scene("", w)),
        "t.pbrt:3:27: spectrum \"stdillum-D65\" for parameter \"L\" is not supported yet (use rgb)"
    );
    let w = "AreaLightSource \"diffuse\" \"string filename\" \"a.exr\"\n";
    assert!(err(&scene("", w)).starts_with("t.pbrt:3:27: image area lights"));
    let w = format!("AreaLightSource \"diffuse\" \"float power\" 10\n{TRI}");
    assert!(has_warning(&ok(&scene("", &w)), "t.pbrt:3:27: \"power\" is not supported; ignored"));
}

#[test]
fn block_errors() {
    assert_eq!(
        err(TRI),
        "t.pbrt:1:1: scene description must be inside the world block; \"Shape\" is not allowed before WorldBegin"
    );
    assert_eq!(
        err(&scene("", "Camera \"perspective\"\n")),
        "t.pbrt:3:1: options cannot be set inside the world block; \"Camera\" is not allowed after WorldBegin"
    );
    assert_eq!(
        err(&scene("", "WorldBegin\n")),
        "t.pbrt:3:1: options cannot be set inside the world block; \"WorldBegin\" is not allowed after WorldBegin"
    );
    assert_eq!(err("Film \"rgb\"\n"), "t.pbrt:2:1: end of file before WorldBegin");
    assert_eq!(
        err(&scene("", &format!("AttributeBegin\n{TRI}"))),
        "t.pbrt:3:1: AttributeBegin without matching AttributeEnd"
    );
    assert_eq!(
        err(&scene("", &format!("ObjectBegin \"o\"\n{TRI}ObjectInstance \"o\"\nObjectEnd\n"))),
        "t.pbrt:5:1: ObjectInstance \"o\" inside an object definition (nested instancing is not supported)"
    );
    assert_eq!(
        err(&scene("", &format!("{TRI}ObjectInstance \"o\"\n"))),
        "t.pbrt:4:1: ObjectInstance of undefined object \"o\""
    );
    assert_eq!(
        err(&scene("", "ObjectBegin \"o\"\nAttributeEnd\n")),
        "t.pbrt:4:1: mismatched nesting: ObjectBegin at t.pbrt:3:1 is still open at AttributeEnd"
    );
    assert_eq!(
        err(&scene("", "LightSource \"goniometric\"\n")),
        "t.pbrt:3:1: light \"goniometric\" is not supported yet"
    );
    assert_eq!(
        err(&scene("", "Shape \"cone\"\n")).split(" (").next(),
        Some("t.pbrt:3:1: shape \"cone\" is not supported")
    );
    assert_eq!(
        err(&scene("", "Shape \"plymesh\" \"string filename\" \"a.ply\"\n")),
        "t.pbrt:3:1: cannot read PLY \"a.ply\": No such file or directory"
    );
    assert_eq!(
        err(&scene("", "MediumInterface \"fog\" \"\"\n")),
        "t.pbrt:3:1: participating media are not supported yet (MediumInterface \"fog\" \"\")"
    );
}

#[test]
fn tolerated_directives_warn() {
    let s = ok(&format!(
        "Option \"bool wavefront\" false\nColorSpace \"rec2020\"\nAccelerator \"bvh\" \"integer maxnodeprims\" 4\n\
         MediumInterface \"\" \"\"\nMakeNamedMedium \"fog\" \"string type\" \"homogeneous\"\nWorldBegin\n\
         TransformBegin\n{TRI}TransformEnd\nTransformBegin\nTransformEnd\nWorldEnd\n"
    ));
    for (at, what) in [
        ("t.pbrt:1:1:", "Option \"bool wavefront\" is ignored"),
        ("t.pbrt:2:1:", "color space \"rec2020\" is not supported"),
        ("t.pbrt:4:1:", "MediumInterface \"\" is ignored"),
        ("t.pbrt:5:1:", "MakeNamedMedium \"fog\" is ignored"),
        ("t.pbrt:7:1:", "TransformBegin/TransformEnd are deprecated"),
        ("t.pbrt:12:1:", "WorldEnd is a pbrt-v3 directive; ignored"),
    ] {
        assert!(has_warning(&s, &format!("{at} {what}")), "{what}: {:?}", s.warnings);
    }
    assert_eq!(s.warnings.iter().filter(|w| w.contains("deprecated")).count(), 1);
}

#[test]
fn transform_begin_restores_the_whole_graphics_state_like_pbrt_v4() {
    let w = format!("TransformBegin\nMaterial \"conductor\"\nTransformEnd\n{TRI}");
    let s = ok(&scene("", &w));
    assert_eq!(s.materials[0].name, "diffuse#0");
}

#[test]
fn errors_are_one_line_and_quote_names() {
    let e = err("WorldBegin\nShape \"a\\nb\"\n");
    assert_eq!(e, "t.pbrt:2:1: unknown shape \"a\\nb\"");
    assert!(!e.contains('\n'));
    let e = load_str(TRI, "x\ny.pbrt", Path::new(".")).unwrap_err().to_string();
    assert!(!e.contains('\n'), "{e}");
}

#[test]
fn include_and_import_resolve_relative_to_the_including_file() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("sub");
    fs::create_dir(&sub).unwrap();
    fs::write(dir.path().join("main.pbrt"), "Include \"sub/opts.pbrt\"\nWorldBegin\nImport \"sub/geo.pbrt\"\nShape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0]\n").unwrap();
    fs::write(sub.join("opts.pbrt"), "Film \"rgb\" \"integer xresolution\" 10\n").unwrap();
    // geo.pbrt includes mesh.pbrt next to it, and changes state that Import must restore.
    fs::write(sub.join("geo.pbrt"), "Translate 0 0 5\nMaterial \"conductor\"\nInclude \"mesh.pbrt\"\n").unwrap();
    fs::write(sub.join("mesh.pbrt"), "Shape \"trianglemesh\" \"point3 P\" [0 0 0 1 0 0 0 1 0] \"float bogus\" 1\n")
        .unwrap();
    let s = load(&dir.path().join("main.pbrt")).unwrap();
    assert_eq!(s.film.xresolution, 10);
    assert_eq!(s.shapes.len(), 2);
    assert_eq!(s.shapes[0].mesh.positions[0], Vec3::new(0.0, 0.0, 5.0));
    assert_eq!(s.shapes[1].mesh.positions[0], Vec3::ZERO);
    assert!(matches!(s.materials[s.shapes[0].material].material, Material::Conductor(_)));
    assert!(matches!(s.materials[s.shapes[1].material].material, Material::Diffuse { .. }));
    let mesh_file = sub.join("mesh.pbrt").display().to_string();
    assert!(has_warning(&s, &format!("{mesh_file}:1:53: unused parameter \"float bogus\"")), "{:?}", s.warnings);
    assert!(s.shapes[0].origin.starts_with(&mesh_file));

    // A name relative to the top-level file also works (where pbrt looks).
    fs::write(sub.join("opts.pbrt"), "Include \"sub/opts2.pbrt\"\n").unwrap();
    fs::write(sub.join("opts2.pbrt"), "Film \"rgb\" \"integer xresolution\" 20\n").unwrap();
    assert_eq!(load(&dir.path().join("main.pbrt")).unwrap().film.xresolution, 20);
}

#[test]
fn include_errors() {
    let dir = tempfile::tempdir().unwrap();
    let main = dir.path().join("main.pbrt");
    fs::write(&main, "WorldBegin\n  Include \"self.pbrt\"\n").unwrap();
    fs::write(dir.path().join("self.pbrt"), "Include \"self.pbrt\"\n").unwrap();
    let e = load(&main).unwrap_err().to_string();
    assert!(
        e.ends_with("self.pbrt:1:1: Include of \"self.pbrt\" nested more than 32 levels deep (recursive include?)"),
        "{e}"
    );

    let e = load_str("WorldBegin\nImport \"nope.pbrt\"\n", "s.pbrt", dir.path()).unwrap_err();
    assert_eq!(e.to_string(), "s.pbrt:2:1: cannot open imported file \"nope.pbrt\": No such file or directory");
    assert!(matches!(e, SceneError::Io { .. }));
    let e = load_str("Import \"x.pbrt\"\n", "s.pbrt", dir.path()).unwrap_err().to_string();
    assert!(e.starts_with("s.pbrt:1:1: scene description must be inside the world block"), "{e}");
    let e = load(&dir.path().join("missing.pbrt")).unwrap_err();
    assert_eq!(e.to_string(), format!("{}: No such file or directory", dir.path().join("missing.pbrt").display()));
    fs::write(dir.path().join("open.pbrt"), "AttributeBegin\n").unwrap();
    let e = load_str("WorldBegin\nImport \"open.pbrt\"\n", "s.pbrt", dir.path()).unwrap_err().to_string();
    assert!(e.starts_with("s.pbrt:2:1: imported file ends inside the block opened at"), "{e}");
    let e = load_str("WorldBegin\nInclude \".\"\n", "s.pbrt", dir.path()).unwrap_err().to_string();
    assert_eq!(e, "s.pbrt:2:1: cannot open included file \".\": Is a directory");
}

#[test]
fn random_bytes_never_panic() {
    use proptest::prelude::*;
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig { cases: 300, ..ProptestConfig::default() });
    let words = prop::sample::select(vec![
        "WorldBegin ",
        "Shape ",
        "\"trianglemesh\" ",
        "\"point3 P\" ",
        "[",
        "]",
        "0 ",
        "1 ",
        "-2.5e3 ",
        "\"integer indices\" ",
        "AttributeBegin\n",
        "AttributeEnd\n",
        "\"",
        "\\",
        "#",
        "\n",
        "nan ",
        "Material ",
        "\"conductor\" ",
        "Rotate ",
        "LookAt ",
        "Transform ",
        "ReverseOrientation ",
        "\"rgb L\" ",
        "AreaLightSource \"diffuse\" ",
        "Include ",
        "NamedMaterial ",
        "\"bilinearmesh\" ",
        "\u{e9}",
        "\u{0}",
    ]);
    let text = prop::collection::vec(words, 0..60).prop_map(|v| v.concat());
    runner
        .run(&text, |s| {
            let _ = super::load_bytes(s.as_bytes(), "f.pbrt", Path::new("/nonexistent-dir"));
            Ok(())
        })
        .unwrap();
    runner
        .run(&prop::collection::vec(any::<u8>(), 0..200), |b| {
            let _ = super::load_bytes(&b, "f.pbrt", Path::new("/nonexistent-dir"));
            Ok(())
        })
        .unwrap();
}
