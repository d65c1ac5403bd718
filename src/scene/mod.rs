//! Scene description and loaders.
//!
//! [`load`] / [`load_str`] read the pbrt-v4 scene format (a subset; see
//! [`pbrt`](self) module docs in the source), [`builtin`] returns scenes
//! compiled into the binary. Errors are [`SceneError`]s, one line each;
//! warnings end up in [`Scene::warnings`].

mod builtin;
mod error;
mod model;
mod pbrt;

pub use builtin::{builtin, builtin_names};
pub use error::SceneError;
pub use model::*;
pub use pbrt::{load, load_str};
