//! The plant's side of a run, the same in every mode (in-process, lockstep, real time, replay): the
//! trimmed plant, the scenario's flight condition and fault schedule, the logical-execution-time rule for
//! commands, and the plant's half of the trace row.
//!
//! LET (docs/DESIGN.md section 2): at tick k the plant's sample y_k is the state at t_k; the command applied over
//! [t_k, t_{k+1}) is u_{k-1}, the controller's answer to y_{k-1}. When u_{k-1} has not arrived the plant holds
//! the newest older command (zero-order hold) and counts a *late command*. A fault scheduled at tick k acts
//! on the physics from t_k on (the interval [t_k, t_{k+1}) is the first it changes); the first sample that
//! shows it is y_{k+1}. It knows nothing about processes or clocks.

use rt_core::contract::interlock::{ms_to_ticks, CommandWatchdog, InterlockPolicy, Latch, Trip};
use rt_core::contract::params::EhaParams;
use rt_core::contract::payloads::{plant_flags, InterlockLayer, InterlockReason};
use rt_core::contract::process_faults::{ProcessFaultKind, ProcessFaultPlan};
use rt_core::contract::scenario::{tick_of, PositionFeedback, Scenario};

use crate::faults::PlantFault;
use crate::plant::{BegunTick, Inputs, Plant, PlantError};
use crate::sensors::SensorSample;
use crate::state::ContinuousState;

/// A command as the plant applies it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// The tick of the sample this command answers (u_k answers y_k).
    pub tick: u64,
    pub ka: f64,
    pub kb: f64,
    pub kc: f64,
    pub drive_enable: bool,
    pub mode_valve_active: bool,
}

/// One fault of the scenario's schedule, in ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduledFault {
    pub tick: u64,
    pub fault: PlantFault,
    pub magnitude: f64,
    /// Cleared at this tick (exclusive end), if the fault has a duration.
    pub clear_tick: Option<u64>,
}

/// The trim the plant started at, for the controller's own trim (integrators at the operating point).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimSummary {
    pub x_jack_m: f64,
    pub elevator_angle_rad: f64,
    pub isq_a: f64,
    pub omega_motor_rad_s: f64,
    /// Absolute chamber pressures, Pa.
    pub p1_abs_pa: f64,
    pub p2_abs_pa: f64,
}

/// The plant's half of a trace row (the state at t_k and what acts on [t_k, t_{k+1})). Pressures absolute.
pub const PLANT_COLUMNS: &[&str] = &[
    "setpoint_deg",
    "elevator_angle_deg",
    "elevator_rate_deg_s",
    "x_jack_m",
    "x_rod_m",
    "x_body_m",
    "omega_motor_rad_s",
    "isd_a",
    "isq_a",
    "i_a_a",
    "i_b_a",
    "i_c_a",
    "vsd_v",
    "vsq_v",
    "ka_applied",
    "kb_applied",
    "kc_applied",
    "drive_enabled",
    "cem_nm",
    "pump_torque_nm",
    "aero_torque_nm",
    "gust_torque_nm",
    "link_force_n",
    "p1_pa",
    "p2_pa",
    "p_acc_pa",
    "v_bus_v",
    "mode_valve_position",
    "altitude_m",
    "airspeed_kmh",
    "command_tick_applied",
    "late_command",
    "x_jack_meas_m",
    "elevator_angle_meas_deg",
    "omega_motor_meas_rad_s",
    "plant_fault_mask",
    "safe_state",
    "watchdog_late_run",
    "plant_latch_reason",
    "plant_trip_now",
    "interlock_external",
    "plant_latch_applied",
    "plant_reset",
];

/// The plant's integrated state turned non-finite: at `tick` (the first tick whose state, the result of the
/// previous tick's integration, holds a NaN or an infinity), first in state order the variable `signal`
/// (an index into [`ContinuousState::NAMES`]). From that tick the physics stops (the state is no longer
/// integrated, faults no longer injected) and the plant is in the safe state to the end of the run; no reset
/// clears it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Divergence {
    pub tick: u64,
    pub signal: usize,
}

