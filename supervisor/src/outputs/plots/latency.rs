//! Latency plots of the benches (`eha bench`): HdrHistogram's percentile-distribution plot
//! ([`plot_latency_percentiles`]) and OSADL's log-count histogram ([`plot_latency_histogram`]), in the
//! house style of [`super::svg`].

use std::path::Path;

use latency::export::percentiles::{parse_percentiles, write_percentiles};
use latency::hist::LatencyHist;
use plotters::prelude::*;

use super::legend::{draw_legend, note, split_legend, LegendEntry};
use super::svg::{
    decimals_for, plot_error, AXIS_TITLE_PT, FONT, HEIGHT_PX, PALETTE, TICK_PT, TITLE_PT, WIDTH_PX,
};
use crate::error::CliError;

/// HdrHistogram's percentile-distribution plot: latency (µs, linear) against the percentile on a log axis
/// of 1/(1 - percentile), labelled 0 %, 90 %, 99 %, 99.9 %, ... The points are the rows of the percentile
/// file ([`latency::export::percentiles`]); the 100 % row is placed at 1/(1 - p) = the sample count. The
/// legend gives each histogram's p99.9 and max.
pub fn plot_latency_percentiles(
    path: &Path,
    title: &str,
    hists: &[(&str, &LatencyHist)],
) -> Result<(), CliError> {
    let err = |e: &dyn std::fmt::Display| plot_error(path, e);
    let mut curves: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (name, h) in hists {
        let mut text = Vec::new();
        write_percentiles(h, &mut text).map_err(|e| err(&e))?;
        let rows = parse_percentiles(&String::from_utf8_lossy(&text)).map_err(|e| err(&e))?;
        let count = h.count().max(1) as f64;
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| (r.inverse.unwrap_or(count).max(1.0), r.value))
            .collect();
        let s = h.summary();
        let label = format!(
            "{name}: p99.9 {:.1} µs, max {:.1} µs, {} samples",
            s.p999_ns as f64 / 1e3,
            s.max_ns as f64 / 1e3,
            s.count
        );
        curves.push((label, pts));
    }
    let x_max_seen = curves
        .iter()
        .flat_map(|c| c.1.iter().map(|p| p.0))
        .fold(10.0_f64, f64::max);
    let decades = x_max_seen.log10().ceil().max(1.0) as i32;
    let x_max = 10_f64.powi(decades);
    let y_top = curves
        .iter()
        .flat_map(|c| c.1.iter().map(|p| p.1))
        .fold(0.0_f64, f64::max);
    let y_range = 0.0..if y_top > 0.0 { y_top * 1.08 } else { 1.0 };
    let y_dec = decimals_for(&y_range);

    let root = SVGBackend::new(path, (WIDTH_PX, HEIGHT_PX)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let body = root
        .titled(title, (FONT, TITLE_PT).into_font())
        .map_err(|e| err(&e))?;
    let names: Vec<&str> = curves.iter().map(|c| c.0.as_str()).collect();
    let (area, legend) = split_legend(&body, &names);
    let mut chart = ChartBuilder::on(&area)
        .margin(12)
        .margin_right(48)
        .x_label_area_size(60)
        .y_label_area_size(95)
        .build_cartesian_2d((1.0..x_max).log_scale(), y_range)
        .map_err(|e| err(&e))?;
    let x_fmt = |v: &f64| percentile_label(*v);
    let y_fmt = move |v: &f64| format!("{v:.y_dec$}");
    chart
        .configure_mesh()
        .x_desc("percentile (log scale of 1/(1 - percentile))")
        .y_desc("latency (µs)")
        .x_labels(decades as usize + 1)
        .y_labels(10)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style((FONT, TICK_PT))
        .axis_desc_style((FONT, AXIS_TITLE_PT))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(200, 200, 200))
        .draw()
        .map_err(|e| err(&e))?;
    for (i, (_, pts)) in curves.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(|e| err(&e))?;
    }
    if curves.iter().all(|c| c.1.is_empty()) {
        note(&area, "no samples").map_err(|e| err(&e))?;
    }
    if let Some(legend) = legend {
        let entries: Vec<LegendEntry> = curves
            .iter()
            .enumerate()
            .map(|(i, c)| LegendEntry {
                name: c.0.clone(),
                color: PALETTE[i % PALETTE.len()],
                dashed: false,
            })
            .collect();
        draw_legend(&legend, &entries).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

/// `1/(1-p)` at a power of ten as a percentile label: 1 -> "0%", 10 -> "90%", 1000 -> "99.9%"; other
/// values unlabelled.
fn percentile_label(v: f64) -> String {
    let k = v.log10().round();
    if (v.log10() - k).abs() > 1e-6 || k < 0.0 {
        return String::new();
    }
    if k == 0.0 {
        return "0%".into();
    }
    let nines = k as usize;
    // 100 (1 - 10^-k): 90, 99, 99.9, 99.99, ...
    if nines == 1 {
        return "90%".into();
    }
    let mut s = String::from("99");
    if nines > 2 {
        s.push('.');
        s.push_str(&"9".repeat(nines - 2));
    }
    s.push('%');
    s
}

/// OSADL-style latency histogram: sample count per latency bin on a log axis, one line per histogram,
/// zero bins left out (a bin alone between zeros is marked with a dot, so isolated outliers show). Bins are
/// 1, 2 or 5 × 10^k ns wide, the smallest giving at most 200 bins up to the largest sample (1 µs up to
/// 200 µs, as cyclictest bins). A sample counts in the bin of its HdrHistogram bucket's highest equivalent
/// value, as the cyclictest export does.
pub fn plot_latency_histogram(
    path: &Path,
    title: &str,
    hists: &[(&str, &LatencyHist)],
) -> Result<(), CliError> {
    let err = |e: &dyn std::fmt::Display| plot_error(path, e);
    let max_ns = hists
        .iter()
        .map(|(_, h)| h.histogram().max())
        .max()
        .unwrap_or(0);
    let bin_ns = nice_bin_ns(max_ns, 200);
    let n_bins = (max_ns / bin_ns + 1) as usize;
    let mut curves: Vec<(String, Vec<u64>)> = Vec::new();
    for (name, h) in hists {
        let mut bins = vec![0_u64; n_bins];
        for v in h.histogram().iter_recorded() {
            let b = (v.value_iterated_to() / bin_ns) as usize;
            if let Some(slot) = bins.get_mut(b) {
                *slot += v.count_at_value();
            }
        }
        let s = h.summary();
        curves.push((
            format!(
                "{name}: max {:.1} µs, {} samples",
                s.max_ns as f64 / 1e3,
                s.count
            ),
            bins,
        ));
    }
    let top = curves
        .iter()
        .flat_map(|c| c.1.iter().copied())
        .max()
        .unwrap_or(0)
        .max(1);
    let y_max = 10_f64.powf((top as f64).log10().ceil().max(1.0));
    let bin_us = bin_ns as f64 / 1e3;
    let x_range = 0.0..((n_bins as f64 + 1.0) * bin_us * 1.02).max(bin_us);
    let x_dec = decimals_for(&x_range);

    let root = SVGBackend::new(path, (WIDTH_PX, HEIGHT_PX)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let body = root
        .titled(title, (FONT, TITLE_PT).into_font())
        .map_err(|e| err(&e))?;
    let names: Vec<&str> = curves.iter().map(|c| c.0.as_str()).collect();
    let (area, legend) = split_legend(&body, &names);
    let mut chart = ChartBuilder::on(&area)
        .margin(12)
        .margin_right(48)
        .x_label_area_size(60)
        .y_label_area_size(95)
        .build_cartesian_2d(x_range, (0.5..y_max).log_scale())
        .map_err(|e| err(&e))?;
    let x_fmt = move |v: &f64| format!("{v:.x_dec$}");
    let y_fmt = |v: &f64| {
        let k = v.log10();
        if (k - k.round()).abs() < 1e-6 && k >= 0.0 {
            format!("{}", 10_u64.pow(k.round() as u32))
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .x_desc(format!("latency (µs), bins of {}", bin_label(bin_ns)))
        .y_desc("samples per bin (log scale)")
        .x_labels(12)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style((FONT, TICK_PT))
        .axis_desc_style((FONT, AXIS_TITLE_PT))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(200, 200, 200))
        .draw()
        .map_err(|e| err(&e))?;
    for (i, (_, bins)) in curves.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let centre = |b: usize| (b as f64 + 0.5) * bin_us;
        let mut run: Vec<(f64, f64)> = Vec::new();
        for (b, &n) in bins.iter().enumerate() {
            if n > 0 {
                run.push((centre(b), n as f64));
            }
            let ends = n == 0 || b + 1 == bins.len();
            if ends && !run.is_empty() {
                if run.len() == 1 {
                    chart
                        .draw_series(std::iter::once(Circle::new(run[0], 4, color.filled())))
                        .map_err(|e| err(&e))?;
                } else {
                    chart
                        .draw_series(LineSeries::new(run.iter().copied(), color.stroke_width(2)))
                        .map_err(|e| err(&e))?;
                }
                run.clear();
            }
        }
    }
    if curves.iter().all(|c| c.1.iter().all(|&n| n == 0)) {
        note(&area, "no samples").map_err(|e| err(&e))?;
    }
    if let Some(legend) = legend {
        let entries: Vec<LegendEntry> = curves
            .iter()
            .enumerate()
            .map(|(i, c)| LegendEntry {
                name: c.0.clone(),
                color: PALETTE[i % PALETTE.len()],
                dashed: false,
            })
            .collect();
        draw_legend(&legend, &entries).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

/// The smallest 1, 2 or 5 × 10^k ns bin giving at most `max_bins` bins up to `max_ns`.
fn nice_bin_ns(max_ns: u64, max_bins: u64) -> u64 {
    let mut decade = 1_u64;
    loop {
        for m in [1, 2, 5] {
            let b = m * decade;
            if max_ns / b < max_bins {
                return b;
            }
        }
        decade = decade.saturating_mul(10);
        if decade >= u64::MAX / 10 {
            return decade;
        }
    }
}

fn bin_label(bin_ns: u64) -> String {
    if bin_ns >= 1000 {
        format!("{} µs", bin_ns as f64 / 1e3)
    } else {
        format!("{bin_ns} ns")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn tmp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("eha-plots-lat-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn sample_hist(seed: u64, n: u64) -> LatencyHist {
        // A deterministic long-tailed distribution: ~5 us body, rare outliers to ~80 us.
        let mut h = LatencyHist::new(10_000_000);
        let mut s = seed;
        for _ in 0..n {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let u = ((s >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
            let v = 4_000.0 + 1_500.0 * (-u.ln()).powf(1.6);
            h.record(v as u64);
        }
        h
    }

    #[test]
    fn latency_plots_are_written_with_percentile_labels() {
        let dir = tmp_dir("lat");
        let a = sample_hist(1, 200_000);
        let b = sample_hist(2, 50_000);
        let p = dir.join("pct.svg");
        plot_latency_percentiles(
            &p,
            "Wake-up latency",
            &[("executor", &a), ("bare loop", &b)],
        )
        .unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        for t in [
            "Wake-up latency",
            "latency (µs)",
            "99.9%",
            "90%",
            "executor: p99.9",
        ] {
            assert!(svg.contains(t), "{t} missing");
        }
        let p = dir.join("hist.svg");
        plot_latency_histogram(
            &p,
            "Wake-up latency histogram",
            &[("executor", &a), ("bare", &b)],
        )
        .unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        assert!(svg.contains("samples per bin") && svg.contains("bins of"));
        // Empty histograms draw too.
        let e = LatencyHist::new(1000);
        plot_latency_histogram(&p, "empty", &[("none", &e)]).unwrap();
        plot_latency_percentiles(&p, "empty", &[("none", &e)]).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn labels_and_bins() {
        assert_eq!(percentile_label(1.0), "0%");
        assert_eq!(percentile_label(10.0), "90%");
        assert_eq!(percentile_label(100.0), "99%");
        assert_eq!(percentile_label(1e4), "99.99%");
        assert_eq!(percentile_label(20.0), "");
        assert_eq!(nice_bin_ns(150_000, 200), 1000);
        assert_eq!(nice_bin_ns(3_000, 200), 20);
        assert_eq!(nice_bin_ns(0, 200), 1);
    }
}
