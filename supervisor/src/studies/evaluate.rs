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
use crate::outputs::report::{Bound, Check, DivergenceReport, InterlockReport, Measured};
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
    /// Every criterion evaluated, in order (none when the plant diverged: nothing it measured means
    /// anything).
    pub checks: Vec<Check>,
    /// Why the run failed, one line each: the plant's divergence, then every failed check; empty: no
    /// failure.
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

/// The set points of a diverged run: each segment's time and target, every metric null.
fn diverged_setpoints(s: &Scenario, t0: f64) -> Vec<SetpointReport> {
    let null = |kind, t_s, target_deg| SetpointReport {
        kind,
        step: StepMetrics::unmeasured(t_s, target_deg),
        hold_error_max_deg: None,
        surface_error_estimate_deg: None,
        tracking: None,
        chirp: None,
    };
    let mut out = vec![null("trim", t0, s.setpoint.initial_deg)];
    out.extend(
        s.setpoint
            .segments
            .iter()
            .map(|seg| null(seg.kind(), seg.t_s(), seg.final_deg())),
    );
    out
}

/// Metrics of every set-point segment and the check of the expectations. A diverged run (`diverged`) has
/// null metrics, no check, and fails with the divergence's line.
pub fn evaluate(
    d: &TraceData,
    s: &Scenario,
    plant: &EhaParams,
    interlock: &InterlockReport,
    diverged: Option<&DivergenceReport>,
) -> Result<Evaluation, CliError> {
    if let Some(dv) = diverged {
        let t0 = col(d, "t_s")?.first().copied().unwrap_or(0.0);
        return Ok(Evaluation {
            setpoints: diverged_setpoints(s, t0),
            checks: Vec::new(),
            failures: vec![dv.message()],
        });
    }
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

    let checks = check(
        s,
        &setpoints,
        interlock,
        &series,
        plant.integrator.tick_period_ns,
    );
    let failures = checks
        .iter()
        .filter(|c| !c.passed())
        .map(Check::failure_line)
        .collect();
    Ok(Evaluation {
        setpoints,
        checks,
        failures,
    })
}

/// A check of `measured` <= `bound` (`abs`: of |measured|); a missing measurement fails with `missing`.
fn bounded(
    name: &'static str,
    at: &str,
    v: Option<f64>,
    missing: &'static str,
    unit: &'static str,
    bound: f64,
    abs: bool,
) -> Check {
    let (measured, pass) = match v {
        Some(v) if v.is_finite() => (
            Measured::Number(v),
            if abs { v.abs() <= bound } else { v <= bound },
        ),
        Some(_) => (Measured::Missing("not finite"), false),
        None => (Measured::Missing(missing), false),
    };
    Check {
        name,
        at: Some(at.to_string()),
        measured,
        unit: Some(unit),
        bound: if abs {
            Bound::AbsMax(bound)
        } else {
            Bound::Max(bound)
        },
        pass,
        declared: true,
    }
}

/// How a trip reads in a check: `tripped (plant-watchdog by the plant layer at tick 15)`.
fn trip_text(il: &InterlockReport) -> String {
    let tick = il
        .trip_tick
        .map_or(String::new(), |k| format!(" at tick {k}"));
    format!(
        "tripped ({} by the {} layer{tick})",
        il.reason.as_deref().unwrap_or("unknown"),
        il.layer.as_deref().unwrap_or("unknown"),
    )
}

