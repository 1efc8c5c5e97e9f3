//! `eha sim`: plant and controller in one thread on the logical clock, with the same LET exchange the two
//! processes use (u_k answers y_k and acts from tick k+1). The deterministic reference that every other
//! mode must reproduce bit for bit (docs/DESIGN.md section 2, contract 1).

use std::path::PathBuf;
use std::time::Instant;

use control_proc::side::{
    commands_payload, sensor_input_from_payload, ControlSide, LogicalTick, CONTROL_COLUMNS,
};
use control_proc::{FaultCode, OperatingPoint};
use plant_proc::side::{command_from_payload, sensors_payload, Command, PlantSide, PLANT_COLUMNS};
use rt_core::contract::process_faults::{LogicalSupervisorEvent, ProcessFaultPlan};
use rt_core::contract::scenario_check::{period_ns, DIVIDER_MAX, PERIOD_MAX_NS, PERIOD_MIN_NS};
use rt_core::units::Ns;

use super::scenarios::Loaded;
use super::trips::{role_name, TripInputs};
use crate::error::CliError;
use crate::outputs::progress::{Progress, Shown, Tally, Task};
use crate::outputs::report::{DivergenceReport, InterlockEvent, MonitorPeaksReport};
use crate::outputs::trace::{TraceFiles, TraceOptions, TraceOutcome, TraceWriter};
use crate::running::guard::Delivered;
use rt_core::contract::interlock::Trip;
use rt_core::contract::payloads::InterlockLayer;
use rt_core::contract::scenario::Scenario;

/// Resolved timing of a run: the base period and the outer-loop divider, and where each came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct RunTiming {
    pub period_ns: u64,
    pub outer_loop_divider: u32,
    pub ticks: u64,
    /// `cli` (`--rate`), `scenario` (`timing.period`) or `parameters` (`integrator.tick_period_ns`).
    pub period_from: &'static str,
    /// `scenario` (`timing.outer_loop_divider`), `parameters` (`control.outer_loop_divider`, at the
    /// parameter file's period) or `scaled` (the parameter file's outer period kept at another base
    /// period: 10 at 10 kHz, 20 at 20 kHz, 50 at 50 kHz).
    pub divider_from: &'static str,
}

/// Precedence: `--rate` (`l.rate_ns`) > scenario `[timing]` > parameter file. The plant integrates
/// exactly one period per tick. Unless the scenario sets the divider, the outer loops keep the parameter
/// file's outer period (`tick_period_ns` x `outer_loop_divider`, 1 ms by default) at any base period; a
/// base period that does not divide it is refused.
pub fn resolve_timing(l: &mut Loaded) -> Result<RunTiming, CliError> {
    let s = &l.scenario;
    let src = &l.source;
    let file_period_ns = l.plant.integrator.tick_period_ns;
    // The scenario's own values were checked on load (`Scenario::validate`), `--rate` by its parser; the
    // parameter file's were checked by its own rules, which allow a wider range than a run does.
    let (period_ns, period_from) = match (l.rate_ns, &s.timing.period) {
        (Some(ns), _) => (ns, "cli"),
        (None, Some(p)) => (
            period_ns(p).map_err(|e| CliError::invalid(format!("{src}: `timing.period`: {e}")))?,
            "scenario",
        ),
        (None, None) => (file_period_ns, "parameters"),
    };
    if !(PERIOD_MIN_NS..=PERIOD_MAX_NS).contains(&period_ns) {
        return Err(CliError::invalid(format!(
            "{src}: `params.plant.integrator.tick_period_ns` = {period_ns}: out of range for a run (valid: {PERIOD_MIN_NS} to {PERIOD_MAX_NS} ns)"
        )));
    }
    let file_divider = l.controller.control.outer_loop_divider;
    let (divider, divider_from) = match s.timing.outer_loop_divider {
        Some(d) => (d, "scenario"),
        None if period_ns == file_period_ns => (file_divider, "parameters"),
        None => {
            let outer_ns = file_period_ns * u64::from(file_divider);
            if !outer_ns.is_multiple_of(period_ns) {
                return Err(CliError::invalid(format!(
                    "{src}: base period {} does not divide the outer loops' period {} (parameter file: {} x {file_divider}): set `timing.outer_loop_divider`",
                    Ns(period_ns),
                    Ns(outer_ns),
                    Ns(file_period_ns)
                )));
            }
            let d = u32::try_from(outer_ns / period_ns).unwrap_or(u32::MAX);
            (d, "scaled")
        }
    };
    if !(1..=DIVIDER_MAX).contains(&divider) {
        return Err(CliError::invalid(format!(
            "{src}: `timing.outer_loop_divider` = {divider}: out of range (valid: 1 to {DIVIDER_MAX})"
        )));
    }
    l.plant.integrator.tick_period_ns = period_ns;
    l.controller.integrator.tick_period_ns = period_ns;
    let ticks = rt_core::contract::scenario::tick_of(l.scenario.duration_s, period_ns).max(1);
    Ok(RunTiming {
        period_ns,
        outer_loop_divider: divider,
        ticks,
        period_from,
        divider_from,
    })
}

