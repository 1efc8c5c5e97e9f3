//! The report of a two-process run: the same keys as `eha sim`'s (built by
//! [`crate::studies::sim_cmd::build_report`] from the merged trace), plus what only a run of processes has:
//! the interlock events of every layer as the records, the statuses and the supervisor saw them, the
//! counters of both processes, the `timing` key (run id, PM QoS, each process's final status and loop
//! histograms, the merge), and the failures of the run itself (missing ticks, interrupted, hung).

use std::path::Path;

use rt_core::contract::payloads::{ProcessState, StatusV3};
use rt_core::contract::process_faults::ProcessFaultPlan;
use rt_core::contract::run_config::RunMode;
use rt_core::os::pm_qos::PmQosReport;

use super::applied_inputs::AppliedInputs;
use super::children::ExitSummary;
use super::guard::{Guard, CONTROL, PLANT};
use super::merge::Merger;
use crate::error::CliError;
use crate::outputs::report::Counters;
use crate::outputs::trace::TraceOutcome;
use crate::studies::scenarios::Loaded;
use crate::studies::sim::{ControllerTrip, RunTiming, SimRun};
use crate::studies::sim_cmd::{build_report, RunReport};

/// What a finished run leaves for its report.
pub(super) struct RunEnd<'a> {
    pub l: &'a Loaded,
    pub timing: RunTiming,
    pub mode: RunMode,
    pub dir: &'a Path,
    pub run_id: &'a str,
    pub plan: &'a ProcessFaultPlan,
    pub merger: &'a Merger,
    pub guard: &'a Guard,
    pub applied: &'a AppliedInputs,
    pub trace: TraceOutcome,
    pub wall_s: f64,
    /// The newest status of each process at the end (plant, control).
    pub final_status: [StatusV3; 2],
    pub exit: &'a ExitSummary,
    /// Records the rings could not take, both rings.
    pub dropped: u64,
    /// The supervisor's own PM QoS request, as read back while both processes ran.
    pub pm_qos: &'a PmQosReport,
    /// Why the supervisor stopped a hung process, if it did.
    pub hung: Option<String>,
    pub interrupted: bool,
}

