//! A full Gauss–Seidel sweep split over threads, for large solves.
//!
//! The sweep order is cut into `parts` contiguous pieces. Each thread backs
//! up the states of its piece, in order, in its own copy of the values, and
//! reads the other pieces as they were when the sweep began: Gauss–Seidel
//! within a piece, Jacobi between pieces. The pieces' values are then merged.
//! The result depends only on `parts`, never on timing, and converges to the
//! same fixed point as the serial sweep (a few more sweeps, each shorter).

use super::policy::full_sweep;
use super::Mdp;

/// Sweeps shorter than this are not split: a thread would cost more than it saves.
pub const MIN_SPLIT_STATES: usize = 20_000;

/// Reusable per-thread copies of the values.
#[derive(Debug, Default)]
pub struct SplitSweep {
    copies: Vec<Vec<f64>>,
}

impl SplitSweep {
    /// One full sweep of `sweep` over `parts` threads (the caller's thread
    /// takes the first piece); the largest change.
    pub fn run(&mut self, mdp: &Mdp, sweep: &[u32], values: &mut [f64], f: f64, parts: usize) -> f64 {
        if parts <= 1 || sweep.len() < MIN_SPLIT_STATES {
            return full_sweep(mdp, sweep, values, f);
        }
        let pieces: Vec<&[u32]> = sweep.chunks(sweep.len().div_ceil(parts)).collect();
        self.copies.resize_with(pieces.len() - 1, Vec::new);
        for copy in &mut self.copies {
            copy.clear();
            copy.extend_from_slice(values);
        }
        let delta = std::thread::scope(|scope| {
            let others: Vec<_> = pieces[1..]
                .iter()
                .zip(self.copies.iter_mut())
                .map(|(&piece, copy)| scope.spawn(move || full_sweep(mdp, piece, copy, f)))
                .collect();
            let first = full_sweep(mdp, pieces[0], values, f);
            others.into_iter().map(|h| h.join().expect("a sweep thread panicked")).fold(first, f64::max)
        });
        for (piece, copy) in pieces[1..].iter().zip(&self.copies) {
            for &s in *piece {
                values[s as usize] = copy[s as usize];
            }
        }
        delta
    }
}

/// The number of threads a solve uses when configured with `threads` (0: one per available core).
/// The core count is looked up once (it reads cgroup files) and kept: decisions ask at every state change.
pub fn solve_threads(threads: usize) -> usize {
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    match threads {
        0 => *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        n => n,
    }
}