/// The trace schema and the time of a tick, `t_s` (both hashed), live with the trace's column dictionary.
pub use crate::outputs::trace::{tick_time_s, trace_schema};

/// Row layout offsets.
pub const PLANT_OFFSET: usize = 2;
pub const CONTROL_OFFSET: usize = 2 + PLANT_COLUMNS.len();
pub const ROW_LEN: usize = CONTROL_OFFSET + CONTROL_COLUMNS.len();

/// The controller's trim from the plant's.
pub fn operating_point(p: &PlantSide) -> OperatingPoint {
    let t = p.trim();
    OperatingPoint {
        x_jack_m: t.x_jack_m,
        elevator_angle_rad: t.elevator_angle_rad,
        isq_a: t.isq_a,
        omega_motor_rad_s: t.omega_motor_rad_s,
        p1_pa: t.p1_abs_pa,
        p2_pa: t.p2_abs_pa,
    }
}

/// A trip of the controller's monitors, as the run saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerTrip {
    pub code: FaultCode,
    pub tick: u64,
}

/// How many of the newest commands the in-process exchange keeps, by tick (the longest delay of the
/// catalogue is 100 ticks; an overrun adds one).
const SENT_RING: usize = 128;
/// The run's progress is looked at once in this many ticks (a clock read when it is shown), not every tick.
const PROGRESS_EVERY_TICKS: u64 = 1000;

/// Both sides in one thread, with the logical twins of the process and timing faults and of the
/// supervisor layer (docs/DESIGN.md section 2): the controller answers y_k only when the plan says it is alive,
/// the plant has at tick k the newest command whose twin arrival is <= k, and the supervisor's latch is
/// seen by both sides at the tick its twin trips.
pub struct InProcess {
    pub plant: PlantSide,
    pub ctrl: ControlSide,
    plan: ProcessFaultPlan,
    sent: [Option<Command>; SENT_RING],
    supervisor: Vec<LogicalSupervisorEvent>,
    next_supervisor: usize,
    k: u64,
    pub trip: Option<ControllerTrip>,
}

impl InProcess {
    pub fn new(l: &Loaded, t: &RunTiming) -> Result<InProcess, CliError> {
        let src = &l.source;
        let plant = PlantSide::new(&l.plant, &l.scenario, t.period_ns)
            .map_err(|e| CliError::invalid(format!("{src}: {e}")))?;
        let ctrl = ControlSide::new(
            &l.controller,
            &l.scenario,
            t.period_ns,
            t.outer_loop_divider,
            &operating_point(&plant),
        )
        .map_err(|e| CliError::invalid(format!("{src}: controller: {e}")))?;
        let plan = plant.plan().clone();
        let supervisor = plan.supervisor_twin(plant.policy(), t.period_ns, t.ticks);
        Ok(InProcess {
            plant,
            ctrl,
            plan,
            sent: [None; SENT_RING],
            supervisor,
            next_supervisor: 0,
            k: 0,
            trip: None,
        })
    }

    /// The same run with every detecting layer off (docs/FAULTS.md, "Coverage"): the controller's monitors
    /// only report, the plant's command watchdog and supervisor watch never latch, and the supervisor twin
    /// trips nothing. What a fault then does to the physics is what it would do undetected.
    pub fn monitors_off(self) -> InProcess {
        InProcess {
            plant: self.plant.interlock_off(),
            ctrl: self.ctrl.monitors_off(),
            supervisor: Vec::new(),
            ..self
        }
    }

