//! Reader for (a subset of) the pbrt-v4 scene format.
//!
//! [`lexer`] splits text into tokens with their positions, [`params`] parses
//! and looks up parameter lists, [`parser`] reads directives and handles
//! `Include`/`Import`, and [`build`] keeps pbrt's graphics state and turns
//! directives into a [`Scene`] (with [`options`], [`materials`] and
//! [`shapes`] for the individual entity types).

mod build;
mod lexer;
mod lights;
mod materials;
mod options;
mod params;
mod parser;
mod shapes;
mod textures;
mod transform;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_geometry;

use std::fmt;
use std::path::Path;
use std::rc::Rc;

use super::error::one_line;
use super::{Scene, SceneError};

pub(crate) type Result<T> = std::result::Result<T, SceneError>;

/// A position in a scene file (1-based line and column).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Loc {
    /// File name as shown in messages.
    pub file: Rc<str>,
    /// Line.
    pub line: u32,
    /// Column (characters).
    pub col: u32,
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file, self.line, self.col)
    }
}

impl Loc {
    /// A parse error at this location.
    pub fn error(&self, message: impl Into<String>) -> SceneError {
        SceneError::Parse { file: self.file.to_string(), line: self.line, col: self.col, message: message.into() }
    }
    /// A warning line at this location.
    pub fn warning(&self, message: impl fmt::Display) -> String {
        format!("{self}: {message}")
    }
}

/// Loads a pbrt-v4 scene file.
///
/// Relative `Include`/`Import` file names are resolved against the directory
/// of the file that names them, falling back to the top-level file's
/// directory (where pbrt itself looks) when that does not exist.
pub fn load(path: &Path) -> std::result::Result<Scene, SceneError> {
    let name = one_line(&path.display().to_string());
    let bytes = parser::read_file(path).map_err(|reason| SceneError::Io { path: name.clone(), message: reason })?;
    let dir = path.parent().unwrap_or(Path::new(""));
    load_bytes(&bytes, &name, dir)
}

/// Loads a pbrt-v4 scene from a string, like [`crate::scene::load`]; `name` is the file
/// name used in messages and `base_dir` plays the role of the file's
/// directory for relative `Include`/`Import` names.
pub fn load_str(source: &str, name: &str, base_dir: &Path) -> std::result::Result<Scene, SceneError> {
    load_bytes(source.as_bytes(), name, base_dir)
}

/// Loads a scene from raw bytes (need not be valid UTF-8).
pub(crate) fn load_bytes(source: &[u8], name: &str, base_dir: &Path) -> std::result::Result<Scene, SceneError> {
    let file: Rc<str> = one_line(name).into();
    let mut b = build::Builder::new(file.clone());
    let result = parser::parse_top(&mut b, source, file, base_dir).and_then(|()| b.finish());
    result.map_err(SceneError::into_one_line).map(|mut scene| {
        for w in &mut scene.warnings {
            *w = one_line(w);
        }
        scene
    })
}
