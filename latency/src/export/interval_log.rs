//! HdrHistogram interval logs, histograms compressed in the V2 deflate encoding: the format of
//! HdrHistogram's `HistogramLogWriter` (log format version 1.3), read by its
//! `HistogramLogProcessor` (Debian package libhdrhistogram-java).
//!
//! A log written by [`IntervalLogWriter`]:
//!
//! ```text
//! #[eha latency interval log: histogram values in ns, Interval_Max in ns]
//! #[Histogram log format version 1.3]
//! #[StartTime: 1700000000.000 (seconds since epoch), Tue Nov 14 22:13:20 UTC 2023]
//! #[BaseTime: 1700000000.000 (seconds since epoch)]
//! "StartTimestamp","Interval_Length","Interval_Max","Interval_Compressed_Histogram"
//! #[Counters: tag=bare missed=0 clamped=0]
//! Tag=bare,0.000,1.000,52543.000,HISTFAAAA...
//! ```
//!
//! Interval start times are seconds since BaseTime (= StartTime = the `start_time` given to
//! [`IntervalLogWriter::new`]). Each interval line carries a tag, so several loops can share one
//! log (select one with `HistogramLogProcessor -tag NAME`); an empty tag writes an untagged line
//! (what `HistogramLogProcessor` reads without `-tag`). Histogram values are nanoseconds: give
//! `HistogramLogProcessor` `-outputValueUnitRatio 1000` for microseconds (its default, 1e6,
//! prints milliseconds). The `#[Counters: ...]` comment before each interval carries the missed
//! periods and clamped samples that the histogram encoding has no room for; HdrHistogram's
//! readers skip it as a comment.

use std::io::{self, Write};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use base64::Engine as _;
use hdrhistogram::serialization::interval_log::{
    IntervalLogIterator, IntervalLogWriterBuilder, IntervalLogWriterError, LogEntry, Tag,
};
use hdrhistogram::serialization::{Deserializer, V2DeflateSerializer};
use hdrhistogram::Histogram;
use thiserror::Error;

use crate::hist::LatencyHist;

/// The legend line HdrHistogram writes before the first interval.
pub const LEGEND: &str =
    "\"StartTimestamp\",\"Interval_Length\",\"Interval_Max\",\"Interval_Compressed_Histogram\"";
/// HdrHistogram's log format version written in the header.
pub const LOG_FORMAT_VERSION: &str = "1.3";
const COUNTERS_PREFIX: &str = "#[Counters: ";

/// Writes an interval log to `W`. Writing an interval serialises and base64-encodes one
/// histogram (allocating per interval, never per recorded value).
pub struct IntervalLogWriter<W: Write> {
    out: W,
    serializer: V2DeflateSerializer,
}

impl<W: Write> IntervalLogWriter<W> {
    /// Writes the header: a comment line, the log format version, `#[StartTime: ...]` and
    /// `#[BaseTime: ...]` (both `start_time`) and the legend.
    pub fn new(mut out: W, start_time: SystemTime) -> io::Result<IntervalLogWriter<W>> {
        let since_epoch = start_time
            .duration_since(UNIX_EPOCH)
            .unwrap_or(Duration::ZERO);
        // Millisecond resolution, like HdrHistogram's writer.
        let ms = since_epoch.as_millis() as u64;
        let secs = ms as f64 / 1000.0;
        writeln!(
            out,
            "#[eha latency interval log: histogram values in ns, Interval_Max in ns]"
        )?;
        writeln!(out, "#[Histogram log format version {LOG_FORMAT_VERSION}]")?;
        writeln!(
            out,
            "#[StartTime: {secs:.3} (seconds since epoch), {}]",
            java_date_utc(ms / 1000)
        )?;
        writeln!(out, "#[BaseTime: {secs:.3} (seconds since epoch)]")?;
        writeln!(out, "{LEGEND}")?;
        Ok(IntervalLogWriter {
            out,
            serializer: V2DeflateSerializer::new(),
        })
    }

    /// Writes a comment; each line of `text` becomes one `#` line.
    pub fn write_comment(&mut self, text: &str) -> io::Result<()> {
        for l in text.split('\n') {
            writeln!(self.out, "#{l}")?;
        }
        Ok(())
    }

