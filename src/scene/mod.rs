//! Scene description and loaders.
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
mod model;
mod pbrt;
pub mod ply;

pub use builtin::{builtin, builtin_names};
pub use error::SceneError;
pub use model::*;
pub use pbrt::{load, load_str};
