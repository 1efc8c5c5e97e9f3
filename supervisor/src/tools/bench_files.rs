//! The files every benchmark part writes: HdrHistogram percentile files, one interval log with an interval
//! per slice (tagged), a cyclictest-format histogram with a column per loop, and two SVG plots: the
//! percentile distribution (HdrHistogram's plot, log scale of 1/(1 - percentile)) and the latency histogram
//! with a log count axis (as OSADL draws cyclictest's).

use std::io::Write as _;
use std::path::Path;
use std::time::{Duration, SystemTime};

use latency::export::interval_log::IntervalLogWriter;
use latency::hist::LatencyHist;

use crate::error::CliError;
use crate::outputs::plots;

/// One slice of a benchmark's rotation, for the interval log.
pub struct LoggedSlice<'a> {
    pub tag: &'a str,
    /// From the start of the measurement.
    pub start: Duration,
    pub length: Duration,
    pub hist: &'a LatencyHist,
}

/// Writes `<name>.percentiles.txt` for each of `percentiles`, `latency.hlog` (the slices, after a comment),
/// `histogram.txt` (the `columns`, in order, 1 us bins up to `max_us`; overflows counted beyond),
/// `percentiles.svg` (every histogram of `percentiles`) and `histogram.svg` (the `columns`), plots titled
/// `title`.
#[allow(clippy::too_many_arguments)]
pub fn write_bench_files(
    out: &Path,
    title: &str,
    percentiles: &[(String, &LatencyHist)],
    start_wall: SystemTime,
    comment: &str,
    slices: &[LoggedSlice<'_>],
    columns: &[(String, &LatencyHist)],
    max_us: usize,
) -> Result<(), CliError> {
    let io = |p: &Path, e: std::io::Error| CliError::infra(format!("{}: {e}", p.display()));
    for (name, hist) in percentiles {
        let p = out.join(format!("{name}.percentiles.txt"));
        let mut f = std::io::BufWriter::new(std::fs::File::create(&p).map_err(|e| io(&p, e))?);
        latency::export::percentiles::write_percentiles(hist, &mut f).map_err(|e| io(&p, e))?;
        f.flush().map_err(|e| io(&p, e))?;
    }
    let p = out.join("latency.hlog");
    let f = std::io::BufWriter::new(std::fs::File::create(&p).map_err(|e| io(&p, e))?);
    let mut log = IntervalLogWriter::new(f, start_wall).map_err(|e| io(&p, e))?;
    log.write_comment(comment).map_err(|e| io(&p, e))?;
    for s in slices {
        log.write_interval(s.tag, s.start, s.length, s.hist)
            .map_err(|e| io(&p, e))?;
    }
    log.flush().map_err(|e| io(&p, e))?;
    let p = out.join("histogram.txt");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&p).map_err(|e| io(&p, e))?);
    let cols: Vec<&LatencyHist> = columns.iter().map(|c| c.1).collect();
    latency::export::cyclictest::write_cyclictest_hist(&cols, max_us, &mut f)
        .map_err(|e| io(&p, e))?;
    f.flush().map_err(|e| io(&p, e))?;
    let pct_refs: Vec<(&str, &LatencyHist)> =
        percentiles.iter().map(|(n, h)| (n.as_str(), *h)).collect();
    plots::plot_latency_percentiles(
        &out.join("percentiles.svg"),
        &format!("{title}: latency by percentile"),
        &pct_refs,
    )?;
    let col_refs: Vec<(&str, &LatencyHist)> =
        columns.iter().map(|(n, h)| (n.as_str(), *h)).collect();
    plots::plot_latency_histogram(
        &out.join("histogram.svg"),
        &format!("{title}: latency histogram (log count)"),
        &col_refs,
    )
}
