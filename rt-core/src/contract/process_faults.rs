//! The process and timing faults of the docs/FAULTS.md catalogue (and the loss of command, which the
//! controller's set-point source suffers), each with its logical twin (docs/DESIGN.md section 2).
//!
//! In real time the supervisor delivers the real fault at tick k's wall-clock time (SIGKILL, SIGSTOP /
//! SIGCONT) or the process that owns the channel end does it itself on the scheduled ticks (an overrun by
//! bounded busy work past the plant's next release; a sample not published; a command held back), and
//! the recorded schedule says what took effect. In-process and lockstep runs apply the twin instead: a
//! function of the tick, the same in every process that asks, so those runs stay bit-reproducible.
//!
//! | name | magnitude | duration | real time | logical twin |
//! |---|---|---|---|---|
//! | `controller_kill` | ignored | ignored | SIGKILL of `eha-control` | the controller answers nothing from tick k |
//! | `controller_hang` | ignored | hang length (default: to the end) | SIGSTOP, SIGCONT after the duration | answers nothing in [k, k + d) |
//! | `plant_kill` | ignored | ignored | SIGKILL of `eha-plant` | no sample from tick k; the plant goes to the safe state (its load de-energised) |
//! | `supervisor_kill` | ignored | ignored | the supervisor SIGKILLs itself | the processes see its heartbeat stop |
//! | `overrun_storm` | every m-th tick misses, 1 to 1000 | storm length (default 100 ms) | the controller computes past its deadline on those ticks (bounded busy work) | u_j of a missed tick arrives one tick late |
//! | `sample_loss` | channel: 1 = sensors, 2 = commands | ticks lost (default 1 tick) | the publisher drops the samples | those commands never arrive (a lost y_j is not answered) |
//! | `sample_delay` | delay, ticks, 1 to 100 | delayed span (default 100 ms) | the controller holds its commands back | u_j arrives at j + 1 + delay |
//! | `loss_of_command` | ignored | default: to the end | the set point becomes NaN | same (the controller sees it) |
//! | `plant_hang` | ignored | hang length, required | the supervisor SIGSTOPs `eha-plant`, SIGCONT after the duration; the plant re-anchors | the physics is frozen in [k, k + d): no sample, no command taken, nothing latched or counted; what fell due applies at k + d |
//! | `supervisor_hang` | ignored | hang length, required | the harness that injects it (a test, the campaign runner) SIGSTOPs the supervisor and SIGCONTs it after the duration | the processes see its heartbeat stop (if it stops longer than their supervisor deadline) |

use super::interlock::{ms_to_ticks, InterlockPolicy};
use super::scenario::{tick_of, Scenario};

macro_rules! process_faults {
    ($($variant:ident => $name:literal,)*) => {
        /// A process, timing or command fault kind.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum ProcessFaultKind {
            $($variant,)*
        }
        impl ProcessFaultKind {
            pub const ALL: &'static [ProcessFaultKind] = &[$(ProcessFaultKind::$variant,)*];
            /// The snake_case name scenario files use.
            pub const fn name(self) -> &'static str {
                match self {
                    $(ProcessFaultKind::$variant => $name,)*
                }
            }
            pub fn from_name(s: &str) -> Option<ProcessFaultKind> {
                match s {
                    $($name => Some(ProcessFaultKind::$variant),)*
                    _ => None,
                }
            }
        }
    };
}

process_faults! {
    ControllerKill => "controller_kill",
    ControllerHang => "controller_hang",
    PlantKill => "plant_kill",
    SupervisorKill => "supervisor_kill",
    OverrunStorm => "overrun_storm",
    SampleLoss => "sample_loss",
    SampleDelay => "sample_delay",
    LossOfCommand => "loss_of_command",
    PlantHang => "plant_hang",
    SupervisorHang => "supervisor_hang",
}

/// The channel a `sample_loss` acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LossChannel {
    Sensors,
    Commands,
}