impl Divergence {
    /// The state variable's name (`p1_pa`, `omega_m_rad_s`, ...).
    pub fn signal_name(&self) -> &'static str {
        ContinuousState::NAMES
            .get(self.signal)
            .copied()
            .unwrap_or("unknown")
    }
    /// The plant's `fault_code` in its status: 1 + the signal's index (0 = not diverged).
    pub fn code(&self) -> u32 {
        self.signal as u32 + 1
    }
    /// The name of the signal of status `fault_code` `code`, if it names one.
    pub fn signal_of_code(code: u32) -> Option<&'static str> {
        (code as usize)
            .checked_sub(1)
            .and_then(|i| ContinuousState::NAMES.get(i).copied())
    }
}

/// The first non-finite variable of `x`, by index in state order. Cheap: 16 comparisons, no allocation.
#[inline]
pub fn first_non_finite(x: &ContinuousState) -> Option<usize> {
    x.to_array().iter().position(|v| !v.is_finite())
}

/// Most trips one run records per layer (more are counted, not kept: nothing allocates in the loop).
pub const MAX_TRIPS: usize = 64;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Why a scenario's fault schedule was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SideError {
    #[error(transparent)]
    Plant(#[from] PlantError),
    #[error("faults[{index}]: {message}")]
    Fault { index: usize, message: String },
}

/// One plant in a run.
pub struct PlantSide {
    plant: Plant,
    scenario: Scenario,
    period_ns: u64,
    p_atm_pa: f64,
    applied: Command,
    late: bool,
    late_commands: u64,
    schedule: Vec<ScheduledFault>,
    next_fault: usize,
    /// The last tick the fault schedule was applied at (clears due since then apply at the next).
    faults_through: Option<u64>,
    trim: TrimSummary,
    interlock: PlantInterlock,
}

/// The plant's layer of the interlock: its command watchdog and its supervisor watch latch the plant's own
/// latch; the supervisor's interlock is held apart (`external`), so each layer's trip is recorded on its
/// own. The plant is in the safe state while either holds.
struct PlantInterlock {
    policy: InterlockPolicy,
    plan: ProcessFaultPlan,
    /// Logical twins of process faults and of the supervisor layer (in-process and lockstep); off in real
    /// time (the real faults happen) and in replay (the schedule says what happened).
    twins: bool,
    watchdog: CommandWatchdog,
    /// The command watchdog and the supervisor watch may latch (off: `interlock_off`, "monitors off" runs).
    own_monitors: bool,
    latch: Latch,
    /// The supervisor's interlock, as applied at this plant.
    external: bool,
    /// Pending from the outside for the next step: the supervisor's latch, the supervisor lost, a reset.
    pending_external: bool,
    pending_lost: bool,
    pending_reset: bool,
    reset_ticks: Vec<u64>,
    next_reset: usize,
    /// Twin: supervisor-layer events (tick at which the plant sees the supervisor's latch).
    twin_external: Vec<u64>,
    next_twin_external: usize,
    twin_lost: Option<u64>,
    /// Twin: the tick the supervisor stopped (killed, or hung past the deadline): the supervisor-lost
    /// trip's fault tick.
    twin_lost_fault: Option<u64>,
    plant_dead_from: Option<u64>,
    received_any: bool,
    reset_now: bool,
    /// The reason code of a plant-layer trip recorded at this tick (0: none).
    trip_now: u32,
    /// The plant's state diverged: safe to the end, whatever resets come.
    diverged: Option<Divergence>,
    /// The supervisor's latch was applied at this tick.
    latch_now: bool,
    trips: [Option<Trip>; MAX_TRIPS],
    trip_count: usize,
}

impl PlantInterlock {
    fn new(scenario: &Scenario, period_ns: u64, ticks: u64) -> Result<PlantInterlock, SideError> {
        let policy = scenario.interlock.clone();
        let plan =
            ProcessFaultPlan::from_scenario(scenario, period_ns).map_err(|e| SideError::Fault {
                index: e.index,
                message: e.source.to_string(),
            })?;
        let twin_external = plan
            .supervisor_twin(&policy, period_ns, ticks)
            .iter()
            .map(|e| e.trip_tick)
            .collect();
        let reset_ticks = policy.reset_ticks(period_ns).collect();
        Ok(PlantInterlock {
            watchdog: CommandWatchdog::new(policy.watchdog_ticks_at(period_ns)),
            twin_lost: plan.supervisor_lost_tick(&policy, period_ns),
            twin_lost_fault: plan
                .supervisor_stopped_at(ms_to_ticks(policy.supervisor_deadline_ms, period_ns)),
            plant_dead_from: plan.plant_killed_at(),
            policy,
            plan,
            twins: true,
            own_monitors: true,
            latch: Latch::default(),
            external: false,
            pending_external: false,
            pending_lost: false,
            pending_reset: false,
            reset_ticks,
            next_reset: 0,
            twin_external,
            next_twin_external: 0,
            received_any: false,
            reset_now: false,
            trip_now: 0,
            diverged: None,
            latch_now: false,
            trips: [None; MAX_TRIPS],
            trip_count: 0,
        })
    }

