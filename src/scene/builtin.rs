//! Scenes compiled into the binary.

use std::path::Path;

use super::{load_str, Scene, SceneError};

/// The built-in scenes: name and pbrt source.
const BUILTINS: &[(&str, &str)] = &[("cornell-box", include_str!("../../scenes/cornell-box.pbrt"))];

/// Names of the built-in scenes.
const NAMES: &[&str] = &["cornell-box"];

/// Loads the built-in scene `name`, or `None` if there is no such scene.
///
/// `"cornell-box"` is the repository's `scenes/cornell-box.pbrt`.
pub fn builtin(name: &str) -> Option<Result<Scene, SceneError>> {
    let (_, source) = BUILTINS.iter().find(|(n, _)| *n == name)?;
    Some(load_str(source, &format!("{name}.pbrt"), Path::new(".")))
}

/// Names accepted by [`builtin`].
pub fn builtin_names() -> &'static [&'static str] {
    NAMES
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_loads() {
        assert_eq!(builtin_names().len(), BUILTINS.len());
        for name in builtin_names() {
            let scene = builtin(name).expect("listed").expect("loads");
            assert!(!scene.shapes.is_empty());
        }
        assert!(builtin("no-such-scene").is_none());
    }
}
