//! What the benches share: the paper case (the built-in scenario `paper-case`: 5000 m, 500 km/h, the
//! default parameters, 10 kHz) as a closed loop that can be stepped one tick at a time and restarts from its
//! trim when its 3 s run is over, so that every timed tick is a tick of that run; and criterion's settings,
//! short enough that `cargo bench -p supervisor` stays under about two minutes.

#![allow(dead_code)]

use std::time::Duration;

use criterion::Criterion;
use supervisor::studies::scenarios::{load, Loaded};
use supervisor::studies::sim::{resolve_timing, InProcess, RunTiming, ROW_LEN};

/// Criterion's settings for these benches: 1 s of warm-up, 3 s of measurement, 30 samples.
pub fn criterion() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .sample_size(30)
}

/// The paper case in process, at its tick `k`.
pub struct PaperCase {
    pub loaded: Loaded,
    pub timing: RunTiming,
    pub sim: InProcess,
    pub row: [f64; ROW_LEN],
    pub k: u64,
}

impl PaperCase {
    /// The built-in scenario `paper-case` with the default parameters, at tick 0 (trimmed).
    pub fn new() -> PaperCase {
        let mut loaded = load(Some("paper-case")).expect("the built-in paper case");
        let timing = resolve_timing(&mut loaded).expect("its timing");
        let sim = InProcess::new(&loaded, &timing).expect("its plant and controller");
        PaperCase {
            loaded,
            timing,
            sim,
            row: [0.0; ROW_LEN],
            k: 0,
        }
    }

    /// Back to tick 0 when the run is over (not timed by the benches: they call it between ticks). Returns
    /// whether it restarted.
    pub fn restart_if_over(&mut self) -> bool {
        if self.k < self.timing.ticks {
            return false;
        }
        self.sim = InProcess::new(&self.loaded, &self.timing).expect("its plant and controller");
        self.k = 0;
        true
    }

    /// One whole tick of the run (`InProcess::step`): its row is in `self.row`.
    #[inline]
    pub fn step(&mut self) {
        self.sim.step(self.timing.period_ns, &mut self.row);
        self.k += 1;
    }
}
