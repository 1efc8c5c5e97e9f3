//! The safety interlock of docs/DESIGN.md section 4 as data: the policy (thresholds per layer, grace period,
//! re-arm), the latch every layer keeps, the plant's command watchdog, the supervisor's overrun policy, and
//! the attribution of a trip. Decisions are pure functions of what a layer observed, so a test can
//! enumerate them ([`attribute`], [`CommandWatchdog::observe`], [`OverrunMonitor::observe`]); the processes
//! and the supervisor only feed them.
//!
//! Three independent layers, each with its own latch:
//! - **plant**: the command watchdog (N consecutive late ticks, counted in base ticks), and the supervisor's
//!   heartbeat (a supervisor silent for `supervisor_deadline_ms` makes the plant go safe and exit);
//! - **controller**: its monitors (stale sample, sensor range and rate, overcurrent, overspeed, set point);
//! - **supervisor**: heartbeat deadlines, child exit, node death, the overrun policy, faults reported.
//!
//! Safe state = mode valve de-energised to damping, inverter off, motor free-wheeling. A latch holds until a
//! reset (a scenario event `interlock.resets_s`, or a reset published on the interlock channel, which the
//! supervisor does by itself when `rearm` is on, after `rearm_after_ms`).

use serde::{Deserialize, Serialize};

use super::payloads::{InterlockLayer, InterlockReason};

/// The interlock policy: every threshold, named and validated like the rest of a scenario (`[interlock]`).
///
/// Why these defaults (measured on the 2-core Firecracker VM this was built on, stock kernel, 10 kHz): a
/// prototype of the exchange with both processes at SCHED_FIFO on one CPU saw runs of up to 5 late commands
/// in a row, host stalls of up to about 20 ms that freeze every process at once, and 0.2-1 % of commands late.
/// - `watchdog_ticks = 10` (1 ms): twice the longest run of late commands seen, and the stall that freezes
///   both processes re-anchors the plant instead of counting late ticks; a silent controller is caught in
///   1 ms. A tuned PREEMPT_RT host can go lower; `eha doctor` recommends a value from its measured latency.
/// - `heartbeat_deadline_ms = 100`: statuses come at 1 kHz, so this is 100 missed heartbeats; five times
///   the longest host stall seen (and a stall of the supervisor itself is never held against a child: the
///   supervisor measures its own lateness and restarts its deadlines after one).
/// - `supervisor_deadline_ms = 250`: the processes are the last line; they must not trip on a supervisor
///   that was descheduled (it runs at normal priority), but must go safe well within a second.
/// - overruns: `overrun_consecutive_max = 20` deadline misses in a row, or more than `overrun_window_max =
///   200` (2 %) in any `overrun_window_ms = 1000` window, after `overrun_grace_ms = 500` of start-up (page
///   faults of first use, cache warm-up).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InterlockPolicy {
    /// Plant: consecutive late ticks that trip the command watchdog (N), 2 to 10000, in ticks of 100 us
    /// (a run at another period counts the same time: [`InterlockPolicy::watchdog_ticks_at`]).
    pub watchdog_ticks: u32,
    /// Controller: ticks without a fresh sensor sample that trip its stale-sample monitor, 2 to 10000, in
    /// ticks of 100 us ([`InterlockPolicy::stale_sample_ticks_at`]).
    pub stale_sample_ticks: u32,
    /// Supervisor: a child whose status heartbeat does not move for this long trips, ms, 1 to 60000.
    pub heartbeat_deadline_ms: u32,
    /// Plant and controller: a supervisor heartbeat older than this makes them go safe and exit, ms, 1 to
    /// 60000.
    pub supervisor_deadline_ms: u32,
    /// Supervisor: no overrun decision before this much of the run has gone, ms, 0 to 3600000.
    pub overrun_grace_ms: u32,
    /// Supervisor: consecutive deadline misses of one process that trip, 1 to 1000000, counted at 10 kHz
    /// (scaled to the run's period).
    pub overrun_consecutive_max: u32,
    /// Supervisor: length of the (tumbling) window the per-window limit counts in, ms, 1 to 3600000.
    pub overrun_window_ms: u32,
    /// Supervisor: deadline misses of one process in one window that trip, 1 to 100000000, counted at
    /// 10 kHz (scaled to the run's period: the same fraction of the window's ticks).
    pub overrun_window_max: u32,
    /// Soak: after a trip the supervisor resets the interlock by itself after `rearm_after_ms`.
    pub rearm: bool,
    /// Soak: how long the safe state is held before the automatic reset, ms, 0 to 3600000.
    pub rearm_after_ms: u32,
    /// Scenario resets: the interlock is reset at these times, s (each within the run).
    pub resets_s: Vec<f64>,
    /// Controller: the position-disagreement monitor trips when the compliance-compensated surface angle
    /// predicted from the jack sensor and the surface-angle sensor differ by more than this, deg, above 0
    /// to 30 (docs/FAULTS.md "How each threshold was set").
    pub position_disagreement_max_deg: f64,
    /// Controller: the hydraulic flow monitor's allowed flow gap, m3/s, above 0 to 0.01 (the residual trips
    /// beyond `flow_gap_max_m3_s + flow_leak_factor_max x G_nom x |dp|`).
    pub flow_gap_max_m3_s: f64,
    /// Controller: the leakage conductance the hydraulic flow monitor allows above nominal, in multiples of
    /// the nominal total, above 0 to 1000000.
    pub flow_leak_factor_max: f64,
}

