//! The histogram file `cyclictest --histfile` writes (rt-tests `src/cyclictest/cyclictest.c`,
//! `print_hist`), so scripts made for cyclictest (e.g. OSADL's latency plots) read ours.
//!
//! ```text
//! # Histogram
//! 000000 000000<TAB>000000
//! 000001 000012<TAB>000034
//! ...
//! # Total: 000099990 000099990
//! # Min Latencies: 00001 00001
//! # Avg Latencies: 00003 00003
//! # Max Latencies: 00123 00098
//! # Histogram Overflows: 00010 00010
//! # Histogram Overflow at cycle number:
//! # Thread 0: # 00010 others
//! # Thread 1: # 00010 others
//! # Missed Periods: 00003 00000
//!
//! ```
//!
//! (`<TAB>` stands for a tab character.) One row per microsecond bin `0 .. max_us` (`%06d ` then `%06lu` per column, tab separated),
//! one column per loop or thread. Formats are cyclictest's: `# Total:` ` %09llu`, the
//! Min/Avg/Max/Overflows lines ` %05lu`, then the per-thread overflow lines.
//!
//! How our nanosecond histograms map onto it:
//! - a sample's bin is its value in whole microseconds, truncated (cyclictest truncates too); a
//!   sample is the highest equivalent value of its HdrHistogram bucket, which is exact below
//!   16.384 us and within 0.1 % above;
//! - samples at or above `max_us` are overflows, as in cyclictest, and so are clamped samples
//!   (recorded at the top of the histogram, true value unknown); Min/Avg/Max count every sample,
//!   as cyclictest's do; Avg is the truncated mean of the truncated microsecond values;
//! - cyclictest lists the cycle numbers of the first overflows; a histogram does not keep cycle
//!   numbers, so each thread line holds only the ` # %05lu others` count (what cyclictest prints
//!   for overflows beyond its list);
//! - an empty column prints Min 00000 (cyclictest would print its initial 1000000);
//! - `# Missed Periods:` is our addition, in the same column style, where cyclictest puts its
//!   optional `# SMIs:` line: **cyclictest has no such line**, because it skips missed periods
//!   silently.

use std::io::{self, Write};

use crate::hist::LatencyHist;

const NS_PER_US: u64 = 1000;

/// Per-column figures in microseconds.
struct Column {
    bins: Vec<u64>,
    overflows: u64,
    min_us: u64,
    avg_us: u64,
    max_us: u64,
}

fn column(h: &LatencyHist, max_us: usize) -> Column {
    let hist = h.histogram();
    let mut bins = vec![0_u64; max_us];
    let mut overflows = 0;
    let mut sum_us: u128 = 0;
    let mut min_us = None;
    let mut max_seen = 0;
    // Clamped samples sit in the bucket of `highest_ns`; they are moved to the overflows.
    let clamp_bucket = hist.highest_equivalent(h.highest_ns());
    for v in hist.iter_recorded() {
        let value_ns = v.value_iterated_to();
        let mut n = v.count_at_value();
        let us = value_ns / NS_PER_US;
        min_us.get_or_insert(us);
        max_seen = us;
        sum_us += u128::from(us) * u128::from(n);
        if value_ns == clamp_bucket {
            let c = h.clamped().min(n);
            overflows += c;
            n -= c;
        }
        match usize::try_from(us) {
            Ok(b) if b < max_us => bins[b] += n,
            _ => overflows += n,
        }
    }
    let count = hist.len();
    Column {
        bins,
        overflows,
        min_us: min_us.unwrap_or(0),
        avg_us: if count == 0 {
            0
        } else {
            (sum_us / u128::from(count)) as u64
        },
        max_us: max_seen,
    }
}

/// Writes `columns` (one per thread or loop) as a `cyclictest --histfile` histogram with
/// `max_us` one-microsecond bins, plus our `# Missed Periods:` line.
///
/// Allocates `max_us` counters per column, never per recorded value.
pub fn write_cyclictest_hist(
    columns: &[&LatencyHist],
    max_us: usize,
    w: &mut impl Write,
) -> io::Result<()> {
    let cols: Vec<Column> = columns.iter().map(|h| column(h, max_us)).collect();
    let mut line = String::with_capacity(16 + 8 * cols.len());
    use std::fmt::Write as _;

    writeln!(w, "# Histogram")?;
    for i in 0..max_us {
        line.clear();
        let _ = write!(line, "{i:06} ");
        for (j, c) in cols.iter().enumerate() {
            let _ = write!(line, "{:06}", c.bins[i]);
            if j + 1 < cols.len() {
                line.push('\t');
            }
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    let stat_line = |w: &mut dyn Write, label: &str, width: usize, f: &dyn Fn(&Column) -> u64| {
        let mut s = String::with_capacity(label.len() + 12 * cols.len());
        s.push_str(label);
        for c in &cols {
            let _ = write!(s, " {:0width$}", f(c));
        }
        s.push('\n');
        w.write_all(s.as_bytes())
    };
    stat_line(w, "# Total:", 9, &|c| c.bins.iter().sum())?;
    stat_line(w, "# Min Latencies:", 5, &|c| c.min_us)?;
    stat_line(w, "# Avg Latencies:", 5, &|c| c.avg_us)?;
    stat_line(w, "# Max Latencies:", 5, &|c| c.max_us)?;
    stat_line(w, "# Histogram Overflows:", 5, &|c| c.overflows)?;
    writeln!(w, "# Histogram Overflow at cycle number:")?;
    for (i, c) in cols.iter().enumerate() {
        if c.overflows > 0 {
            writeln!(w, "# Thread {i}: # {:05} others", c.overflows)?;
        } else {
            writeln!(w, "# Thread {i}:")?;
        }
    }
    let mut s = String::from("# Missed Periods:");
    for h in columns {
        let _ = write!(s, " {:05}", h.missed());
    }
    writeln!(w, "{s}")?;
    writeln!(w)
}

/// A cyclictest histogram file read back (for round-trip tests and for reading cyclictest's own
/// files, which have no `# Missed Periods:` line).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CyclictestHist {
    /// `bins[column][us]`.
    pub bins: Vec<Vec<u64>>,
    pub total: Vec<u64>,
    pub min_us: Vec<u64>,
    pub avg_us: Vec<u64>,
    pub max_us: Vec<u64>,
    pub overflows: Vec<u64>,
    /// Empty when the file has no `# Missed Periods:` line (cyclictest's own files).
    pub missed: Vec<u64>,
}

/// Why a cyclictest histogram file did not parse. Lines are 1-based.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CyclictestParseError {
    #[error("line {line}: malformed histogram row {text:?}")]
    BadRow { line: usize, text: String },
    #[error("line {line}: malformed footer {text:?}")]
    BadFooter { line: usize, text: String },
    #[error("line {line}: bin {bin} out of sequence")]
    OutOfSequence { line: usize, bin: u64 },
}

