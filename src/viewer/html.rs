//! Static export of the viewer: a folder that opens from disk (`file://`).
//!
//! Browsers block `fetch` and module imports from `file://` pages, so the
//! folder uses classic scripts only and carries the solution as base64 in
//! `solution.js` (besides `solution.glb` for other tools).

use crate::radiosity::export::{write_bytes, ExportError};
use std::path::Path;

/// Writes `index.html`, `viewer.js`, `three.min.js`, `three.LICENSE`,
/// `config.js`, `solution.js` and `solution.glb` into `dir` (created if
/// missing; each file written atomically).
pub fn write_html(dir: &Path, glb: &[u8]) -> Result<(), ExportError> {
    std::fs::create_dir_all(dir).map_err(|source| ExportError::Io { path: dir.to_path_buf(), source })?;
    let files: [(&str, &[u8]); 5] = [
        ("index.html", super::INDEX_HTML.as_bytes()),
        ("viewer.js", super::VIEWER_JS.as_bytes()),
        ("three.min.js", super::THREE_JS.as_bytes()),
        ("three.LICENSE", super::THREE_LICENSE.as_bytes()),
        ("solution.glb", glb),
    ];
    for (name, bytes) in files {
        write_bytes(&dir.join(name), bytes)?;
    }
    write_bytes(&dir.join("config.js"), super::config_js(false).as_bytes())?;
    let mut js = String::with_capacity(glb.len() * 4 / 3 + 64);
    js.push_str("window.ECLAT_SOLUTION_BASE64 = \"");
    base64(glb, &mut js);
    js.push_str("\";\n");
    write_bytes(&dir.join("solution.js"), js.as_bytes())
}

/// Standard base64 (RFC 4648, padded) of `bytes`, appended to `out`.
pub fn base64(bytes: &[u8], out: &mut String) {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        out.push(A[(n >> 18) as usize & 63] as char);
        out.push(A[(n >> 12) as usize & 63] as char);
        out.push(if c.len() > 1 { A[(n >> 6) as usize & 63] as char } else { '=' });
        out.push(if c.len() > 2 { A[n as usize & 63] as char } else { '=' });
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_vectors() {
        for (i, o) in [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foobar", "Zm9vYmFy")] {
            let mut s = String::new();
            super::base64(i.as_bytes(), &mut s);
            assert_eq!(s, o);
        }
    }
}