/// Default `position_disagreement_max_deg` (docs/FAULTS.md "How each threshold was set").
pub const DEFAULT_DISAGREEMENT_MAX_DEG: f64 = 0.2;
/// Default `flow_gap_max_m3_s` (docs/FAULTS.md "How each threshold was set").
pub const DEFAULT_FLOW_GAP_MAX_M3_S: f64 = 3e-5;
/// Default `flow_leak_factor_max` (docs/FAULTS.md "How each threshold was set").
pub const DEFAULT_FLOW_LEAK_FACTOR_MAX: f64 = 20.0;

impl Default for InterlockPolicy {
    fn default() -> Self {
        InterlockPolicy {
            watchdog_ticks: 10,
            stale_sample_ticks: 10,
            heartbeat_deadline_ms: 100,
            supervisor_deadline_ms: 250,
            overrun_grace_ms: 500,
            overrun_consecutive_max: 20,
            overrun_window_ms: 1000,
            overrun_window_max: 200,
            rearm: false,
            rearm_after_ms: 100,
            resets_s: Vec::new(),
            position_disagreement_max_deg: DEFAULT_DISAGREEMENT_MAX_DEG,
            flow_gap_max_m3_s: DEFAULT_FLOW_GAP_MAX_M3_S,
            flow_leak_factor_max: DEFAULT_FLOW_LEAK_FACTOR_MAX,
        }
    }
}

/// A policy value out of its range: the field (under `interlock.`) and the valid range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`interlock.{field}` = {value}: out of range (valid {lo} to {hi})")]
pub struct PolicyError {
    pub field: &'static str,
    pub value: String,
    pub lo: String,
    pub hi: String,
}

fn within(field: &'static str, v: u32, lo: u32, hi: u32) -> Result<(), PolicyError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(PolicyError {
            field,
            value: v.to_string(),
            lo: lo.to_string(),
            hi: hi.to_string(),
        })
    }
}

/// The period the tick-counted thresholds are stated at: 100 us (10 kHz). `watchdog_ticks`,
/// `stale_sample_ticks`, `overrun_consecutive_max`, `overrun_window_max` and a scenario's
/// `expect.trip_within_ticks` count ticks of this period; a run at another period counts
/// [`scaled_ticks`] of its own, so each threshold keeps its meaning in time (docs/DESIGN.md section 4).
pub const REFERENCE_PERIOD_NS: u64 = 100_000;