    /// One tick: y_k, u_k = C(y_k), the plant advances over [t_k, t_{k+1}) with the newest command it has
    /// (u_{k-1} unless a fault's twin says otherwise); `row` gets tick k.
    #[inline]
    pub fn step(&mut self, period_ns: u64, row: &mut [f64]) {
        let k = self.k;
        while let Some(e) = self.supervisor.get(self.next_supervisor) {
            if e.trip_tick > k {
                break;
            }
            if e.trip_tick == k {
                // The plant applies the supervisor's latch; the controller follows from the plant's safe
                // flag, as in lockstep (where the controller ignores the wall-clock supervisor).
                self.plant.apply_supervisor_interlock();
            }
            self.next_supervisor += 1;
        }
        row[0] = tick_time_s(k, period_ns);
        row[1] = k as f64;
        let what = self.ctrl.logical_tick(k);
        if what == LogicalTick::Answer {
            // Through the channels' payloads, exactly as the two processes exchange them.
            let y = sensors_payload(&self.plant.sample(), k, 0, 0, &self.plant);
            let input = sensor_input_from_payload(&y, self.ctrl.atmospheric_pa());
            let u = self.ctrl.step(k, &input);
            if self.trip.is_none() && u.fault != FaultCode::None {
                self.trip = Some(ControllerTrip {
                    code: u.fault,
                    tick: k,
                });
            }
            self.ctrl
                .record(k, &input, &u, &mut row[CONTROL_OFFSET..ROW_LEN]);
            self.sent[k as usize % SENT_RING] =
                Some(command_from_payload(&commands_payload(&u, 0, 0)));
        } else {
            if what == LogicalTick::Skip {
                self.ctrl.skip(k);
            }
            row[CONTROL_OFFSET..ROW_LEN].fill(f64::NAN);
        }
        let cmd = self
            .plan
            .newest_arrived(k)
            .and_then(|j| self.sent[j as usize % SENT_RING].filter(|c| c.tick == j));
        self.plant
            .step(k, cmd.as_ref(), &mut row[PLANT_OFFSET..CONTROL_OFFSET]);
        self.k += 1;
    }
}

/// Options of an in-process run.
#[derive(Debug, Clone)]
pub struct SimOptions {
    pub decimate: u32,
    pub records: bool,
    pub out_dir: Option<PathBuf>,
    /// Progress on stderr (long runs only: see [`crate::outputs::progress`]).
    pub progress: Shown,
    /// Hash, format and write the trace on a recorder thread of its own (`eha sim`), or on the simulating
    /// thread (a campaign whose workers already keep every CPU busy). The trace is the same either way.
    pub threaded_recorder: bool,
    /// Every detecting layer off ([`InProcess::monitors_off`]).
    pub monitors_off: bool,
}

/// What an in-process run produced.
pub struct SimRun {
    pub timing: RunTiming,
    pub trace: TraceOutcome,
    pub wall_s: f64,
    pub late_commands: u64,
    /// Every layer's trips, for the report.
    pub events: Vec<InterlockEvent>,
    /// The plant's fault mask where it changed, `(tick, mask)`, from every tick's record.
    pub fault_mask: Vec<(u64, u64)>,
    /// Real time: the process faults the supervisor delivered (empty in logical runs).
    pub delivered: Vec<Delivered>,
    /// The plant's state diverged (non-finite) at this tick, in this variable.
    pub divergence: Option<DivergenceReport>,
    /// Every detecting layer was off (`eha sim --monitors-off`).
    pub monitors_off: bool,
    /// The controller's peak residuals (in process; `None` when the controller ran in its own process).
    pub monitors: Option<MonitorPeaksReport>,
}

/// The controller's peak residuals, in the report's units.
pub fn monitor_peaks(ctrl: &ControlSide) -> MonitorPeaksReport {
    let p = ctrl.monitor_peaks();
    MonitorPeaksReport {
        peak_disagreement_deg: p.disagreement_rad.to_degrees(),
        peak_flow_residual_m3_s: p.flow_residual_m3_s,
    }
}

