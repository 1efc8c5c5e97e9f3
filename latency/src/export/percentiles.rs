//! HdrHistogram's percentile-distribution text (`AbstractHistogram.outputPercentileDistribution`
//! of HdrHistogram 2.1.x, plain-text form), and a parser for it.
//!
//! Layout, as HdrHistogram prints it:
//!
//! ```text
//!        Value     Percentile TotalCount 1/(1-Percentile)
//!
//!        1.023 0.000000000000          1           1.00
//!        ...
//!      123.391 1.000000000000      10000
//! #[Mean    =       10.041, StdDeviation   =        3.307]
//! #[Max     =      123.391, Total count    =        10000]
//! #[Buckets =           20, SubBuckets     =         2048]
//! ```
//!
//! Rows are `%12.3f %2.12f %10d %14.2f` (the last row, at percentile 1, has no fourth column);
//! the value has as many decimals as the histogram has significant digits (3). Values are the
//! histogram's nanoseconds divided by [`NS_PER_US`], i.e. printed in microseconds, exactly what
//! Java's `outputPercentileDistribution(out, 5, 1000.0)` prints for the same histogram.
//! Percentile steps follow HdrHistogram's percentile iterator with
//! [`PERCENTILE_TICKS_PER_HALF_DISTANCE`] ticks per half distance to 100 %: 5 steps from 0 to 50 %,
//! 5 from 50 to 75 %, 5 from 75 to 87.5 %, and so on, then a final row at 100 %.
//! Mean and standard deviation use each bucket's median equivalent value, as HdrHistogram does.
//!
//! Missed periods and clamped samples have no place in this format; they are in the
//! [`crate::Summary`], the JSON report and the cyclictest file.

use std::io::{self, Write};

use hdrhistogram::Histogram;
use thiserror::Error;

use super::javafmt::{push_fixed, push_padded};
use crate::hist::LatencyHist;

/// Output value unit ratio: histogram values are nanoseconds, the text shows microseconds.
pub const NS_PER_US: f64 = 1000.0;
/// Reporting ticks per half distance to 100 % (HdrHistogram's default, and
/// `HistogramLogProcessor`'s `-percentilesOutputTicksPerHalf` default).
pub const PERCENTILE_TICKS_PER_HALF_DISTANCE: u32 = 5;

/// The header line (followed by an empty line in the output).
pub const HEADER: &str = "       Value     Percentile TotalCount 1/(1-Percentile)";

/// Writes `hist` as HdrHistogram's percentile distribution, in microseconds, 5 ticks per half
/// distance. Allocates per output row, never per recorded value.
pub fn write_percentiles(hist: &LatencyHist, w: &mut impl Write) -> io::Result<()> {
    write_percentile_distribution(
        hist.histogram(),
        w,
        PERCENTILE_TICKS_PER_HALF_DISTANCE,
        NS_PER_US,
    )
}

