//! How `trace.csv` prints a row, and the one parse that is not `str::parse::<f64>`.
//!
//! Numbers are the shortest digits that parse back (Rust `str::parse::<f64>`, Python `float`, numpy, pandas)
//! to the identical `f64` (ryu's format, through the `csv` crate: `0.1`, `-3.25`, `100.0`, `1e-7`, `2.5e20`,
//! `-0.0`, `NaN`, `inf`). [`CsvKind::Integer`] columns print as integers (`12345`, `-1`) when the value is an
//! integer below 2^53 in magnitude. The [`CsvKind::TickTime`] column `t_s` prints as the exact decimal of
//! tick x period (`0.99`, where the recorded `f64` prints as `0.9900000000000001`); [`parse_exact_seconds`]
//! and [`seconds_of_ns`] turn it back into the recorded `f64`.

use std::io::Write as _;

use serde::ser::{Serialize, SerializeSeq, Serializer};

use super::schema::{tick_time_s, CsvKind, TraceSchema, TICK_COLUMN};

/// The CSV writer of traces: no quoting is ever needed (names are `a-z 0-9 _`, values numbers), `\n` line
/// ends, a 64 KiB buffer.
pub(super) fn csv_writer<W: std::io::Write>(w: W) -> csv::Writer<W> {
    csv::WriterBuilder::new()
        .has_headers(false)
        .terminator(csv::Terminator::Any(b'\n'))
        .buffer_capacity(1 << 16)
        .from_writer(w)
}

/// Largest magnitude below which every integer is an exact `f64` (2^53).
const EXACT_INT_LIMIT: f64 = 9_007_199_254_740_992.0;
const NS_PER_S: u64 = 1_000_000_000;

/// How the columns of one schema print: their kinds, and where the tick is for the tick-time column.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct RowFormat {
    kinds: Vec<CsvKind>,
    /// The `tick` column and the period, ns, when the tick time prints exactly.
    tick_time: Option<(usize, u64)>,
}

impl RowFormat {
    /// The format of `schema`'s rows; the tick-time column prints exactly only with the period.
    pub(super) fn new(schema: &TraceSchema, period_ns: Option<u64>) -> RowFormat {
        RowFormat {
            kinds: schema.columns().iter().map(|c| c.kind()).collect(),
            tick_time: schema.index_of(TICK_COLUMN).zip(period_ns),
        }
    }

    /// The row, ready for `csv::Writer::serialize`.
    pub(super) fn row<'a>(&'a self, row: &'a [f64]) -> CsvRow<'a> {
        CsvRow { row, format: self }
    }
}

/// One CSV row; see the module documentation.
pub(super) struct CsvRow<'a> {
    row: &'a [f64],
    format: &'a RowFormat,
}

impl Serialize for CsvRow<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.row.len()))?;
        for (&v, &kind) in self.row.iter().zip(&self.format.kinds) {
            match kind {
                CsvKind::Integer if v.fract() == 0.0 && v.abs() < EXACT_INT_LIMIT => {
                    seq.serialize_element(&(v as i64))?;
                }
                CsvKind::TickTime => {
                    let mut buf = [0_u8; 32];
                    match self.exact_tick_time(v, &mut buf) {
                        Some(text) => seq.serialize_element(text)?,
                        None => seq.serialize_element(&v)?,
                    }
                }
                _ => seq.serialize_element(&v)?,
            }
        }
        seq.end()
    }
}

impl CsvRow<'_> {
    /// `v` as the exact decimal of the row's tick x the period, if `v` is [`tick_time_s`] of them.
    fn exact_tick_time<'b>(&self, v: f64, buf: &'b mut [u8; 32]) -> Option<&'b str> {
        let (tick_col, period_ns) = self.format.tick_time?;
        let tick = *self.row.get(tick_col)?;
        if !((0.0..EXACT_INT_LIMIT).contains(&tick) && tick.fract() == 0.0) {
            return None;
        }
        let k = tick as u64;
        if tick_time_s(k, period_ns).to_bits() != v.to_bits() {
            return None;
        }
        let ns = k.checked_mul(period_ns)?;
        format_exact_seconds(ns, buf)
    }
}

/// `ns` nanoseconds as seconds with no trailing zeros but one (`0.0`, `1.5`, `0.99`, `0.0001`), in `buf`.
fn format_exact_seconds(ns: u64, buf: &mut [u8; 32]) -> Option<&str> {
    let mut cursor = std::io::Cursor::new(&mut buf[..]);
    write!(cursor, "{}.{:09}", ns / NS_PER_S, ns % NS_PER_S).ok()?;
    let mut len = usize::try_from(cursor.position()).ok()?;
    while len >= 2 && buf[len - 1] == b'0' && buf[len - 2] != b'.' {
        len -= 1;
    }
    std::str::from_utf8(&buf[..len]).ok()
}

