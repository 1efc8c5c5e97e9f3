//! A preallocated latency histogram in nanoseconds (docs/DESIGN.md section 5).
//!
//! Wraps `hdrhistogram::Histogram<u64>` with lowest discernible value 1 ns, 3 significant digits
//! and auto-resize off, so every byte is allocated (and touched) in [`LatencyHist::new`] and
//! [`LatencyHist::record`] never allocates. Two things cyclictest loses are kept here:
//! values above the range are recorded as the highest trackable value and counted
//! ([`LatencyHist::clamped`]), and missed periods are counted ([`LatencyHist::missed`]).

use hdrhistogram::Histogram;

use crate::summary::Summary;

/// Lowest discernible value: 1 ns.
pub const LOWEST_NS: u64 = 1;
/// Significant decimal digits kept: 3 (values within 0.1 %; exact below 2048 ns).
pub const SIGNIFICANT_DIGITS: u8 = 3;
/// The smallest `highest_ns` the underlying histogram accepts (twice the lowest value).
pub const MIN_HIGHEST_NS: u64 = 2 * LOWEST_NS;
/// The largest `highest_ns` accepted; larger requests are reduced to this (about 146 years).
pub const MAX_HIGHEST_NS: u64 = 1 << 62;

/// A latency histogram in nanoseconds with explicit clamped-value and missed-period counters.
#[derive(Debug, Clone)]
pub struct LatencyHist {
    hist: Histogram<u64>,
    highest_ns: u64,
    clamped: u64,
    missed: u64,
}

impl LatencyHist {
    /// A histogram tracking 0 ..= `highest_ns` nanoseconds at 3 significant digits.
    ///
    /// `highest_ns` is brought into `MIN_HIGHEST_NS ..= MAX_HIGHEST_NS`. All memory is allocated
    /// here and every counter is written once, so later recording neither allocates nor takes a
    /// first-touch page fault.
    pub fn new(highest_ns: u64) -> LatencyHist {
        let highest_ns = highest_ns.clamp(MIN_HIGHEST_NS, MAX_HIGHEST_NS);
        let mut hist = match Histogram::new_with_bounds(LOWEST_NS, highest_ns, SIGNIFICANT_DIGITS) {
            Ok(h) => h,
            // Unreachable: the bounds were clamped into the range the crate accepts.
            Err(e) => panic!("hdrhistogram rejected clamped bounds 1..={highest_ns}: {e:?}"),
        };
        hist.auto(false);
        // `reset` writes every counter: this prefaults the pages the allocator handed out lazily.
        hist.reset();
        LatencyHist {
            hist,
            highest_ns,
            clamped: 0,
            missed: 0,
        }
    }

    /// A histogram of range `highest_ns` holding the samples of `hist` (e.g. one read back from an interval
    /// log) and the given counters; samples above the range are clamped and counted. Allocates (not for
    /// real-time loops).
    pub fn from_parts(
        hist: &Histogram<u64>,
        highest_ns: u64,
        missed: u64,
        clamped: u64,
    ) -> LatencyHist {
        let mut h = LatencyHist::new(highest_ns);
        for v in hist.iter_recorded() {
            let n = v.count_at_value();
            let value = v.value_iterated_to();
            let value = if value > h.highest_ns {
                h.clamped = h.clamped.saturating_add(n);
                h.highest_ns
            } else {
                value
            };
            let _ = h.hist.record_n(value, n);
        }
        h.clamped = h.clamped.saturating_add(clamped);
        h.missed = missed;
        h
    }

    /// Records one value. Never allocates. A value above [`Self::highest_ns`] is recorded as
    /// `highest_ns` and counted in [`Self::clamped`]: outliers are never dropped.
    #[inline]
    pub fn record(&mut self, ns: u64) {
        let v = if ns > self.highest_ns {
            self.clamped += 1;
            self.highest_ns
        } else {
            ns
        };
        // Cannot fail: v <= highest_ns, which the counts array covers.
        let _ = self.hist.record(v);
    }

    /// Counts `n` missed periods (releases for which no cycle ran, hence no sample exists).
    #[inline]
    pub fn add_missed(&mut self, n: u64) {
        self.missed = self.missed.saturating_add(n);
    }

    /// Missed periods counted with [`Self::add_missed`].
    pub fn missed(&self) -> u64 {
        self.missed
    }

    /// Values that were above [`Self::highest_ns`] and were recorded as `highest_ns`.
    pub fn clamped(&self) -> u64 {
        self.clamped
    }

    /// Recorded samples (clamped ones included; missed periods are not samples).
    pub fn count(&self) -> u64 {
        self.hist.len()
    }

    /// The configured highest trackable value in nanoseconds.
    pub fn highest_ns(&self) -> u64 {
        self.highest_ns
    }

    /// Empties the histogram and both counters; keeps the configuration and the memory.
    pub fn reset(&mut self) {
        self.hist.reset();
        self.clamped = 0;
        self.missed = 0;
    }

