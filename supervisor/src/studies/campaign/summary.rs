//! `summary.md` of a campaign directory and its plots: the outcome and expectation totals, the detection
//! coverage (% detected of the detectable), the outcome matrix (fault kind x magnitude -> counts per
//! outcome), the detection latency per fault kind (min, median, p90, max, ticks and ms), every trip with its
//! latency, the entries not as expected, the entries that missed, failed or could not run, and two SVG plots
//! (`plots/outcomes.svg`, `plots/latency.svg`, the latter on a log axis). Computed from the rows alone, so a
//! merge writes the same summary as the unsharded run.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;

use super::results::ShardInfo;
use super::run::{Row, OUTCOMES};
use super::throughput::{mib, Throughput};
use crate::error::CliError;

const FONT: &str = "sans-serif";

/// The outcome colours (same order as [`OUTCOMES`]).
const OUTCOME_COLORS: [RGBColor; 7] = [
    RGBColor(31, 119, 180),  // detected
    RGBColor(44, 160, 44),   // tolerated
    RGBColor(214, 39, 40),   // missed
    RGBColor(255, 127, 14),  // false_trip
    RGBColor(140, 200, 140), // nominal
    RGBColor(148, 103, 189), // failed
    RGBColor(90, 90, 90),    // error
];

fn mag_label(m: Option<f64>) -> String {
    match m {
        None => "-".to_string(),
        Some(m) if m != 0.0 && (m.abs() < 1e-3 || m.abs() >= 1e6) => format!("{m:e}"),
        Some(m) => m.to_string(),
    }
}

/// Nearest-rank percentile of sorted values (the default when there are none).
fn pct<T: Copy + Default>(sorted: &[T], p: f64) -> T {
    if sorted.is_empty() {
        return T::default();
    }
    let rank = libm::ceil(p / 100.0 * sorted.len() as f64).max(1.0) as usize;
    sorted[rank.min(sorted.len()) - 1]
}

/// The expectation values, in the order [`expectation_totals`] counts them.
pub const EXPECTATIONS: [&str; 3] = ["met", "not_met", "unknown"];

/// Entries per expectation: met, not met, unknown (error entries).
pub fn expectation_totals(rows: &[Row]) -> [usize; 3] {
    let mut t = [0; 3];
    for r in rows {
        t[EXPECTATIONS
            .iter()
            .position(|x| *x == r.expectation)
            .unwrap_or(2)] += 1;
    }
    t
}

/// Detection coverage: (detected, detectable) over the fault entries. Detectable: the fault showed, by a
/// trip at or after its injection (`detected`) or by taking the controlled variable past the tolerated
/// bound without one (`missed`); a `tolerated` fault needed no detection, a `false_trip` detected nothing,
/// an `error` entry did not run.
pub fn coverage(rows: &[Row]) -> (usize, usize) {
    let detected = rows.iter().filter(|r| r.outcome == "detected").count();
    let missed = rows.iter().filter(|r| r.outcome == "missed").count();
    (detected, detected + missed)
}

/// `17 of 19 detectable fault entries detected (89.5 %)`.
pub fn coverage_text(detected: usize, detectable: usize) -> String {
    if detectable == 0 {
        "no detectable fault entry (none detected, none missed)".to_string()
    } else {
        format!(
            "{detected} of {detectable} detectable fault entries detected ({:.1} %)",
            100.0 * detected as f64 / detectable as f64
        )
    }
}

/// A latency in ms for the tables: up to 4 decimals, trailing zeros dropped (0.1, 1.8, 250).
fn ms(v: f64) -> String {
    let t = format!("{v:.4}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    t.to_string()
}

/// Fault kinds in order of first appearance (the campaign's order).
fn kinds(rows: &[Row]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in rows {
        if !out.contains(&r.fault) {
            out.push(r.fault.clone());
        }
    }
    out
}

/// (fault, magnitude label) in order of first appearance, with counts per outcome.
fn matrix(rows: &[Row]) -> Vec<((String, String), [usize; 7])> {
    let mut out: Vec<((String, String), [usize; 7])> = Vec::new();
    for r in rows {
        let key = (r.fault.clone(), mag_label(r.magnitude));
        let i = OUTCOMES.iter().position(|o| *o == r.outcome).unwrap_or(6);
        match out.iter_mut().find(|(k, _)| *k == key) {
            Some((_, c)) => c[i] += 1,
            None => {
                let mut c = [0; 7];
                c[i] = 1;
                out.push((key, c));
            }
        }
    }
    out
}

fn opt<T: ToString>(v: &Option<T>) -> String {
    v.as_ref().map_or("-".to_string(), |x| x.to_string())
}

fn num(v: Option<f64>, prec: usize) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.prec$}"))
}

