//! Cost of one plant tick (docs/DESIGN.md section 8): `PlantSide::step`, the plant advancing one 100 us
//! period (its RK4 substeps, sensors, faults and watchdog, its part of the trace row) under the command
//! the controller gave the tick before, in the paper case (built-in `paper-case`, default parameters).
//! `cargo bench -p supervisor --bench plant_side_step`.
//!
//! One iteration is one plant tick. The closed loop runs as in `eha sim` (the controller answers every
//! tick); only the plant's step is timed (an `Instant` pair around it, about 40 ns of the figure). The run
//! restarts from its trim every 3 s of simulated time, untimed.

mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use control_proc::side::{commands_payload, sensor_input_from_payload};
use criterion::{criterion_group, criterion_main, Criterion};
use plant_proc::side::{command_from_payload, sensors_payload, Command};
use supervisor::studies::sim::{CONTROL_OFFSET, PLANT_OFFSET};

fn bench(c: &mut Criterion) {
    c.bench_function("plant_side_step", |b| {
        b.iter_custom(|iters| {
            let mut p = common::PaperCase::new();
            let mut applied: Option<Command> = None;
            let mut in_plant = Duration::ZERO;
            for _ in 0..iters {
                if p.restart_if_over() {
                    applied = None;
                }
                let k = p.k;
                let s = &mut p.sim;
                let y = sensors_payload(&s.plant.sample(), k, 0, 0, &s.plant);
                let input = sensor_input_from_payload(&y, s.ctrl.atmospheric_pa());
                let u = s.ctrl.step(k, &input);
                let t = Instant::now();
                s.plant.step(
                    k,
                    black_box(applied.as_ref()),
                    &mut p.row[PLANT_OFFSET..CONTROL_OFFSET],
                );
                in_plant += t.elapsed();
                applied = Some(command_from_payload(&commands_payload(&u, 0, 0)));
                p.k += 1;
            }
            black_box(&p.row);
            in_plant
        })
    });
}

criterion_group! {
    name = benches;
    config = common::criterion();
    targets = bench
}
criterion_main!(benches);