impl ProcessFaultKind {
    /// Whether `m` is a valid magnitude of this kind; the error names the valid range.
    pub fn check_magnitude(self, m: f64) -> Result<(), MagnitudeError> {
        let int_in = |lo: f64, hi: f64, what: &'static str| {
            if m.is_finite() && m.fract() == 0.0 && (lo..=hi).contains(&m) {
                Ok(())
            } else {
                Err(MagnitudeError::NotAnIntegerIn {
                    value: m,
                    kind: self.name(),
                    lo,
                    hi,
                    what,
                })
            }
        };
        match self {
            ProcessFaultKind::OverrunStorm => int_in(1.0, 1000.0, "every m-th tick misses"),
            ProcessFaultKind::SampleLoss => int_in(1.0, 2.0, "channel: 1 = sensors, 2 = commands"),
            ProcessFaultKind::SampleDelay => int_in(1.0, 100.0, "delay in ticks"),
            _ if m.is_finite() => Ok(()),
            _ => Err(MagnitudeError::NotFinite { value: m }),
        }
    }

    /// Is it delivered to a process by a signal in real time (by the supervisor, or for a supervisor hang by
    /// the harness, which the resumed supervisor records)?
    pub fn is_signal(self) -> bool {
        matches!(
            self,
            ProcessFaultKind::ControllerKill
                | ProcessFaultKind::ControllerHang
                | ProcessFaultKind::PlantKill
                | ProcessFaultKind::SupervisorKill
                | ProcessFaultKind::PlantHang
                | ProcessFaultKind::SupervisorHang
        )
    }

    /// Must the scenario give its `duration_s` (a hang of a process that cannot be left stopped to the end)?
    pub fn requires_duration(self) -> bool {
        matches!(
            self,
            ProcessFaultKind::PlantHang | ProcessFaultKind::SupervisorHang
        )
    }

    /// Default span when the scenario gives no duration, ticks (None: to the end of the run).
    fn default_span(self, period_ns: u64) -> Option<u64> {
        match self {
            ProcessFaultKind::OverrunStorm | ProcessFaultKind::SampleDelay => {
                Some(ms_to_ticks(100, period_ns))
            }
            ProcessFaultKind::SampleLoss => Some(1),
            _ => None,
        }
    }
}

/// One scheduled process fault, in ticks: active on [tick, end).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedFault {
    pub kind: ProcessFaultKind,
    pub magnitude: f64,
    pub tick: u64,
    /// Exclusive end; u64::MAX = to the end of the run.
    pub end: u64,
}

impl PlannedFault {
    #[inline]
    fn active(&self, j: u64) -> bool {
        self.tick <= j && j < self.end
    }
}

/// A logical event of the supervisor layer, as the twin has it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogicalSupervisorEvent {
    pub reason: super::payloads::InterlockReason,
    /// The process concerned (ProcessRole code: 1 plant, 2 controller; 0 the supervisor itself).
    pub role: u32,
    pub fault_tick: u64,
    pub trip_tick: u64,
}

/// Why a fault's magnitude was refused (a process fault's, checked here, or a plant fault's, checked by the
/// plant's catalogue through [`Limits::plant_magnitude`](super::scenario::Limits)).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MagnitudeError {
    /// A plant fault kind's magnitude outside its range; `valid` is the range as the plant's catalogue
    /// states it.
    #[error("{} is out of range for {kind} (valid: {valid})", super::params::fmt_num(*.value))]
    OutOfRange {
        value: f64,
        kind: String,
        valid: String,
    },
    /// A kind whose magnitude is an integer in `lo ..= hi`.
    #[error("{value} is out of range for {kind} (valid: an integer {lo} to {hi}, {what})")]
    NotAnIntegerIn {
        value: f64,
        kind: &'static str,
        lo: f64,
        hi: f64,
        what: &'static str,
    },
    /// A kind that ignores its magnitude (which must still be a finite number).
    #[error("{value} is not a finite number (valid: any finite number, ignored)")]
    NotFinite { value: f64 },
}

/// Why a scenario's process faults could not be planned: the fault (by its index in `faults`) and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("faults[{index}]: {source}")]
pub struct PlanError {
    pub index: usize,
    pub source: MagnitudeError,
}

/// The scenario's process faults, queried by tick. No allocation after construction: the real-time loops
/// ask it every tick.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ProcessFaultPlan {
    faults: Vec<PlannedFault>,
}

/// The supervisor's loop period in the twin, ticks of 100 us: it sees a child's exit within one loop.
pub const SUPERVISOR_LOOP_MS: u32 = 1;