/// Writes `summary.md` and the plots into `dir`; returns the files written (relative).
pub fn write_summary(
    dir: &Path,
    info: &ShardInfo,
    rows: &[Row],
    throughput: Option<&Throughput>,
) -> Result<Vec<String>, CliError> {
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots)
        .map_err(|e| CliError::infra(format!("{}: {e}", plots.display())))?;
    plot_outcomes(&plots.join("outcomes.svg"), &info.campaign, rows)?;
    plot_latency(&plots.join("latency.svg"), &info.campaign, rows)?;
    let md = markdown(info, rows, throughput);
    let p = dir.join("summary.md");
    std::fs::write(&p, md).map_err(|e| CliError::infra(format!("{}: {e}", p.display())))?;
    Ok(vec![
        "summary.md".into(),
        "plots/outcomes.svg".into(),
        "plots/latency.svg".into(),
    ])
}

/// The totals per outcome, in [`OUTCOMES`] order.
pub fn totals(rows: &[Row]) -> [usize; 7] {
    let mut t = [0; 7];
    for r in rows {
        t[OUTCOMES.iter().position(|o| *o == r.outcome).unwrap_or(6)] += 1;
    }
    t
}

/// One line of a run's throughput: entries per second, the workers, the peak memory.
pub fn throughput_text(t: &Throughput) -> String {
    format!(
        "throughput: {:.2} entries/s ({} entries in {:.2} s on {} jobs, recorder {}); peak RSS {:.1} MiB, \
         {:.1} MiB per job",
        t.entries_per_s,
        t.entries,
        t.wall_s,
        t.jobs,
        t.recorder,
        mib(t.peak_rss_bytes),
        mib(t.peak_rss_per_job_bytes)
    )
}

