//! The signal trace of a run (docs/DESIGN.md sections 2 and 5): a [`TraceSchema`] of named columns
//! ([`schema`], documented in [`dictionary`]) and a [`TraceWriter`] ([`writer`]) that takes one row of `f64`
//! per tick and ([`sink`])
//!
//! - feeds **every** row to the trace hash ([`super::hash`], wall-clock columns left out);
//! - writes `trace.csv` decimated (row `k` is written when `k % decimate == 0`, so one row per tick from tick
//!   0 gives ticks 0, N, 2N, ...; `decimate = 1` writes every tick), formatted as [`csv_format`] says, and
//!   next to it its column dictionary `trace.columns.json`;
//! - keeps a decimated in-memory copy ([`TraceData`], [`memory`]) for plots and metrics, bounded by
//!   [`TraceOptions::max_memory_rows`] (the CSV and the records are never thinned);
//! - optionally writes the full-rate binary records (`records.bin`, [`super::records`]) for replay's
//!   first-divergence search.
//!
//! [`read_trace_csv`] ([`reader`]) reads a `trace.csv` back to the recorded values.

pub mod csv_format;
pub mod dictionary;
pub mod memory;
pub mod reader;
pub mod schema;
mod sink;
pub mod writer;

pub use dictionary::trace_schema;
pub use memory::TraceData;
pub use reader::read_trace_csv;
pub use schema::{tick_time_s, Column, TraceSchema};
pub use writer::{TraceFiles, TraceOptions, TraceOutcome, TraceWriter};
