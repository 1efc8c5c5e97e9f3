//! SVG plots of a run (DESIGN.md section 5): time series ([`plot_time_series`], [`plot_lines`]), the seed
//! paper's figures 16-21 plus the aerodynamic torque from the in-memory trace ([`plot_figures`] with
//! [`paper_figures`]), and latency plots of the benches ([`plot_latency_percentiles`], HdrHistogram's
//! percentile-distribution plot; [`plot_latency_histogram`], OSADL's log-count histogram).
//!
//! Plotters' SVG backend without fonts: text is SVG `<text>` in the viewer's sans-serif font. Every plot
//! has a title, axis titles with units and, with more than one line, a legend in a band below the plot
//! (never over the data). Long series are reduced for drawing to the minimum and maximum of each of
//! [`DRAW_BUCKETS`] buckets, which keeps every peak; lines break at non-finite values.

// Generic output machinery: some of it serves commands not wired yet (replay's divergence search, the
// benches' latency plots, reading traces back). Remove this allow once they are.
#![allow(dead_code)]

use std::ops::Range;
use std::path::{Path, PathBuf};

use latency::export::percentiles::{parse_percentiles, write_percentiles};
use latency::hist::LatencyHist;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::trace::TraceData;
use crate::error::CliError;

/// Figure size in pixels.
pub const WIDTH_PX: u32 = 1200;
pub const HEIGHT_PX: u32 = 700;
/// Series longer than twice this are drawn as per-bucket minimum and maximum.
pub const DRAW_BUCKETS: usize = 2000;
const FONT: &str = "sans-serif";
const TITLE_PT: u32 = 26;
const AXIS_TITLE_PT: u32 = 20;
const TICK_PT: u32 = 18;
const LEGEND_PT: u32 = 17;

/// Line colours (Tableau 10): distinct, readable on white, in this order.
const PALETTE: [RGBColor; 10] = [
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

/// One line of a paper figure: a trace column, its legend text, colour and dash.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureSeries {
    pub column: String,
    pub label: String,
    pub color: usize,
    pub dashed: bool,
}

/// A figure drawn from trace columns against `t_s`; values multiplied by `scale` (for units such as mm or
/// bar, which `y_label` names).
#[derive(Debug, Clone, PartialEq)]
pub struct FigureSpec {
    pub file: String,
    pub title: String,
    pub y_label: String,
    pub scale: f64,
    pub series: Vec<FigureSeries>,
}

fn fs(column: &str, label: &str, color: usize, dashed: bool) -> FigureSeries {
    FigureSeries {
        column: column.into(),
        label: label.into(),
        color,
        dashed,
    }
}

fn fig(
    file: &str,
    title: &str,
    y_label: &str,
    scale: f64,
    series: Vec<FigureSeries>,
) -> FigureSpec {
    FigureSpec {
        file: file.into(),
        title: title.into(),
        y_label: y_label.into(),
        scale,
        series,
    }
}

/// The time column the figures use.
pub const TIME_COLUMN: &str = "t_s";

/// The seed paper's figures 16-21 and the aerodynamic torque, with the trace columns they look for (the
/// plant's and controller's column names). Set points are dashed, in the colour of their signal. Figure 20
/// comes twice: the phase currents (their set points `i_a_ref_a`, ... are drawn when the trace has them)
/// and the dq currents with their set points.
pub fn paper_figures() -> Vec<FigureSpec> {
    vec![
        fig(
            "fig16_jack_position.svg",
            "Fig. 16 - Hydraulic jack position",
            "jack position, rod relative to body (mm)",
            1e3,
            vec![
                fs("x_jack_m", "jack position (sensor)", 0, false),
                fs("x_jack_ref_m", "jack position set point", 0, true),
            ],
        ),
        fig(
            "fig17_elevator_position.svg",
            "Fig. 17 - Elevator position",
            "elevator angle (deg)",
            1.0,
            vec![
                fs(
                    "elevator_angle_deg",
                    "elevator angle (surface sensor)",
                    0,
                    false,
                ),
                fs(
                    "theta_controlled_deg",
                    "controlled angle (position loop)",
                    2,
                    false,
                ),
                fs("theta_ref_deg", "elevator angle set point", 3, true),
            ],
        ),
        fig(
            "fig18_pump_machine_speed.svg",
            "Fig. 18 - Pump-machine speed",
            "speed (rad/s)",
            1.0,
            vec![
                fs("omega_motor_rad_s", "motor and pump speed", 0, false),
                fs("omega_ref_rad_s", "speed set point", 0, true),
            ],
        ),
        fig(
            "fig19_torques.svg",
            "Fig. 19 - Machine and pump torques",
            "torque (N m)",
            1.0,
            vec![
                fs("cem_nm", "machine torque Cem", 0, false),
                fs("cem_ref_nm", "machine torque set point", 0, true),
                fs("pump_torque_nm", "pump torque", 1, false),
            ],
        ),
        fig(
            "fig20_phase_currents.svg",
            "Fig. 20 - Stator phase currents and set points",
            "phase current (A)",
            1.0,
            vec![
                fs("i_a_a", "ia", 0, false),
                fs("i_b_a", "ib", 1, false),
                fs("i_c_a", "ic", 2, false),
                fs("i_a_ref_a", "ia set point", 0, true),
                fs("i_b_ref_a", "ib set point", 1, true),
                fs("i_c_ref_a", "ic set point", 2, true),
            ],
        ),
        fig(
            "fig20_dq_currents.svg",
            "Fig. 20 (dq frame) - Stator currents isd, isq and set points",
            "current (A)",
            1.0,
            vec![
                fs("isd_a", "isd", 0, false),
                fs("isq_a", "isq", 1, false),
                fs("isd_ref_a", "isd set point", 0, true),
                fs("isq_ref_a", "isq set point", 1, true),
            ],
        ),
        fig(
            "fig21_chamber_pressures.svg",
            "Fig. 21 - Pressures in chambers 1 and 2",
            "pressure, absolute (bar)",
            1e-5,
            vec![
                fs("p1_pa", "chamber 1 (extends the jack)", 0, false),
                fs("p2_pa", "chamber 2", 1, false),
                fs("p_acc_pa", "accumulator", 7, true),
            ],
        ),
        fig(
            "aero_torque.svg",
            "Aerodynamic hinge torque on the elevator",
            "torque (N m)",
            1.0,
            vec![fs("aero_torque_nm", "aerodynamic hinge torque", 3, false)],
        ),
    ]
}