/// Parses a cyclictest `--histfile` histogram.
pub fn parse_cyclictest_hist(text: &str) -> Result<CyclictestHist, CyclictestParseError> {
    let mut out = CyclictestHist {
        bins: Vec::new(),
        total: Vec::new(),
        min_us: Vec::new(),
        avg_us: Vec::new(),
        max_us: Vec::new(),
        overflows: Vec::new(),
        missed: Vec::new(),
    };
    let mut next_bin = 0_u64;
    for (i, l) in text.lines().enumerate() {
        let line = i + 1;
        if let Some(rest) = l.strip_prefix('#') {
            let rest = rest.trim_start();
            let fields = [
                ("Total:", &mut out.total),
                ("Min Latencies:", &mut out.min_us),
                ("Avg Latencies:", &mut out.avg_us),
                ("Max Latencies:", &mut out.max_us),
                ("Histogram Overflows:", &mut out.overflows),
                ("Missed Periods:", &mut out.missed),
            ];
            for (label, dst) in fields {
                if let Some(nums) = rest.strip_prefix(label) {
                    *dst = nums
                        .split_whitespace()
                        .map(str::parse)
                        .collect::<Result<_, _>>()
                        .map_err(|_| CyclictestParseError::BadFooter {
                            line,
                            text: l.to_owned(),
                        })?;
                }
            }
            continue;
        }
        if l.trim().is_empty() {
            continue;
        }
        let bad = || CyclictestParseError::BadRow {
            line,
            text: l.to_owned(),
        };
        let mut it = l.split_whitespace();
        let bin: u64 = it.next().ok_or_else(bad)?.parse().map_err(|_| bad())?;
        if bin != next_bin {
            return Err(CyclictestParseError::OutOfSequence { line, bin });
        }
        next_bin += 1;
        let counts: Vec<u64> = it
            .map(str::parse)
            .collect::<Result<_, _>>()
            .map_err(|_| bad())?;
        if out.bins.is_empty() {
            out.bins = vec![Vec::new(); counts.len()];
        }
        if counts.len() != out.bins.len() {
            return Err(bad());
        }
        for (col, c) in out.bins.iter_mut().zip(counts) {
            col.push(c);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(cols: &[&LatencyHist], max_us: usize) -> String {
        let mut v = Vec::new();
        write_cyclictest_hist(cols, max_us, &mut v).unwrap();
        String::from_utf8(v).unwrap()
    }

    #[test]
    fn exact_text_for_a_known_set() {
        // Column 0: 1.5 us, 2.0 us, 2.999 us, 7 us (overflow at max_us = 5); 2 missed periods.
        // Column 1: empty.
        let mut a = LatencyHist::new(1_000_000);
        for v in [1_500, 2_000, 2_999, 7_000] {
            a.record(v);
        }
        a.add_missed(2);
        let b = LatencyHist::new(1_000_000);
        let t = text(&[&a, &b], 5);
        let expected = "# Histogram\n\
            000000 000000\t000000\n\
            000001 000001\t000000\n\
            000002 000002\t000000\n\
            000003 000000\t000000\n\
            000004 000000\t000000\n\
            # Total: 000000003 000000000\n\
            # Min Latencies: 00001 00000\n\
            # Avg Latencies: 00003 00000\n\
            # Max Latencies: 00007 00000\n\
            # Histogram Overflows: 00001 00000\n\
            # Histogram Overflow at cycle number:\n\
            # Thread 0: # 00001 others\n\
            # Thread 1:\n\
            # Missed Periods: 00002 00000\n\
            \n";
        // Avg: (1 + 2 + 2 + 7) / 4 = 3 (truncated), as cyclictest computes it.
        assert_eq!(t, expected);
    }

    #[test]
    fn clamped_samples_are_overflows_even_inside_the_bins() {
        let mut h = LatencyHist::new(3_000); // 3 us range, 10 us bins
        h.record(1_000);
        h.record(50_000); // clamped to 3 us
        let p = parse_cyclictest_hist(&text(&[&h], 10)).unwrap();
        assert_eq!(p.bins[0][1], 1);
        assert_eq!(p.bins[0][3], 0);
        assert_eq!(p.overflows, [1]);
        assert_eq!(p.max_us, [3]);
    }

    #[test]
    fn parser_rejects_out_of_sequence_bins() {
        let t = "# Histogram\n000000 000001\n000002 000001\n";
        assert_eq!(
            parse_cyclictest_hist(t),
            Err(CyclictestParseError::OutOfSequence { line: 3, bin: 2 })
        );
    }
}
