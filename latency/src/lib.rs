//! Loop-latency measurement for the EHA emulator (docs/DESIGN.md sections 5 and 8).
//!
//! - [`hist::LatencyHist`]: a preallocated HdrHistogram of nanoseconds. Recording never allocates,
//!   outliers are never dropped (values above the range are clamped and counted) and missed periods
//!   are counted explicitly (cyclictest silently skips them; we do not).
//! - [`Summary`]: min, p50 .. p99.99, max, missed periods and count; printed max and p99.9 first.
//! - [`record`]: the per-cycle timing record (release, wake, end) and a fixed-capacity ring of them.
//! - [`alloc`]: a counting global allocator, to prove that a loop allocates nothing.
//! - [`export`]: the HdrHistogram percentile-distribution text, the HdrHistogram interval log
//!   (compressed V2) and the `cyclictest --histfile` histogram, each with a reader for round trips.
//! - [`baseline`]: the bare `clock_nanosleep` loop (cyclictest's method) and the two clock calls
//!   the executor's monotonic clock shares with it.

pub mod alloc;
pub mod baseline;
pub mod export;
pub mod hist;
pub mod record;
pub mod summary;

pub use hist::LatencyHist;
pub use summary::Summary;