    /// Writes one interval of `hist`: its `#[Counters: ...]` comment and its histogram line.
    /// `start_offset` is measured from the log's start time. `tag` must not contain `,`, space,
    /// CR or LF (an `InvalidInput` error otherwise); an empty tag writes an untagged line.
    pub fn write_interval(
        &mut self,
        tag: &str,
        start_offset: Duration,
        length: Duration,
        hist: &LatencyHist,
    ) -> io::Result<()> {
        let tag_checked = check_tag(tag)?;
        writeln!(
            self.out,
            "{COUNTERS_PREFIX}tag={tag} missed={} clamped={}]",
            hist.missed(),
            hist.clamped()
        )?;
        self.write_line(tag_checked, start_offset, length, hist.histogram())
    }

    /// Writes one interval line for a bare histogram (no counters comment).
    pub fn write_histogram(
        &mut self,
        tag: &str,
        start_offset: Duration,
        length: Duration,
        h: &Histogram<u64>,
    ) -> io::Result<()> {
        let tag_checked = check_tag(tag)?;
        self.write_line(tag_checked, start_offset, length, h)
    }

    fn write_line(
        &mut self,
        tag: Option<Tag<'_>>,
        start_offset: Duration,
        length: Duration,
        h: &Histogram<u64>,
    ) -> io::Result<()> {
        // A builder with nothing configured writes no header lines: it only formats the line.
        let mut w =
            IntervalLogWriterBuilder::new().begin_log_with(&mut self.out, &mut self.serializer)?;
        w.write_histogram(h, start_offset, length, tag)
            .map_err(|e| match e {
                IntervalLogWriterError::IoError(e) => e,
                IntervalLogWriterError::SerializeError(e) => {
                    io::Error::other(format!("histogram serialisation failed: {e}"))
                }
            })
    }

    /// Flushes the underlying writer.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.out
    }
}

fn check_tag(tag: &str) -> io::Result<Option<Tag<'_>>> {
    if tag.is_empty() {
        return Ok(None);
    }
    Tag::new(tag).map(Some).ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("interval log tag {tag:?} contains ',', ' ', CR or LF"),
        )
    })
}

/// `java.util.Date.toString()` in UTC: `EEE MMM dd HH:mm:ss zzz yyyy`.
fn java_date_utc(unix_s: u64) -> String {
    const DAYS: [&str; 7] = ["Thu", "Fri", "Sat", "Sun", "Mon", "Tue", "Wed"];
    const MONTHS: [&str; 12] = [
        "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
    ];
    let days = unix_s / 86_400;
    let sod = unix_s % 86_400;
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{} {} {:02} {:02}:{:02}:{:02} UTC {}",
        DAYS[(days % 7) as usize],
        MONTHS[(m - 1) as usize],
        d,
        sod / 3600,
        sod % 3600 / 60,
        sod % 60,
        y
    )
}