    /// Adds `other` (samples, clamped and missed counts) into `self`.
    ///
    /// With the same `highest_ns` this is a counter-by-counter addition without allocation. With
    /// a different range, `other`'s values are re-recorded one bucket at a time (still without
    /// allocation), values above `self`'s range clamped and counted.
    pub fn add(&mut self, other: &LatencyHist) {
        if other.highest_ns == self.highest_ns {
            // Cannot fail: identical configuration, so every source index exists here.
            let _ = self.hist.add(&other.hist);
        } else {
            for v in other.hist.iter_recorded() {
                let n = v.count_at_value();
                let value = v.value_iterated_to();
                let value = if value > self.highest_ns {
                    self.clamped = self.clamped.saturating_add(n);
                    self.highest_ns
                } else {
                    value
                };
                let _ = self.hist.record_n(value, n);
            }
        }
        self.clamped = self.clamped.saturating_add(other.clamped);
        self.missed = self.missed.saturating_add(other.missed);
    }

    /// The underlying histogram (nanoseconds), for exports and custom queries.
    pub fn histogram(&self) -> &Histogram<u64> {
        &self.hist
    }

    /// Min, percentiles, max, mean and counters. Does not allocate. Zeros when empty.
    pub fn summary(&self) -> Summary {
        Summary::of(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_above_highest_are_clamped_and_counted_not_dropped() {
        let mut h = LatencyHist::new(10_000);
        h.record(5);
        h.record(10_000);
        h.record(10_001);
        h.record(u64::MAX);
        assert_eq!(h.count(), 4);
        assert_eq!(h.clamped(), 2);
        assert_eq!(h.histogram().count_at(10_000), 3);
        assert!(h.histogram().equivalent(h.summary().max_ns, 10_000));
    }

    #[test]
    fn missed_periods_are_counted_apart_from_samples() {
        let mut h = LatencyHist::new(1_000_000);
        h.record(100);
        h.add_missed(3);
        h.add_missed(2);
        assert_eq!(h.missed(), 5);
        assert_eq!(h.count(), 1);
        let s = h.summary();
        assert_eq!(s.missed, 5);
        assert_eq!(s.count, 1);
    }

    #[test]
    fn reset_clears_samples_and_counters() {
        let mut h = LatencyHist::new(1000);
        h.record(2000);
        h.add_missed(1);
        h.reset();
        assert_eq!((h.count(), h.clamped(), h.missed()), (0, 0, 0));
        assert_eq!(h.highest_ns(), 1000);
    }

    #[test]
    fn add_merges_samples_and_counters_same_config() {
        let mut a = LatencyHist::new(1_000_000);
        let mut b = LatencyHist::new(1_000_000);
        a.record(10);
        b.record(20);
        b.record(2_000_000);
        b.add_missed(7);
        a.add(&b);
        assert_eq!(a.count(), 3);
        assert_eq!(a.clamped(), 1);
        assert_eq!(a.missed(), 7);
        assert_eq!(a.histogram().count_at(20), 1);
    }

    #[test]
    fn add_from_wider_range_clamps_into_narrower() {
        let mut narrow = LatencyHist::new(1000);
        let mut wide = LatencyHist::new(1_000_000);
        wide.record(500);
        wide.record(900_000);
        narrow.add(&wide);
        assert_eq!(narrow.count(), 2);
        assert_eq!(narrow.clamped(), 1);
        assert_eq!(narrow.histogram().count_at(500), 1);
        assert_eq!(narrow.histogram().count_at(1000), 1);
    }

    #[test]
    fn out_of_range_configuration_is_brought_into_range() {
        assert_eq!(LatencyHist::new(0).highest_ns(), MIN_HIGHEST_NS);
        assert_eq!(LatencyHist::new(u64::MAX).highest_ns(), MAX_HIGHEST_NS);
        let mut h = LatencyHist::new(u64::MAX);
        h.record(u64::MAX);
        assert_eq!(h.clamped(), 1);
    }

    #[test]
    fn from_parts_keeps_samples_and_counters() {
        let mut a = LatencyHist::new(1_000_000);
        for v in [10, 20, 5000, 999_000] {
            a.record(v);
        }
        let b = LatencyHist::from_parts(a.histogram(), 1_000_000, 4, 1);
        assert_eq!(b.summary().count, 4);
        assert_eq!((b.missed(), b.clamped()), (4, 1));
        assert_eq!(b.summary().p50_ns, a.summary().p50_ns);
        assert_eq!(b.summary().max_ns, a.summary().max_ns);
        let c = LatencyHist::from_parts(a.histogram(), 10_000, 0, 0);
        assert_eq!((c.count(), c.clamped()), (4, 1));
    }

    #[test]
    fn zero_is_recordable() {
        let mut h = LatencyHist::new(1000);
        h.record(0);
        assert_eq!(h.count(), 1);
        assert_eq!(h.summary().min_ns, 0);
    }
}
