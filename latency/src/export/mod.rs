//! File formats for latency histograms (docs/DESIGN.md section 5), each with a reader for round trips:
//!
//! - [`percentiles`]: HdrHistogram's `outputPercentileDistribution` text, in microseconds;
//! - [`interval_log`]: HdrHistogram interval logs (compressed V2), one tagged line per interval;
//! - [`cyclictest`]: the `cyclictest --histfile` histogram (1 us bins, a column per thread).
//!
//! Writers return `io::Result` and allocate per output line or per interval, never per recorded
//! value.

pub mod cyclictest;
pub mod interval_log;
mod javafmt;
pub mod percentiles;

pub use cyclictest::{
    parse_cyclictest_hist, write_cyclictest_hist, CyclictestHist, CyclictestParseError,
};
pub use interval_log::{read_interval_log, IntervalLogError, IntervalLogWriter, LoggedInterval};
pub use percentiles::{
    parse_percentile_distribution, parse_percentiles, write_percentile_distribution,
    write_percentiles, PercentileDistribution, PercentileFooter, PercentileParseError,
    PercentileRow,
};