/// Proleptic Gregorian (year, month 1..=12, day 1..=31) of a day count since 1970-01-01.
fn civil_from_days(z: i64) -> (i64, i64, i64) {
    // Eras of 400 years (146097 days) starting on March 1st, so the leap day ends each year.
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// One interval read back from a log.
#[derive(Debug, Clone)]
pub struct LoggedInterval {
    /// The line's tag; `None` for an untagged line.
    pub tag: Option<String>,
    /// Start, as written (seconds since BaseTime when the log has one, as ours do).
    pub start: Duration,
    /// Interval length.
    pub length: Duration,
    /// The `Interval_Max` column as written (ns for our logs).
    pub max_column: f64,
    /// The decoded histogram.
    pub histogram: Histogram<u64>,
    /// Missed periods from the preceding `#[Counters: ...]` comment (0 without one).
    pub missed: u64,
    /// Clamped samples from the preceding `#[Counters: ...]` comment (0 without one).
    pub clamped: u64,
}

/// Why an interval log did not read back. Lines are 1-based.
#[derive(Debug, Error)]
pub enum IntervalLogError {
    #[error("line {line}: not an interval log line: {text:?}")]
    Parse { line: usize, text: String },
    #[error("line {line}: histogram payload is not valid base64")]
    Base64 { line: usize },
    #[error("line {line}: histogram payload does not decode: {message}")]
    Deserialize { line: usize, message: String },
    #[error("line {line}: malformed counters comment {text:?}")]
    BadCounters { line: usize, text: String },
}

/// Reads every interval of an interval log (tag, start, length, histogram, counters).
pub fn read_interval_log(input: &[u8]) -> Result<Vec<LoggedInterval>, IntervalLogError> {
    let mut out = Vec::new();
    let mut pending: Option<(u64, u64)> = None;
    let mut deserializer = Deserializer::new();
    let mut line_buf = Vec::new();
    for (i, raw) in input.split_inclusive(|&b| b == b'\n').enumerate() {
        let line = i + 1;
        let text = || String::from_utf8_lossy(raw).trim_end().to_owned();
        if raw.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        if let Some(rest) = raw.strip_prefix(COUNTERS_PREFIX.as_bytes()) {
            pending = Some(
                parse_counters(rest)
                    .ok_or_else(|| IntervalLogError::BadCounters { line, text: text() })?,
            );
            continue;
        }
        // The crate's parser wants each line terminated by '\n'.
        line_buf.clear();
        line_buf.extend_from_slice(raw);
        if !line_buf.ends_with(b"\n") {
            line_buf.push(b'\n');
        }
        for entry in IntervalLogIterator::new(&line_buf) {
            let entry = entry.map_err(|_| IntervalLogError::Parse { line, text: text() })?;
            let LogEntry::Interval(h) = entry else {
                continue; // StartTime / BaseTime
            };
            let bytes = base64::engine::general_purpose::STANDARD
                .decode(h.encoded_histogram())
                .map_err(|_| IntervalLogError::Base64 { line })?;
            let histogram: Histogram<u64> = deserializer
                .deserialize(&mut io::Cursor::new(&bytes))
                .map_err(|e| IntervalLogError::Deserialize {
                    line,
                    message: e.to_string(),
                })?;
            let (missed, clamped) = pending.take().unwrap_or((0, 0));
            out.push(LoggedInterval {
                tag: h.tag().map(|t| t.as_str().to_owned()),
                start: h.start_timestamp(),
                length: h.duration(),
                max_column: h.max(),
                histogram,
                missed,
                clamped,
            });
        }
    }
    Ok(out)
}

/// `tag=NAME missed=N clamped=M]` -> (N, M).
fn parse_counters(rest: &[u8]) -> Option<(u64, u64)> {
    let s = std::str::from_utf8(rest)
        .ok()?
        .trim_end()
        .strip_suffix(']')?;
    let mut missed = None;
    let mut clamped = None;
    for kv in s.split(' ') {
        match kv.split_once('=')? {
            ("missed", v) => missed = Some(v.parse().ok()?),
            ("clamped", v) => clamped = Some(v.parse().ok()?),
            _ => {}
        }
    }
    Some((missed?, clamped?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn java_date_format() {
        assert_eq!(java_date_utc(0), "Thu Jan 01 00:00:00 UTC 1970");
        assert_eq!(java_date_utc(1_700_000_000), "Tue Nov 14 22:13:20 UTC 2023");
        // 2024-02-29 12:00:00 UTC, a leap day.
        assert_eq!(java_date_utc(1_709_208_000), "Thu Feb 29 12:00:00 UTC 2024");
    }

    #[test]
    fn header_has_start_and_base_time_and_legend() {
        let t = UNIX_EPOCH + Duration::from_millis(1_700_000_000_123);
        let w = IntervalLogWriter::new(Vec::new(), t).unwrap();
        let text = String::from_utf8(w.into_inner()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[1], "#[Histogram log format version 1.3]");
        assert_eq!(
            lines[2],
            "#[StartTime: 1700000000.123 (seconds since epoch), Tue Nov 14 22:13:20 UTC 2023]"
        );
        assert_eq!(
            lines[3],
            "#[BaseTime: 1700000000.123 (seconds since epoch)]"
        );
        assert_eq!(lines[4], LEGEND);
    }

    #[test]
    fn bad_tag_is_invalid_input() {
        let mut w = IntervalLogWriter::new(Vec::new(), UNIX_EPOCH).unwrap();
        let h = LatencyHist::new(1000);
        let e = w
            .write_interval("a b", Duration::ZERO, Duration::from_secs(1), &h)
            .unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
    }

    #[test]
    fn reader_reports_the_bad_line() {
        let log = b"#c\nTag=x,0.000,1.000,0.0,!!!notbase64\n";
        assert!(matches!(
            read_interval_log(log),
            Err(IntervalLogError::Base64 { line: 2 })
        ));
        let log = b"#c\nthis is not a log line\n";
        assert!(matches!(
            read_interval_log(log),
            Err(IntervalLogError::Parse { line: 2, .. })
        ));
        let log = b"#[Counters: tag=x missed=a clamped=0]\n";
        assert!(matches!(
            read_interval_log(log),
            Err(IntervalLogError::BadCounters { line: 1, .. })
        ));
    }
}