/// `n` ticks of [`REFERENCE_PERIOD_NS`] in ticks of `period_ns`: the same time, rounded up to a whole
/// tick, at least 1. The identity at 100 us.
pub fn scaled_ticks(n: u64, period_ns: u64) -> u64 {
    (n.saturating_mul(REFERENCE_PERIOD_NS))
        .div_ceil(period_ns.max(1))
        .max(1)
}

/// Milliseconds to ticks of `period_ns`, at least 1.
pub fn ms_to_ticks(ms: u32, period_ns: u64) -> u64 {
    (u64::from(ms) * 1_000_000)
        .div_ceil(period_ns.max(1))
        .max(1)
}

/// The integer keys of the policy and their valid ranges (inclusive): the one table `validate` checks
/// and scenario errors quote.
pub const BOUNDS: [(&str, u32, u32); 9] = [
    ("watchdog_ticks", 2, 10_000),
    ("stale_sample_ticks", 2, 10_000),
    ("heartbeat_deadline_ms", 1, 60_000),
    ("supervisor_deadline_ms", 1, 60_000),
    ("overrun_grace_ms", 0, 3_600_000),
    ("overrun_consecutive_max", 1, 1_000_000),
    ("overrun_window_ms", 1, 3_600_000),
    ("overrun_window_max", 1, 100_000_000),
    ("rearm_after_ms", 0, 3_600_000),
];

/// The real-valued keys of the policy and their valid ranges: above the first (exclusive) up to the second
/// (inclusive); the one table `validate` checks and scenario errors quote.
pub const FLOAT_BOUNDS: [(&str, f64, f64); 3] = [
    ("position_disagreement_max_deg", 0.0, 30.0),
    ("flow_gap_max_m3_s", 0.0, 0.01),
    ("flow_leak_factor_max", 0.0, 1e6),
];

impl InterlockPolicy {
    /// The value of one of the [`FLOAT_BOUNDS`] keys (NaN for any other name).
    fn bounded_f64(&self, name: &str) -> f64 {
        match name {
            "position_disagreement_max_deg" => self.position_disagreement_max_deg,
            "flow_gap_max_m3_s" => self.flow_gap_max_m3_s,
            "flow_leak_factor_max" => self.flow_leak_factor_max,
            _ => f64::NAN,
        }
    }

    /// The value of one of the [`BOUNDS`] keys (0 for any other name).
    fn bounded(&self, name: &str) -> u32 {
        match name {
            "watchdog_ticks" => self.watchdog_ticks,
            "stale_sample_ticks" => self.stale_sample_ticks,
            "heartbeat_deadline_ms" => self.heartbeat_deadline_ms,
            "supervisor_deadline_ms" => self.supervisor_deadline_ms,
            "overrun_grace_ms" => self.overrun_grace_ms,
            "overrun_consecutive_max" => self.overrun_consecutive_max,
            "overrun_window_ms" => self.overrun_window_ms,
            "overrun_window_max" => self.overrun_window_max,
            "rearm_after_ms" => self.rearm_after_ms,
            _ => 0,
        }
    }

    /// Checks every value against its range (`duration_s`: the run's length, for the reset times).
    pub fn validate(&self, duration_s: f64) -> Result<(), PolicyError> {
        for (name, lo, hi) in BOUNDS {
            within(name, self.bounded(name), lo, hi)?;
        }
        for (name, lo, hi) in FLOAT_BOUNDS {
            let v = self.bounded_f64(name);
            if !(v.is_finite() && v > lo && v <= hi) {
                return Err(PolicyError {
                    field: name,
                    value: v.to_string(),
                    lo: format!("above {lo}"),
                    hi: hi.to_string(),
                });
            }
        }
        let mut prev = -1.0;
        for (i, &t) in self.resets_s.iter().enumerate() {
            if !t.is_finite() || t < 0.0 || t > duration_s || t <= prev {
                return Err(PolicyError {
                    field: "resets_s",
                    value: format!("[{i}] = {t}"),
                    lo: "0".into(),
                    hi: format!("duration_s = {duration_s}, increasing"),
                });
            }
            prev = t;
        }
        Ok(())
    }