/// `period_ns`: the run's base period (`trip_within_ticks` is stated in ticks of 100 us and checked as the
/// same time in the run's ticks).
fn check(
    s: &Scenario,
    setpoints: &[SetpointReport],
    il: &InterlockReport,
    series: &Series<'_>,
    period_ns: u64,
) -> Vec<Check> {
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
            f.push(bounded(
                "steady_state_error",
                &at,
                sp.step.steady_state_error_deg,
                "no sample",
                "deg",
                b,
                true,
            ));
        }
        if sp.kind == "step" {
            if let Some(b) = e.settling_time_max_s {
                f.push(bounded(
                    "settling_time",
                    &at,
                    sp.step.settling_time_s,
                    "never settled",
                    "s",
                    b,
                    false,
                ));
            }
            if let Some(b) = e.overshoot_max_pct {
                // No overshoot is defined for a step of zero size (or without samples): not evaluated.
                if sp.step.overshoot_pct.is_some() {
                    f.push(bounded(
                        "overshoot",
                        &at,
                        sp.step.overshoot_pct,
                        "no sample",
                        "%",
                        b,
                        false,
                    ));
                }
            }
        }
        if let Some(b) = e.hold_error_max_deg {
            f.push(bounded(
                "hold_error",
                &at,
                sp.hold_error_max_deg,
                "no sample",
                "deg",
                b,
                false,
            ));
        }
        if let (Some(b), Some(t)) = (e.tracking_rms_max_deg, &sp.tracking) {
            f.push(bounded(
                "tracking_rms",
                &at,
                Some(t.rms_error_deg),
                "no sample",
                "deg",
                b,
                false,
            ));
        }
    }
    let first_fault_t = s
        .faults
        .iter()
        .map(|x| x.t_s)
        .fold(None, |a: Option<f64>, t| Some(a.map_or(t, |a| a.min(t))));
    let measured_trip = || {
        Measured::Text(if tripped {
            trip_text(il)
        } else {
            "did not trip".into()
        })
    };
    match e.interlock {
        InterlockExpectation::None => f.push(Check {
            name: "interlock",
            at: None,
            measured: measured_trip(),
            unit: None,
            bound: Bound::Is("no trip".into()),
            pass: !tripped,
            // The default rule: a trip fails the run unless the scenario expects one.
            declared: false,
        }),
        InterlockExpectation::Trip => {
            f.push(Check {
                name: "interlock",
                at: None,
                measured: measured_trip(),
                unit: None,
                bound: Bound::Is("trip".into()),
                pass: tripped,
                declared: true,
            });
            if tripped {
                // Defence in depth: every layer detects on its own, so the declared layer must have
                // detected (within the bound), whichever layer was first (in real time the supervisor,
                // which delivered a kill itself, may see the exit before the plant's watchdog counts N
                // ticks).
                let of_layer: Vec<_> = il
                    .events
                    .iter()
                    .filter(|ev| e.trip_layer.as_ref().is_none_or(|w| *w == ev.layer))
                    .collect();
                if let Some(layer) = &e.trip_layer {
                    let detected_by: Vec<String> = il
                        .events
                        .iter()
                        .map(|ev| format!("{} {}", ev.layer, ev.reason))
                        .collect();
                    f.push(Check {
                        name: "trip_layer",
                        at: None,
                        measured: Measured::Text(format!(
                            "detected by: {}",
                            detected_by.join(", ")
                        )),
                        unit: None,
                        bound: Bound::Is(format!("detected by the {layer} layer")),
                        pass: !of_layer.is_empty(),
                        declared: true,
                    });
                }
                if let (Some(within), false) = (e.trip_within_ticks, of_layer.is_empty()) {
                    let b = rt_core::contract::interlock::scaled_ticks(within, period_ns);
                    let lat = of_layer
                        .iter()
                        .filter_map(|ev| ev.detection_latency_ticks)
                        .min();
                    f.push(Check {
                        name: "detection_latency",
                        at: Some(format!(
                            "the {} layer",
                            e.trip_layer.as_deref().unwrap_or("first")
                        )),
                        measured: lat.map_or(Measured::Missing("no fault tick"), Measured::Count),
                        unit: Some("ticks"),
                        bound: Bound::MaxCount(b),
                        pass: lat.is_some_and(|v| v <= b),
                        declared: true,
                    });
                }
            }
        }
        InterlockExpectation::Any => {}
    }
    if let (Some(b), Some(t0)) = (e.tolerated_error_max_deg, first_fault_t) {
        let worst = series
            .t_s
            .iter()
            .zip(series.target.iter().zip(series.measured))
            .filter(|(t, _)| **t >= t0)
            .map(|(_, (a, b))| (b - a).abs())
            .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))));
        f.push(Check {
            at: Some(format!("from the first fault at {t0} s")),
            ..bounded(
                "error_after_fault",
                "",
                worst,
                "no sample after the fault",
                "deg",
                b,
                false,
            )
        });
    }
    f
}
