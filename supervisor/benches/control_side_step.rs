//! Cost of one controller tick (docs/DESIGN.md section 8): `ControlSide::step`, the controller's answer u_k
//! to the sensors y_k (monitors, the position, speed and current loops at their rates, SVPWM), in the
//! paper case (built-in `paper-case`, default parameters). `cargo bench -p supervisor --bench
//! control_side_step`.
//!
//! One iteration is one controller tick. The closed loop runs as in `eha sim` (the plant steps with the
//! previous command); only the controller's step is timed (an `Instant` pair around it, about 40 ns of the
//! figure). The outer loop runs every 10th tick, so the figure is the mean over the rate groups. The run
//! restarts from its trim every 3 s of simulated time, untimed.

mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use control_proc::side::{commands_payload, sensor_input_from_payload};
use criterion::{criterion_group, criterion_main, Criterion};
use plant_proc::side::{command_from_payload, sensors_payload, Command};
use supervisor::studies::sim::{CONTROL_OFFSET, PLANT_OFFSET};

fn bench(c: &mut Criterion) {
    c.bench_function("control_side_step", |b| {
        b.iter_custom(|iters| {
            let mut p = common::PaperCase::new();
            let mut applied: Option<Command> = None;
            let mut in_ctrl = Duration::ZERO;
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
                in_ctrl += t.elapsed();
                s.plant.step(
                    k,
                    applied.as_ref(),
                    &mut p.row[PLANT_OFFSET..CONTROL_OFFSET],
                );
                applied = Some(command_from_payload(&commands_payload(&u, 0, 0)));
                p.k += 1;
            }
            black_box(&p.row);
            in_ctrl
        })
    });
}

criterion_group! {
    name = benches;
    config = common::criterion();
    targets = bench
}
criterion_main!(benches);
