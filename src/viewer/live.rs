//! Live state of a running solve, shared between the solver's observer
//! (which publishes) and the viewer server (which streams it).

use crate::spectrum::Rgb;
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

/// What the page shows about the solve (sent as JSON over Server-Sent Events).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct LiveStatus {
    /// Increases with every published update.
    pub generation: u64,
    /// Solver iteration (shot) of the update.
    pub iteration: usize,
    /// Unshot (residual) power relative to the emitted power (`null` for
    /// hierarchical radiosity, which has no such measure).
    pub unshot: Option<f64>,
    /// Seconds since the solve started.
    pub elapsed: f64,
    /// True once the solve has finished.
    pub done: bool,
    /// What is happening: "computing form factors", "solving" or "solved".
    pub phase: String,
    /// Solver name.
    pub solver: String,
    /// Number of elements.
    pub elements: usize,
    /// Mesh generation: 0 for the mesh the server started with, then one
    /// more for every new mesh (hierarchical refinement passes); the page
    /// reloads `solution.glb` when it changes.
    pub mesh: u64,
}

/// The latest update: status plus colours (`colors.bin`: little-endian f32
/// RGB of every vertex, then of every triangle).
#[derive(Default)]
struct Latest {
    status: LiveStatus,
    colors: Arc<Vec<u8>>,
    /// The current mesh as GLB, once it differs from the server's initial one.
    glb: Option<Arc<Vec<u8>>>,
}

/// Shared, thread-safe live state.
#[derive(Default)]
pub struct LiveState {
    latest: Mutex<Latest>,
    changed: Condvar,
}

impl LiveState {
    /// A state for `solver` on `elements` elements, with initial colours.
    pub fn new(solver: &str, elements: usize, vertex: &[Rgb], triangle: &[Rgb]) -> LiveState {
        let status = LiveStatus {
            solver: solver.to_string(),
            elements,
            phase: "computing form factors".into(),
            ..Default::default()
        };
        LiveState {
            latest: Mutex::new(Latest { status, colors: Arc::new(encode(vertex, triangle)), glb: None }),
            changed: Condvar::new(),
        }
    }

    /// Publishes an update and wakes every waiting stream.
    pub fn publish(
        &self,
        iteration: usize,
        unshot: Option<f64>,
        elapsed: f64,
        done: bool,
        vertex: &[Rgb],
        triangle: &[Rgb],
    ) {
        self.update(iteration, unshot, elapsed, done, vertex, triangle, None);
    }

    /// Publishes a new mesh (`glb`, with `elements` elements) and its colours.
    #[allow(clippy::too_many_arguments)]
    pub fn publish_mesh(
        &self,
        glb: Vec<u8>,
        elements: usize,
        iteration: usize,
        elapsed: f64,
        done: bool,
        vertex: &[Rgb],
        triangle: &[Rgb],
    ) {
        self.update(iteration, None, elapsed, done, vertex, triangle, Some((glb, elements)));
    }

    #[allow(clippy::too_many_arguments)]
    fn update(
        &self,
        iteration: usize,
        unshot: Option<f64>,
        elapsed: f64,
        done: bool,
        vertex: &[Rgb],
        triangle: &[Rgb],
        mesh: Option<(Vec<u8>, usize)>,
    ) {
        let colors = Arc::new(encode(vertex, triangle));
        let mut l = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((glb, elements)) = mesh {
            l.glb = Some(Arc::new(glb));
            l.status.mesh += 1;
            l.status.elements = elements;
        }
        let s = &mut l.status;
        s.generation += 1;
        s.iteration = iteration;
        s.unshot = unshot;
        s.elapsed = elapsed;
        s.done = done;
        s.phase = if done { "solved" } else { "solving" }.into();
        l.colors = colors;
        self.changed.notify_all();
    }

    /// The current mesh and its generation, once it differs from the initial one.
    pub fn glb(&self) -> Option<(u64, Arc<Vec<u8>>)> {
        let l = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        l.glb.clone().map(|g| (l.status.mesh, g))
    }

    /// The current status.
    pub fn status(&self) -> LiveStatus {
        self.latest.lock().unwrap_or_else(|e| e.into_inner()).status.clone()
    }

    /// The current colours.
    pub fn colors(&self) -> Arc<Vec<u8>> {
        self.latest.lock().unwrap_or_else(|e| e.into_inner()).colors.clone()
    }

    /// Waits until the generation exceeds `seen` or `timeout` passes; returns the status then.
    pub fn wait_newer(&self, seen: u64, timeout: Duration) -> LiveStatus {
        let l = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        let (l, _) = self
            .changed
            .wait_timeout_while(l, timeout, |l| l.status.generation <= seen)
            .unwrap_or_else(|e| e.into_inner());
        l.status.clone()
    }
}

/// Little-endian f32 RGB triples of `vertex` then `triangle`.
fn encode(vertex: &[Rgb], triangle: &[Rgb]) -> Vec<u8> {
    vertex.iter().chain(triangle).flat_map(|c| c.to_array()).flat_map(f32::to_le_bytes).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn publish_wakes_and_encodes() {
        let s = Arc::new(LiveState::new("progressive", 2, &[Rgb::ONE], &[Rgb::ZERO]));
        assert_eq!(s.colors().len(), 24);
        let t = {
            let s = s.clone();
            std::thread::spawn(move || s.wait_newer(0, Duration::from_secs(10)))
        };
        s.publish(5, Some(0.5), 1.0, false, &[Rgb::splat(2.0)], &[Rgb::ONE]);
        let st = t.join().unwrap();
        assert_eq!((st.generation, st.iteration), (1, 5));
        assert_eq!(&s.colors()[0..4], &2.0f32.to_le_bytes());
        assert_eq!(s.wait_newer(1, Duration::from_millis(10)).generation, 1);
        assert!(s.glb().is_none());
        s.publish_mesh(vec![1, 2, 3], 7, 6, 2.0, true, &[Rgb::ONE], &[]);
        let st = s.status();
        assert_eq!((st.mesh, st.elements, st.unshot, st.phase.as_str()), (1, 7, None, "solved"));
        assert_eq!(s.glb().unwrap(), (1, Arc::new(vec![1, 2, 3])));
    }
}
