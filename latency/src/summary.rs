//! The figures every report prints for one latency histogram, tails first (docs/DESIGN.md section 5).

use serde::Serialize;

use crate::hist::LatencyHist;

/// Summary of a [`LatencyHist`] in nanoseconds. An empty histogram gives all zeros.
///
/// Percentiles are HdrHistogram's `value_at_quantile` (the highest value equivalent, at 3
/// significant digits, to the smallest recorded value with at least that fraction of samples at
/// or below it); `min_ns` is the lowest equivalent value of the smallest sample, `max_ns` the
/// highest equivalent value of the largest. `count` counts samples (clamped ones included),
/// `missed` counts periods without a sample, `clamped` counts samples above the histogram range
/// that were recorded at its top (so `max_ns` is then a lower bound).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    pub count: u64,
    pub missed: u64,
    pub clamped: u64,
    pub min_ns: u64,
    pub p50_ns: u64,
    pub p90_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub p9999_ns: u64,
    pub max_ns: u64,
    pub mean_ns: f64,
}

impl Summary {
    /// Summarises `h` without allocating.
    pub fn of(h: &LatencyHist) -> Summary {
        let hist = h.histogram();
        if hist.is_empty() {
            return Summary {
                count: 0,
                missed: h.missed(),
                clamped: h.clamped(),
                min_ns: 0,
                p50_ns: 0,
                p90_ns: 0,
                p99_ns: 0,
                p999_ns: 0,
                p9999_ns: 0,
                max_ns: 0,
                mean_ns: 0.0,
            };
        }
        Summary {
            count: hist.len(),
            missed: h.missed(),
            clamped: h.clamped(),
            min_ns: hist.min(),
            p50_ns: hist.value_at_quantile(0.5),
            p90_ns: hist.value_at_quantile(0.9),
            p99_ns: hist.value_at_quantile(0.99),
            p999_ns: hist.value_at_quantile(0.999),
            p9999_ns: hist.value_at_quantile(0.9999),
            max_ns: hist.max(),
            mean_ns: hist.mean(),
        }
    }

    /// One line in microseconds (one decimal), max and p99.9 first, e.g.
    /// `max=123.4us p99.9=56.7 p99.99=60.1 p99=40.2 p90=20.0 p50=10.1 min=5.0 missed=3 count=100000`.
    /// When samples were clamped, ` clamped=N` is appended (max is then a lower bound).
    pub fn line_us(&self) -> String {
        let us = |ns: u64| ns as f64 / 1000.0;
        let mut line = format!(
            "max={:.1}us p99.9={:.1} p99.99={:.1} p99={:.1} p90={:.1} p50={:.1} min={:.1} missed={} count={}",
            us(self.max_ns),
            us(self.p999_ns),
            us(self.p9999_ns),
            us(self.p99_ns),
            us(self.p90_ns),
            us(self.p50_ns),
            us(self.min_ns),
            self.missed,
            self.count
        );
        if self.clamped > 0 {
            line.push_str(&format!(" clamped={}", self.clamped));
        }
        line
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_histogram_gives_zeros() {
        let s = LatencyHist::new(1_000_000).summary();
        assert_eq!(s.count, 0);
        assert_eq!((s.min_ns, s.p50_ns, s.p9999_ns, s.max_ns), (0, 0, 0, 0));
        assert_eq!(s.mean_ns, 0.0);
    }

    #[test]
    fn percentiles_of_1_to_1000_are_exact_below_2048() {
        // 1..=1000 ns are all exactly representable: the q-quantile is ceil(q * 1000).
        let mut h = LatencyHist::new(1_000_000);
        for v in 1..=1000 {
            h.record(v);
        }
        let s = h.summary();
        assert_eq!(s.min_ns, 1);
        assert_eq!(s.p50_ns, 500);
        assert_eq!(s.p90_ns, 900);
        assert_eq!(s.p99_ns, 990);
        assert_eq!(s.p999_ns, 999);
        assert_eq!(s.p9999_ns, 1000);
        assert_eq!(s.max_ns, 1000);
        assert!((s.mean_ns - 500.5).abs() < 1e-9);
        assert_eq!(s.count, 1000);
    }

    #[test]
    fn line_prints_max_and_p999_first_in_us() {
        let mut h = LatencyHist::new(1_000_000);
        for v in 1..=1000 {
            h.record(v * 100); // 0.1 us .. 100 us; above 2048 ns values are bucketed
        }
        h.add_missed(3);
        let line = h.summary().line_us();
        assert!(line.starts_with("max=100.0us p99.9=99.9 "), "{line}");
        assert!(line.ends_with(" missed=3 count=1000"), "{line}");
        let keys: Vec<&str> = line
            .split(' ')
            .map(|kv| kv.split('=').next().unwrap_or(""))
            .collect();
        assert_eq!(
            keys,
            ["max", "p99.9", "p99.99", "p99", "p90", "p50", "min", "missed", "count"]
        );
    }

    #[test]
    fn line_reports_clamped_samples() {
        let mut h = LatencyHist::new(1000);
        h.record(5000);
        assert!(h.summary().line_us().ends_with(" count=1 clamped=1"));
    }
}