    /// The plant's watchdog threshold at `period_ns`, ticks (`watchdog_ticks` is stated at 10 kHz).
    pub fn watchdog_ticks_at(&self, period_ns: u64) -> u32 {
        scaled_u32(self.watchdog_ticks, period_ns)
    }

    /// The controller's stale-sample threshold at `period_ns`, ticks (`stale_sample_ticks` is stated at
    /// 10 kHz).
    pub fn stale_sample_ticks_at(&self, period_ns: u64) -> u32 {
        scaled_u32(self.stale_sample_ticks, period_ns)
    }

    /// The scenario's reset ticks, in order.
    pub fn reset_ticks(&self, period_ns: u64) -> impl Iterator<Item = u64> + '_ {
        self.resets_s
            .iter()
            .map(move |&t| super::scenario::tick_of(t, period_ns))
    }
}

/// [`scaled_ticks`] of a u32 threshold, saturating at `u32::MAX`.
fn scaled_u32(n: u32, period_ns: u64) -> u32 {
    u32::try_from(scaled_ticks(u64::from(n), period_ns)).unwrap_or(u32::MAX)
}

/// One trip of one layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Trip {
    pub reason: InterlockReason,
    pub layer: InterlockLayer,
    /// Detail code: the controller's fault code, the process role of a supervisor trip, 0 otherwise.
    pub detail: u32,
    /// The tick at which the fault took effect (plant watchdog: the first late tick).
    pub fault_tick: u64,
    /// The tick at which the safe state was commanded.
    pub trip_tick: u64,
}

impl Trip {
    /// trip_tick - fault_tick.
    pub fn latency_ticks(&self) -> u64 {
        self.trip_tick.saturating_sub(self.fault_tick)
    }
}

/// A latch: the first trip holds until a reset; later trips while latched are not new trips.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Latch {
    trip: Option<Trip>,
    resets: u64,
}

impl Latch {
    /// Latches `t` unless already latched; true when it latched now.
    pub fn trip(&mut self, t: Trip) -> bool {
        if self.trip.is_some() {
            return false;
        }
        self.trip = Some(t);
        true
    }
    pub fn latched(&self) -> bool {
        self.trip.is_some()
    }
    pub fn current(&self) -> Option<&Trip> {
        self.trip.as_ref()
    }
    /// Clears the latch (re-arms the layer); true when it was latched.
    pub fn reset(&mut self) -> bool {
        self.resets += 1;
        self.trip.take().is_some()
    }
    pub fn resets(&self) -> u64 {
        self.resets
    }
}

/// The plant's command watchdog (docs/DESIGN.md section 4): tick j is late when u_{j-1} is missing; the watchdog
/// arms at the first command received and trips at the N-th consecutive late tick: fault_tick = the first
/// late tick, trip_tick = fault_tick + N - 1. It allocates nothing and makes no call: it runs in the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandWatchdog {
    n: u32,
    armed: bool,
    run: u32,
    first_late: u64,
    tripped: bool,
}

impl CommandWatchdog {
    pub fn new(n: u32) -> CommandWatchdog {
        CommandWatchdog {
            n: n.max(1),
            armed: false,
            run: 0,
            first_late: 0,
            tripped: false,
        }
    }

