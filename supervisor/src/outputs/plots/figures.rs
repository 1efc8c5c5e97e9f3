//! The seed paper's figures of a run (docs/DESIGN.md section 5): the catalogue ([`paper_figures`]: figures 16-21
//! and the aerodynamic torque, by trace column), drawing them from the in-memory trace ([`plot_figures`]),
//! and the run directory's `plots/` folder ([`write_run_figures`]).

use std::path::{Path, PathBuf};

use super::svg::{plot_lines, LinePlot, PlotSeries};
use crate::error::CliError;
use crate::outputs::trace::TraceData;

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

/// Draws the run's figures into `dir/plots/`; returns the files written, relative to `dir`.
pub fn write_run_figures(
    dir: &Path,
    data: &TraceData,
    title: &str,
) -> Result<Vec<String>, CliError> {
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots)
        .map_err(|e| CliError::infra(format!("{}: {e}", plots.display())))?;
    let rep = plot_figures(&plots, data, &paper_figures(), title)?;
    Ok(rep
        .written
        .iter()
        .filter_map(|p| p.file_name())
        .map(|f| format!("plots/{}", f.to_string_lossy()))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("eha-plots-fig-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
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
}