impl ProcessFaultPlan {
    /// The process faults of `s` (plant faults are the plant's business and skipped). Unknown kinds are
    /// skipped too: the scenario was validated against every known kind before.
    pub fn from_scenario(s: &Scenario, period_ns: u64) -> Result<ProcessFaultPlan, PlanError> {
        let mut faults = Vec::new();
        for (i, f) in s.faults.iter().enumerate() {
            let Some(kind) = ProcessFaultKind::from_name(&f.kind) else {
                continue;
            };
            kind.check_magnitude(f.magnitude)
                .map_err(|source| PlanError { index: i, source })?;
            let tick = tick_of(f.t_s, period_ns);
            let span = match f.duration_s {
                Some(d) => Some(tick_of(d, period_ns).max(1)),
                None => kind.default_span(period_ns),
            };
            faults.push(PlannedFault {
                kind,
                magnitude: f.magnitude,
                tick,
                end: span.map_or(u64::MAX, |d| tick.saturating_add(d)),
            });
        }
        faults.sort_by_key(|f| f.tick);
        Ok(ProcessFaultPlan { faults })
    }

    pub fn faults(&self) -> &[PlannedFault] {
        &self.faults
    }
    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    fn first(&self, kind: ProcessFaultKind) -> Option<&PlannedFault> {
        self.faults.iter().find(|f| f.kind == kind)
    }

    /// Tick from which the controller process is dead (killed), if it is.
    pub fn controller_killed_at(&self) -> Option<u64> {
        self.first(ProcessFaultKind::ControllerKill).map(|f| f.tick)
    }
    /// Tick from which the plant process is dead.
    pub fn plant_killed_at(&self) -> Option<u64> {
        self.first(ProcessFaultKind::PlantKill).map(|f| f.tick)
    }
    /// Tick at which the supervisor dies.
    pub fn supervisor_killed_at(&self) -> Option<u64> {
        self.first(ProcessFaultKind::SupervisorKill).map(|f| f.tick)
    }
    /// Tick at which the supervisor stops for good as the processes' watch sees it: killed, or hung longer
    /// than their supervisor deadline (`deadline_ticks`). A shorter hang goes unseen.
    pub fn supervisor_stopped_at(&self, deadline_ticks: u64) -> Option<u64> {
        self.faults
            .iter()
            .filter(|f| match f.kind {
                ProcessFaultKind::SupervisorKill => true,
                ProcessFaultKind::SupervisorHang => f.end.saturating_sub(f.tick) > deadline_ticks,
                _ => false,
            })
            .map(|f| f.tick)
            .min()
    }

    /// Twin: is the plant process stopped (hung) at tick j? Its physics is frozen on that tick.
    #[inline]
    pub fn plant_hung(&self, j: u64) -> bool {
        self.faults
            .iter()
            .any(|f| f.kind == ProcessFaultKind::PlantHang && f.active(j))
    }

    /// Twin: does the controller answer y_j (alive, not hung, y_j not lost, the plant alive)?
    #[inline]
    pub fn controller_answers(&self, j: u64) -> bool {
        !self.faults.iter().any(|f| match f.kind {
            ProcessFaultKind::ControllerKill | ProcessFaultKind::PlantKill => j >= f.tick,
            ProcessFaultKind::ControllerHang | ProcessFaultKind::PlantHang => f.active(j),
            ProcessFaultKind::SampleLoss => f.magnitude == 1.0 && f.active(j),
            _ => false,
        })
    }

    /// Is y_j lost on the sensors channel (the plant does not publish it)?
    #[inline]
    pub fn sample_lost(&self, j: u64) -> bool {
        self.faults
            .iter()
            .any(|f| f.kind == ProcessFaultKind::SampleLoss && f.magnitude == 1.0 && f.active(j))
    }

    /// Is u_j dropped on the commands channel (computed, never sent)?
    #[inline]
    pub fn command_dropped(&self, j: u64) -> bool {
        self.faults
            .iter()
            .any(|f| f.kind == ProcessFaultKind::SampleLoss && f.magnitude == 2.0 && f.active(j))
    }

