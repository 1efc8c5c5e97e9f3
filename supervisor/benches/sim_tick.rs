//! Cost of one end-to-end in-process tick (docs/DESIGN.md section 8): `InProcess::step` (sensors, the
//! controller's answer through the channels' payloads, the plant's period, the trace row) and, in the
//! recorded variants, the recording of that row as `eha campaign run` records an entry (hash and the
//! full-rate in-memory copy, no files), in the paper case (built-in `paper-case`, default parameters).
//! `cargo bench -p supervisor --bench sim_tick`.
//!
//! One iteration is one tick; the run restarts from its trim every 3 s of simulated time (30 000 ticks).
//!
//! - `sim_tick/step`: the tick alone;
//! - `sim_tick/recorded_inline`: the tick and `TraceWriter::push` on the same thread, the writer's
//!   `finish` amortised over the run's ticks (a campaign whose workers fill the CPUs);
//! - `sim_tick/recorded_threaded`: the same with the recorder on its own thread (`eha sim`, or a campaign
//!   with CPUs to spare): the figure is the simulating thread's wall-clock time per tick, the recorder's
//!   work on the other CPU is not in it unless it falls behind.
//!
//! The timer runs around whole runs (tick 0 to the end and `finish`); building the plant and controller
//! at each restart is not timed.

mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use supervisor::outputs::trace::{TraceFiles, TraceOptions, TraceWriter};
use supervisor::studies::sim::trace_schema;

/// `iters` ticks, recorded as a campaign entry records them when `recorder` is `Some(threaded)`.
fn ticks(iters: u64, recorder: Option<bool>) -> Duration {
    let mut p = common::PaperCase::new();
    let schema = trace_schema().expect("the run's trace schema");
    let (run_ticks, period_ns) = (p.timing.ticks, p.timing.period_ns);
    let opts = |threaded| TraceOptions {
        decimate: 10,
        memory_decimate: 1,
        expected_rows: run_ticks,
        tick_period_ns: Some(period_ns),
        threaded,
        ..TraceOptions::default()
    };
    let writer = |threaded| {
        TraceWriter::create(schema.clone(), &TraceFiles::none(), &opts(threaded)).expect("writer")
    };
    let mut w = recorder.map(writer);
    let mut total = Duration::ZERO;
    let mut t = Instant::now();
    for _ in 0..iters {
        if p.k == p.timing.ticks {
            if let Some(w) = w.take() {
                black_box(w.finish().expect("finish"));
            }
            total += t.elapsed();
            p.restart_if_over();
            w = recorder.map(writer);
            t = Instant::now();
        }
        p.step();
        if let Some(w) = &mut w {
            w.push(&p.row).expect("push");
        }
    }
    if let Some(w) = w.take() {
        black_box(w.finish().expect("finish"));
    }
    black_box(&p.row);
    total + t.elapsed()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim_tick");
    g.bench_function("step", |b| b.iter_custom(|n| ticks(n, None)));
    g.bench_function("recorded_inline", |b| {
        b.iter_custom(|n| ticks(n, Some(false)))
    });
    g.bench_function("recorded_threaded", |b| {
        b.iter_custom(|n| ticks(n, Some(true)))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = common::criterion();
    targets = bench
}
criterion_main!(benches);