fn markdown(info: &ShardInfo, rows: &[Row], throughput: Option<&Throughput>) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "# Campaign `{}`\n", info.campaign);
    if !info.description.is_empty() {
        let _ = writeln!(m, "{}\n", info.description);
    }
    let scope = match info.shard {
        Some([i, n]) => format!("shard {i} of {n}: {} entries", info.entry_ids.len()),
        None if info.entry_ids.len() == info.entries_total => {
            "every entry (unsharded or merged)".to_string()
        }
        None => format!("{} entries", info.entry_ids.len()),
    };
    let _ = writeln!(m, "| | |\n|---|---|");
    let _ = writeln!(m, "| campaign sha256 | `{}` |", info.campaign_sha256);
    let _ = writeln!(m, "| mode | {} |", info.mode);
    let _ = writeln!(m, "| seed | {} |", info.seed);
    let _ = writeln!(
        m,
        "| entries | {} of {} ({scope}) |",
        rows.len(),
        info.entries_total
    );
    let _ = writeln!(
        m,
        "| tolerated bound | {} deg after the fault |",
        info.tolerated_error_max_deg
    );
    if let Some(t) = throughput {
        let _ = writeln!(
            m,
            "| throughput | {:.2} entries/s ({} entries in {:.2} s wall on {} jobs; trace recorder {}) |",
            t.entries_per_s, t.entries, t.wall_s, t.jobs, t.recorder
        );
        let _ = writeln!(
            m,
            "| peak memory | {:.1} MiB resident ({:.1} MiB before the entries); {:.1} MiB per job |",
            mib(t.peak_rss_bytes),
            mib(t.rss_before_bytes),
            mib(t.peak_rss_per_job_bytes)
        );
    }
    let _ = writeln!(m, "| revision | {} |\n", info.revision);
    let t = totals(rows);
    let (detected, detectable) = coverage(rows);
    let _ = writeln!(
        m,
        "**Coverage: {}.** Detectable: `detected` + `missed` (the fault tripped the interlock at or after \
         its injection, or took the controlled variable past the tolerated bound without a trip); \
         `tolerated`, `false_trip` and `error` entries are not counted.\n",
        coverage_text(detected, detectable)
    );
    let _ = writeln!(m, "## Outcomes\n");
    let _ = writeln!(m, "| outcome | entries |\n|---|---:|");
    for (o, n) in OUTCOMES.iter().zip(t) {
        if n > 0 {
            let _ = writeln!(m, "| {o} | {n} |");
        }
    }
    let trips = rows.iter().filter(|r| r.trip_tick.is_some()).count();
    let _ = writeln!(
        m,
        "\n{trips} entries tripped the interlock; each is listed below with its layer, ticks and latency."
    );
    let e = expectation_totals(rows);
    let _ = writeln!(
        m,
        "\n## Expectations\n\nWhether each entry's outcome is one it expects (`expected_outcomes`: its \
         fault group's `expect`, default `detected|tolerated`; `nominal` without a fault).\n"
    );
    let _ = writeln!(m, "| expectation | entries |\n|---|---:|");
    for (x, n) in EXPECTATIONS.iter().zip(e) {
        if n > 0 {
            let _ = writeln!(m, "| {x} | {n} |");
        }
    }
    m.push('\n');

    let _ = writeln!(m, "## Outcome matrix (fault kind x magnitude)\n");
    let _ = write!(m, "| fault | magnitude | entries |");
    for o in OUTCOMES {
        let _ = write!(m, " {o} |");
    }
    let _ = write!(m, "\n|---|---:|---:|");
    for _ in OUTCOMES {
        let _ = write!(m, "---:|");
    }
    m.push('\n');
    for ((fault, mag), c) in matrix(rows) {
        let n: usize = c.iter().sum();
        let _ = write!(m, "| {fault} | {mag} | {n} |");
        for x in c {
            let _ = write!(
                m,
                " {} |",
                if x == 0 { String::new() } else { x.to_string() }
            );
        }
        m.push('\n');
    }

    let _ = writeln!(
        m,
        "\n## Detection latency per fault kind (trip tick - fault tick: ticks, and ms in parentheses)\n"
    );
    let _ = writeln!(
        m,
        "| fault | entries | tripped | with latency | min | median | p90 | max | first layers |\n|---|---:|---:|---:|---:|---:|---:|---:|---|"
    );
    for k in kinds(rows) {
        let of_kind: Vec<&Row> = rows.iter().filter(|r| r.fault == k).collect();
        let tripped: Vec<&&Row> = of_kind.iter().filter(|r| r.trip_tick.is_some()).collect();
        let mut lat: Vec<u64> = tripped
            .iter()
            .filter_map(|r| r.detection_latency_ticks)
            .collect();
        lat.sort_unstable();
        let mut lat_ms: Vec<f64> = tripped
            .iter()
            .filter_map(|r| r.detection_latency_ms)
            .collect();
        lat_ms.sort_by(f64::total_cmp);
        let mut layers: BTreeMap<String, usize> = BTreeMap::new();
        for r in &tripped {
            *layers
                .entry(r.layer.clone().unwrap_or_else(|| "?".into()))
                .or_default() += 1;
        }
        let layers = layers
            .iter()
            .map(|(l, n)| format!("{l} {n}"))
            .collect::<Vec<_>>()
            .join(", ");
        let stat = |p: f64| {
            if lat.is_empty() {
                return "-".to_string();
            }
            let ticks = pct(&lat, p);
            if lat_ms.len() == lat.len() {
                format!("{ticks} ({})", ms(pct(&lat_ms, p)))
            } else {
                ticks.to_string()
            }
        };
        let _ = writeln!(
            m,
            "| {k} | {} | {} | {} | {} | {} | {} | {} | {} |",
            of_kind.len(),
            tripped.len(),
            lat.len(),
            stat(0.0),
            stat(50.0),
            stat(90.0),
            stat(100.0),
            if layers.is_empty() {
                "-".into()
            } else {
                layers
            },
        );
    }

    let _ = writeln!(m, "\n## Every trip\n");
    if trips == 0 {
        let _ = writeln!(m, "No entry tripped the interlock.");
    } else {
        let _ = writeln!(
            m,
            "| entry | fault | magnitude | t_inject_s | outcome | expectation | layer | reason | fault tick | trip tick | latency (ticks) | latency (ms) | attribution | events |\n|---:|---|---:|---:|---|---|---|---|---:|---:|---:|---:|---|---:|"
        );
        for r in rows.iter().filter(|r| r.trip_tick.is_some()) {
            let _ = writeln!(
                m,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.entry_id,
                r.fault,
                mag_label(r.magnitude),
                opt(&r.t_inject_s),
                r.outcome,
                r.expectation,
                opt(&r.layer),
                opt(&r.reason),
                opt(&r.fault_tick),
                opt(&r.trip_tick),
                opt(&r.detection_latency_ticks),
                r.detection_latency_ms.map_or("-".to_string(), ms),
                opt(&r.attribution),
                r.trips,
            );
        }
    }

    let unexpected: Vec<&Row> = rows.iter().filter(|r| r.expectation == "not_met").collect();
    let _ = writeln!(m, "\n## Not as expected\n");
    if unexpected.is_empty() {
        let _ = writeln!(m, "None: every entry's outcome is one it expects.");
    } else {
        let _ = writeln!(
            m,
            "| entry | fault | magnitude | t_inject_s | outcome | expected outcomes | expectation |\n|---:|---|---:|---:|---|---|---|"
        );
        for r in unexpected {
            let _ = writeln!(
                m,
                "| {} | {} | {} | {} | {} | {} | {} |",
                r.entry_id,
                r.fault,
                mag_label(r.magnitude),
                opt(&r.t_inject_s),
                r.outcome,
                // `|` would end the table's cell.
                r.expected_outcomes.replace('|', ", "),
                r.expectation,
            );
        }
    }

    let bad: Vec<&Row> = rows
        .iter()
        .filter(|r| matches!(r.outcome.as_str(), "missed" | "failed" | "error"))
        .collect();
    let _ = writeln!(m, "\n## Missed, failed and errors\n");
    if bad.is_empty() {
        let _ = writeln!(m, "None.");
    } else {
        let _ = writeln!(
            m,
            "| entry | fault | magnitude | t_inject_s | outcome | max error after fault (deg) | max hold error (deg) | max chamber pressure (bar) | final surface (deg) | error |\n|---:|---|---:|---:|---|---:|---:|---:|---:|---|"
        );
        for r in bad {
            let _ = writeln!(
                m,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.entry_id,
                r.fault,
                mag_label(r.magnitude),
                opt(&r.t_inject_s),
                r.outcome,
                num(r.max_error_after_fault_deg, 3),
                num(r.max_hold_error_deg, 3),
                num(r.max_chamber_pressure_bar, 1),
                num(r.final_surface_angle_deg, 2),
                r.error.replace('|', "/"),
            );
        }
    }
    let _ = writeln!(
        m,
        "\n## Plots\n\n![outcome matrix](plots/outcomes.svg)\n\n![detection latency](plots/latency.svg)\n"
    );
    let _ = writeln!(
        m,
        "## Outcomes defined\n\n\
         - `detected`: a fault entry whose interlock tripped at or after the injection tick.\n\
         - `tolerated`: a fault entry, no trip, and the controlled variable stayed within the tolerated bound \
         of its set point from the injection to the end.\n\
         - `missed`: a fault entry, no trip, and the bound was exceeded.\n\
         - `false_trip`: a trip before the injection, or in an entry without a fault.\n\
         - `nominal` / `failed`: an entry without a fault, no trip, and its scenario's own expectations \
         not failed / failed.\n\
         - `error`: the entry could not run (its row says why).\n\n\
         `expectation`: `met` when the outcome is one of the entry's `expected_outcomes`, `not_met` when it \
         is not, `unknown` for an `error` entry. `eha campaign run --fail-on missed` exits 1 when some \
         entry is `missed`, `--fail-on unexpected` when some expectation is `not_met`.\n\n\
         Rows: `results.csv` / `results.json`; latencies in ticks and ms; pressures are absolute, in bar."
    );
    m
}

