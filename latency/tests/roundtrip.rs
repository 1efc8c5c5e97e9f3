//! Exports parse back and agree with the in-memory histogram; the bare loop accounts for time.

use std::time::{Duration, UNIX_EPOCH};

use latency::baseline::bare_loop;
use latency::export::{
    parse_cyclictest_hist, parse_percentile_distribution, read_interval_log, write_cyclictest_hist,
    write_percentiles, IntervalLogWriter,
};
use latency::LatencyHist;

/// Deterministic latency-like samples in ns: a body around 3..40 us and a sparse tail to ~2 ms.
fn samples(n: usize, seed: u64) -> Vec<u64> {
    let mut x = seed | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let r = x % 1_000_000;
            if r < 999_000 {
                3_000 + (x >> 20) % 37_000
            } else {
                40_000 + (x >> 20) % 2_000_000
            }
        })
        .collect()
}

fn hist_of(values: &[u64]) -> LatencyHist {
    let mut h = LatencyHist::new(10_000_000_000);
    for &v in values {
        h.record(v);
    }
    h
}

#[test]
fn percentile_text_round_trip_agrees_with_the_samples() {
    let mut values = samples(100_000, 7);
    let h = hist_of(&values);
    values.sort_unstable();
    let n = values.len() as u64;
    let hist = h.histogram();

    let mut out = Vec::new();
    write_percentiles(&h, &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    let dist = parse_percentile_distribution(&text).unwrap();
    assert!(dist.rows.len() > 50, "{} rows", dist.rows.len());

    let below = |x: u64| values.partition_point(|&s| s < x) as u64;
    let at_or_below = |x: u64| values.partition_point(|&s| s <= x) as u64;
    let mut prev_count = 0;
    for row in &dist.rows {
        let v_ns = (row.value * 1000.0).round() as u64;
        // Each row's value is the top of an HdrHistogram bucket ...
        assert_eq!(v_ns, hist.highest_equivalent(v_ns), "row {row:?}");
        // ... its count is every sample in that bucket and below ...
        assert_eq!(row.total_count, at_or_below(v_ns), "row {row:?}");
        // ... that bucket is the first to reach the row's percentile.
        assert!(
            row.total_count as f64 / n as f64 >= row.percentile - 1e-12,
            "row {row:?}"
        );
        let before = below(hist.lowest_equivalent(v_ns)) as f64 / n as f64;
        assert!(
            before < row.percentile + 1e-12 || row.percentile == 0.0,
            "row {row:?}"
        );
        if row.percentile == 0.0 {
            assert_eq!(below(hist.lowest_equivalent(v_ns)), 0);
        }
        assert!(row.total_count >= prev_count);
        prev_count = row.total_count;
        // The in-memory histogram gives the same value at the listed percentile.
        if row.percentile > 0.0 && row.percentile < 1.0 {
            assert_eq!(hist.value_at_quantile(row.percentile), v_ns, "row {row:?}");
        }
        match row.inverse {
            Some(inv) => assert!((inv - 1.0 / (1.0 - row.percentile)).abs() < 0.006),
            None => assert_eq!(row.percentile, 1.0),
        }
    }
    let last = dist.rows.last().unwrap();
    assert_eq!(last.percentile, 1.0);
    assert_eq!(last.total_count, n);
    let max = *values.last().unwrap();
    assert_eq!(
        (last.value * 1000.0).round() as u64,
        hist.highest_equivalent(max)
    );

    // The percentile levels are HdrHistogram's: 5 ticks per half distance to 100 %.
    let levels: Vec<f64> = dist.rows.iter().map(|r| r.percentile).collect();
    assert_eq!(&levels[..6], &[0.0, 0.1, 0.2, 0.3, 0.4, 0.5]);
    assert!((levels[6] - 0.55).abs() < 1e-12 && (levels[11] - 0.775).abs() < 1e-12);

    assert_eq!(dist.footer.total_count, n);
    assert_eq!(dist.footer.max, hist.max() as f64 / 1000.0);
    let mean_us: f64 = values
        .iter()
        .map(|&v| hist.median_equivalent(v) as f64)
        .sum::<f64>()
        / n as f64
        / 1000.0;
    assert!(
        (dist.footer.mean - mean_us).abs() <= 0.0005 + 1e-9,
        "{} vs {mean_us}",
        dist.footer.mean
    );
    assert_eq!(dist.footer.sub_buckets, 2048);
    assert_eq!(dist.footer.buckets, u64::from(hist.buckets()));
}

#[test]
fn interval_log_round_trip_keeps_every_interval() {
    let loops = ["bare", "executor"];
    let mut written = Vec::new();
    let mut w = IntervalLogWriter::new(Vec::new(), UNIX_EPOCH + Duration::from_secs(1_700_000_000))
        .unwrap();
    for k in 0..3_u64 {
        for (j, tag) in loops.iter().enumerate() {
            let mut h = hist_of(&samples(20_000, 100 * k + j as u64 + 1));
            h.add_missed(k + j as u64);
            h.record(u64::MAX); // one clamped sample
            w.write_interval(tag, Duration::from_secs(k), Duration::from_secs(1), &h)
                .unwrap();
            written.push((tag.to_string(), k, h));
        }
    }
    let bytes = w.into_inner();
    let read = read_interval_log(&bytes).unwrap();
    assert_eq!(read.len(), written.len());
    for (r, (tag, k, h)) in read.iter().zip(&written) {
        let mem = h.histogram();
        assert_eq!(r.tag.as_deref(), Some(tag.as_str()));
        assert_eq!(r.start, Duration::from_secs(*k));
        assert_eq!(r.length, Duration::from_secs(1));
        assert_eq!(r.histogram.len(), mem.len());
        assert_eq!(r.histogram.min(), mem.min());
        assert_eq!(r.histogram.max(), mem.max());
        for q in [0.5, 0.9, 0.99, 0.999, 0.9999] {
            assert_eq!(
                r.histogram.value_at_quantile(q),
                mem.value_at_quantile(q),
                "q={q}"
            );
        }
        assert_eq!(r.max_column, mem.max() as f64);
        assert_eq!(r.missed, h.missed());
        assert_eq!(r.clamped, 1);
    }
}

#[test]
fn interval_log_untagged_line_reads_back_without_tag() {
    let mut w = IntervalLogWriter::new(Vec::new(), UNIX_EPOCH).unwrap();
    let h = hist_of(&[1_000, 2_000]);
    w.write_interval(
        "",
        Duration::from_millis(1500),
        Duration::from_millis(250),
        &h,
    )
    .unwrap();
    let read = read_interval_log(&w.into_inner()).unwrap();
    assert_eq!(read.len(), 1);
    assert_eq!(read[0].tag, None);
    assert_eq!(read[0].start, Duration::from_millis(1500));
    assert_eq!(read[0].length, Duration::from_millis(250));
    assert_eq!(read[0].histogram.len(), 2);
}

#[test]
fn cyclictest_file_bins_and_footer_match_the_samples() {
    // Samples at k us + offset (< 0.4 us), below 1 ms, land in bin k exactly (HdrHistogram
    // buckets are at most 512 ns wide there); 500 bins, so the tail overflows.
    let max_us = 500;
    let mut cols = Vec::new();
    let mut raw: Vec<Vec<u64>> = Vec::new();
    for c in 0..3_u64 {
        let vals: Vec<u64> = samples(30_000, c + 11)
            .iter()
            .map(|&v| (v % 1_000_000) / 1000 * 1000 + (v % 400))
            .collect();
        let mut h = hist_of(&vals);
        h.add_missed(c * 5);
        cols.push(h);
        raw.push(vals);
    }
    let refs: Vec<&LatencyHist> = cols.iter().collect();
    let mut out = Vec::new();
    write_cyclictest_hist(&refs, max_us, &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    let p = parse_cyclictest_hist(&text).unwrap();

    assert_eq!(p.bins.len(), 3);
    for (c, vals) in raw.iter().enumerate() {
        let us: Vec<u64> = vals.iter().map(|v| v / 1000).collect();
        let overflows = us.iter().filter(|&&u| u >= max_us as u64).count() as u64;
        assert!(overflows > 0, "the tail reaches past {max_us} us");
        assert_eq!(p.bins[c].len(), max_us);
        let sum: u64 = p.bins[c].iter().sum();
        assert_eq!(sum, vals.len() as u64 - overflows);
        assert_eq!(p.total[c], sum);
        assert_eq!(p.overflows[c], overflows);
        for (b, &count) in p.bins[c].iter().enumerate() {
            assert_eq!(
                count,
                us.iter().filter(|&&u| u == b as u64).count() as u64,
                "bin {b}"
            );
        }
        assert_eq!(p.min_us[c], *us.iter().min().unwrap());
        assert_eq!(p.max_us[c], *us.iter().max().unwrap());
        assert_eq!(p.avg_us[c], us.iter().sum::<u64>() / us.len() as u64);
        assert_eq!(p.missed[c], c as u64 * 5);
    }
    // The per-thread overflow lines, cyclictest style.
    assert!(text.contains(&format!("# Thread 0: # {:05} others\n", p.overflows[0])));
    assert!(text.ends_with("# Missed Periods: 00000 00005 00010\n\n"));
}

#[test]
fn bare_loop_smoke_accounts_for_every_period() {
    let period_ns = 1_000_000;
    let mut h = LatencyHist::new(10_000_000_000);
    let s = bare_loop(period_ns, 200, &mut h);
    assert_eq!(s.cycles_run, 200);
    assert_eq!(h.count(), s.cycles_run);
    assert_eq!(h.missed(), s.missed);
    // Whatever the machine does: the last wake lies at or after the last release, before the
    // next one, so elapsed covers exactly the run and missed periods.
    let periods = s.cycles_run + s.missed;
    assert!(s.elapsed_ns >= periods * period_ns, "{s:?}");
    assert!(s.elapsed_ns < (periods + 1) * period_ns, "{s:?}");
}
