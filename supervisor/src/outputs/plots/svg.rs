//! The SVG line-plot engine of every plot (docs/DESIGN.md section 5): [`plot_lines`] and its shorthand
//! [`plot_time_series`], the house style (size, fonts, the Tableau 10 palette) and the reduction of long
//! series for drawing.
//!
//! Plotters' SVG backend without fonts: text is SVG `<text>` in the viewer's sans-serif font. Every plot
//! has a title, axis titles with units and, with more than one line, a legend in a band below the plot
//! (never over the data, [`super::legend`]). Long series are reduced for drawing to the minimum and maximum
//! of each of [`DRAW_BUCKETS`] buckets, which keeps every peak; lines break at non-finite values.

use std::ops::Range;
use std::path::Path;

use plotters::prelude::*;

use super::legend::{draw_legend, note, split_legend, LegendEntry};
use crate::error::CliError;

/// Figure size in pixels.
pub const WIDTH_PX: u32 = 1200;
pub const HEIGHT_PX: u32 = 700;
/// Series longer than twice this are drawn as per-bucket minimum and maximum.
pub const DRAW_BUCKETS: usize = 2000;
pub(super) const FONT: &str = "sans-serif";
pub(super) const TITLE_PT: u32 = 26;
pub(super) const AXIS_TITLE_PT: u32 = 20;
pub(super) const TICK_PT: u32 = 18;
pub(super) const LEGEND_PT: u32 = 17;

/// Line colours (Tableau 10): distinct, readable on white, in this order.
pub(super) const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// One line of a plot.
#[derive(Debug, Clone, Copy)]
pub struct PlotSeries<'a> {
    pub name: &'a str,
    pub x: &'a [f64],
    pub y: &'a [f64],
    /// Palette index (modulo 10).
    pub color: usize,
    /// Dashed (set points), else solid.
    pub dashed: bool,
}

/// A line plot on linear axes.
#[derive(Debug, Clone)]
pub struct LinePlot<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: Vec<PlotSeries<'a>>,
}

/// A titled time-series plot with axis titles and a legend; series `(name, x, y)` get the palette's colours
/// in order, solid lines.
pub fn plot_time_series(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(&str, &[f64], &[f64])],
) -> Result<(), CliError> {
    plot_lines(
        path,
        &LinePlot {
            title,
            x_label,
            y_label,
            series: series
                .iter()
                .enumerate()
                .map(|(i, &(name, x, y))| PlotSeries {
                    name,
                    x,
                    y,
                    color: i,
                    dashed: false,
                })
                .collect(),
        },
    )
}

/// Draws `plot` into the SVG file `path`.
pub fn plot_lines(path: &Path, plot: &LinePlot) -> Result<(), CliError> {
    if plot.series.is_empty() {
        return Err(CliError::infra(format!(
            "plot {}: no series",
            path.display()
        )));
    }
    if let Some(s) = plot.series.iter().find(|s| s.x.len() != s.y.len()) {
        return Err(CliError::infra(format!(
            "plot {}: series {:?} has {} x and {} y values",
            path.display(),
            s.name,
            s.x.len(),
            s.y.len()
        )));
    }
    let reduced: Vec<Vec<Vec<(f64, f64)>>> = plot
        .series
        .iter()
        .map(|s| finite_runs(&reduce_for_drawing(s.x, s.y)))
        .collect();
    let points = || reduced.iter().flatten().flatten();
    let x_range = padded_range(points().map(|p| p.0), 0.0);
    let y_range = padded_range(points().map(|p| p.1), 0.05);
    let has_data = points().next().is_some();

    let err = |e: &dyn std::fmt::Display| plot_error(path, e);
    let root = SVGBackend::new(path, (WIDTH_PX, HEIGHT_PX)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let body = root
        .titled(plot.title, (FONT, TITLE_PT).into_font())
        .map_err(|e| err(&e))?;
    let names: Vec<&str> = plot.series.iter().map(|s| s.name).collect();
    let (area, legend) = split_legend(&body, &names);
    let mut chart = ChartBuilder::on(&area)
        .margin(12)
        .margin_right(48)
        .x_label_area_size(60)
        .y_label_area_size(95)
        .build_cartesian_2d(x_range.clone(), y_range.clone())
        .map_err(|e| err(&e))?;
    let (x_dec, y_dec) = (decimals_for(&x_range), decimals_for(&y_range));
    let x_fmt = move |v: &f64| format!("{v:.x_dec$}");
    let y_fmt = move |v: &f64| format!("{v:.y_dec$}");
    chart
        .configure_mesh()
        .x_desc(plot.x_label)
        .y_desc(plot.y_label)
        .x_labels(12)
        .y_labels(10)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style((FONT, TICK_PT))
        .axis_desc_style((FONT, AXIS_TITLE_PT))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(200, 200, 200))
        .draw()
        .map_err(|e| err(&e))?;
    for (s, runs) in plot.series.iter().zip(&reduced) {
        let style = PALETTE[s.color % PALETTE.len()].stroke_width(2);
        for run in runs {
            if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(run.iter().copied(), 10, 6, style))
                    .map_err(|e| err(&e))?;
            } else {
                chart
                    .draw_series(LineSeries::new(run.iter().copied(), style))
                    .map_err(|e| err(&e))?;
            }
        }
    }
    if !has_data {
        note(&area, "no finite data").map_err(|e| err(&e))?;
    }
    if let Some(legend) = legend {
        let entries: Vec<LegendEntry> = plot
            .series
            .iter()
            .map(|s| LegendEntry {
                name: s.name.to_owned(),
                color: PALETTE[s.color % PALETTE.len()],
                dashed: s.dashed,
            })
            .collect();
        draw_legend(&legend, &entries).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

pub(super) fn plot_error(path: &Path, e: &dyn std::fmt::Display) -> CliError {
    CliError::infra(format!("plot {}: {e}", path.display()))
}

/// Decimals for tick labels of a range cut into about 10 steps.
pub(super) fn decimals_for(r: &Range<f64>) -> usize {
    let step = (r.end - r.start).abs() / 10.0;
    if !(step.is_finite() && step > 0.0) {
        return 2;
    }
    (-step.log10().floor()).clamp(0.0, 9.0) as usize
}

/// The range of the finite values, widened by `pad` of its span on each side; a flat or empty range is
/// widened to something drawable.
fn padded_range(values: impl Iterator<Item = f64>, pad: f64) -> Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return 0.0..1.0;
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(lo.abs()).max(1e-300) {
        let d = (hi.abs() * 0.05).max(1e-3);
        return lo - d..hi + d;
    }
    let d = (hi - lo) * pad;
    lo - d..hi + d
}

