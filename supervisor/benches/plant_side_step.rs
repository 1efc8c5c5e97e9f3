//! Cost of one plant tick (docs/DESIGN.md section 8): `PlantSide::step`, the plant advancing one 100 us
//! period (its RK4 substeps, sensors, faults and watchdog, its part of the trace row) under the command
//! the controller gave the tick before, in the paper case (built-in `paper-case`, default parameters).
//! `cargo bench -p supervisor --bench plant_side_step`.
//!
//! One iteration is one plant tick. The closed loop runs as in `eha sim` (the controller answers every
//! tick); only the plant's step is timed (an `Instant` pair around it, about 40 ns of the figure). The run
//! restarts from its trim every 3 s of simulated time, untimed.

mod common;

use criterion::{criterion_group, criterion_main, Criterion};

fn bench(c: &mut Criterion) {
    c.bench_function("plant_side_step", |b| {
        b.iter_custom(|iters| common::time_one_side(iters, common::Side::Plant))
    });
}

criterion_group! {
    name = benches;
    config = common::criterion();
    targets = bench
}
criterion_main!(benches);
