//! The viewer's HTTP server (`tiny_http`): a fixed set of routes, nothing
//! read from disk, so no request can reach a file outside the viewer.
//!
//! | path | content |
//! |---|---|
//! | `/`, `/index.html` | the page |
//! | `/viewer.js`, `/three.min.js`, `/three.LICENSE` | its scripts (compiled in) |
//! | `/config.js` | `window.ECLAT_CONFIG` (live or not) |
//! | `/solution.js` | empty (the page then fetches `solution.glb`) |
//! | `/solution.glb` | the lit mesh (live: the latest, with its generation in `X-Eclat-Mesh`) |
//! | `/events` | live only: Server-Sent Events, one JSON [`LiveStatus`] per update |
//! | `/status.json` | live only: the current [`LiveStatus`] |
//! | `/colors.bin` | live only: current colours (see [`LiveState`]) |
//!
//! Anything else, including every path with `..` or percent escapes, is
//! 404; methods other than GET and HEAD are 405. The query string is
//! ignored. The server binds 127.0.0.1 unless given another address.

use super::live::{LiveState, LiveStatus};
use std::io::Write;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

/// What the server serves.
#[derive(Clone)]
pub struct ViewerContent {
    /// The GLB of the lit mesh.
    pub glb: Arc<Vec<u8>>,
    /// Live state, when following a solve.
    pub live: Option<Arc<LiveState>>,
}

/// A route of the server (see the [module documentation](self)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Route {
    /// `index.html`.
    Index,
    /// `viewer.js`.
    ViewerJs,
    /// `three.min.js`.
    ThreeJs,
    /// `three.LICENSE`.
    ThreeLicense,
    /// `config.js`.
    Config,
    /// `solution.js` (empty when served).
    SolutionJs,
    /// `solution.glb`.
    Glb,
    /// `events` (Server-Sent Events).
    Events,
    /// `status.json`.
    Status,
    /// `colors.bin`.
    Colors,
}

/// The route of a request URL (path and optional query), or `None` (404).
/// Only exact names match: no decoding, no normalisation, no file system.
pub fn route(url: &str) -> Option<Route> {
    let path = url.split_once('?').map_or(url, |(p, _)| p);
    Some(match path {
        "/" | "/index.html" => Route::Index,
        "/viewer.js" => Route::ViewerJs,
        "/three.min.js" => Route::ThreeJs,
        "/three.LICENSE" => Route::ThreeLicense,
        "/config.js" => Route::Config,
        "/solution.js" => Route::SolutionJs,
        "/solution.glb" => Route::Glb,
        "/events" => Route::Events,
        "/status.json" => Route::Status,
        "/colors.bin" => Route::Colors,
        _ => return None,
    })
}

/// A running viewer server.
pub struct ViewerServer {
    /// The address it listens on.
    pub addr: SocketAddr,
    thread: std::thread::JoinHandle<()>,
}

impl ViewerServer {
    /// The page's URL.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// Blocks for as long as the server runs (until the process ends).
    pub fn wait(self) {
        let _ = self.thread.join();
    }
}

/// Starts serving `content` on `addr` (e.g. `127.0.0.1:8000`; port 0 picks
/// a free one) in a background thread; each request gets its own thread.
/// Errors name the address.
pub fn start(addr: &str, content: ViewerContent) -> Result<ViewerServer, String> {
    let server = tiny_http::Server::http(addr).map_err(|e| format!("cannot listen on {addr}: {e}"))?;
    let local = server.server_addr().to_ip().ok_or_else(|| format!("{addr}: not an IP address"))?;
    let thread = std::thread::spawn(move || {
        for request in server.incoming_requests() {
            let content = content.clone();
            std::thread::spawn(move || handle(request, &content));
        }
    });
    Ok(ViewerServer { addr: local, thread })
}

fn header(name: &str, value: &str) -> tiny_http::Header {
    // Names and values are ASCII constants here.
    tiny_http::Header::from_bytes(name.as_bytes(), value.as_bytes())
        .unwrap_or_else(|_| tiny_http::Header::from_bytes(&b"X-Invalid"[..], &b"1"[..]).expect("constant header"))
}