    fn record_trip(&mut self, t: Trip) {
        self.trip_now = t.reason.as_u32();
        if let Some(slot) = self.trips.get_mut(self.trip_count) {
            *slot = Some(t);
        }
        self.trip_count += 1;
    }

    fn safe(&self, k: u64) -> bool {
        self.latch.latched()
            || self.external
            || self.diverged.is_some()
            || (self.twins && self.plant_dead_from.is_some_and(|d| k >= d))
    }
}

/// The plant trimmed so that the *controlled variable* sits at the initial set point: with the position loop
/// on the jack sensor the surface then sits off by the compliance under load (as it will in steady state),
/// so the run starts without a transient. A few fixed-point steps on the deflection (the compliance offset
/// barely changes with it) bring the jack-derived angle to the set point within 1e-9 deg.
fn trimmed_for_controlled_variable(
    params: &EhaParams,
    scenario: &Scenario,
) -> Result<Plant, PlantError> {
    let (alt, spd) = scenario.initial_flight();
    let target = scenario.setpoint.initial_deg;
    let mut deflection = target;
    let mut plant = Plant::trimmed(params, deflection, alt, spd)?;
    if scenario.control.position_feedback == PositionFeedback::Surface {
        return Ok(plant);
    }
    let (r, n) = (params.linkage.lever_arm_m, params.linkage.neutral_angle_deg);
    for _ in 0..6 {
        let x = plant.state().x.x_jack_m();
        let controlled = n + libm::asin((x / r).clamp(-1.0, 1.0)) / DEG;
        let miss = target - controlled;
        if miss.abs() < 1e-9 {
            break;
        }
        deflection += miss;
        plant = Plant::trimmed(params, deflection, alt, spd)?;
    }
    Ok(plant)
}

impl PlantSide {
    /// The plant trimmed at the scenario's initial set point and flight condition, with the trim's command
    /// applied until the controller's first answer arrives.
    pub fn new(
        params: &EhaParams,
        scenario: &Scenario,
        period_ns: u64,
    ) -> Result<PlantSide, SideError> {
        let plant = trimmed_for_controlled_variable(params, scenario)?;
        let inputs = plant.trim_inputs().unwrap_or_default();
        let x = &plant.state().x;
        let p_atm_pa = params.hydraulic.atmospheric_pa;
        let trim = TrimSummary {
            x_jack_m: x.x_jack_m(),
            elevator_angle_rad: x.theta_el_rad,
            isq_a: x.isq_a,
            omega_motor_rad_s: x.omega_m_rad_s,
            p1_abs_pa: x.p1_pa + p_atm_pa,
            p2_abs_pa: x.p2_pa + p_atm_pa,
        };
        let mut schedule = Vec::with_capacity(scenario.faults.len());
        for (index, f) in scenario.faults.iter().enumerate() {
            if ProcessFaultKind::from_name(&f.kind).is_some() {
                // A process, timing or command fault: the run's business, not the physics'.
                continue;
            }
            let fault: PlantFault = f.kind.parse().map_err(|e| SideError::Fault {
                index,
                message: format!("{e}"),
            })?;
            let spec = fault.magnitude_spec();
            if !spec.accepts(f.magnitude) {
                return Err(SideError::Fault {
                    index,
                    message: format!("magnitude {} out of range for {}", f.magnitude, f.kind),
                });
            }
            let tick = tick_of(f.t_s, period_ns);
            schedule.push(ScheduledFault {
                tick,
                fault,
                magnitude: f.magnitude,
                clear_tick: f.duration_s.map(|d| tick + tick_of(d, period_ns).max(1)),
            });
        }
        schedule.sort_by_key(|s| s.tick);
        let ticks = tick_of(scenario.duration_s, period_ns).max(1);
        let interlock = PlantInterlock::new(scenario, period_ns, ticks)?;
        Ok(PlantSide {
            plant,
            scenario: scenario.clone(),
            period_ns,
            p_atm_pa,
            applied: Command {
                tick: u64::MAX,
                ka: inputs.ka,
                kb: inputs.kb,
                kc: inputs.kc,
                drive_enable: inputs.drive_enable,
                mode_valve_active: inputs.mode_valve_active,
            },
            late: false,
            late_commands: 0,
            schedule,
            next_fault: 0,
            faults_through: None,
            trim,
            interlock,
        })
    }