fn plot_err(path: &Path, e: &dyn std::fmt::Display) -> CliError {
    CliError::infra(format!("plot {}: {e}", path.display()))
}

/// A heat map: one row per (fault, magnitude), one column per outcome, the count in each cell.
fn plot_outcomes(path: &Path, campaign: &str, rows: &[Row]) -> Result<(), CliError> {
    let mx = matrix(rows);
    let err = |e: &dyn std::fmt::Display| plot_err(path, e);
    let row_h = 22i32;
    let (left, top, col_w) = (330i32, 90i32, 100i32);
    let width = (left + col_w * OUTCOMES.len() as i32 + 30) as u32;
    let height = (top + row_h * mx.len().max(1) as i32 + 30) as u32;
    let root = SVGBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let title = format!("{campaign}: outcome per fault kind and magnitude");
    root.draw(&Text::new(title, (10, 12), (FONT, 22).into_font()))
        .map_err(|e| err(&e))?;
    let maxc = mx
        .iter()
        .flat_map(|(_, c)| c.iter().copied())
        .max()
        .unwrap_or(1)
        .max(1);
    for (j, o) in OUTCOMES.iter().enumerate() {
        let x = left + col_w * j as i32;
        root.draw(&Text::new(*o, (x + 6, top - 24), (FONT, 15).into_font()))
            .map_err(|e| err(&e))?;
    }
    for (i, ((fault, mag), c)) in mx.iter().enumerate() {
        let y = top + row_h * i as i32;
        root.draw(&Text::new(
            format!("{fault} {mag}"),
            (8, y + 4),
            (FONT, 14).into_font(),
        ))
        .map_err(|e| err(&e))?;
        for (j, n) in c.iter().enumerate() {
            let x = left + col_w * j as i32;
            let base = OUTCOME_COLORS[j];
            let a = if *n == 0 {
                0.0
            } else {
                0.25 + 0.75 * *n as f64 / maxc as f64
            };
            let mix = |c: u8| (255.0 - a * (255.0 - f64::from(c))) as u8;
            let fill = RGBColor(mix(base.0), mix(base.1), mix(base.2));
            root.draw(&Rectangle::new(
                [(x, y), (x + col_w - 2, y + row_h - 2)],
                fill.filled(),
            ))
            .map_err(|e| err(&e))?;
            if *n > 0 {
                root.draw(&Text::new(
                    n.to_string(),
                    (x + col_w / 2 - 6, y + 4),
                    (FONT, 14).into_font(),
                ))
                .map_err(|e| err(&e))?;
            }
        }
    }
    root.present().map_err(|e| err(&e))
}