impl InProcess {
    /// Every layer's trips of this run: the plant's (watchdog, supervisor watch), the controller's
    /// monitors, the supervisor twin's. `late`: the ticks the plant held an older command, increasing.
    pub fn events(&self, scenario: &Scenario, period_ns: u64, late: &[u64]) -> Vec<InterlockEvent> {
        let inputs = TripInputs {
            scenario,
            plan: &self.plan,
            period_ns,
            late,
            diverged_at: self.plant.divergence().map(|d| d.tick),
        };
        let mut out = Vec::new();
        let (plant_trips, _) = self.plant.trips();
        for t in plant_trips {
            out.push(inputs.event(t, t.reason.as_str().to_string(), Some("plant"), false));
        }
        if let Some((code, fault_tick, trip_tick)) = self.ctrl.trip() {
            out.push(inputs.controller_event(
                code.name(),
                code as u32,
                Some(fault_tick),
                trip_tick,
            ));
        }
        for e in &self.supervisor {
            let t = Trip {
                reason: e.reason,
                layer: InterlockLayer::Supervisor,
                detail: e.role,
                fault_tick: e.fault_tick,
                trip_tick: e.trip_tick,
            };
            out.push(inputs.event(&t, e.reason.as_str().to_string(), role_name(e.role), false));
        }
        out
    }
}

/// Runs `l` in process, recording every tick.
pub fn run_in_process(l: &mut Loaded, opts: &SimOptions) -> Result<SimRun, CliError> {
    let timing = resolve_timing(l)?;
    let mut sim = InProcess::new(l, &timing)?;
    if opts.monitors_off {
        sim = sim.monitors_off();
    }
    let files = match &opts.out_dir {
        Some(d) => TraceFiles::in_dir(d, opts.records),
        None => TraceFiles::none(),
    };
    let memory_decimate = if timing.ticks <= 600_000 {
        1
    } else {
        opts.decimate
    };
    let topts = TraceOptions {
        decimate: opts.decimate,
        memory_decimate,
        expected_rows: timing.ticks,
        tick_period_ns: Some(timing.period_ns),
        threaded: opts.threaded_recorder,
        ..TraceOptions::default()
    };
    let mut writer = TraceWriter::create(trace_schema()?, &files, &topts)?;
    let mut row = [0.0f64; ROW_LEN];
    let progress = Progress::start(
        opts.progress,
        Task::Sim {
            ticks: timing.ticks,
            period_ns: timing.period_ns,
        },
    );
    let late_col = PLANT_OFFSET
        + PLANT_COLUMNS
            .iter()
            .position(|c| *c == "late_command")
            .unwrap_or(0);
    let mask_col = PLANT_OFFSET
        + PLANT_COLUMNS
            .iter()
            .position(|c| *c == "plant_fault_mask")
            .unwrap_or(0);
    let mut late: Vec<u64> = Vec::new();
    let mut fault_mask: Vec<(u64, u64)> = Vec::new();
    let mut mask = 0.0;
    let t0 = Instant::now();
    for k in 0..timing.ticks {
        sim.step(timing.period_ns, &mut row);
        if row[late_col] == 1.0 {
            late.push(k);
        }
        if row[mask_col] != mask {
            mask = row[mask_col];
            fault_mask.push((k, mask as u64));
        }
        writer.push(&row)?;
        if k % PROGRESS_EVERY_TICKS == 0 {
            progress.set(k, Tally::default());
        }
    }
    let trace = writer.finish()?;
    let wall_s = t0.elapsed().as_secs_f64();
    progress.set(timing.ticks, Tally::default());
    progress.finish();
    let events = sim.events(&l.scenario, timing.period_ns, &late);
    let divergence = sim.plant.divergence().map(|d| DivergenceReport {
        tick: d.tick,
        t_s: tick_time_s(d.tick, timing.period_ns),
        signal: d.signal_name().to_string(),
    });
    Ok(SimRun {
        timing,
        trace,
        wall_s,
        late_commands: sim.plant.late_commands(),
        events,
        fault_mask,
        delivered: Vec::new(),
        divergence,
        monitors_off: opts.monitors_off,
        monitors: Some(monitor_peaks(&sim.ctrl)),
    })
}