    pub fn trim(&self) -> &TrimSummary {
        &self.trim
    }
    pub fn plant(&self) -> &Plant {
        &self.plant
    }
    /// Absolute pressure offset the sensors' gauge readings need (the controller works in absolute Pa).
    pub fn atmospheric_pa(&self) -> f64 {
        self.p_atm_pa
    }
    /// The command being applied (its `tick` is u64::MAX for the trim command of tick 0).
    pub fn applied(&self) -> &Command {
        &self.applied
    }
    /// Go safe: the EHA's fail-safe from this tick on (mode valve to damping, inverter off), as if commanded.
    pub fn command_safe(&mut self) {
        self.applied.drive_enable = false;
        self.applied.mode_valve_active = false;
    }

    /// Real time and replay: no logical twins (the real process faults and the real supervisor act, or the
    /// recorded schedule replays what they did). The command watchdog and the scenario's resets stay on:
    /// they are the plant's own logic.
    pub fn without_twins(mut self) -> PlantSide {
        self.interlock.twins = false;
        self
    }
    /// "Monitors off": the plant's own interlock (its command watchdog and its supervisor watch) never
    /// latches; the physics, the divergence check, the supervisor's latch and the fault twins are unchanged.
    pub fn interlock_off(mut self) -> PlantSide {
        self.interlock.own_monitors = false;
        self
    }
    /// The run's process-fault plan (the plant drops its samples where it says so).
    pub fn plan(&self) -> &ProcessFaultPlan {
        &self.interlock.plan
    }
    /// The run's interlock policy.
    pub fn policy(&self) -> &InterlockPolicy {
        &self.interlock.policy
    }
    /// The supervisor's interlock is latched: the plant goes safe at the next step.
    pub fn apply_supervisor_interlock(&mut self) {
        if !self.interlock.external {
            self.interlock.pending_external = true;
        }
    }
    /// The plant's supervisor watch fired (heartbeat too old, or the death signal): it trips the plant's
    /// own latch (reason supervisor-lost) at the next step.
    pub fn supervisor_lost(&mut self) {
        self.interlock.pending_lost = true;
    }
    /// A reset from the interlock channel: every latch clears at the next step (the watchdog re-arms at the
    /// next command received).
    pub fn reset_interlock(&mut self) {
        self.interlock.pending_reset = true;
    }
    /// In the safe state now (any layer's latch).
    pub fn is_safe(&self, k: u64) -> bool {
        self.interlock.safe(k)
    }
    /// The plant's state diverged (non-finite), if it did: the tick and the first non-finite variable.
    pub fn divergence(&self) -> Option<Divergence> {
        self.interlock.diverged
    }
    /// The supervisor's latch is applied here.
    pub fn external_latched(&self) -> bool {
        self.interlock.external
    }
    /// The plant layer's own latched trip, if any.
    pub fn own_trip(&self) -> Option<&Trip> {
        self.interlock.latch.current()
    }
    /// Every trip of the plant layer so far (the first [`MAX_TRIPS`]) and how many there were.
    pub fn trips(&self) -> (impl Iterator<Item = &Trip>, usize) {
        (
            self.interlock.trips.iter().flatten(),
            self.interlock.trip_count,
        )
    }
    /// Resets applied so far.
    pub fn resets(&self) -> u64 {
        self.interlock.latch.resets()
    }
    /// Consecutive late ticks now (the watchdog's count).
    pub fn late_run(&self) -> u32 {
        self.interlock.watchdog.run()
    }
    /// Plant status bits of the interlock for the sensors payload.
    pub fn interlock_flags(&self, k: u64) -> u32 {
        let il = &self.interlock;
        let mut f = 0;
        if il.safe(k) {
            f |= plant_flags::SAFE_STATE;
        }
        if il
            .latch
            .current()
            .is_some_and(|t| t.reason == InterlockReason::PlantWatchdog)
        {
            f |= plant_flags::WATCHDOG_TRIPPED;
        }
        if il.external {
            f |= plant_flags::INTERLOCK_LATCHED;
        }
        if il.watchdog.armed() {
            f |= plant_flags::WATCHDOG_ARMED;
        }
        if self.late {
            f |= plant_flags::COMMAND_LATE;
        }
        if self.plant.faults().mask() != 0 {
            f |= plant_flags::FAULT_INJECTED;
        }
        f
    }