/// Writes any `Histogram<u64>` as HdrHistogram's percentile distribution, with values divided by
/// `value_unit_ratio` and `ticks_per_half_distance` reporting points per half distance
/// (0 is treated as 1).
pub fn write_percentile_distribution(
    h: &Histogram<u64>,
    w: &mut impl Write,
    ticks_per_half_distance: u32,
    value_unit_ratio: f64,
) -> io::Result<()> {
    let ticks = i64::from(ticks_per_half_distance.max(1));
    let decimals = usize::from(h.sigfig());
    let mut line = String::with_capacity(128);
    let mut num = String::with_capacity(32);

    writeln!(w, "{HEADER}\n")?;

    let total = h.len();
    if total > 0 {
        let mut row = |w: &mut dyn Write, value: u64, level: f64, cum: u64| -> io::Result<()> {
            line.clear();
            num.clear();
            push_fixed(&mut num, value as f64 / value_unit_ratio, decimals);
            push_padded(&mut line, &num, 12);
            line.push(' ');
            num.clear();
            push_fixed(&mut num, level / 100.0, 12);
            push_padded(&mut line, &num, 2);
            line.push(' ');
            push_padded(&mut line, &cum.to_string(), 10);
            if level != 100.0 {
                line.push(' ');
                num.clear();
                push_fixed(&mut num, 1.0 / (1.0 - level / 100.0), 2);
                push_padded(&mut line, &num, 14);
            }
            line.push('\n');
            w.write_all(line.as_bytes())
        };

        // HdrHistogram's percentile iteration: walk the non-empty buckets in value order; at each
        // one, report every percentile level its cumulative count reaches (stopping once the
        // total is reached), then one last row at 100 %.
        let mut level = 0.0_f64;
        let mut cum = 0_u64;
        let mut last_value = 0;
        'buckets: for v in h.iter_recorded() {
            cum += v.count_at_value();
            last_value = v.value_iterated_to();
            while 100.0 * cum as f64 / total as f64 >= level {
                row(w, last_value, level, cum)?;
                level = next_level(level, ticks);
                if cum >= total {
                    break 'buckets;
                }
            }
        }
        row(w, last_value, 100.0, cum)?;
    }

    let (mean, stdev) = java_mean_stdev(h);
    line.clear();
    line.push_str("#[Mean    = ");
    push_num(&mut line, mean / value_unit_ratio, decimals, 12);
    line.push_str(", StdDeviation   = ");
    push_num(&mut line, stdev / value_unit_ratio, decimals, 12);
    line.push_str("]\n#[Max     = ");
    push_num(&mut line, h.max() as f64 / value_unit_ratio, decimals, 12);
    line.push_str(", Total count    = ");
    push_padded(&mut line, &total.to_string(), 12);
    line.push_str("]\n#[Buckets = ");
    push_padded(&mut line, &h.buckets().to_string(), 12);
    line.push_str(", SubBuckets     = ");
    // sub_bucket_count = 2^ceil(log2(2 * 10^sigfig)), as HdrHistogram defines it.
    let sub_buckets = (2 * 10_u64.pow(u32::from(h.sigfig()))).next_power_of_two();
    push_padded(&mut line, &sub_buckets.to_string(), 12);
    line.push_str("]\n");
    w.write_all(line.as_bytes())
}

fn push_num(line: &mut String, x: f64, decimals: usize, width: usize) {
    let mut s = String::with_capacity(32);
    push_fixed(&mut s, x, decimals);
    push_padded(line, &s, width);
}

/// The next reporting level after `level` (percent): the 0..100 range is cut into
/// `ticks * 2^(floor(log2(100 / (100 - level))) + 1)` equal steps at the current half distance.
fn next_level(level: f64, ticks: i64) -> f64 {
    let halvings = (libm::log(100.0 / (100.0 - level)) / libm::log(2.0)) as i64;
    let reporting_ticks = ticks.wrapping_mul(libm::pow(2.0, (halvings + 1) as f64) as i64);
    level + 100.0 / reporting_ticks as f64
}

/// Mean and standard deviation over each bucket's median equivalent value, summed in the order
/// and with the operations HdrHistogram uses (so the printed digits agree).
fn java_mean_stdev(h: &Histogram<u64>) -> (f64, f64) {
    let total = h.len();
    if total == 0 {
        return (0.0, 0.0);
    }
    let mut sum = 0.0_f64;
    for v in h.iter_recorded() {
        sum += h.median_equivalent(v.value_iterated_to()) as f64 * v.count_at_value() as f64;
    }
    let mean = sum / total as f64;
    let mut dev_sum = 0.0_f64;
    for v in h.iter_recorded() {
        let dev = h.median_equivalent(v.value_iterated_to()) as f64 - mean;
        dev_sum += dev * dev * v.count_at_value() as f64;
    }
    (mean, (dev_sum / total as f64).sqrt())
}

/// One row of the percentile distribution, in the file's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PercentileRow {
    /// Value (microseconds for files written by [`write_percentiles`]).
    pub value: f64,
    /// Percentile level as a fraction, 0 ..= 1.
    pub percentile: f64,
    /// Samples at or below this value's bucket.
    pub total_count: u64,
    /// `1/(1-Percentile)`; absent on the last row (percentile 1).
    pub inverse: Option<f64>,
}

/// The footer of a percentile distribution, in the file's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PercentileFooter {
    pub mean: f64,
    pub std_deviation: f64,
    pub max: f64,
    pub total_count: u64,
    pub buckets: u64,
    pub sub_buckets: u64,
}