/// The run's report and the in-memory run it was built from (for the run directory's other files).
pub(super) fn assemble(end: RunEnd<'_>) -> Result<(RunReport, SimRun), CliError> {
    let RunEnd {
        l,
        timing,
        mode,
        dir,
        run_id,
        plan,
        merger,
        guard,
        applied,
        trace,
        wall_s,
        final_status: [final_plant, final_control],
        exit,
        dropped,
        pm_qos,
        hung,
        interrupted,
    } = end;
    let counts = merger.counts();
    // The controller's latch as its records show it; one latched on a tick it skipped (a stale sample from
    // skipped ticks, as a hung plant's twin makes in lockstep) has no row of its own, so its tick is the
    // one its final status holds.
    let trip = merger.controller_trip.and_then(|(tick, code)| {
        let skipped = final_control.fault_code == u32::from(code) && final_control.trip_tick < tick;
        let tick = if skipped {
            final_control.trip_tick
        } else {
            tick
        };
        control_proc::FaultCode::from_code(code).map(|code| ControllerTrip { code, tick })
    });
    // Late ticks: every tick the plant applied anything but u_{k-1}.
    let late: Vec<u64> = applied.applied_exceptions.iter().map(|e| e.0).collect();
    // The plant's divergence: its trip in the records (the tick), its status (the variable).
    let divergence = merger
        .seen
        .plant_trips
        .iter()
        .find(|t| t.1 == rt_core::contract::payloads::InterlockReason::PlantDiverged.as_u32())
        .map(|&(tick, _)| crate::outputs::report::DivergenceReport {
            tick,
            t_s: crate::studies::sim::tick_time_s(tick, timing.period_ns),
            signal: plant_proc::side::Divergence::signal_of_code(final_plant.fault_code)
                .unwrap_or("unknown")
                .to_string(),
        });
    let inputs = crate::studies::trips::TripInputs {
        scenario: &l.scenario,
        plan,
        period_ns: timing.period_ns,
        late: &late,
        diverged_at: divergence.as_ref().map(|d| d.tick),
    };
    let events = realtime_events(
        l,
        &timing,
        &inputs,
        &merger.seen,
        (mode == RunMode::Realtime).then_some(guard),
        trip,
    );
    let sim_run = SimRun {
        timing,
        trace,
        wall_s,
        late_commands: counts.late_commands,
        events,
        fault_mask: merger.seen.fault_mask.clone(),
        delivered: guard.delivered.clone(),
        divergence,
        monitors_off: false,
        monitors: None,
    };
    let mut report = build_report(l, &sim_run, mode.name())?;
    report.counters = Counters {
        late_commands: counts.late_commands,
        controller_skips: counts.controller_skips,
        stalls: final_plant.stalls + final_control.stalls,
        stall_ns_total: final_plant.stall_ns_total + final_control.stall_ns_total,
        overruns: final_plant.overruns + final_control.overruns,
        controller_overruns: final_control.overruns,
        plant_misses_by_controller: final_plant.peer_misses,
        dropped_records: dropped,
    };
    report.timing = serde_json::json!({
        "period_ns": timing.period_ns,
        "outer_loop_divider": timing.outer_loop_divider,
        "period_from": timing.period_from,
        "divider_from": timing.divider_from,
        "controller_release": "sample",
        "run_id": run_id,
        // Requested vs in effect (read back while both processes ran); each process holds its own too.
        "pm_qos": pm_qos,
        "processes": {
            "plant": status_json(&final_plant, &exit.plant),
            "control": status_json(&final_control, &exit.control),
        },
        "merge": {
            "rows": counts.rows,
            "misordered": counts.misordered,
        },
        // Per loop, written by each process at exit (real time only): wake-up latency, execution time,
        // sample age, round trip, in ns; max and p99.9 are the figures to read first.
        "loops": {
            "plant": loop_histograms(dir, "plant"),
            "control": loop_histograms(dir, "control"),
        },
        // The supervisor's own stops and stalls its resumed self found (real time).
        "supervisor_stalls": &guard.stalls,
    });
    // The processes lost the supervisor (their watch tripped, or the supervisor found itself stopped by a
    // supervisor hang): they went safe and exited, as designed (docs/DESIGN.md section 4), so the records
    // end early.
    let supervisor_lost = merger
        .seen
        .plant_trips
        .iter()
        .any(|t| t.1 == rt_core::contract::payloads::InterlockReason::SupervisorLost.as_u32())
        || guard.delivered.iter().any(|d| d.target == "supervisor");
    if counts.rows != timing.ticks && !supervisor_lost {
        report.failures.push(format!(
            "the records hold {} of {} ticks (a process ended early: {}; {})",
            counts.rows, timing.ticks, exit.plant, exit.control
        ));
    }
    if interrupted {
        report
            .failures
            .push("interrupted (SIGINT/SIGTERM): the run stopped early".into());
    }
    if let Some(h) = hung {
        report.failures.push(h);
    }
    report.result = crate::outputs::report::result_of(&report.failures, &report.checks);
    Ok((report, sim_run))
}