    /// The interlock's part of tick k, before the command is taken: resets, the supervisor's latch, the
    /// supervisor watch (pending from the outside, or from the twins).
    fn interlock_before(&mut self, k: u64) {
        let il = &mut self.interlock;
        il.reset_now = false;
        il.trip_now = 0;
        il.latch_now = false;
        let mut reset = std::mem::take(&mut il.pending_reset);
        while il.reset_ticks.get(il.next_reset).is_some_and(|&t| t <= k) {
            // `<=`: a reset that fell due while the plant was hung applies at its resume.
            reset = true;
            il.next_reset += 1;
        }
        if reset {
            il.latch.reset();
            il.watchdog.rearm();
            il.external = false;
            il.received_any = false;
            il.reset_now = true;
        }
        let mut external = std::mem::take(&mut il.pending_external);
        let mut lost = std::mem::take(&mut il.pending_lost);
        if il.twins {
            while il
                .twin_external
                .get(il.next_twin_external)
                .is_some_and(|&t| t <= k)
            {
                // Every tick passes here but a hung one: what fell due while hung applies at the resume.
                external = true;
                il.next_twin_external += 1;
            }
            if il.twin_lost.is_some_and(|t| t <= k) {
                il.twin_lost = None;
                lost = true;
            }
        }
        if external {
            il.external = true;
            il.latch_now = true;
        }
        if lost && il.own_monitors {
            let fault_tick = if il.twins {
                il.twin_lost_fault.unwrap_or(k)
            } else {
                k
            };
            let t = Trip {
                reason: InterlockReason::SupervisorLost,
                layer: InterlockLayer::Plant,
                detail: 0,
                fault_tick,
                trip_tick: k,
            };
            if il.latch.trip(t) {
                il.record_trip(t);
            }
        }
    }
    /// Commands that were not there when due.
    pub fn late_commands(&self) -> u64 {
        self.late_commands
    }
    /// The fault schedule, in ticks.
    pub fn schedule(&self) -> &[ScheduledFault] {
        &self.schedule
    }

    /// y_k: the sensor sample of the state at t_k.
    #[inline]
    pub fn sample(&self) -> SensorSample {
        self.plant.sensors()
    }

