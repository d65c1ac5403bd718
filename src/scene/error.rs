//! Errors produced while loading a scene.

use thiserror::Error;

/// Why a scene could not be loaded.
///
/// Every variant displays as exactly one line, so callers can print it as is.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum SceneError {
    /// The scene text is malformed or uses something unsupported, at a known
    /// place. Displays as `file:line:col: message` (line and column 1-based).
    #[error("{file}:{line}:{col}: {message}")]
    Parse {
        /// File name as given to the loader (or the including path).
        file: String,
        /// 1-based line.
        line: u32,
        /// 1-based column (in characters).
        col: u32,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read. Displays as `path: message`.
    ///
    /// For the top-level file `path` is the file name and `message` the OS
    /// reason. For a file named by `Include`/`Import`, `path` is the
    /// `file:line:col` of the directive and `message` names the file and the
    /// OS reason, e.g. `scene.pbrt:3:9: cannot open included file "x.pbrt": No
    /// such file or directory`.
    #[error("{path}: {message}")]
    Io {
        /// File name, or the `file:line:col` of the directive naming it.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// The scene parsed but cannot be rendered (e.g. `scene has no shapes`).
    #[error("{message}")]
    Invalid {
        /// What is wrong.
        message: String,
    },
}

impl SceneError {
    /// The same error with any line breaks or other control characters in
    /// its text escaped, so it displays as one line whatever the input was.
    pub fn into_one_line(self) -> SceneError {
        match self {
            SceneError::Parse { file, line, col, message } => {
                SceneError::Parse { file: one_line(&file), line, col, message: one_line(&message) }
            }
            SceneError::Io { path, message } => SceneError::Io { path: one_line(&path), message: one_line(&message) },
            SceneError::Invalid { message } => SceneError::Invalid { message: one_line(&message) },
        }
    }
}

/// Escapes control characters (newlines, tabs, ...) so `s` fits on one line.
pub(crate) fn one_line(s: &str) -> String {
    if !s.chars().any(char::is_control) {
        return s.to_string();
    }
    let mut out = String::with_capacity(s.len() + 8);
    for c in s.chars() {
        if c.is_control() {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn displays_one_line() {
        let e = SceneError::Parse { file: "a.pbrt".into(), line: 3, col: 9, message: "bad".into() };
        assert_eq!(e.to_string(), "a.pbrt:3:9: bad");
        let e = SceneError::Io { path: "x.pbrt".into(), message: "No such file or directory".into() };
        assert_eq!(e.to_string(), "x.pbrt: No such file or directory");
        let e = SceneError::Invalid { message: "two\nlines".into() }.into_one_line();
        assert_eq!(e.to_string(), "two\\nlines");
    }
}
