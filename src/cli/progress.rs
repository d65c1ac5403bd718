//! Progress bar on stderr (only when it is a terminal).

use eclat::render::Progress;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

/// An `indicatif` bar with ETA, hidden when stderr is not a terminal.
pub struct Bar(ProgressBar);

impl Bar {
    /// A bar over `total` rows.
    pub fn new(total: u64, quiet: bool) -> Bar {
        if quiet || !std::io::stderr().is_terminal() {
            return Bar(ProgressBar::hidden());
        }
        let pb = ProgressBar::new(total);
        let style =
            ProgressStyle::with_template("{spinner} [{elapsed_precise}] {wide_bar} {percent:>3}% rows, ETA {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar());
        pb.set_style(style);
        Bar(pb)
    }
    /// Removes the bar.
    pub fn finish(&self) {
        self.0.finish_and_clear();
    }
}

impl Progress for Bar {
    fn advance(&self, rows: u64) {
        self.0.inc(rows);
    }
}
