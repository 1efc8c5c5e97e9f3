//! Cost of recording and hashing one tick of the run's trace (68 columns) on the calling thread, against
//! the budget of docs/DESIGN.md section 8 (500 ns). `cargo bench -p supervisor --bench trace_record`.
//!
//! One iteration is one row: `TraceWriter::push`, with the writer's `create` and `finish` amortised over
//! the rows (each is timed and added in).
//!
//! - `record/hash`: hash and in-memory copy on the calling thread, no files (a campaign entry whose
//!   worker records inline);
//! - `record/inline`: the same with `trace.csv` at 1/10;
//! - `record/inline_records`: the same with `records.bin`;
//! - `record/threaded_records`: the default mode of `eha sim --records`, where the calling thread copies
//!   the row into a block and a recorder thread does the rest.
//!
//! Each push is timed on its own, between rounds of about 1.5 us of stand-in simulation work (the plant's
//! and controller's budgets), so that the threaded recorder is measured as a simulation sees it: it keeps
//! up, and the calling thread pays the copy. The files go to `/dev/null` (the formatting and the writes are
//! paid, the disk is not filled); the in-memory copy is bounded to 4096 rows.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};

use supervisor::outputs::trace::{
    tick_time_s, trace_schema, TraceFiles, TraceOptions, TraceWriter,
};

mod common;

const PERIOD_NS: u64 = 100_000;

/// Stand-in for a simulation step: a dependent chain of multiply-adds.
fn work(n: u32) -> f64 {
    let mut x = 1.000_000_1_f64;
    for _ in 0..n {
        x = black_box(x * 1.000_000_01 + 1e-9);
    }
    x
}

/// Work steps that take about 1.5 us on this machine.
fn calibrate() -> u32 {
    let t = Instant::now();
    black_box(work(1_000_000));
    (1_000_000.0 * 1500.0 / t.elapsed().as_nanos().max(1) as f64) as u32
}

/// Cheap to generate, yet full-length decimals as a simulation's values are.
fn fill(row: &mut [f64], k: u64) {
    row[0] = tick_time_s(k, PERIOD_NS);
    row[1] = k as f64;
    for (i, v) in row.iter_mut().enumerate().skip(2) {
        *v = 1e5 + (k * i as u64) as f64 * 1.234_567_8e-3;
    }
}

fn bench(c: &mut Criterion) {
    let schema = trace_schema().expect("the run's trace schema");
    let work_n = calibrate();
    let mut g = c.benchmark_group("record");
    for (name, threaded, csv, records) in [
        ("hash", false, false, false),
        ("inline", false, true, false),
        ("inline_records", false, true, true),
        ("threaded_records", true, true, true),
    ] {
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let t = Instant::now();
                let files = TraceFiles {
                    csv: csv.then(|| PathBuf::from("/dev/null")),
                    columns: None,
                    records: records.then(|| PathBuf::from("/dev/null")),
                };
                let opts = TraceOptions {
                    threaded,
                    max_memory_rows: 4096,
                    tick_period_ns: Some(PERIOD_NS),
                    ..TraceOptions::default()
                };
                let mut w = TraceWriter::create(schema.clone(), &files, &opts).expect("writer");
                let mut in_writer = t.elapsed();
                let mut row = vec![0.0_f64; schema.len()];
                for k in 0..iters {
                    fill(&mut row, k);
                    black_box(work(work_n));
                    let t = Instant::now();
                    w.push(black_box(&row)).expect("push");
                    in_writer += t.elapsed();
                }
                let t = Instant::now();
                black_box(w.finish().expect("finish"));
                in_writer + t.elapsed()
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = common::criterion();
    targets = bench
}
criterion_main!(benches);
