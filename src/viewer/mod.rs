//! The browser viewer of radiosity solutions: a three.js page (compiled into
//! the binary from `web/`), a loopback HTTP server for it ([`server`]), live
//! progressive-refinement updates ([`live`]) and a static export that opens
//! from disk ([`html`]).

pub mod html;
pub mod live;
pub mod server;

/// The page.
pub const INDEX_HTML: &str = include_str!("../../web/index.html");
/// The viewer script.
pub const VIEWER_JS: &str = include_str!("../../web/viewer.js");
/// three.js r159, classic build (see `web/vendor/README.md`).
pub const THREE_JS: &str = include_str!("../../web/vendor/three.min.js");
/// three.js's licence.
pub const THREE_LICENSE: &str = include_str!("../../web/vendor/three.LICENSE");

/// `config.js`: tells the page whether to follow a live solve.
pub fn config_js(live: bool) -> String {
    format!("window.ECLAT_CONFIG = {{ \"live\": {live} }};\n")
}