/// A parsed percentile distribution.
#[derive(Debug, Clone, PartialEq)]
pub struct PercentileDistribution {
    pub rows: Vec<PercentileRow>,
    pub footer: PercentileFooter,
}

/// Why a percentile-distribution text did not parse. Lines are 1-based.
#[derive(Debug, Error, PartialEq)]
pub enum PercentileParseError {
    #[error("line 1: expected the header {HEADER:?}")]
    MissingHeader,
    #[error("line {line}: expected 3 or 4 numeric columns (Value Percentile TotalCount [1/(1-Percentile)]), got {text:?}")]
    BadRow { line: usize, text: String },
    #[error("line {line}: malformed footer {text:?}")]
    BadFooter { line: usize, text: String },
    #[error("footer line #[{0} ...] missing")]
    MissingFooter(&'static str),
}

/// Parses the rows of a percentile distribution (header required, footer ignored).
pub fn parse_percentiles(text: &str) -> Result<Vec<PercentileRow>, PercentileParseError> {
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, l)) if l.trim_end() == HEADER => {}
        _ => return Err(PercentileParseError::MissingHeader),
    }
    let mut rows = Vec::new();
    for (i, l) in lines {
        let t = l.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        rows.push(parse_row(t).ok_or_else(|| PercentileParseError::BadRow {
            line: i + 1,
            text: l.to_owned(),
        })?);
    }
    Ok(rows)
}

/// Parses rows and footer.
pub fn parse_percentile_distribution(
    text: &str,
) -> Result<PercentileDistribution, PercentileParseError> {
    let rows = parse_percentiles(text)?;
    let mut mean_sd = None;
    let mut max_count = None;
    let mut buckets = None;
    for (i, l) in text.lines().enumerate() {
        let t = l.trim();
        let bad = || PercentileParseError::BadFooter {
            line: i + 1,
            text: l.to_owned(),
        };
        if t.starts_with("#[Mean") {
            let (a, b) = footer_pair(t).ok_or_else(bad)?;
            mean_sd = Some((
                a.parse::<f64>().map_err(|_| bad())?,
                b.parse::<f64>().map_err(|_| bad())?,
            ));
        } else if t.starts_with("#[Max") {
            let (a, b) = footer_pair(t).ok_or_else(bad)?;
            max_count = Some((
                a.parse::<f64>().map_err(|_| bad())?,
                b.parse::<u64>().map_err(|_| bad())?,
            ));
        } else if t.starts_with("#[Buckets") {
            let (a, b) = footer_pair(t).ok_or_else(bad)?;
            buckets = Some((
                a.parse::<u64>().map_err(|_| bad())?,
                b.parse::<u64>().map_err(|_| bad())?,
            ));
        }
    }
    let (mean, std_deviation) = mean_sd.ok_or(PercentileParseError::MissingFooter("Mean"))?;
    let (max, total_count) = max_count.ok_or(PercentileParseError::MissingFooter("Max"))?;
    let (buckets, sub_buckets) = buckets.ok_or(PercentileParseError::MissingFooter("Buckets"))?;
    Ok(PercentileDistribution {
        rows,
        footer: PercentileFooter {
            mean,
            std_deviation,
            max,
            total_count,
            buckets,
            sub_buckets,
        },
    })
}

fn parse_row(t: &str) -> Option<PercentileRow> {
    let mut it = t.split_whitespace();
    let value = it.next()?.parse().ok()?;
    let percentile = it.next()?.parse().ok()?;
    let total_count = it.next()?.parse().ok()?;
    let inverse = match it.next() {
        Some(s) => Some(s.parse().ok()?),
        None => None,
    };
    if it.next().is_some() {
        return None;
    }
    Some(PercentileRow {
        value,
        percentile,
        total_count,
        inverse,
    })
}