/// At most 2 * [`DRAW_BUCKETS`] points: for long series, the minimum and maximum of each bucket of
/// consecutive samples, in their order. Non-finite samples are kept (they break the line).
fn reduce_for_drawing(x: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len());
    if n <= 2 * DRAW_BUCKETS {
        return x.iter().copied().zip(y.iter().copied()).take(n).collect();
    }
    let mut out = Vec::with_capacity(2 * DRAW_BUCKETS + 2);
    for b in 0..DRAW_BUCKETS {
        let (i0, i1) = (b * n / DRAW_BUCKETS, (b + 1) * n / DRAW_BUCKETS);
        let mut lo: Option<usize> = None;
        let mut hi: Option<usize> = None;
        for i in i0..i1 {
            if !y[i].is_finite() {
                out.push((x[i], y[i]));
                continue;
            }
            if lo.is_none_or(|l| y[i] < y[l]) {
                lo = Some(i);
            }
            if hi.is_none_or(|h| y[i] > y[h]) {
                hi = Some(i);
            }
        }
        match (lo, hi) {
            (Some(l), Some(h)) if l == h => out.push((x[l], y[l])),
            (Some(l), Some(h)) => {
                let (a, b) = if l < h { (l, h) } else { (h, l) };
                out.push((x[a], y[a]));
                out.push((x[b], y[b]));
            }
            _ => {}
        }
    }
    out
}

/// The runs of consecutive finite points (a line breaks at NaN or infinity).
fn finite_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut cur = Vec::new();
    for &(x, y) in points {
        if x.is_finite() && y.is_finite() {
            cur.push((x, y));
        } else if !cur.is_empty() {
            runs.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn tmp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("eha-plots-svg-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn time_series_svg_has_title_axis_titles_and_legend() {
        let dir = tmp_dir("ts");
        let t: Vec<f64> = (0..3000).map(|k| k as f64 * 1e-3).collect();
        let a: Vec<f64> = t.iter().map(|x| (6.0 * x).sin()).collect();
        let b: Vec<f64> = t.iter().map(|x| if *x < 1.0 { 0.0 } else { 0.5 }).collect();
        let p = dir.join("ts.svg");
        plot_time_series(
            &p,
            "Test signal",
            "time (s)",
            "angle (deg)",
            &[("measured", &t, &a), ("set point", &t, &b)],
        )
        .unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        for text in [
            "Test signal",
            "time (s)",
            "angle (deg)",
            "measured",
            "set point",
        ] {
            assert!(svg.contains(text), "{text} missing");
        }
        assert!(svg.contains("<polyline"), "no line drawn");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_plot_input_is_an_error_not_a_panic() {
        let dir = tmp_dir("bad");
        let p = dir.join("x.svg");
        assert!(plot_time_series(&p, "t", "x", "y", &[]).is_err());
        assert!(plot_time_series(&p, "t", "x", "y", &[("a", &[1.0, 2.0], &[1.0])]).is_err());
        // All-NaN and flat data still draw.
        plot_time_series(
            &p,
            "t",
            "x",
            "y",
            &[("a", &[1.0, 2.0], &[f64::NAN, f64::NAN])],
        )
        .unwrap();
        plot_time_series(&p, "t", "x", "y", &[("a", &[1.0, 2.0], &[3.0, 3.0])]).unwrap();
        assert!(plot_time_series(
            Path::new("/nonexistent-eha/x.svg"),
            "t",
            "x",
            "y",
            &[("a", &[1.0, 2.0], &[1.0, 2.0])]
        )
        .is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reduction_keeps_the_peaks_and_lines_break_at_nan() {
        let n = 100_000;
        let x: Vec<f64> = (0..n).map(|k| k as f64).collect();
        let mut y = vec![0.0; n];
        y[54_321] = 7.0;
        y[12_345] = -3.0;
        let r = reduce_for_drawing(&x, &y);
        assert!(r.len() <= 2 * DRAW_BUCKETS);
        assert!(r.contains(&(54_321.0, 7.0)) && r.contains(&(12_345.0, -3.0)));
        assert!(r.windows(2).all(|w| w[0].0 <= w[1].0));
        let runs = finite_runs(&[(0.0, 1.0), (1.0, f64::NAN), (2.0, 2.0), (3.0, 3.0)]);
        assert_eq!(runs, vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]);
    }

    #[test]
    fn decimals_and_ranges() {
        assert_eq!(decimals_for(&(0.0..1.0)), 1);
        assert_eq!(decimals_for(&(0.0..200.0)), 0);
        let r = padded_range([3.0, 3.0].into_iter(), 0.05);
        assert!(r.start < 3.0 && r.end > 3.0);
    }
}
