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

use criterion::{criterion_group, criterion_main, Criterion};

fn bench(c: &mut Criterion) {
    c.bench_function("control_side_step", |b| {
        b.iter_custom(|iters| common::time_one_side(iters, common::Side::Control))
    });
}

criterion_group! {
    name = benches;
    config = common::criterion();
    targets = bench
}
criterion_main!(benches);