    /// Advances from t_k to t_{k+1}. `cmd` is the newest command received (u_{k-1} when it came in time): a
    /// command newer than the one applied is taken; when the applied one is not u_{k-1} the tick counts a late
    /// command (never tick 0: the trim command covers it). The plant's half of row k is written into `row`
    /// before integrating.
    ///
    /// The interlock acts here too: resets due, the supervisor's latch and the supervisor watch (pending, or
    /// from the twins), then the command watchdog on this tick's lateness: at its N-th consecutive late tick
    /// the safe state is commanded for this very interval (trip_tick = k). In the safe state the newest
    /// command is still tracked (lateness, `command_tick_applied`) but acts with the inverter off and the
    /// mode valve de-energised.
    ///
    /// Divergence: the state at t_k (the previous integration's result) is checked for a NaN or an infinity
    /// once per tick, before anything acts on it. The first non-finite state latches the plant's own trip
    /// (reason `plant-diverged`, fault tick = trip tick = k), commands the safe state for this interval and
    /// stops the physics: from then on the state is held as it is (not integrated, no fault injected) and
    /// the rows record it; no reset brings the plant out of the safe state. A run that never diverges takes
    /// exactly the same numerical path as without the check.
    ///
    /// A hung tick (the twin of a `plant_hang`, in-process and lockstep): the process is stopped, so nothing
    /// happens but the row, which records the held state: no fault applied, no latch, no reset, no command
    /// taken, no lateness counted, no integration. What fell due meanwhile applies at the first tick after.
    pub fn step(&mut self, k: u64, cmd: Option<&Command>, row: &mut [f64]) {
        if self.hung(k) {
            let il = &mut self.interlock;
            il.reset_now = false;
            il.trip_now = 0;
            il.latch_now = false;
            let t = k as f64 * self.period_ns as f64 * 1e-9;
            let begun = self.plant.begin_tick(&self.held_inputs(t));
            self.record(k, t, &begun, row);
            return;
        }
        let newly_diverged = if self.interlock.diverged.is_none() {
            first_non_finite(&self.plant.state().x)
        } else {
            None
        };
        let physics = self.interlock.diverged.is_none() && newly_diverged.is_none();
        if physics {
            self.apply_faults(k);
        }
        self.interlock_before(k);
        if let Some(signal) = newly_diverged {
            let il = &mut self.interlock;
            il.diverged = Some(Divergence { tick: k, signal });
            let t = Trip {
                reason: InterlockReason::PlantDiverged,
                layer: InterlockLayer::Plant,
                detail: signal as u32,
                fault_tick: k,
                trip_tick: k,
            };
            // Already latched by another cause or not, the divergence is a trip of its own.
            il.latch.trip(t);
            il.record_trip(t);
        }
        if let Some(c) = cmd {
            if self.applied.tick == u64::MAX || c.tick > self.applied.tick {
                self.applied = *c;
                self.interlock.received_any = true;
            }
        }
        self.late = k > 0 && self.applied.tick.wrapping_add(1) != k;
        if self.late {
            self.late_commands += 1;
        }
        let il = &mut self.interlock;
        // Twin of a killed plant: a dead emulator detects nothing.
        let dead = il.twins && il.plant_dead_from.is_some_and(|d| k >= d);
        let watched = il.own_monitors && !dead;
        if let Some((fault_tick, trip_tick)) =
            il.watchdog
                .observe(k, il.received_any && watched, self.late && watched)
        {
            let t = Trip {
                reason: InterlockReason::PlantWatchdog,
                layer: InterlockLayer::Plant,
                detail: 0,
                fault_tick,
                trip_tick,
            };
            // Already safe by another cause or not, the watchdog's detection is a trip of its own layer.
            il.latch.trip(t);
            il.record_trip(t);
        }
        if self.interlock.safe(k) {
            self.command_safe();
        }
        let t = k as f64 * self.period_ns as f64 * 1e-9;
        let inputs = self.held_inputs(t);
        // The record of tick k and the tick's first rate evaluation are one evaluation at x_k.
        let begun = self.plant.begin_tick(&inputs);
        self.record(k, t, &begun, row);
        if physics {
            self.plant.finish_tick(&begun);
        }
    }

    /// Twin of a `plant_hang`: is the plant process stopped at tick k (never in real time or replay, where
    /// the real process stops)?
    #[inline]
    pub fn hung(&self, k: u64) -> bool {
        self.interlock.twins && self.interlock.plan.plant_hung(k)
    }

    /// The plant's inputs at time t: the applied command and the flight condition.
    fn held_inputs(&self, t: f64) -> Inputs {
        let (altitude_m, airspeed_kmh) = self.scenario.flight_at(t);
        Inputs {
            ka: self.applied.ka,
            kb: self.applied.kb,
            kc: self.applied.kc,
            drive_enable: self.applied.drive_enable,
            mode_valve_active: self.applied.mode_valve_active,
            altitude_m,
            airspeed_kmh,
            gust_nm: 0.0,
            motor_speed_override_rad_s: None,
        }
    }

    fn apply_faults(&mut self, k: u64) {
        while let Some(f) = self.schedule.get(self.next_fault) {
            if f.tick > k {
                break;
            }
            // Magnitudes were checked at construction: an injection cannot fail here.
            let _ = self.plant.inject(f.fault, f.magnitude);
            self.next_fault += 1;
        }
        // Every tick since the last call (one, unless the plant was hung): a clear due while hung applies now.
        let after = self.faults_through.replace(k);
        for f in &self.schedule[..self.next_fault] {
            if f.clear_tick
                .is_some_and(|c| c <= k && after.is_none_or(|a| c > a))
            {
                self.plant.clear(f.fault);
            }
        }
    }