/// The report's interlock events of a real-time or lockstep run: the plant's trips from its records, the
/// controller's latched monitor, the supervisor layer's latches with what it knew then. `inputs`: the
/// scenario, the plan, the late ticks and the divergence the attribution looks at.
fn realtime_events(
    l: &Loaded,
    timing: &RunTiming,
    inputs: &crate::studies::trips::TripInputs<'_>,
    seen: &super::merge::InterlockSeen,
    // None in lockstep (the supervisor layer is the twin's there).
    guard: Option<&Guard>,
    trip: Option<ControllerTrip>,
) -> Vec<crate::outputs::report::InterlockEvent> {
    let plan = inputs.plan;
    let stall_near = |k: u64, w: u64| guard.is_some_and(|g| g.stall_near(k, w));
    // The wake-up lateness of both processes when the supervisor saw process `c`'s latch of `trip_tick`
    // (real time only: a process's latch reaches the supervisor in its status).
    let late_reported = |c: usize, trip_tick: u64| {
        guard.and_then(|g| {
            g.reported
                .iter()
                .zip(&g.reported_late)
                .find(|((rc, _, _, t), _)| *rc == c && *t == trip_tick)
                .map(|(_, l)| *l)
        })
    };
    use crate::studies::trips::role_name;
    use rt_core::contract::interlock::Trip;
    use rt_core::contract::payloads::{InterlockLayer, InterlockReason};
    let n = u64::from(l.scenario.interlock.watchdog_ticks_at(timing.period_ns));
    let window = 2 * n;
    // When the supervisor stopped: in real time the gap its resumed self found (a supervisor hang), else
    // the plan's tick.
    let supervisor_stopped = guard
        .and_then(|g| {
            g.delivered
                .iter()
                .find(|d| d.target == "supervisor" && d.signal == "SIGSTOP")
                .map(|d| d.delivered_tick)
        })
        .or_else(|| {
            plan.supervisor_stopped_at(rt_core::contract::interlock::ms_to_ticks(
                l.scenario.interlock.supervisor_deadline_ms,
                timing.period_ns,
            ))
        });
    let mut out = Vec::new();
    {
        for &(k, code) in &seen.plant_trips {
            let Some(reason) = InterlockReason::from_u32(code) else {
                continue;
            };
            let fault_tick = match reason {
                InterlockReason::PlantWatchdog => k + 1 - n,
                // The supervisor stopped (killed, or hung past the deadline): from then, not from the trip.
                InterlockReason::SupervisorLost => supervisor_stopped.unwrap_or(k),
                _ => k,
            };
            let t = Trip {
                reason,
                layer: InterlockLayer::Plant,
                detail: 1,
                fault_tick,
                trip_tick: k,
            };
            let stall = stall_near(k, window);
            let mut e = inputs.event(&t, reason.as_str().into(), Some("plant"), stall);
            set_lateness(&mut e, late_reported(PLANT, k));
            out.push(e);
        }
    }
    if let Some(t) = trip {
        let mut e = inputs.controller_event(t.code.name(), t.code as u32, None, t.tick);
        e.host_stall = stall_near(t.tick, window);
        set_lateness(&mut e, late_reported(CONTROL, t.tick));
        out.push(e);
    }
    // A latch the controller reported that its records cannot show (a plant silent in wall-clock time:
    // no sample, so no row).
    for &(c, code, fault_tick, trip_tick) in guard.map_or(&[][..], |g| &g.reported[..]) {
        if c != CONTROL || trip.is_some_and(|t| t.tick == trip_tick) {
            continue;
        }
        let Some(fc) = u16::try_from(code)
            .ok()
            .and_then(control_proc::FaultCode::from_code)
        else {
            continue;
        };
        let mut e = inputs.controller_event(fc.name(), code, Some(fault_tick), trip_tick);
        e.host_stall = stall_near(trip_tick, window);
        set_lateness(&mut e, late_reported(CONTROL, trip_tick));
        out.push(e);
    }
    let Some(guard) = guard else {
        // Lockstep: the supervisor layer is the twin's (its wall-clock deadlines are off).
        for e in plan.supervisor_twin(&l.scenario.interlock, timing.period_ns, timing.ticks) {
            let t = Trip {
                reason: e.reason,
                layer: InterlockLayer::Supervisor,
                detail: e.role,
                fault_tick: e.fault_tick,
                trip_tick: e.trip_tick,
            };
            out.push(inputs.event(&t, e.reason.as_str().into(), role_name(e.role), false));
        }
        return out;
    };
    for st in &guard.trips {
        let t = &st.trip;
        let mut e = inputs.event(
            t,
            t.reason.as_str().into(),
            role_name(t.detail),
            st.host_stall,
        );
        e.plant_wake_late_ns = st.plant_wake_late_ns;
        e.control_wake_late_ns = st.control_wake_late_ns;
        e.supervisor_latency_ns = st.fault_wall_ns.map(|f| st.wall_ns.saturating_sub(f));
        out.push(e);
    }
    out
}

/// Fills an event's wake-up lateness of both processes (plant, controller), when known.
fn set_lateness(
    e: &mut crate::outputs::report::InterlockEvent,
    late: Option<(Option<u64>, Option<u64>)>,
) {
    if let Some((plant, control)) = late {
        e.plant_wake_late_ns = plant;
        e.control_wake_late_ns = control;
    }
}

/// `WHO.histograms.json` of the run directory (written by the process at exit), or null.
fn loop_histograms(dir: &Path, who: &str) -> serde_json::Value {
    std::fs::read_to_string(dir.join(format!("{who}.histograms.json")))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null)
}

/// A process's final status in the report's `timing.processes`.
fn status_json(s: &StatusV3, exit: &str) -> serde_json::Value {
    serde_json::json!({
        "exit": exit,
        "heartbeat": s.heartbeat,
        "last_tick": s.tick,
        "late_commands": s.late_commands,
        "skips": s.skips,
        "overruns": s.overruns,
        "stalls": s.stalls,
        "stall_ns_total": s.stall_ns_total,
        "peer_misses": s.peer_misses,
        "exec_ns_max": s.exec_ns_max,
        "wake_latency_ns_max": s.wake_latency_ns_max,
        "records_written": s.records_written,
        "records_dropped": s.records_dropped,
        "state": ProcessState::from_u32(s.state).map_or("unknown", |p| p.as_str()),
    })
}
