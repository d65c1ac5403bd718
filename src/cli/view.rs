//! `eclat view`, and the lit-mesh outputs shared by `radiosity` and
//! `export`: `--glb`, `--html`, `--serve` (with `--port`, `--bind`).

use super::Failure;
use clap::Args;
use eclat::radiosity::glb::{glb_bytes, read_lit_gltf};
use eclat::radiosity::lit_mesh::LitMesh;
use eclat::viewer::html::write_html;
use eclat::viewer::server::{start, ViewerContent, ViewerServer};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Where the lit mesh goes: files and/or the browser viewer.
#[derive(Args, Debug, Clone)]
pub struct LitArgs {
    /// Write the lit mesh as glTF 2.0 binary (COLOR_0 = linear radiance).
    #[arg(long)]
    pub glb: Option<PathBuf>,
    /// Write the browser viewer with the solution into this folder (opens from disk).
    #[arg(long, value_name = "DIR")]
    pub html: Option<PathBuf>,
    /// Serve the browser viewer while the solver runs (live progressive refinement), then keep serving.
    #[arg(long)]
    pub serve: bool,
    /// Port of the viewer server (0: any free port).
    #[arg(long, default_value_t = 8000)]
    pub port: u16,
    /// Address the viewer server binds (loopback by default; e.g. 0.0.0.0 to share it on the network).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: String,
}

impl LitArgs {
    /// The `ADDR:PORT` to listen on.
    pub fn addr(&self) -> String {
        if self.bind.contains(':') && !self.bind.starts_with('[') {
            format!("[{}]:{}", self.bind, self.port)
        } else {
            format!("{}:{}", self.bind, self.port)
        }
    }

    /// Writes `--glb` and `--html` outputs of `lit`.
    pub fn write(&self, lit: &LitMesh) -> Result<(), Failure> {
        if self.glb.is_none() && self.html.is_none() {
            return Ok(());
        }
        let bytes = glb_bytes(lit).map_err(|e| Failure::runtime(format!("cannot encode glTF: {e}")))?;
        if let Some(p) = &self.glb {
            eclat::radiosity::export::write_bytes(p, &bytes).map_err(|e| Failure::runtime(e.to_string()))?;
            eprintln!("lit mesh (glTF): {}", p.display());
        }
        if let Some(d) = &self.html {
            write_html(d, &bytes).map_err(|e| Failure::runtime(e.to_string()))?;
            eprintln!("viewer: {}", d.join("index.html").display());
        }
        Ok(())
    }
}

/// Starts the viewer server, printing its URL (the line tests look for).
pub fn serve(addr: &str, content: ViewerContent) -> Result<ViewerServer, Failure> {
    let server = start(addr, content).map_err(Failure::runtime)?;
    eprintln!("viewer: serving {} (Ctrl-C to stop)", server.url());
    Ok(server)
}

/// Arguments of `eclat view`.
#[derive(Args, Debug)]
pub struct ViewArgs {
    /// A solution written by `eclat radiosity --glb` (.glb), or a scene to solve (live) and show.
    pub input: String,
    /// Target number of elements when solving a scene.
    #[arg(long)]
    pub elements: Option<usize>,
    /// Port of the viewer server (0: any free port).
    #[arg(long, default_value_t = 8000)]
    pub port: u16,
    /// Address to bind (loopback by default).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: String,
}

/// Runs `eclat view`.
pub fn run(a: ViewArgs) -> Result<(), Failure> {
    let path = Path::new(&a.input);
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let lit_args = LitArgs { glb: None, html: None, serve: true, port: a.port, bind: a.bind.clone() };
    if ext == "glb" || ext == "gltf" {
        let lit = match read_lit_gltf(path) {
            Ok(Some(lit)) => lit,
            Ok(None) => {
                return Err(Failure::input(format!(
                    "{}: not a baked radiosity solution (no COLOR_0 with an unlit material); solve it with `eclat view` on a scene",
                    a.input
                )))
            }
            Err(e) => return Err(Failure::input(e)),
        };
        let glb = glb_bytes(&lit).map_err(|e| Failure::input(format!("{}: {e}", a.input)))?;
        let server = serve(&lit_args.addr(), ViewerContent { glb: Arc::new(glb), live: None })?;
        server.wait();
        return Ok(());
    }
    // A scene: solve it with the default settings and follow it live.
    let mut argv = vec!["radiosity".to_string(), a.input.clone(), "--no-image".into(), "-q".into()];
    argv.extend(["--serve".into(), "--port".into(), a.port.to_string(), "--bind".into(), a.bind.clone()]);
    if let Some(n) = a.elements {
        argv.extend(["--elements".into(), n.to_string()]);
    }
    #[derive(clap::Parser)]
    struct Wrapper {
        #[command(flatten)]
        radiosity: super::radiosity::RadiosityArgs,
    }
    let w = <Wrapper as clap::Parser>::try_parse_from(argv).map_err(|e| Failure::input(e.to_string()))?;
    super::radiosity::run(w.radiosity)
}