fn respond(request: tiny_http::Request, status: u16, mime: &str, body: Vec<u8>) {
    respond_with(request, status, mime, body, None)
}

fn respond_with(request: tiny_http::Request, status: u16, mime: &str, body: Vec<u8>, mesh: Option<u64>) {
    let mut response = tiny_http::Response::from_data(body)
        .with_status_code(status)
        .with_header(header("Content-Type", mime))
        .with_header(header("Cache-Control", "no-store"))
        .with_header(header("X-Content-Type-Options", "nosniff"));
    if let Some(m) = mesh {
        response = response.with_header(header("X-Eclat-Mesh", &m.to_string()));
    }
    // A client that went away is not an error of the server.
    let _ = request.respond(response);
}

fn handle(request: tiny_http::Request, content: &ViewerContent) {
    use tiny_http::Method;
    if !matches!(request.method(), Method::Get | Method::Head) {
        return respond(request, 405, "text/plain", b"method not allowed\n".to_vec());
    }
    let not_found = |r| respond(r, 404, "text/plain", b"not found\n".to_vec());
    let Some(route) = route(request.url()) else { return not_found(request) };
    let live = content.live.as_ref();
    match route {
        Route::Index => respond(request, 200, "text/html; charset=utf-8", super::INDEX_HTML.into()),
        Route::ViewerJs => respond(request, 200, "text/javascript; charset=utf-8", super::VIEWER_JS.into()),
        Route::ThreeJs => respond(request, 200, "text/javascript; charset=utf-8", super::THREE_JS.into()),
        Route::ThreeLicense => respond(request, 200, "text/plain; charset=utf-8", super::THREE_LICENSE.into()),
        Route::Config => {
            respond(request, 200, "text/javascript; charset=utf-8", super::config_js(live.is_some()).into_bytes())
        }
        Route::SolutionJs => respond(request, 200, "text/javascript; charset=utf-8", b"// solution.glb\n".to_vec()),
        Route::Glb => match live.and_then(|l| l.glb()) {
            Some((m, glb)) => respond_with(request, 200, "model/gltf-binary", glb.to_vec(), Some(m)),
            None => respond_with(request, 200, "model/gltf-binary", content.glb.to_vec(), Some(0)),
        },
        Route::Status => match live {
            Some(l) => respond(request, 200, "application/json", status_json(&l.status()).into_bytes()),
            None => not_found(request),
        },
        Route::Colors => match live {
            Some(l) => respond(request, 200, "application/octet-stream", l.colors().to_vec()),
            None => not_found(request),
        },
        Route::Events => match live {
            Some(l) => events(request, l),
            None => not_found(request),
        },
    }
}

fn status_json(s: &LiveStatus) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "{}".into())
}

/// Streams Server-Sent Events: the current status at once, then each newer
/// one (a comment every 15 s keeps idle connections open), until the client
/// disconnects.
fn events(request: tiny_http::Request, live: &LiveState) {
    let mut w = request.into_writer();
    let head =
        "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n";
    if w.write_all(head.as_bytes()).and_then(|_| w.flush()).is_err() {
        return;
    }
    let mut seen = u64::MAX;
    loop {
        let s = if seen == u64::MAX { live.status() } else { live.wait_newer(seen, Duration::from_secs(15)) };
        let msg = if s.generation == seen {
            ": keep-alive\n\n".to_string()
        } else {
            format!("data: {}\n\n", status_json(&s))
        };
        seen = s.generation;
        if w.write_all(msg.as_bytes()).and_then(|_| w.flush()).is_err() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_exact_names_route() {
        assert_eq!(route("/"), Some(Route::Index));
        assert_eq!(route("/colors.bin?gen=3"), Some(Route::Colors));
        for bad in [
            "/../Cargo.toml",
            "/%2e%2e/Cargo.toml",
            "/..%2fCargo.toml",
            "/viewer.js/../../etc/passwd",
            "//etc/passwd",
            "/index.html%00",
            "/./index.html",
            "/web/index.html",
            "",
        ] {
            assert_eq!(route(bad), None, "{bad}");
        }
    }
}