    fn record(&self, k: u64, t: f64, begun: &BegunTick, row: &mut [f64]) {
        let x = &self.plant.state().x;
        let (d, inputs) = (&begun.diagnostics, begun.inputs());
        let y = self.plant.sensors();
        let c = &self.applied;
        let vals = [
            self.scenario.setpoint_deg(t),
            x.theta_el_rad / DEG,
            x.omega_el_rad_s / DEG,
            x.x_jack_m(),
            x.x_rod_m,
            x.x_body_m,
            x.omega_m_rad_s,
            x.isd_a,
            x.isq_a,
            d.i_out_a[0],
            d.i_out_a[1],
            d.i_out_a[2],
            d.vsd_v,
            d.vsq_v,
            c.ka,
            c.kb,
            c.kc,
            f64::from(u8::from(c.drive_enable)),
            d.cem_nm,
            d.pump_torque_nm,
            d.hinge_torque_nm,
            d.gust_nm,
            d.link_force_n,
            x.p1_pa + self.p_atm_pa,
            x.p2_pa + self.p_atm_pa,
            d.p_acc_pa + self.p_atm_pa,
            x.v_dc_v,
            x.mode_valve_position,
            inputs.altitude_m,
            inputs.airspeed_kmh,
            if c.tick == u64::MAX {
                -1.0
            } else {
                c.tick as f64
            },
            f64::from(u8::from(self.late)),
            y.jack_position_m,
            y.elevator_angle_rad / DEG,
            y.motor_speed_rad_s,
            self.plant.faults().mask() as f64,
            f64::from(u8::from(self.interlock.safe(k))),
            f64::from(self.interlock.watchdog.run()),
            self.interlock
                .latch
                .current()
                .map_or(0.0, |t| f64::from(t.reason.as_u32())),
            f64::from(self.interlock.trip_now),
            f64::from(u8::from(self.interlock.external)),
            f64::from(u8::from(self.interlock.latch_now)),
            f64::from(u8::from(self.interlock.reset_now)),
        ];
        row[..vals.len()].copy_from_slice(&vals);
    }
}

/// The plant's sample as it travels on the `sensors` channel (a copy of every reading; the flight condition
/// and the set point at t_k ride along for monitors). `release_ns` and `publish_ns` are wall-clock data of
/// the exchange, never part of the trace.
pub fn sensors_payload(
    y: &SensorSample,
    k: u64,
    release_ns: u64,
    publish_ns: u64,
    side: &PlantSide,
) -> rt_core::contract::payloads::SensorsV1 {
    let t = k as f64 * side.period_ns as f64 * 1e-9;
    let (altitude_m, airspeed_kmh) = side.scenario.flight_at(t);
    rt_core::contract::payloads::SensorsV1 {
        tick: k,
        release_ns,
        publish_ns,
        x_jack_m: y.jack_position_m,
        omega_motor_rad_s: y.motor_speed_rad_s,
        theta_resolver_rad: y.rotor_angle_rad,
        i_a_a: y.phase_current_a_a,
        i_b_a: y.phase_current_b_a,
        v_bus_v: y.dc_bus_voltage_v,
        p1_pa: y.chamber1_pressure_pa,
        p2_pa: y.chamber2_pressure_pa,
        elevator_angle_rad: y.elevator_angle_rad,
        mode_valve_position: y.mode_valve_position,
        elevator_ref_rad: side.scenario.setpoint_deg(t) * DEG,
        altitude_m,
        airspeed_m_s: airspeed_kmh / 3.6,
        status_flags: y.flags | side.interlock_flags(k),
        reserved: 0,
    }
}