/// What [`plot_figures`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FigureReport {
    pub written: Vec<PathBuf>,
    /// Figures not drawn (none of their columns, or no time column), with the reason.
    pub skipped: Vec<String>,
    /// Series left out of drawn figures: (file, column).
    pub missing: Vec<(String, String)>,
}

/// Draws each figure of `specs` whose columns are in `data` into `dir`, titles suffixed with
/// `" - {title_suffix}"` when it is not empty (e.g. the scenario's name). A figure with none of its columns
/// is skipped, one with some drawn with those; neither is an error.
pub fn plot_figures(
    dir: &Path,
    data: &TraceData,
    specs: &[FigureSpec],
    title_suffix: &str,
) -> Result<FigureReport, CliError> {
    let mut report = FigureReport::default();
    let Some(t) = data.column(TIME_COLUMN) else {
        report.skipped = specs
            .iter()
            .map(|s| format!("{}: no {TIME_COLUMN} column", s.file))
            .collect();
        return Ok(report);
    };
    for spec in specs {
        let mut scaled: Vec<(&FigureSeries, Vec<f64>)> = Vec::new();
        for s in &spec.series {
            match data.column(&s.column) {
                Some(y) => scaled.push((s, y.iter().map(|v| v * spec.scale).collect())),
                None => report.missing.push((spec.file.clone(), s.column.clone())),
            }
        }
        if scaled.is_empty() {
            let cols: Vec<&str> = spec.series.iter().map(|s| s.column.as_str()).collect();
            report
                .skipped
                .push(format!("{}: no column of {}", spec.file, cols.join(", ")));
            continue;
        }
        let title = if title_suffix.is_empty() {
            spec.title.clone()
        } else {
            format!("{} - {title_suffix}", spec.title)
        };
        let plot = LinePlot {
            title: &title,
            x_label: "time (s)",
            y_label: &spec.y_label,
            series: scaled
                .iter()
                .map(|(s, y)| PlotSeries {
                    name: &s.label,
                    x: t,
                    y,
                    color: s.color,
                    dashed: s.dashed,
                })
                .collect(),
        };
        let path = dir.join(&spec.file);
        plot_lines(&path, &plot)?;
        report.written.push(path);
    }
    Ok(report)
}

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

struct LegendEntry {
    name: String,
    color: RGBColor,
    dashed: bool,
}

/// Estimated width of `text` in pixels at `pt` (DejaVu Sans averages about 0.45 em per character; 0.5
/// leaves room for wider fonts).
fn text_width_px(text: &str, pt: u32) -> u32 {
    text.chars().count() as u32 * pt / 2
}

/// Legend layout: entries in a grid of equal cells, as many columns as fit the width.
fn legend_grid(names: &[&str], width_px: u32) -> (u32, u32, u32) {
    let longest = names
        .iter()
        .map(|n| text_width_px(n, LEGEND_PT))
        .max()
        .unwrap_or(0);
    let cell = (64 + longest).min(width_px.saturating_sub(24)).max(1);
    let cols = ((width_px.saturating_sub(24)) / cell).clamp(1, names.len().max(1) as u32);
    let rows = (names.len() as u32).div_ceil(cols);
    (cell, cols, rows)
}

const LEGEND_ROW_PX: u32 = LEGEND_PT * 17 / 10;

