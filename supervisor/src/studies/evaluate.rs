//! Tracking metrics of a run and the check of its scenario's expectations.
//!
//! The controlled variable is the position loop's, as an angle: the (true) jack position through the
//! plant's lever kinematics, theta = theta_n + asin(x / r), or the surface angle when the scenario closes
//! the loop on it. Errors are signed, measured minus target. `surface_error_deg` is the elevator's own
//! error over the same window; under load it differs from the controlled variable's by the compliance of
//! anchorage and transmission, estimated as hinge torque / (k r^2) with k the two stiffnesses in series.

use rt_core::contract::params::EhaParams;
use rt_core::contract::scenario::{InterlockExpectation, PositionFeedback, Scenario, Segment};
use serde::Serialize;

use crate::error::CliError;
use crate::outputs::metrics::{
    chirp_response, step_metrics, tracking_error, Chirp, ChirpMetrics, ChirpWindows, Series,
    StepMetrics, StepSegment, Sweep, TrackingError, STEADY_WINDOW_S,
};
use crate::outputs::report::InterlockReport;
use crate::outputs::trace::TraceData;

/// One entry of `setpoints` in the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SetpointReport {
    /// `trim` (the initial segment), `step`, `ramp`, `sine`, `chirp`.
    pub kind: &'static str,
    #[serde(flatten)]
    pub step: StepMetrics,
    /// Max |error| of the controlled variable over the last 50 ms of the segment, deg.
    pub hold_error_max_deg: Option<f64>,
    /// The compliance estimate of the surface's offset: mean hinge torque / (k r^2), deg.
    pub surface_error_estimate_deg: Option<f64>,
    /// Ramps, sines, chirps: RMS and max error over the segment.
    pub tracking: Option<TrackingError>,
    /// Chirps: gain and phase of the controlled variable per frequency.
    pub chirp: Option<ChirpMetrics>,
}

/// What the evaluation found.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub setpoints: Vec<SetpointReport>,
    /// Expectations not met, one line each; empty: pass.
    pub failures: Vec<String>,
}

fn col<'a>(d: &'a TraceData, name: &str) -> Result<&'a [f64], CliError> {
    d.column(name)
        .ok_or_else(|| CliError::infra(format!("trace has no column {name}")))
}

/// The controlled variable, deg, at every row of `d`.
pub fn controlled_deg(d: &TraceData, s: &Scenario, p: &EhaParams) -> Result<Vec<f64>, CliError> {
    Ok(match s.control.position_feedback {
        PositionFeedback::Surface => col(d, "elevator_angle_deg")?.to_vec(),
        PositionFeedback::Jack => {
            let r = p.linkage.lever_arm_m;
            let n = p.linkage.neutral_angle_deg;
            col(d, "x_jack_m")?
                .iter()
                .map(|x| n + libm::asin((x / r).clamp(-1.0, 1.0)).to_degrees())
                .collect()
        }
    })
}

/// Metrics of every set-point segment and the check of the expectations.
pub fn evaluate(
    d: &TraceData,
    s: &Scenario,
    plant: &EhaParams,
    interlock: &InterlockReport,
) -> Result<Evaluation, CliError> {
    let t = col(d, "t_s")?;
    let target = col(d, "setpoint_deg")?;
    let measured = controlled_deg(d, s, plant)?;
    let series = Series::new(t, target, &measured)?;
    let surface = col(d, "elevator_angle_deg")?;
    let surface_series = Series::new(t, target, surface)?;
    let aero = col(d, "aero_torque_nm")?;

    // Boundaries: the trim, then every segment's start (a step's window ends where the next segment begins).
    let mut kinds = vec!["trim"];
    let mut segs = vec![StepSegment {
        t_s: t[0],
        target: s.setpoint.initial_deg,
        previous_target: None,
    }];
    let mut value = s.setpoint.initial_deg;
    for seg in &s.setpoint.segments {
        segs.push(StepSegment {
            t_s: seg.t_s(),
            target: seg.final_deg(),
            previous_target: Some(value),
        });
        kinds.push(seg.kind());
        value = seg.final_deg();
    }
    let steps = step_metrics(&series, &segs);
    let surface_steps = step_metrics(&surface_series, &segs);
    let k_series =
        1.0 / (1.0 / plant.jack.anchorage_stiffness_n_m + 1.0 / plant.linkage.stiffness_n_m);
    let r = plant.linkage.lever_arm_m;
    let t_end = t[t.len() - 1] + (t[t.len() - 1] - t[0]) / (t.len().max(2) - 1) as f64;

    let mut setpoints = Vec::new();
    for (i, (mut m, kind)) in steps.into_iter().zip(kinds.iter().copied()).enumerate() {
        let seg_end = segs.get(i + 1).map_or(t_end, |n| n.t_s);
        let w0 = seg_end - STEADY_WINDOW_S;
        let window: Vec<usize> = (0..t.len())
            .filter(|&j| t[j] >= w0 - 1e-9 && t[j] < seg_end - 1e-9)
            .collect();
        let hold = window
            .iter()
            .map(|&j| (measured[j] - target[j]).abs())
            .fold(None, |a: Option<f64>, e| Some(a.map_or(e, |a| a.max(e))));
        let estimate = (!window.is_empty()).then(|| {
            let mean_c = window.iter().map(|&j| aero[j]).sum::<f64>() / window.len() as f64;
            (mean_c / (k_series * r * r)).to_degrees()
        });
        m.surface_error_deg = surface_steps[i].steady_state_error_deg;
        let (tracking, chirp) =
            match s.setpoint.segments.get(i.wrapping_sub(1)) {
                Some(
                    seg @ (Segment::Ramp { duration_s, .. } | Segment::Sine { duration_s, .. }),
                ) if i > 0 => (
                    tracking_error(&series, seg.t_s(), seg.t_s() + duration_s),
                    None,
                ),
                Some(
                    seg @ Segment::Chirp {
                        duration_s,
                        f0_hz,
                        f1_hz,
                        ..
                    },
                ) if i > 0 => {
                    let c = Chirp {
                        t_start_s: seg.t_s(),
                        duration_s: *duration_s,
                        f0_hz: *f0_hz,
                        f1_hz: *f1_hz,
                        sweep: Sweep::Linear,
                    };
                    let r = chirp_response(&series, &c, &ChirpWindows::default()).ok();
                    (
                        tracking_error(&series, seg.t_s(), seg.t_s() + duration_s),
                        r,
                    )
                }
                _ => (None, None),
            };
        if kind != "step" && kind != "trim" {
            // A ramp's or an oscillation's "step" metrics would describe the hold after it: keep the final
            // value and the steady-state error, drop rise, settling and overshoot.
            m.rise_time_s = None;
            m.settling_time_s = None;
            m.overshoot_pct = None;
        }
        setpoints.push(SetpointReport {
            kind,
            step: m,
            hold_error_max_deg: hold,
            surface_error_estimate_deg: estimate,
            tracking,
            chirp,
        });
    }

    let failures = check(s, &setpoints, interlock, &series);
    Ok(Evaluation {
        setpoints,
        failures,
    })
}