    /// Extra ticks u_j is held back before it is sent (0: sent at once).
    #[inline]
    pub fn command_delay(&self, j: u64) -> u64 {
        self.faults
            .iter()
            .filter(|f| f.kind == ProcessFaultKind::SampleDelay && f.active(j))
            .map(|f| f.magnitude as u64)
            .max()
            .unwrap_or(0)
    }

    /// Does the controller miss its deadline at tick j (an overrun storm's chosen tick)?
    #[inline]
    pub fn overrun_at(&self, j: u64) -> bool {
        self.faults.iter().any(|f| {
            f.kind == ProcessFaultKind::OverrunStorm
                && f.active(j)
                && (j - f.tick).is_multiple_of(f.magnitude.max(1.0) as u64)
        })
    }

    /// Is the set point invalid (NaN) at tick j?
    #[inline]
    pub fn setpoint_lost(&self, j: u64) -> bool {
        self.faults
            .iter()
            .any(|f| f.kind == ProcessFaultKind::LossOfCommand && f.active(j))
    }

    /// Twin: the first tick at which the plant may apply u_j, or None when u_j never reaches it. Normally
    /// j + 1 (LET); an overrun makes it one tick later; a delay, `delay` ticks later.
    #[inline]
    pub fn command_arrival(&self, j: u64) -> Option<u64> {
        if !self.controller_answers(j) || self.command_dropped(j) {
            return None;
        }
        let overrun = u64::from(self.overrun_at(j));
        Some(j + 1 + overrun + self.command_delay(j))
    }

    /// Twin: the newest command the plant has at tick k (None: none yet), searching back `window` ticks
    /// (commands older than that are superseded in any plan this catalogue can build: the longest delay is
    /// 100 ticks, an overrun adds one).
    #[inline]
    pub fn newest_arrived(&self, k: u64) -> Option<u64> {
        const WINDOW: u64 = 128;
        let lo = k.saturating_sub(WINDOW);
        (lo..k)
            .rev()
            .find(|&j| self.command_arrival(j).is_some_and(|a| a <= k))
    }

    /// Twin of the supervisor layer for in-process and lockstep runs: the trips a supervisor would latch on
    /// this plan, in logical time. Its wall-clock deadlines become tick counts: a child's exit is seen
    /// within the supervisor's loop (1 ms), a hang at the heartbeat deadline (if it lasts that long), the
    /// overrun policy on the controller's missed ticks. The supervisor's own death is seen by the
    /// processes (their supervisor deadline), which is the plant layer's trip, not this one's.
    pub fn supervisor_twin(
        &self,
        policy: &InterlockPolicy,
        period_ns: u64,
        ticks: u64,
    ) -> Vec<LogicalSupervisorEvent> {
        use super::payloads::InterlockReason as R;
        let mut out = Vec::new();
        let loop_ticks = ms_to_ticks(SUPERVISOR_LOOP_MS, period_ns);
        let hb = ms_to_ticks(policy.heartbeat_deadline_ms, period_ns);
        for f in &self.faults {
            match f.kind {
                ProcessFaultKind::ControllerKill | ProcessFaultKind::PlantKill => {
                    out.push(LogicalSupervisorEvent {
                        reason: R::ChildExited,
                        role: if f.kind == ProcessFaultKind::PlantKill {
                            1
                        } else {
                            2
                        },
                        fault_tick: f.tick,
                        trip_tick: f.tick + loop_ticks,
                    });
                }
                ProcessFaultKind::ControllerHang | ProcessFaultKind::PlantHang
                    if f.end.saturating_sub(f.tick) > hb =>
                {
                    out.push(LogicalSupervisorEvent {
                        reason: R::HeartbeatMissed,
                        role: if f.kind == ProcessFaultKind::PlantHang {
                            1
                        } else {
                            2
                        },
                        fault_tick: f.tick,
                        trip_tick: f.tick + hb,
                    });
                }
                _ => {}
            }
        }
        // The overrun policy on the controller's misses, tick by tick.
        if self
            .faults
            .iter()
            .any(|f| f.kind == ProcessFaultKind::OverrunStorm)
        {
            let mut m = super::interlock::OverrunMonitor::new(policy, period_ns);
            let (mut total, mut run) = (0u64, 0u64);
            let first = self
                .faults
                .iter()
                .filter(|f| f.kind == ProcessFaultKind::OverrunStorm)
                .map(|f| f.tick)
                .min()
                .unwrap_or(0);
            for k in 0..ticks {
                if self.overrun_at(k) {
                    total += 1;
                    run += 1;
                } else {
                    run = 0;
                }
                if m.observe(k, total, run).is_some() {
                    out.push(LogicalSupervisorEvent {
                        reason: R::OverrunPolicy,
                        role: 2,
                        fault_tick: first,
                        trip_tick: k,
                    });
                    break;
                }
            }
        }
        out.retain(|e| e.trip_tick < ticks);
        out.sort_by_key(|e| e.trip_tick);
        out
    }

