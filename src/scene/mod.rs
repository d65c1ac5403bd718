//! Scene description and loaders.
//!
//! [`load`] picks the reader by extension: Wavefront OBJ + MTL ([`load_obj`])
//! and glTF 2.0 / GLB ([`load_gltf`]) besides pbrt-v4. Mesh files get a
//! default camera framing the model, a default "sky light" (a two-sided
//! emissive quad above the model, with a warning) when nothing emits, and
//! film defaults 1024×768, 64 spp Sobol, path max depth 5, `stem.exr`.
//!
//! [`load`] and [`load_str`] read a subset of the pbrt-v4 scene format into a
//! [`Scene`]; [`builtin`] returns scenes compiled into the binary. Failures
//! are [`SceneError`]s (one line each, with `file:line:col` when there is a
//! place to point at); things that are accepted but approximated or ignored
//! become `file:line:col: text` lines in [`Scene::warnings`].
//!
//! Semantics follow pbrt-v4 (CTM post-multiplication, `Transform` matrices in
//! column-major order, left-handed `LookAt`, `ReverseOrientation`, parameter
//! look-up by name and type, attribute defaults, `Import` state isolation).
//!
//! | | directives / types |
//! |---|---|
//! | supported | `Identity` `Translate` `Scale` `Rotate` `LookAt` `Transform` `ConcatTransform` `CoordinateSystem` `CoordSysTransform` `ActiveTransform` `TransformTimes` `AttributeBegin/End` `Attribute` ("shape", "light", "material") `ReverseOrientation` `Camera "perspective"` `Film "rgb"` `Sampler` `Integrator "path"` (and our `"direct"`) `PixelFilter` (box, triangle, gaussian) `Accelerator` `WorldBegin` `Material`/`MakeNamedMaterial`/`NamedMaterial` (diffuse; smooth conductor as a mirror) `AreaLightSource "diffuse"` `Shape` (trianglemesh, bilinearmesh, plymesh: ascii/binary/gzipped PLY via [`ply`]) `Include` `Import` |
//! | accepted with a warning | `TransformBegin/End` (deprecated; as `AttributeBegin/End` like pbrt-v4) `WorldEnd` `Option` `ColorSpace` other than srgb, `MakeNamedMedium`, `MediumInterface ""`, `Attribute` "medium"/"texture", films gbuffer/spectral, samplers halton/pmj02bn/stratified (rendered with Sobol), integrators volpath/bdpt/mlt/sppm/lightpath/simplepath/simplevolpath/randomwalk (rendered with path), filters mitchell/lanczos (gaussian), unused parameters and unsupported ones that change the image |
//! | rejected | `Texture`, `LightSource`, object instancing, media, other cameras, rough conductors and all other materials, other shapes, spectral/blackbody/texture parameters where only RGB is supported |

mod builtin;
mod error;
mod gltf;
mod model;
mod obj;
mod pbrt;
pub mod ply;

pub use builtin::{builtin, builtin_names};
pub use error::SceneError;
pub use gltf::{gltf_camera, load_gltf};
pub use model::*;
pub use obj::load_obj;
pub use pbrt::load_str;

use std::path::Path;

/// Loads a scene file, choosing the reader by extension (case-insensitive):
/// `.obj` → [`load_obj`] (Wavefront OBJ + MTL), `.gltf`/`.glb` →
/// [`load_gltf`] (glTF 2.0), anything else (including `.pbrt`) → the pbrt-v4
/// reader. OBJ and glTF files get default camera, light and render settings
/// where the file has none (documented on the loaders).
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match ext.as_str() {
        "obj" => load_obj(path),
        "gltf" | "glb" => load_gltf(path),
        _ => pbrt::load(path),
    }
}