fn check(
    s: &Scenario,
    setpoints: &[SetpointReport],
    il: &InterlockReport,
    series: &Series<'_>,
) -> Vec<String> {
    let e = &s.expect;
    let mut f = Vec::new();
    let tripped = il.tripped;
    for (i, sp) in setpoints.iter().enumerate() {
        let at = format!(
            "set point {i} ({} to {} deg at {} s)",
            sp.kind, sp.step.target_deg, sp.step.t_s
        );
        // After a trip the surface is in damping mode: its tracking is not the controller's to meet.
        if tripped && il.trip_tick.is_some() && e.interlock != InterlockExpectation::None {
            break;
        }
        if let Some(b) = e.steady_state_error_max_deg {
            match sp.step.steady_state_error_deg {
                Some(v) if v.abs() <= b => {}
                v => f.push(format!(
                    "{at}: steady-state error {v:?} deg, expected |e| <= {b}"
                )),
            }
        }
        if sp.kind == "step" {
            if let Some(b) = e.settling_time_max_s {
                match sp.step.settling_time_s {
                    Some(v) if v <= b => {}
                    v => f.push(format!("{at}: settling time {v:?} s, expected <= {b}")),
                }
            }
            if let Some(b) = e.overshoot_max_pct {
                match sp.step.overshoot_pct {
                    Some(v) if v <= b => {}
                    None => {}
                    v => f.push(format!("{at}: overshoot {v:?} %, expected <= {b}")),
                }
            }
        }
        if let Some(b) = e.hold_error_max_deg {
            match sp.hold_error_max_deg {
                Some(v) if v <= b => {}
                v => f.push(format!("{at}: hold error {v:?} deg, expected <= {b}")),
            }
        }
        if let (Some(b), Some(t)) = (e.tracking_rms_max_deg, &sp.tracking) {
            if t.rms_error_deg > b {
                f.push(format!(
                    "{at}: RMS tracking error {} deg, expected <= {b}",
                    t.rms_error_deg
                ));
            }
        }
    }
    let first_fault_t = s
        .faults
        .iter()
        .map(|x| x.t_s)
        .fold(None, |a: Option<f64>, t| Some(a.map_or(t, |a| a.min(t))));
    match e.interlock {
        InterlockExpectation::None if tripped => f.push(format!(
            "interlock tripped ({} by the {} layer at tick {:?}) but the scenario expects no trip",
            il.reason.clone().unwrap_or_default(),
            il.layer.clone().unwrap_or_default(),
            il.trip_tick
        )),
        InterlockExpectation::Trip if !tripped => {
            f.push("the scenario expects an interlock trip; none happened".to_string())
        }
        InterlockExpectation::Trip => {
            // Defence in depth: every layer detects on its own, so the declared layer must have detected
            // (within the bound), whichever layer was first (in real time the supervisor, which delivered a
            // kill itself, may see the exit before the plant's watchdog counts N ticks).
            let of_layer: Vec<_> = il
                .events
                .iter()
                .filter(|ev| e.trip_layer.as_ref().is_none_or(|w| *w == ev.layer))
                .collect();
            if of_layer.is_empty() {
                f.push(format!(
                    "the {} layer did not detect the fault (detected by: {})",
                    e.trip_layer.clone().unwrap_or_default(),
                    il.events
                        .iter()
                        .map(|ev| format!("{} {}", ev.layer, ev.reason))
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            } else if let Some(b) = e.trip_within_ticks {
                let lat = of_layer
                    .iter()
                    .filter_map(|ev| ev.detection_latency_ticks)
                    .min();
                match lat {
                    Some(v) if v <= b => {}
                    v => f.push(format!(
                        "detection latency of the {} layer {v:?} ticks, expected <= {b}",
                        e.trip_layer.clone().unwrap_or_else(|| "first".into())
                    )),
                }
            }
        }
        _ => {}
    }
    if let (Some(b), Some(t0)) = (e.tolerated_error_max_deg, first_fault_t) {
        let worst = series
            .t_s
            .iter()
            .zip(series.target.iter().zip(series.measured))
            .filter(|(t, _)| **t >= t0)
            .map(|(_, (a, b))| (b - a).abs())
            .fold(0.0f64, f64::max);
        if worst > b {
            f.push(format!(
                "max error after the fault {worst} deg, expected <= {b}"
            ));
        }
    }
    f
}
