//! Progress of a long run on stderr: an `indicatif` bar when stderr is a
//! terminal, one line per step otherwise (a log, CI, a pipe), so that a log
//! never fills with carriage-return redraws. Shared by threads: steps may
//! come from several workers at once.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};

use indicatif::{ProgressBar, ProgressStyle};

/// A count of steps towards `total`, shown as it goes.
pub struct Progress {
    label: String,
    total: u64,
    done: AtomicU64,
    /// The bar, on a terminal.
    bar: Option<ProgressBar>,
}

impl Progress {
    pub fn new(label: &str, total: u64) -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = ProgressBar::new(total);
            let style = ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} {elapsed} {wide_msg}")
                .map(|s| s.progress_chars("#> "))
                .unwrap_or_else(|_| ProgressStyle::default_bar());
            bar.set_style(style);
            bar.set_prefix(label.to_string());
            bar
        });
        Progress { label: label.to_string(), total, done: AtomicU64::new(0), bar }
    }

    /// One step done; `message` says what it was.
    pub fn step(&self, message: &str) {
        let n = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        match &self.bar {
            Some(bar) => {
                bar.set_message(message.to_string());
                bar.inc(1);
            }
            None => eprintln!("{} [{n}/{}] {message}", self.label, self.total),
        }
    }

    /// Clears the bar (the lines stay).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