    /// Tick `k`: `received_any` = a command from the controller has been received (arms the watchdog);
    /// `late` = u_{k-1} was missing. Returns (fault_tick, trip_tick) at the N-th tick of each run of late
    /// ticks (the latch that holds the safe state is the caller's).
    #[inline]
    pub fn observe(&mut self, k: u64, received_any: bool, late: bool) -> Option<(u64, u64)> {
        if !self.armed {
            if !received_any {
                return None;
            }
            self.armed = true;
        }
        if !late {
            self.run = 0;
            return None;
        }
        if self.run == 0 {
            self.first_late = k;
        }
        self.run = self.run.saturating_add(1);
        // Once per run of late ticks, at its N-th: a plant already in the safe state (by another cause, or
        // an earlier run) still records that its controller fell silent.
        if self.run == self.n {
            self.tripped = true;
            return Some((self.first_late, k));
        }
        None
    }

    /// Consecutive late ticks now.
    pub fn run(&self) -> u32 {
        self.run
    }
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// After a reset: disarmed until the next command received, run cleared.
    pub fn rearm(&mut self) {
        self.armed = false;
        self.run = 0;
        self.tripped = false;
    }
}

/// Which limit of the overrun policy was crossed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum OverrunLimit {
    Consecutive,
    Window,
}

/// The supervisor's overrun policy for one process, in ticks: consecutive misses, misses per tumbling
/// window (both counts stated at 10 kHz and scaled to the run's period), nothing decided during the grace
/// period. Fed with cumulative counts (real time: each status at
/// 1 kHz; logical twin: every tick), so it decides the same on the same observations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OverrunMonitor {
    grace_ticks: u64,
    consecutive_max: u64,
    window_ticks: u64,
    window_max: u64,
    window: u64,
    window_start_total: u64,
    last_total: u64,
}

impl OverrunMonitor {
    pub fn new(p: &InterlockPolicy, period_ns: u64) -> OverrunMonitor {
        OverrunMonitor {
            grace_ticks: if p.overrun_grace_ms == 0 {
                0
            } else {
                ms_to_ticks(p.overrun_grace_ms, period_ns)
            },
            consecutive_max: scaled_ticks(u64::from(p.overrun_consecutive_max), period_ns),
            window_ticks: ms_to_ticks(p.overrun_window_ms, period_ns),
            window_max: scaled_ticks(u64::from(p.overrun_window_max), period_ns),
            window: 0,
            window_start_total: 0,
            last_total: 0,
        }
    }

    /// At tick `k` the process has missed `total` deadlines so far, the newest `run` of them in a row.
    /// Returns the limit crossed, if one is.
    pub fn observe(&mut self, k: u64, total: u64, run: u64) -> Option<OverrunLimit> {
        let w = k / self.window_ticks;
        if w != self.window {
            self.window = w;
            // The misses since the last observation may straddle the boundary: they count in the new window
            // (conservative: a window never loses a miss).
            self.window_start_total = self.last_total;
        }
        self.last_total = total;
        if k < self.grace_ticks {
            // Misses of the grace period count in no window.
            self.window_start_total = total;
            return None;
        }
        if run >= self.consecutive_max {
            return Some(OverrunLimit::Consecutive);
        }
        if total.saturating_sub(self.window_start_total) > self.window_max {
            return Some(OverrunLimit::Window);
        }
        None
    }
}

/// What a trip is attributed to (docs/DESIGN.md section 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Attribution {
    /// A host stall froze both processes (the plant re-anchored): not a failure of either.
    HostStall,
    /// Commands came late while the plant ran on time: the controller side (or the exchange) failed to keep
    /// up.
    CommandsLate,
    /// A process failed: killed, hung, exited, overran, lost or delayed its samples.
    ProcessFailure,
    /// A physical or sensor fault of the plant (injected), seen by a monitor.
    PlantFault,
    /// None of the above explains it (reported as such, never hidden).
    Unexplained,
    /// The plant model's state had turned non-finite (its numerics diverged): the emulator failed, not the
    /// EHA. The report also gives it to a trip of a diverged run that nothing else explains (a diverging
    /// integration swings wildly before it turns non-finite, and monitors trip on that).
    PlantDiverged,
}