/// The nanoseconds of a decimal number of seconds with at most 9 decimals (`0.99` -> 990000000), or
/// `None` for anything else (a float such as `1e-7` or `0.9900000000000001`, a sign, an empty part).
pub(super) fn parse_exact_seconds(text: &str) -> Option<u64> {
    let (int, frac) = text.split_once('.')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !digits(int) || !digits(frac) || frac.len() > 9 {
        return None;
    }
    let secs: u64 = int.parse().ok()?;
    let frac_ns: u64 = frac.parse::<u64>().ok()? * 10_u64.pow(9 - frac.len() as u32);
    secs.checked_mul(NS_PER_S)?.checked_add(frac_ns)
}

/// The recorded `f64` of a tick time of `ns` nanoseconds: [`tick_time_s`]`(k, period)` for every `k` and
/// `period` below 2^53 with `k * period = ns` (their `f64` product is `ns` rounded once, as `ns as f64` is).
pub(super) fn seconds_of_ns(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    use super::super::schema::Column;
    use super::*;

    fn text(schema: &TraceSchema, period: Option<u64>, row: &[f64]) -> String {
        let format = RowFormat::new(schema, period);
        let mut w = csv_writer(Vec::new());
        w.serialize(format.row(row)).unwrap();
        String::from_utf8(w.into_inner().unwrap()).unwrap()
    }

    fn floats(n: usize) -> TraceSchema {
        TraceSchema::new((0..n).map(|i| Column::new(format!("c{i}_x"))).collect()).unwrap()
    }

    #[test]
    fn csv_values_round_trip_exactly() {
        let values = [
            0.0,
            -0.0,
            0.1,
            1.0 / 3.0,
            -2.5e-12,
            1e-5,
            9.99999e-6,
            123_456_789.123_456_79,
            1e16,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            std::f64::consts::PI,
        ];
        let line = text(&floats(13), None, &values);
        let fields: Vec<&str> = line.trim_end_matches('\n').split(',').collect();
        assert_eq!(fields.len(), values.len(), "{line}");
        for (v, s) in values.iter().zip(&fields) {
            let back: f64 = s.parse().unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v:e} printed as {s}");
            assert!(s.len() <= 24, "{s} too long");
        }
        assert_eq!(fields[2], "0.1");
        let ints =
            TraceSchema::new((0..5).map(|i| Column::integer(format!("c{i}_x"))).collect()).unwrap();
        assert_eq!(
            text(&ints, None, &[12345.0, 0.5, -1.0, 1e300, f64::NAN]),
            "12345,0.5,-1,1e300,NaN\n"
        );
        assert_eq!(text(&floats(2), None, &[3.0, f64::INFINITY]), "3.0,inf\n");
    }

    #[test]
    fn tick_time_prints_exactly_and_reads_back_to_the_recorded_value() {
        let schema = TraceSchema::new(vec![
            Column::of_kind("t_s", CsvKind::TickTime),
            Column::integer("tick"),
        ])
        .unwrap();
        let period = 100_000;
        for (k, expect) in [
            (0_u64, "0.0"),
            (1, "0.0001"),
            (9900, "0.99"),
            (10_000, "1.0"),
            (123_456_789, "12345.6789"),
        ] {
            let t = tick_time_s(k, period);
            let line = text(&schema, Some(period), &[t, k as f64]);
            assert_eq!(line, format!("{expect},{k}\n"));
            let ns = parse_exact_seconds(expect).unwrap();
            assert_eq!(ns, k * period);
            assert_eq!(seconds_of_ns(ns).to_bits(), t.to_bits(), "tick {k}");
        }
        // Odd periods, long runs: the read-back value is still the recorded one.
        for (k, p) in [
            (7_u64, 333_333),
            (86_400 * 20_000, 50_000),
            (999_999, 1_000_001),
        ] {
            let t = tick_time_s(k, p);
            let line = text(&schema, Some(p), &[t, k as f64]);
            let field = line.split(',').next().unwrap();
            let ns = parse_exact_seconds(field).unwrap();
            assert_eq!(seconds_of_ns(ns).to_bits(), t.to_bits(), "{line}");
        }
        // Without the period, or a value that is not the tick's time: printed as the float.
        assert_eq!(
            text(&schema, None, &[tick_time_s(9900, period), 9900.0]),
            "0.9900000000000001,9900\n"
        );
        assert_eq!(text(&schema, Some(period), &[0.5, 3.0]), "0.5,3\n");
        for bad in [
            "1e-7",
            "0.9900000000000001",
            "-0.5",
            ".5",
            "1.",
            "1",
            "a.b",
            "",
        ] {
            assert_eq!(parse_exact_seconds(bad), None, "{bad}");
        }
    }
}
