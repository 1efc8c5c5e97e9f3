//! What the benches share: the paper case (the built-in scenario `paper-case`: 5000 m, 500 km/h, the
//! default parameters, 10 kHz) as a closed loop that can be stepped one tick at a time and restarts from its
//! trim when its 3 s run is over, so that every timed tick is a tick of that run; the loop that times one
//! side of it ([`time_one_side`]); and criterion's settings,
//! short enough that `cargo bench -p supervisor` stays under about two minutes.

#![allow(dead_code)]

use std::hint::black_box;
use std::time::{Duration, Instant};

use control_proc::side::{commands_payload, sensor_input_from_payload};
use criterion::Criterion;
use plant_proc::side::{command_from_payload, sensors_payload, Command};
use supervisor::studies::scenarios::{load, Loaded};
use supervisor::studies::sim::{
    resolve_timing, InProcess, RunTiming, CONTROL_OFFSET, PLANT_OFFSET, ROW_LEN,
};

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

/// The side whose step [`time_one_side`] times.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Plant,
    Control,
}

/// `iters` ticks of the paper case's closed loop as `eha sim` runs it (the controller answers y_k, the plant
/// steps with the command of the tick before), timing only `side`'s step (an `Instant` pair around it, about
/// 40 ns of the figure); restarts from the trim when the run is over, untimed.
pub fn time_one_side(iters: u64, side: Side) -> Duration {
    let mut p = PaperCase::new();
    let mut applied: Option<Command> = None;
    let mut timed = Duration::ZERO;
    for _ in 0..iters {
        if p.restart_if_over() {
            applied = None;
        }
        let k = p.k;
        let s = &mut p.sim;
        let y = sensors_payload(&s.plant.sample(), k, 0, 0, &s.plant);
        let input = sensor_input_from_payload(&y, s.ctrl.atmospheric_pa());
        let t = Instant::now();
        let u = s.ctrl.step(k, black_box(&input));
        if side == Side::Control {
            timed += t.elapsed();
        }
        let t = Instant::now();
        s.plant.step(
            k,
            black_box(applied.as_ref()),
            &mut p.row[PLANT_OFFSET..CONTROL_OFFSET],
        );
        if side == Side::Plant {
            timed += t.elapsed();
        }
        applied = Some(command_from_payload(&commands_payload(&u, 0, 0)));
        p.k += 1;
    }
    black_box(&p.row);
    timed
}