impl Attribution {
    pub const ALL: [Attribution; 6] = [
        Attribution::HostStall,
        Attribution::CommandsLate,
        Attribution::ProcessFailure,
        Attribution::PlantFault,
        Attribution::Unexplained,
        Attribution::PlantDiverged,
    ];
    pub fn as_str(self) -> &'static str {
        match self {
            Attribution::HostStall => "host_stall",
            Attribution::CommandsLate => "commands_late",
            Attribution::ProcessFailure => "process_failure",
            Attribution::PlantFault => "plant_fault",
            Attribution::Unexplained => "unexplained",
            Attribution::PlantDiverged => "plant_diverged",
        }
    }
}

/// What was known when a layer tripped: the inputs of [`attribute`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TripContext {
    /// An injected process or timing fault was in effect (or had happened) at the fault tick.
    pub process_fault_injected: bool,
    /// An injected plant (physical or sensor) fault was in effect at the fault tick.
    pub plant_fault_injected: bool,
    /// A host stall was under way: the plant itself woke a period or more late around the trip.
    pub host_stall: bool,
    /// The trip is the plant watchdog's, or late commands preceded it within the watchdog window.
    pub commands_late: bool,
    /// The trip came from a process event the supervisor saw (exit, hang, node death, overruns).
    pub process_event: bool,
    /// The plant's state had turned non-finite at or before the trip (its `plant-diverged` trip, or any
    /// layer's trip that followed it).
    pub plant_diverged: bool,
}

/// The attribution decision table, in priority order:
///
/// | plant diverged | injected process fault | injected plant fault | host stall | commands late | process event | -> |
/// |---|---|---|---|---|---|---|
/// | yes | any | any | any | any | any | plant_diverged |
/// | no | yes | any | any | any | any | process_failure |
/// | no | no | yes | any | any | any | plant_fault |
/// | no | no | no | yes | any | any | host_stall |
/// | no | no | no | no | any | yes | process_failure |
/// | no | no | no | no | yes | no | commands_late |
/// | no | no | no | no | no | no | unexplained |
pub fn attribute(c: &TripContext) -> Attribution {
    if c.plant_diverged {
        Attribution::PlantDiverged
    } else if c.process_fault_injected {
        Attribution::ProcessFailure
    } else if c.plant_fault_injected {
        Attribution::PlantFault
    } else if c.host_stall {
        Attribution::HostStall
    } else if c.process_event {
        Attribution::ProcessFailure
    } else if c.commands_late {
        Attribution::CommandsLate
    } else {
        Attribution::Unexplained
    }
}