/// The command the plant applies, from the `commands` channel.
pub fn command_from_payload(c: &rt_core::contract::payloads::CommandsV2) -> Command {
    Command {
        tick: c.tick,
        ka: c.ka,
        kb: c.kb,
        kc: c.kc,
        drive_enable: c.drive_enable == 1,
        mode_valve_active: c.mode_valve_cmd == 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_non_finite_variable_names_the_divergence() {
        let mut x = ContinuousState::default();
        assert_eq!(first_non_finite(&x), None);
        x.p2_pa = f64::INFINITY;
        x.v_rod_m_s = f64::NAN;
        let i = first_non_finite(&x).unwrap();
        let d = Divergence { tick: 7, signal: i };
        assert_eq!(d.signal_name(), "p2_pa");
        assert_eq!(Divergence::signal_of_code(d.code()), Some("p2_pa"));
        assert_eq!(Divergence::signal_of_code(0), None);
        assert_eq!(Divergence::signal_of_code(10_000), None);
    }

    const T_NS: u64 = 100_000;

    fn side_of(faults: &str) -> PlantSide {
        let text = format!("name = \"side\"\nduration_s = 0.5\n{faults}");
        let s = Scenario::from_resolved_toml(&text).unwrap();
        PlantSide::new(&EhaParams::default(), &s, T_NS).unwrap()
    }

    /// Runs `side` for `ticks` ticks, rows returned: the trim command repeated as u_{k-1} up to tick
    /// `until`, then nothing (a controller gone).
    fn run_until(side: &mut PlantSide, ticks: u64, until: u64) -> Vec<[f64; ROW_LEN]> {
        let trim = *side.applied();
        (0..ticks)
            .map(|k| {
                let mut row = [0.0; ROW_LEN];
                let cmd = (k > 0 && k <= until).then(|| Command {
                    tick: k - 1,
                    ..trim
                });
                side.step(k, cmd.as_ref(), &mut row);
                row
            })
            .collect()
    }
    fn run(side: &mut PlantSide, ticks: u64) -> Vec<[f64; ROW_LEN]> {
        run_until(side, ticks, 50)
    }
    const ROW_LEN: usize = PLANT_COLUMNS.len();

    #[test]
    fn interlock_off_never_latches_the_watchdog_or_the_supervisor_watch() {
        // No command comes after tick 50, and the supervisor is killed at tick 10: the plant's own
        // interlock trips (the watchdog at 60, the twin of the supervisor watch at 2510), unless it is off.
        let kill = "[[faults]]\nt_s = 0.001\nkind = \"supervisor_kill\"\n";
        let reason = |s: &PlantSide| s.own_trip().map(|t| t.reason);
        let mut on = side_of(kill);
        run(&mut on, 3000);
        assert_eq!(reason(&on), Some(InterlockReason::PlantWatchdog));
        let mut on = side_of(kill);
        run_until(&mut on, 3000, 3000);
        assert_eq!(reason(&on), Some(InterlockReason::SupervisorLost));
        let mut off = side_of(kill).interlock_off();
        let fresh = side_of("");
        let (a, b) = (run(&mut off, 3000), run(&mut fresh.interlock_off(), 3000));
        assert!(off.own_trip().is_none() && !off.is_safe(2999));
        assert_eq!(off.trips().1, 0);
        assert_eq!(a, b, "the physics is the unwatched run's");
        // The supervisor's latch still applies.
        off.apply_supervisor_interlock();
        let mut row = [0.0; ROW_LEN];
        off.step(3000, None, &mut row);
        assert!(off.is_safe(3000) && off.own_trip().is_none());
    }

    #[test]
    fn a_hung_plant_holds_its_state_and_applies_what_fell_due_at_resume() {
        // Hung on [100, 300); a gust due at tick 200 (inside) and cleared at 250 (inside too).
        let faults = "[[faults]]\nt_s = 0.01\nkind = \"plant_hang\"\nduration_s = 0.02\n\
                      [[faults]]\nt_s = 0.02\nkind = \"gust\"\nmagnitude = 500.0\nduration_s = 0.005\n";
        let mut side = side_of(faults);
        assert!(!side.hung(99) && side.hung(100) && side.hung(299) && !side.hung(300));
        let rows = run(&mut side, 400);
        assert!(
            (101..300).all(|k| rows[k][2..] == rows[100][2..]),
            "held state"
        );
        assert_ne!(rows[301][2..], rows[300][2..], "moving again");
        assert_eq!(
            side.plant().faults().mask(),
            0,
            "the gust came and went at resume"
        );
        // Late from tick 51 on (no command after 50), but not on the 200 hung ticks: a stopped plant counts
        // nothing.
        assert_eq!(side.late_commands(), 400 - 51 - 200);
        let real_time = side_of(faults).without_twins();
        assert!(
            !real_time.hung(150),
            "no twin in real time: the real process stops"
        );
    }
}
