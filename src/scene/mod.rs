//! Scene description and loaders.

mod model;
pub use model::*;