/// `#[Name = A, Other = B]` -> ("A", "B").
fn footer_pair(t: &str) -> Option<(&str, &str)> {
    let inner = t.strip_prefix("#[")?.strip_suffix(']')?;
    let (first, second) = inner.split_once(',')?;
    let a = first.split_once('=')?.1.trim();
    let b = second.split_once('=')?.1.trim();
    Some((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text_of(h: &LatencyHist) -> String {
        let mut out = Vec::new();
        write_percentiles(h, &mut out).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn empty_histogram_prints_header_and_zero_footer() {
        let t = text_of(&LatencyHist::new(1_000_000));
        assert_eq!(
            t,
            format!(
                "{HEADER}\n\n\
                 #[Mean    =        0.000, StdDeviation   =        0.000]\n\
                 #[Max     =        0.000, Total count    =            0]\n\
                 #[Buckets =           10, SubBuckets     =         2048]\n"
            )
        );
        assert!(parse_percentiles(&t).unwrap().is_empty());
    }

    #[test]
    fn single_value_gives_a_zero_row_and_a_100_row() {
        // One sample of 1000 ns: HdrHistogram prints the 0 % row, then the 100 % row.
        let mut h = LatencyHist::new(1_000_000);
        h.record(1000);
        let t = text_of(&h);
        let expected = format!(
            "{HEADER}\n\n\
             \x20      1.000 0.000000000000          1           1.00\n\
             \x20      1.000 1.000000000000          1\n\
             #[Mean    =        1.000, StdDeviation   =        0.000]\n\
             #[Max     =        1.000, Total count    =            1]\n\
             #[Buckets =           10, SubBuckets     =         2048]\n"
        );
        assert_eq!(t, expected);
    }

    #[test]
    fn matches_hdrhistogram_java_output_byte_for_byte() {
        // Expected text printed by HdrHistogram 2.1.11 (Debian libhdrhistogram-java):
        // `HistogramLogProcessor -outputValueUnitRatio 1000` on an interval log holding exactly
        // this histogram (its own first comment line removed). Exercises rows that land exactly
        // on a level (10 %, 60 %, ...), bucketed values above 2048 ns and the mean/stddev footer.
        let mut h = LatencyHist::new(1_000_000);
        for v in 1..=10 {
            h.record(v * 1000);
        }
        let expected = r#"       Value     Percentile TotalCount 1/(1-Percentile)

       1.000 0.000000000000          1           1.00
       1.000 0.100000000000          1           1.11
       2.000 0.200000000000          2           1.25
       3.001 0.300000000000          3           1.43
       4.001 0.400000000000          4           1.67
       5.003 0.500000000000          5           2.00
       6.003 0.550000000000          6           2.22
       6.003 0.600000000000          6           2.50
       7.003 0.650000000000          7           2.86
       7.003 0.700000000000          7           3.33
       8.003 0.750000000000          8           4.00
       8.003 0.775000000000          8           4.44
       8.003 0.800000000000          8           5.00
       9.007 0.825000000000          9           5.71
       9.007 0.850000000000          9           6.67
       9.007 0.875000000000          9           8.00
       9.007 0.887500000000          9           8.89
       9.007 0.900000000000          9          10.00
      10.007 0.912500000000         10          11.43
      10.007 1.000000000000         10
#[Mean    =        5.502, StdDeviation   =        2.874]
#[Max     =       10.007, Total count    =           10]
#[Buckets =           10, SubBuckets     =         2048]
"#;
        assert_eq!(text_of(&h), expected);
    }

    #[test]
    fn percentile_levels_follow_the_halving_ticks() {
        // 0, 10, 20, 30, 40 | 50, 55, 60, 65, 70 | 75, 77.5, ... (5 ticks per half distance).
        let mut l = 0.0;
        let mut levels = Vec::new();
        for _ in 0..12 {
            levels.push(l);
            l = next_level(l, 5);
        }
        let expected = [
            0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 77.5,
        ];
        for (a, b) in levels.iter().zip(expected) {
            assert!((a - b).abs() < 1e-9, "{levels:?}");
        }
    }

    #[test]
    fn parser_rejects_garbage_with_line_numbers() {
        assert_eq!(
            parse_percentiles("nope"),
            Err(PercentileParseError::MissingHeader)
        );
        let bad = format!("{HEADER}\n\n   1.000 0.5 x 2.0\n");
        assert!(matches!(
            parse_percentiles(&bad),
            Err(PercentileParseError::BadRow { line: 3, .. })
        ));
        let no_footer = format!("{HEADER}\n\n   1.000 1.000000000000 1\n");
        assert_eq!(
            parse_percentile_distribution(&no_footer),
            Err(PercentileParseError::MissingFooter("Mean"))
        );
    }
}