    /// Twin of the processes' supervisor watch: the tick at which they see the supervisor's heartbeat stop
    /// (a kill, or a hang longer than the deadline).
    pub fn supervisor_lost_tick(&self, policy: &InterlockPolicy, period_ns: u64) -> Option<u64> {
        let deadline = ms_to_ticks(policy.supervisor_deadline_ms, period_ns);
        self.supervisor_stopped_at(deadline).map(|k| k + deadline)
    }

    /// Is any process fault active (or a kill past) at tick j? (Attribution.)
    pub fn any_at(&self, j: u64) -> bool {
        self.faults.iter().any(|f| {
            f.kind != ProcessFaultKind::LossOfCommand
                && f.tick <= j
                && (j < f.end || f.end == u64::MAX)
        })
    }

    /// Kinds of the plan, by name (reports).
    pub fn kinds(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.faults.iter().map(|f| f.kind.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(faults: &[(ProcessFaultKind, f64, u64, u64)]) -> ProcessFaultPlan {
        ProcessFaultPlan {
            faults: faults
                .iter()
                .map(|&(kind, magnitude, tick, end)| PlannedFault {
                    kind,
                    magnitude,
                    tick,
                    end,
                })
                .collect(),
        }
    }

    #[test]
    fn nominal_plan_delivers_every_command_next_tick() {
        let p = ProcessFaultPlan::default();
        for j in 0..1000 {
            assert_eq!(p.command_arrival(j), Some(j + 1));
            assert_eq!(p.newest_arrived(j + 1), Some(j));
        }
        assert_eq!(p.newest_arrived(0), None);
    }

    #[test]
    fn kill_stops_answers_and_the_newest_command_stays_the_last_sent() {
        let p = plan(&[(ProcessFaultKind::ControllerKill, 1.0, 100, u64::MAX)]);
        assert!(p.controller_answers(99));
        assert!(!p.controller_answers(100));
        // Last command received u_99; tick 100 applies it; tick 101 is the first late tick (m + 2).
        assert_eq!(p.newest_arrived(100), Some(99));
        assert_eq!(p.newest_arrived(101), Some(99));
        assert_eq!(
            p.newest_arrived(5000),
            None,
            "beyond the look-back: nothing new"
        );
    }

    #[test]
    fn hang_loss_delay_and_overrun_twins() {
        let p = plan(&[(ProcessFaultKind::ControllerHang, 1.0, 10, 20)]);
        assert!((10..20).all(|j| p.command_arrival(j).is_none()));
        assert_eq!(p.command_arrival(20), Some(21));
        let p = plan(&[(ProcessFaultKind::SampleLoss, 2.0, 10, 11)]);
        assert!(p.controller_answers(10) && p.command_dropped(10));
        assert_eq!(p.newest_arrived(11), Some(9));
        let p = plan(&[(ProcessFaultKind::SampleLoss, 1.0, 10, 11)]);
        assert!(p.sample_lost(10) && !p.controller_answers(10));
        let p = plan(&[(ProcessFaultKind::SampleDelay, 3.0, 10, 20)]);
        assert_eq!(p.command_arrival(10), Some(14));
        // At tick 12 the plant has u_9 (the last undelayed); at 14, u_10.
        assert_eq!(p.newest_arrived(12), Some(9));
        assert_eq!(p.newest_arrived(14), Some(10));
        let p = plan(&[(ProcessFaultKind::OverrunStorm, 4.0, 100, 120)]);
        let missed: Vec<u64> = (0..200).filter(|&j| p.overrun_at(j)).collect();
        assert_eq!(missed, vec![100, 104, 108, 112, 116]);
        assert_eq!(p.command_arrival(100), Some(102));
        // Tick 101: u_100 not there yet, the plant holds u_99; tick 102: u_101 is newest.
        assert_eq!(p.newest_arrived(101), Some(99));
        assert_eq!(p.newest_arrived(102), Some(101));
    }

    #[test]
    fn supervisor_twin_latencies_follow_the_policy() {
        let pol = InterlockPolicy::default();
        let t = 100_000;
        let p = plan(&[(ProcessFaultKind::ControllerKill, 1.0, 100, u64::MAX)]);
        let e = p.supervisor_twin(&pol, t, 100_000);
        assert_eq!(e.len(), 1);
        assert_eq!((e[0].fault_tick, e[0].trip_tick), (100, 110));
        let p = plan(&[(ProcessFaultKind::ControllerHang, 1.0, 100, 100 + 5000)]);
        let e = p.supervisor_twin(&pol, t, 100_000);
        assert_eq!(e[0].trip_tick, 100 + 1000, "100 ms heartbeat deadline");
        // A hang shorter than the deadline is not seen by the supervisor.
        let p = plan(&[(ProcessFaultKind::ControllerHang, 1.0, 100, 200)]);
        assert!(p.supervisor_twin(&pol, t, 100_000).is_empty());
        // Storm every tick: 20 in a row after the grace period.
        let p = plan(&[(ProcessFaultKind::OverrunStorm, 1.0, 10_000, 20_000)]);
        let e = p.supervisor_twin(&pol, t, 100_000);
        assert_eq!(e[0].trip_tick, 10_019);
        // Every other tick: 201 misses in one 1 s window.
        let p = plan(&[(ProcessFaultKind::OverrunStorm, 2.0, 10_000, 20_000)]);
        let e = p.supervisor_twin(&pol, t, 100_000);
        assert_eq!(e[0].trip_tick, 10_400);
        assert_eq!(
            p.supervisor_lost_tick(&pol, t),
            None,
            "no supervisor kill planned"
        );
    }

    #[test]
    fn hang_twins_freeze_the_plant_and_stop_the_supervisor() {
        let pol = InterlockPolicy::default();
        let t = 100_000;
        let p = plan(&[(ProcessFaultKind::PlantHang, 1.0, 100, 100 + 2000)]);
        assert!(
            !p.plant_hung(99) && p.plant_hung(100) && p.plant_hung(2099) && !p.plant_hung(2100)
        );
        assert!(!p.controller_answers(100) && p.controller_answers(2100));
        let e = p.supervisor_twin(&pol, t, 100_000);
        assert_eq!(e.len(), 1);
        assert_eq!(
            (e[0].role, e[0].trip_tick),
            (1, 100 + 1000),
            "the plant's heartbeat"
        );
        let p = plan(&[(ProcessFaultKind::PlantHang, 1.0, 100, 600)]);
        assert!(
            p.supervisor_twin(&pol, t, 100_000).is_empty(),
            "shorter than the deadline"
        );
        let p = plan(&[(ProcessFaultKind::SupervisorHang, 1.0, 100, 100 + 4000)]);
        assert!(p.supervisor_twin(&pol, t, 100_000).is_empty());
        assert_eq!(p.supervisor_lost_tick(&pol, t), Some(100 + 2500));
        let p = plan(&[(ProcessFaultKind::SupervisorHang, 1.0, 100, 100 + 2000)]);
        assert_eq!(
            p.supervisor_lost_tick(&pol, t),
            None,
            "unseen: under the deadline"
        );
        assert!(ProcessFaultKind::PlantHang.requires_duration());
        assert!(!ProcessFaultKind::ControllerHang.requires_duration());
    }

    #[test]
    fn magnitudes_are_checked() {
        assert!(ProcessFaultKind::SampleLoss.check_magnitude(3.0).is_err());
        assert!(ProcessFaultKind::SampleDelay.check_magnitude(0.5).is_err());
        assert!(ProcessFaultKind::OverrunStorm.check_magnitude(2.0).is_ok());
        assert!(ProcessFaultKind::ControllerKill
            .check_magnitude(f64::NAN)
            .is_err());
        for k in ProcessFaultKind::ALL {
            assert_eq!(ProcessFaultKind::from_name(k.name()), Some(*k));
        }
    }
}