/// Splits off a legend band below the plot when there are at least two lines (one line needs none: the
/// title and the axis title say what it is). The band never covers data.
fn split_legend<'a>(
    body: &DrawingArea<SVGBackend<'a>, Shift>,
    names: &[&str],
) -> (
    DrawingArea<SVGBackend<'a>, Shift>,
    Option<DrawingArea<SVGBackend<'a>, Shift>>,
) {
    if names.len() < 2 {
        return (body.clone(), None);
    }
    let (w, h) = body.dim_in_pixel();
    let (_, _, rows) = legend_grid(names, w);
    let band = (rows * LEGEND_ROW_PX + 22).min(h / 3);
    let (plot, legend) = body.split_vertically(h - band);
    (plot, Some(legend))
}

fn draw_legend(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    entries: &[LegendEntry],
) -> Result<(), DrawingAreaErrorKind<<SVGBackend<'static> as DrawingBackend>::ErrorType>> {
    let (w, h) = area.dim_in_pixel();
    let names: Vec<&str> = entries.iter().map(|e| e.name.as_str()).collect();
    let (cell, cols, rows) = legend_grid(&names, w);
    let row = LEGEND_ROW_PX as i32;
    let font = (FONT, LEGEND_PT).into_font().color(&BLACK);
    // Centred box around the grid.
    let grid_w = (cell * cols) as i32;
    let x0 = ((w as i32 - grid_w) / 2).max(4);
    let top = 6;
    area.draw(&Rectangle::new(
        [
            (x0 - 4, top),
            (
                x0 + grid_w + 4,
                (top + row * rows as i32 + 10).min(h as i32 - 1),
            ),
        ],
        RGBColor(170, 170, 170).stroke_width(1),
    ))?;
    for (i, e) in entries.iter().enumerate() {
        let (c, r) = ((i as u32 % cols) as i32, (i as u32 / cols) as i32);
        let x = x0 + 8 + c * cell as i32;
        let y = top + 5 + r * row + row / 2;
        let style = e.color.stroke_width(3);
        if e.dashed {
            for dx in [0, 16] {
                area.draw(&PathElement::new(
                    vec![(x + dx, y), (x + dx + 10, y)],
                    style,
                ))?;
            }
        } else {
            area.draw(&PathElement::new(vec![(x, y), (x + 30, y)], style))?;
        }
        area.draw(&Text::new(
            e.name.clone(),
            (x + 40, y - (LEGEND_PT as i32) / 2),
            font.clone(),
        ))?;
    }
    Ok(())
}

fn note(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    text: &str,
) -> Result<(), DrawingAreaErrorKind<<SVGBackend<'static> as DrawingBackend>::ErrorType>> {
    let (w, h) = area.dim_in_pixel();
    area.draw(&Text::new(
        text.to_owned(),
        (w as i32 / 2 - 60, h as i32 / 2),
        (FONT, AXIS_TITLE_PT)
            .into_font()
            .color(&RGBColor(120, 120, 120)),
    ))
}

fn plot_error(path: &Path, e: &dyn std::fmt::Display) -> CliError {
    CliError::infra(format!("plot {}: {e}", path.display()))
}

/// Decimals for tick labels of a range cut into about 10 steps.
fn decimals_for(r: &Range<f64>) -> usize {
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

    fn tmp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("eha-plots-{tag}-{}", std::process::id()));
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
    fn figures_skip_absent_columns_and_scale_units() {
        let dir = tmp_dir("figs");
        let t: Vec<f64> = (0..500).map(|k| k as f64 * 1e-3).collect();
        let x: Vec<f64> = t.iter().map(|v| 0.01 * v).collect();
        let data = TraceData::from_columns(
            vec!["t_s".into(), "x_jack_m".into(), "p1_pa".into()],
            vec![t.clone(), x, vec![2e6; 500]],
        )
        .unwrap();
        let r = plot_figures(&dir, &data, &paper_figures(), "unit test").unwrap();
        let names: Vec<String> = r
            .written
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            ["fig16_jack_position.svg", "fig21_chamber_pressures.svg"]
        );
        assert_eq!(r.skipped.len(), paper_figures().len() - 2);
        assert!(r
            .missing
            .contains(&("fig16_jack_position.svg".into(), "x_jack_ref_m".into())));
        let svg = std::fs::read_to_string(dir.join("fig21_chamber_pressures.svg")).unwrap();
        // 2e6 Pa is drawn as 20 bar: the axis is labelled around 20.
        assert!(svg.contains("Fig. 21") && svg.contains("unit test") && svg.contains("20.0"));
        // No time column: everything skipped, no error.
        let no_t = TraceData::from_columns(vec!["x_jack_m".into()], vec![vec![1.0]]).unwrap();
        let r = plot_figures(&dir, &no_t, &paper_figures(), "").unwrap();
        assert!(r.written.is_empty() && r.skipped.len() == paper_figures().len());
        std::fs::remove_dir_all(&dir).unwrap();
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
        assert_eq!(decimals_for(&(0.0..1.0)), 1);
        assert_eq!(decimals_for(&(0.0..200.0)), 0);
        let r = padded_range([3.0, 3.0].into_iter(), 0.05);
        assert!(r.start < 3.0 && r.end > 3.0);
    }
}