/// The layer that detected first among trips: the earliest trip tick, ties to the layer closest to the
/// hardware (plant, then controller, then supervisor).
pub fn first_detection<'a>(trips: impl IntoIterator<Item = &'a Trip>) -> Option<&'a Trip> {
    trips
        .into_iter()
        .min_by_key(|t| (t.trip_tick, t.layer.as_u32()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn watchdog_trips_at_the_nth_consecutive_late_tick() {
        for n in [2u32, 3, 10, 50] {
            let mut w = CommandWatchdog::new(n);
            // Not armed before the first command: late ticks do not count.
            for k in 0..100 {
                assert_eq!(w.observe(k, false, true), None);
            }
            // Armed; u_99 received, then the controller dies after u_m = 120: tick 121 applies u_120, tick
            // 122 is the first late tick.
            let m = 120u64;
            let mut trip = None;
            for k in 100..400 {
                let late = k > m + 1;
                if let Some(t) = w.observe(k, true, late) {
                    assert!(trip.is_none(), "trips once");
                    trip = Some(t);
                }
            }
            let fault = m + 2;
            assert_eq!(trip, Some((fault, fault + u64::from(n) - 1)), "n = {n}");
        }
    }

    #[test]
    fn watchdog_ignores_runs_shorter_than_n_and_rearms() {
        let mut w = CommandWatchdog::new(10);
        for k in 0..1000u64 {
            // Runs of 9 late ticks every 20.
            let late = k % 20 < 9 && k > 0;
            assert_eq!(w.observe(k, true, late), None, "tick {k}");
        }
        for k in 1000..1010u64 {
            let r = w.observe(k, true, true);
            assert_eq!(r.is_some(), k == 1009);
        }
        // The same run of late ticks trips once; a new run trips again (each silence is recorded).
        assert_eq!(w.observe(1010, true, true), None);
        assert_eq!(w.observe(1011, true, false), None);
        let again: Vec<_> = (1012..1022u64)
            .filter_map(|k| w.observe(k, true, true))
            .collect();
        assert_eq!(again, vec![(1012, 1021)]);
        w.rearm();
        assert!(!w.armed());
        for k in 1011..1030u64 {
            assert_eq!(w.observe(k, false, true), None);
        }
        let mut t = None;
        for k in 1030..1040u64 {
            t = t.or(w.observe(k, true, true));
        }
        assert_eq!(t, Some((1030, 1039)));
    }

    #[test]
    fn tick_thresholds_keep_their_time_at_any_period() {
        assert_eq!(scaled_ticks(10, 100_000), 10);
        assert_eq!(scaled_ticks(10, 50_000), 20);
        assert_eq!(scaled_ticks(10, 20_000), 50);
        // Rounded up to a whole tick, never 0.
        assert_eq!(scaled_ticks(10, 300_000), 4);
        assert_eq!(scaled_ticks(1, 1_000_000), 1);
        let p = InterlockPolicy::default();
        assert_eq!(p.watchdog_ticks_at(20_000), 50);
        assert_eq!(p.stale_sample_ticks_at(50_000), 20);
        // The overrun counts: 200 misses per second at 10 kHz are 1000 at 50 kHz (the same 2 %).
        let m = OverrunMonitor::new(&p, 20_000);
        assert_eq!((m.consecutive_max, m.window_max), (100, 1000));
    }

    #[test]
    fn latch_holds_the_first_trip_until_reset() {
        let mut l = Latch::default();
        let a = Trip {
            reason: InterlockReason::PlantWatchdog,
            layer: InterlockLayer::Plant,
            detail: 0,
            fault_tick: 5,
            trip_tick: 14,
        };
        let b = Trip {
            reason: InterlockReason::ChildExited,
            layer: InterlockLayer::Supervisor,
            trip_tick: 20,
            ..a
        };
        assert!(l.trip(a));
        assert!(!l.trip(b));
        assert_eq!(l.current(), Some(&a));
        assert_eq!(a.latency_ticks(), 9);
        assert!(l.reset());
        assert!(!l.latched());
        assert!(l.trip(b));
        assert_eq!(l.resets(), 1);
    }

    #[test]
    fn overrun_policy_consecutive_window_and_grace() {
        let p = InterlockPolicy {
            overrun_grace_ms: 1,
            overrun_consecutive_max: 5,
            overrun_window_ms: 1,
            overrun_window_max: 3,
            ..InterlockPolicy::default()
        };
        // 100 us ticks: grace 10 ticks, window 10 ticks.
        let mut m = OverrunMonitor::new(&p, 100_000);
        // Everything missed during the grace period: no decision.
        for k in 0..10u64 {
            assert_eq!(m.observe(k, k + 1, k + 1), None);
        }
        // Misses of the grace period do not count in the next window: 3 more are allowed.
        let base = 10;
        assert_eq!(m.observe(10, base + 1, 1), None);
        assert_eq!(m.observe(11, base + 2, 1), None);
        assert_eq!(m.observe(12, base + 3, 1), None);
        assert_eq!(m.observe(13, base + 4, 1), Some(OverrunLimit::Window));
        // A new window starts from the count it inherited.
        let mut m = OverrunMonitor::new(&p, 100_000);
        for k in 10..15u64 {
            let r = m.observe(k, k - 9, k - 9);
            assert_eq!(r.is_some(), k - 9 >= 4, "tick {k}");
        }
        // Consecutive: 5 in a row trips even in a fresh window.
        let p = InterlockPolicy {
            overrun_grace_ms: 0,
            overrun_window_max: 1000,
            ..p
        };
        let mut m = OverrunMonitor::new(&p, 100_000);
        assert_eq!(m.observe(0, 4, 4), None);
        assert_eq!(m.observe(1, 5, 5), Some(OverrunLimit::Consecutive));
    }

    #[test]
    fn attribution_table_is_total_and_ordered() {
        // Every combination of the six inputs has exactly the table's answer.
        for bits in 0u8..64 {
            let c = TripContext {
                process_fault_injected: bits & 1 != 0,
                plant_fault_injected: bits & 2 != 0,
                host_stall: bits & 4 != 0,
                commands_late: bits & 8 != 0,
                process_event: bits & 16 != 0,
                plant_diverged: bits & 32 != 0,
            };
            let expected = if c.plant_diverged {
                "plant_diverged"
            } else if c.process_fault_injected {
                "process_failure"
            } else if c.plant_fault_injected {
                "plant_fault"
            } else if c.host_stall {
                "host_stall"
            } else if c.process_event {
                "process_failure"
            } else if c.commands_late {
                "commands_late"
            } else {
                "unexplained"
            };
            assert_eq!(attribute(&c).as_str(), expected, "{c:?}");
        }
    }

    #[test]
    fn policy_validation_names_the_field_and_range() {
        assert!(InterlockPolicy::default().validate(1.0).is_ok());
        let p = InterlockPolicy {
            watchdog_ticks: 1,
            ..InterlockPolicy::default()
        };
        let e = p.validate(1.0).unwrap_err().to_string();
        assert_eq!(
            e,
            "`interlock.watchdog_ticks` = 1: out of range (valid 2 to 10000)"
        );
        let p = InterlockPolicy {
            resets_s: vec![0.5, 0.4],
            ..InterlockPolicy::default()
        };
        assert!(p
            .validate(1.0)
            .unwrap_err()
            .to_string()
            .contains("resets_s"));
        let p = InterlockPolicy {
            resets_s: vec![f64::NAN],
            ..InterlockPolicy::default()
        };
        assert!(p.validate(1.0).is_err());
        for (bad, field) in [
            (
                InterlockPolicy {
                    position_disagreement_max_deg: 0.0,
                    ..InterlockPolicy::default()
                },
                "position_disagreement_max_deg",
            ),
            (
                InterlockPolicy {
                    flow_gap_max_m3_s: f64::NAN,
                    ..InterlockPolicy::default()
                },
                "flow_gap_max_m3_s",
            ),
            (
                InterlockPolicy {
                    flow_leak_factor_max: f64::INFINITY,
                    ..InterlockPolicy::default()
                },
                "flow_leak_factor_max",
            ),
        ] {
            let e = bad.validate(1.0).unwrap_err();
            assert_eq!(e.field, field);
        }
        let e = InterlockPolicy {
            position_disagreement_max_deg: 45.0,
            ..InterlockPolicy::default()
        }
        .validate(1.0)
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            "`interlock.position_disagreement_max_deg` = 45: out of range (valid above 0 to 30)"
        );
    }

    #[test]
    fn first_detection_prefers_earliest_then_plant() {
        let t = |layer, tick| Trip {
            reason: InterlockReason::ChildExited,
            layer,
            detail: 0,
            fault_tick: 0,
            trip_tick: tick,
        };
        let trips = [
            t(InterlockLayer::Supervisor, 10),
            t(InterlockLayer::Plant, 10),
            t(InterlockLayer::Controller, 12),
        ];
        assert_eq!(
            first_detection(&trips).unwrap().layer,
            InterlockLayer::Plant
        );
        assert!(first_detection(&[]).is_none());
    }
}