/// Where a 0-tick detection (the fault's own tick) is drawn on the log axis: a lane left of 1 tick.
const ZERO_LANE_X: f64 = 0.5;
/// The left edge of the latency axis and the separator between the 0 lane and the log scale.
const AXIS_LO: f64 = 0.35;
const ZERO_LANE_EDGE: f64 = 0.75;

/// The x position of a latency on the log axis: its ticks, or the 0 lane.
fn latency_x(ticks: u64) -> f64 {
    if ticks == 0 {
        ZERO_LANE_X
    } else {
        ticks as f64
    }
}

/// The one period of every entry with a latency, ns (None: none, or they differ).
fn common_period_ns(rows: &[Row]) -> Option<f64> {
    let mut p: Option<f64> = None;
    for r in rows {
        if let (Some(t), Some(m)) = (r.detection_latency_ticks, r.detection_latency_ms) {
            if t == 0 {
                continue;
            }
            let this = m * 1e6 / t as f64;
            match p {
                None => p = Some(this),
                Some(q) if (q - this).abs() > 1e-6 * q => return None,
                Some(_) => {}
            }
        }
    }
    p
}

/// Every detection latency, one row per fault kind (points), with the median marked, on a log axis of
/// ticks (each decade's label with its ms when every entry has the same period). A 0-tick detection cannot
/// sit on a log axis: it is drawn in its own lane left of 1 tick, labelled 0, with a different marker.
fn plot_latency(path: &Path, campaign: &str, rows: &[Row]) -> Result<(), CliError> {
    let err = |e: &dyn std::fmt::Display| plot_err(path, e);
    let per_kind: Vec<(String, Vec<u64>)> = kinds(rows)
        .into_iter()
        .map(|k| {
            let mut v: Vec<u64> = rows
                .iter()
                .filter(|r| r.fault == k)
                .filter_map(|r| r.detection_latency_ticks)
                .collect();
            v.sort_unstable();
            (k, v)
        })
        .filter(|(_, v)| !v.is_empty())
        .collect();
    let n = per_kind.len().max(1);
    let height = (190 + 28 * n) as u32;
    let root = SVGBackend::new(path, (1200, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let body = root
        .titled(
            &format!("{campaign}: detection latency per fault kind (log scale; red bar: median)"),
            (FONT, 22).into_font(),
        )
        .map_err(|e| err(&e))?;
    let max_lat = per_kind
        .iter()
        .filter_map(|(_, v)| v.last().copied())
        .max()
        .unwrap_or(1)
        .max(1) as f64;
    // Whole decades, at least 1 to 10 ticks.
    let decades = libm::ceil(libm::log10(max_lat * 1.0001)).max(1.0) as i32;
    let x_max = 10_f64.powi(decades);
    let names: Vec<String> = per_kind.iter().map(|(k, _)| k.clone()).collect();
    let label = move |y: &f64| {
        let i = libm::round(*y);
        if (y - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
            // The campaign's first kind at the top.
            names[names.len() - 1 - i as usize].clone()
        } else {
            String::new()
        }
    };
    let period_ns = common_period_ns(rows);
    let y_range = -0.5..(n as f64 - 0.5);
    let mut chart = ChartBuilder::on(&body)
        .margin(12)
        .margin_right(80)
        .x_label_area_size(50)
        .y_label_area_size(280)
        .build_cartesian_2d((AXIS_LO..x_max).log_scale(), y_range.clone())
        .map_err(|e| err(&e))?;
    // Powers of ten (with their ms when every entry has the same period); nothing below 1 tick (the 0
    // lane is labelled by hand).
    let x_fmt = move |x: &f64| {
        if *x < 0.999 {
            return String::new();
        }
        let k = libm::round(libm::log10(*x));
        if (libm::log10(*x) - k).abs() > 1e-6 {
            return String::new();
        }
        match period_ns {
            Some(p) => format!("{x:.0} ({} ms)", ms(*x * p / 1e6)),
            None => format!("{x:.0}"),
        }
    };
    chart
        .configure_mesh()
        .x_desc(if period_ns.is_some() {
            "detection latency, ticks (ms), trip tick - fault tick, log scale; 0: detected on the fault's \
             own tick (triangles, in their own lane)"
        } else {
            "detection latency, ticks, trip tick - fault tick, log scale; 0: detected on the fault's own \
             tick (triangles, in their own lane)"
        })
        .x_labels(3 * (decades as usize + 1))
        .y_labels(2 * n + 1)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&label)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()
        .map_err(|e| err(&e))?;
    // The 0 lane: its separator and its label.
    let (y_lo, y_hi) = (y_range.start, y_range.end);
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(ZERO_LANE_EDGE, y_lo), (ZERO_LANE_EDGE, y_hi)],
            RGBColor(120, 120, 120).stroke_width(1),
        )))
        .map_err(|e| err(&e))?;
    let (zx, zy) = chart.backend_coord(&(ZERO_LANE_X, y_lo));
    body.draw(&Text::new(
        "0",
        (
            zx - 4 - body.get_base_pixel().0,
            zy + 6 - body.get_base_pixel().1,
        ),
        (FONT, 14).into_font(),
    ))
    .map_err(|e| err(&e))?;
    for (i, (_, v)) in per_kind.iter().enumerate() {
        let y = (n - 1 - i) as f64;
        let color = OUTCOME_COLORS[0].mix(0.8).filled();
        // The median under the points, so they stay visible.
        let med = latency_x(pct(v, 50.0));
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(med, y - 0.42), (med, y + 0.42)],
                RGBColor(214, 39, 40).mix(0.6).stroke_width(2),
            )))
            .map_err(|e| err(&e))?;
        // A small deterministic vertical jitter keeps equal latencies visible as a count.
        let dy = |j: usize| ((j % 7) as f64 - 3.0) * 0.05;
        chart
            .draw_series(
                v.iter()
                    .enumerate()
                    .filter(|(_, l)| **l > 0)
                    .map(|(j, &l)| Circle::new((l as f64, y + dy(j)), 3, color)),
            )
            .map_err(|e| err(&e))?;
        chart
            .draw_series(
                v.iter()
                    .enumerate()
                    .filter(|(_, l)| **l == 0)
                    .map(|(j, _)| TriangleMarker::new((ZERO_LANE_X, y + dy(j)), 5, color)),
            )
            .map_err(|e| err(&e))?;
    }
    if per_kind.is_empty() {
        body.draw(&Text::new(
            "no detection in these entries",
            (40, 40),
            (FONT, 18).into_font(),
        ))
        .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let v = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10];
        assert_eq!(pct(&v, 50.0), 5);
        assert_eq!(pct(&v, 90.0), 9);
        assert_eq!(pct(&v, 100.0), 10);
        assert_eq!(pct(&[7], 90.0), 7);
    }

    fn row(id: usize, fault: &str, outcome: &str, expectation: &str, lat: Option<u64>) -> Row {
        Row {
            entry_id: id,
            fault: fault.into(),
            magnitude: Some(1.0),
            t_inject_s: Some(0.6),
            duration_s: None,
            params: Vec::new(),
            seed: 1,
            outcome: outcome.into(),
            expected_outcomes: "detected|tolerated".into(),
            expectation: expectation.into(),
            layer: lat.map(|_| "plant".into()),
            reason: None,
            fault_tick: lat.map(|_| 6000),
            trip_tick: lat.map(|l| 6000 + l),
            detection_latency_ticks: lat,
            detection_latency_ms: lat.map(|l| l as f64 * 0.1),
            attribution: None,
            trips: usize::from(lat.is_some()),
            max_error_after_fault_deg: None,
            max_hold_error_deg: None,
            max_chamber_pressure_bar: None,
            final_surface_angle_deg: None,
            trace_blake3: String::new(),
            peak_disagreement_deg: None,
            peak_flow_residual_m3_s: None,
            run_dir: String::new(),
            error: String::new(),
            wall_s: 0.0,
        }
    }

    fn info(n: usize) -> ShardInfo {
        ShardInfo {
            campaign: "t".into(),
            description: String::new(),
            campaign_sha256: "0".into(),
            mode: "in-process".into(),
            seed: 1,
            tolerated_error_max_deg: 0.5,
            entries_total: n,
            shard: None,
            entry_ids: (0..n).collect(),
            param_paths: Vec::new(),
            revision: "test".into(),
        }
    }

    #[test]
    fn coverage_is_detected_of_the_detectable() {
        let rows = [
            row(0, "a", "detected", "met", Some(0)),
            row(1, "a", "detected", "met", Some(18)),
            row(2, "b", "missed", "not_met", None),
            row(3, "b", "tolerated", "met", None),
            row(4, "c", "false_trip", "not_met", Some(3)),
            row(5, "c", "error", "unknown", None),
        ];
        assert_eq!(
            coverage(&rows),
            (2, 3),
            "tolerated, false_trip, error not counted"
        );
        assert_eq!(
            coverage_text(2, 3),
            "2 of 3 detectable fault entries detected (66.7 %)"
        );
        assert!(coverage_text(0, 0).starts_with("no detectable"));
        assert_eq!(expectation_totals(&rows), [3, 2, 1]);
        let md = markdown(&info(rows.len()), &rows, None);
        assert!(
            md.contains("**Coverage: 2 of 3 detectable fault entries detected (66.7 %).**"),
            "{md}"
        );
        // Latencies in ticks and ms; the entries not as expected listed with what they expected.
        assert!(
            md.contains("| a | 2 | 2 | 2 | 0 (0) | 0 (0) | 18 (1.8) | 18 (1.8) |"),
            "{md}"
        );
        assert!(
            md.contains("| 2 | b | 1 | 0.6 | missed | detected, tolerated | not_met |"),
            "{md}"
        );
        assert!(md.contains("| 18 | 1.8 |"), "every trip has its ms: {md}");
    }

    #[test]
    fn latency_plot_has_a_zero_lane_on_its_log_axis() {
        assert!(latency_x(0) < ZERO_LANE_EDGE && ZERO_LANE_EDGE < 1.0 && AXIS_LO < latency_x(0));
        assert_eq!(latency_x(18), 18.0);
        let rows = [
            row(0, "a", "detected", "met", Some(0)),
            row(1, "b", "detected", "met", Some(2500)),
        ];
        assert_eq!(common_period_ns(&rows), Some(100_000.0));
        let d = std::env::temp_dir().join(format!("eha-campaign-plot-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("latency.svg");
        plot_latency(&p, "t", &rows).unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        assert!(svg.contains("log scale"), "the axis says so");
        assert!(svg.contains("1000 (100 ms)"), "decades in ticks and ms");
        let _ = std::fs::remove_dir_all(&d);
    }
}
