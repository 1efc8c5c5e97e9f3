//! The supervisor's layer of the interlock in a real-time run (docs/DESIGN.md section 4): heartbeat deadlines,
//! child exit, the overrun policy, faults the processes report; the delivery of the scenario's process
//! faults at their ticks' wall-clock times; the latch it publishes on the interlock channel, its resets
//! (scenario times, and the automatic re-arm of a soak).
//!
//! Its decisions are [`decide`]: a pure function of what one look at the children found, so a test can
//! enumerate them. The children's heartbeats are watched by [`HeartbeatWatch`], the supervisor's one watch
//! of them: the interlock's deadline here in real time, and `eha run`'s hang check in lockstep, read it. Times are CLOCK_MONOTONIC ns; the supervisor's notion of "tick now" is the plant's
//! timeline: anchor + k T + the stalls the plant re-anchored over (from its status).

use rt_core::contract::interlock::{InterlockPolicy, Latch, OverrunMonitor, Trip};
use rt_core::contract::payloads::{
    InterlockLayer, InterlockReason, InterlockV1, ProcessState, StatusV3,
};
use rt_core::contract::process_faults::{PlannedFault, ProcessFaultKind, ProcessFaultPlan};

/// The two children, as indices.
pub const PLANT: usize = 0;
pub const CONTROL: usize = 1;
/// The children's names, by index.
pub const CHILD_NAMES: [&str; 2] = ["plant", "control"];
const ROLE: [u32; 2] = [1, 2];

/// The supervisor's watch of the two children's heartbeats: for each, the heartbeat of its newest status,
/// when that last moved (CLOCK_MONOTONIC ns), and whether its newest status said it finished (Exited or
/// Fault).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct HeartbeatWatch {
    heartbeat: [u64; 2],
    seen_ns: [u64; 2],
    finished: [bool; 2],
}

impl HeartbeatWatch {
    /// Takes child `c`'s newest status at `now_ns`; true when its heartbeat moved.
    pub fn observe(&mut self, c: usize, s: &StatusV3, now_ns: u64) -> bool {
        self.finished[c] =
            s.state == ProcessState::Exited.as_u32() || s.state == ProcessState::Fault.as_u32();
        if s.heartbeat == self.heartbeat[c] {
            return false;
        }
        self.heartbeat[c] = s.heartbeat;
        self.seen_ns[c] = now_ns;
        true
    }

    /// Holds nothing against either child before `now_ns` (the start, or a stall of the supervisor itself).
    pub fn excuse(&mut self, now_ns: u64) {
        self.seen_ns = [now_ns; 2];
    }

    /// How long child `c`'s heartbeat has not moved at `now_ns`.
    pub fn silent_ns(&self, c: usize, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.seen_ns[c])
    }

    /// Child `c`'s newest heartbeat.
    pub fn heartbeat(&self, c: usize) -> u64 {
        self.heartbeat[c]
    }

    /// Whether each child's newest status said it finished (plant, control).
    pub fn finished(&self) -> [bool; 2] {
        self.finished
    }
}

/// What the supervisor knows about one child at one look.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ChildView {
    /// It has exited (waitpid) without reporting that it finished.
    pub exited_early: bool,
    /// Its heartbeat has not moved for longer than the deadline (after discounting the supervisor's own
    /// stalls).
    pub heartbeat_late: bool,
    /// Its overrun policy was violated.
    pub overruns: bool,
    /// It reports a latch of its own (safe_reason != 0) not seen before: (fault tick, trip tick).
    pub reported: Option<(u64, u64)>,
    /// It finished normally (its last status said Exited).
    pub finished: bool,
}

/// The supervisor's decision for one look: the first cause that holds, in this order (a death explains
/// a silent heartbeat and the overruns before it; a reported latch is the most specific otherwise).
///
/// | exited early | heartbeat late | reported latch | overruns | -> |
/// |---|---|---|---|---|
/// | yes | any | any | any | child-exited |
/// | no | yes | any | any | heartbeat-missed |
/// | no | no | yes | any | process-fault |
/// | no | no | no | yes | overrun-policy |
/// | no | no | no | no | (nothing) |
///
/// A child that finished normally is never a cause.
pub fn decide(v: &ChildView) -> Option<InterlockReason> {
    if v.finished {
        return None;
    }
    if v.exited_early {
        Some(InterlockReason::ChildExited)
    } else if v.heartbeat_late {
        Some(InterlockReason::HeartbeatMissed)
    } else if v.reported.is_some() {
        Some(InterlockReason::ProcessFault)
    } else if v.overruns {
        Some(InterlockReason::OverrunPolicy)
    } else {
        None
    }
}

/// One trip of the supervisor layer with what was known at that moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorTrip {
    pub trip: Trip,
    /// The process concerned (0 plant, 1 control).
    pub child: usize,
    pub wall_ns: u64,
    /// The wall-clock time the fault took effect, when the supervisor knows it (it delivered it).
    pub fault_wall_ns: Option<u64>,
    pub plant_wake_late_ns: Option<u64>,
    pub control_wake_late_ns: Option<u64>,
    /// The plant stalled (a host stall) within the watchdog window before this look.
    pub host_stall: bool,
}

/// A process fault the supervisor delivered (the applied inputs and the report list them).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Delivered {
    pub kind: String,
    /// The scheduled tick.
    pub tick: u64,
    /// The plant's tick when it was delivered (from the wall clock).
    pub delivered_tick: u64,
    /// `SIGKILL`, `SIGSTOP`, `SIGCONT`.
    pub signal: String,
    pub target: String,
}

/// A gap in the supervisor's own looks (a look more than [`STALL_GAP_NS`] after the previous): it was
/// stopped (a `supervisor_hang`, which the harness that injects it delivers) or its host stalled it. The
/// resumed supervisor records what it found.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SupervisorStall {
    /// The plant's tick at the last look before the gap, and at the first after it.
    pub from_tick: u64,
    pub to_tick: u64,
    pub ms: f64,
}

/// A look this much later than the previous one means the supervisor itself was stalled.
pub const STALL_GAP_NS: u64 = 5_000_000;

/// A signal to deliver at a tick.
#[derive(Debug, Clone, Copy)]
struct Pending {
    tick: u64,
    fault: PlannedFault,
    signal: i32,
    child: Option<usize>,
}

/// The supervisor layer of one run.
pub struct Guard {
    policy: InterlockPolicy,
    period_ns: u64,
    anchor_ns: u64,
    latch: Latch,
    latched_at_ns: u64,
    monitors: [OverrunMonitor; 2],
    beats: HeartbeatWatch,
    reported_trip: [u64; 2],
    last_stalls: u64,
    stall_seen_ns: u64,
    pending: Vec<Pending>,
    next_pending: usize,
    reset_ticks: Vec<u64>,
    next_reset: usize,
    /// Every latch of this layer, in order.
    pub trips: Vec<SupervisorTrip>,
    pub delivered: Vec<Delivered>,
    /// Wall-clock time of each delivered fault (by planned tick), for the latency of its detection.
    fault_wall: Vec<(u64, u64)>,
    pub word: InterlockV1,
    prev_look_ns: u64,
    /// The plant's tick at the previous look.
    prev_look_tick: u64,
    /// The plan's supervisor hangs not yet found (a gap in the looks covering one is its delivery).
    supervisor_hangs: Vec<PlannedFault>,
    /// Every gap in the looks (the supervisor stopped or stalled), in order.
    pub stalls: Vec<SupervisorStall>,
    /// The plant's status tick at each look that saw its stall counter move (host stalls).
    pub stall_ticks: Vec<u64>,
    /// (child, reason) detections recorded and not yet re-armed.
    recorded: Vec<(usize, u32)>,
    /// Latches the processes reported in their status: (child, fault code, fault tick, trip tick).
    pub reported: Vec<(usize, u32, u64, u64)>,
    /// For each entry of `reported`: the wake-up lateness both processes last reported when it was seen
    /// (plant, controller), ns.
    pub reported_late: Vec<(Option<u64>, Option<u64>)>,
}

impl Guard {
    pub fn new(policy: &InterlockPolicy, plan: &ProcessFaultPlan, period_ns: u64) -> Guard {
        let mut pending = Vec::new();
        let mut supervisor_hangs = Vec::new();
        for f in plan.faults() {
            let (sig, child) = match f.kind {
                ProcessFaultKind::ControllerKill => (libc::SIGKILL, Some(CONTROL)),
                ProcessFaultKind::PlantKill => (libc::SIGKILL, Some(PLANT)),
                ProcessFaultKind::SupervisorKill => (libc::SIGKILL, None),
                ProcessFaultKind::ControllerHang | ProcessFaultKind::PlantHang => {
                    let child = if f.kind == ProcessFaultKind::PlantHang {
                        PLANT
                    } else {
                        CONTROL
                    };
                    if f.end != u64::MAX {
                        pending.push(Pending {
                            tick: f.end,
                            fault: *f,
                            signal: libc::SIGCONT,
                            child: Some(child),
                        });
                    }
                    (libc::SIGSTOP, Some(child))
                }
                ProcessFaultKind::SupervisorHang => {
                    // A stopped supervisor cannot resume itself: the harness delivers it, the resumed
                    // supervisor records it (see `look`).
                    supervisor_hangs.push(*f);
                    continue;
                }
                _ => continue,
            };
            pending.push(Pending {
                tick: f.tick,
                fault: *f,
                signal: sig,
                child,
            });
        }
        pending.sort_by_key(|p| p.tick);
        Guard {
            policy: policy.clone(),
            period_ns,
            anchor_ns: 0,
            latch: Latch::default(),
            latched_at_ns: 0,
            monitors: [
                OverrunMonitor::new(policy, period_ns),
                OverrunMonitor::new(policy, period_ns),
            ],
            beats: HeartbeatWatch::default(),
            reported_trip: [0; 2],
            last_stalls: 0,
            stall_seen_ns: 0,
            pending,
            next_pending: 0,
            reset_ticks: policy.reset_ticks(period_ns).collect(),
            next_reset: 0,
            trips: Vec::new(),
            delivered: Vec::new(),
            fault_wall: Vec::new(),
            word: InterlockV1::default(),
            prev_look_ns: 0,
            prev_look_tick: 0,
            supervisor_hangs,
            stalls: Vec::new(),
            stall_ticks: Vec::new(),
            recorded: Vec::new(),
            reported: Vec::new(),
            reported_late: Vec::new(),
        }
    }

    /// The run starts: tick 0 is released at `anchor_ns`.
    pub fn start(&mut self, anchor_ns: u64) {
        self.anchor_ns = anchor_ns;
        self.beats.excuse(anchor_ns);
        self.prev_look_ns = anchor_ns;
    }

    /// The plant's tick at `now_ns`: its newest status's tick plus the periods since it published it (the
    /// plant's timeline shifts by every stall it re-anchors over, so the anchor alone would run ahead);
    /// before the first status of the run, from the anchor.
    pub fn tick_at(&self, now_ns: u64, plant: &StatusV3) -> u64 {
        // A status from before the start (the Ready one) says nothing about the timeline.
        if plant.publish_ns < self.anchor_ns.max(1) {
            return now_ns.saturating_sub(self.anchor_ns) / self.period_ns;
        }
        plant.tick + now_ns.saturating_sub(plant.publish_ns) / self.period_ns
    }

    /// Wall-clock time of tick `k` on the plant's timeline as its newest status has it.
    pub fn wall_of(&self, k: u64, plant: &StatusV3) -> u64 {
        if plant.publish_ns < self.anchor_ns.max(1) {
            return self.anchor_ns + k * self.period_ns;
        }
        let ahead = k.saturating_sub(plant.tick) * self.period_ns;
        plant.publish_ns + ahead
    }

    /// The next delivery's wall-clock time, if any (the loop sleeps exactly until it when it is near).
    pub fn next_delivery_ns(&self, plant: &StatusV3) -> Option<u64> {
        self.pending
            .get(self.next_pending)
            .map(|p| self.wall_of(p.tick, plant))
    }

    /// Delivers every fault whose time has come. `pids`: plant, control. A supervisor kill kills this
    /// process: nothing after it runs.
    pub fn deliver(&mut self, now_ns: u64, plant: &StatusV3, pids: [u32; 2]) {
        while let Some(p) = self.pending.get(self.next_pending).copied() {
            if self.wall_of(p.tick, plant) > now_ns {
                break;
            }
            self.next_pending += 1;
            let target = match p.child {
                Some(c) => pids[c],
                None => std::process::id(),
            };
            self.delivered.push(Delivered {
                kind: p.fault.kind.name().to_string(),
                tick: p.tick,
                delivered_tick: self.tick_at(now_ns, plant),
                signal: match p.signal {
                    libc::SIGKILL => "SIGKILL",
                    libc::SIGSTOP => "SIGSTOP",
                    _ => "SIGCONT",
                }
                .into(),
                target: match p.child {
                    Some(PLANT) => "plant",
                    Some(_) => "control",
                    None => "supervisor",
                }
                .into(),
            });
            if p.signal != libc::SIGCONT {
                self.fault_wall.push((p.tick, now_ns));
            }
            // SAFETY: a signal to our own child (or to ourselves, for the supervisor kill).
            unsafe {
                libc::kill(target as libc::pid_t, p.signal);
            }
        }
    }

    /// The heartbeat watch: what [`Guard::look`] (real time) or [`Guard::observe`] (lockstep) saw.
    pub fn heartbeats(&self) -> &HeartbeatWatch {
        &self.beats
    }

    /// Takes the children's newest statuses (`None` before the first) into the heartbeat watch without
    /// judging them: lockstep, where this layer's wall-clock deadlines are off and `eha run` reads the watch
    /// for hung children. A real-time look observes them itself.
    pub fn observe(&mut self, now_ns: u64, status: [Option<&StatusV3>; 2]) {
        for (c, s) in status.into_iter().enumerate() {
            if let Some(s) = s {
                self.beats.observe(c, s, now_ns);
            }
        }
    }

    /// One look (about every millisecond): the children's statuses (`None` before the first) and whether
    /// each has exited (waitpid). Returns true when the interlock latched now.
    pub fn look(&mut self, now_ns: u64, status: [Option<&StatusV3>; 2], exited: [bool; 2]) -> bool {
        // A look much later than planned: the supervisor itself was stalled (so was everyone, most likely).
        // Heartbeats are not held against the children for that time.
        let plant = status[PLANT].copied().unwrap_or_default();
        self.note_gap(now_ns, &plant);
        if plant.stalls != self.last_stalls {
            self.last_stalls = plant.stalls;
            self.stall_seen_ns = now_ns;
            self.stall_ticks.push(plant.tick);
        }
        let deadline = u64::from(self.policy.heartbeat_deadline_ms) * 1_000_000;
        let mut latched_now = false;
        for c in [PLANT, CONTROL] {
            if let Some(s) = status[c] {
                if self.beats.observe(c, s, now_ns) {
                    let hb = (c, InterlockReason::HeartbeatMissed.as_u32());
                    self.recorded.retain(|&r| r != hb);
                }
            }
            let finished = self.beats.finished()[c];
            let mut v = ChildView {
                exited_early: exited[c] && !finished,
                finished,
                ..ChildView::default()
            };
            if let Some(s) = status[c] {
                let k = s.tick;
                v.overruns = self.monitors[c]
                    .observe(k, s.overruns, s.miss_run)
                    .is_some();
                if s.safe_reason != 0 && s.trip_tick != self.reported_trip[c] {
                    self.reported_trip[c] = s.trip_tick;
                    v.reported = Some((s.fault_tick, s.trip_tick));
                    self.reported
                        .push((c, s.fault_code, s.fault_tick, s.trip_tick));
                    self.reported_late.push((
                        status[PLANT].map(|s| s.wake_latency_ns_last),
                        status[CONTROL].map(|s| s.wake_latency_ns_last),
                    ));
                    let pf = (c, InterlockReason::ProcessFault.as_u32());
                    self.recorded.retain(|&r| r != pf);
                }
            }
            v.heartbeat_late = self.beats.silent_ns(c, now_ns) > deadline;
            let Some(reason) = decide(&v) else { continue };
            // Every detection is recorded once per cause (a death once, a silence once until the heartbeat
            // moves again, a reported latch once per trip tick); only the first latches the interlock.
            let key = (c, reason.as_u32());
            if self.recorded.contains(&key) {
                continue;
            }
            self.recorded.push(key);
            let tick = self.tick_at(now_ns, &plant);
            let fault_tick = match reason {
                InterlockReason::ProcessFault => v.reported.map_or(tick, |r| r.0),
                _ => self
                    .fault_wall
                    .iter()
                    .rev()
                    .map(|&(t, _)| t)
                    .find(|&t| t <= tick)
                    .unwrap_or(status[c].map_or(tick, |s| s.tick)),
            };
            let trip = Trip {
                reason,
                layer: InterlockLayer::Supervisor,
                detail: ROLE[c],
                fault_tick: fault_tick.min(tick),
                trip_tick: tick,
            };
            let first = self.latch.trip(trip);
            if first {
                self.latched_at_ns = now_ns;
            }
            let late = |i: usize| status[i].map(|s| s.wake_latency_ns_last);
            self.trips.push(SupervisorTrip {
                trip,
                child: c,
                wall_ns: now_ns,
                fault_wall_ns: self
                    .fault_wall
                    .iter()
                    .find(|&&(t, _)| t == trip.fault_tick)
                    .map(|&(_, w)| w),
                plant_wake_late_ns: late(PLANT),
                control_wake_late_ns: late(CONTROL),
                host_stall: now_ns.saturating_sub(self.stall_seen_ns)
                    < 2 * u64::from(self.policy.watchdog_ticks_at(self.period_ns)) * self.period_ns
                        + 2_000_000
                    && self.last_stalls > 0,
            });
            if !first {
                continue;
            }
            let w = &mut self.word;
            w.latched = 1;
            w.reason = reason.as_u32();
            w.layer = InterlockLayer::Supervisor.as_u32();
            w.fault_tick = trip.fault_tick;
            w.trip_tick = trip.trip_tick;
            latched_now = true;
        }
        // Resets: the scenario's (the processes reset themselves at that tick; the supervisor clears its own
        // latch), and the soak's re-arm (published: reset_seq moves).
        let tick = self.tick_at(now_ns, &plant);
        while self
            .reset_ticks
            .get(self.next_reset)
            .is_some_and(|&t| t <= tick)
        {
            self.next_reset += 1;
            self.clear();
        }
        if self.policy.rearm
            && self.latch.latched()
            && now_ns.saturating_sub(self.latched_at_ns)
                >= u64::from(self.policy.rearm_after_ms) * 1_000_000
        {
            self.clear();
            self.word.reset_seq += 1;
        }
        latched_now
    }

    /// The supervisor's own stall, if the look at `now_ns` comes more than [`STALL_GAP_NS`] after the
    /// previous one: heartbeats are not held against the children for it, and it is recorded. Also called
    /// once after the loop (the children may both have ended while the supervisor was stopped, so that no
    /// look follows its resume).
    pub fn note_gap(&mut self, now_ns: u64, plant: &StatusV3) {
        let gap = now_ns.saturating_sub(self.prev_look_ns);
        if gap > STALL_GAP_NS {
            self.beats.excuse(now_ns);
            self.found_stall(gap, now_ns, plant);
        }
        self.prev_look_ns = now_ns;
        self.prev_look_tick = self.tick_at(now_ns, plant);
    }

    /// A gap of `gap` ns in the looks, ending now: recorded, and if it covers a planned supervisor hang,
    /// recorded as that hang's delivery (SIGSTOP at the gap's first tick, SIGCONT at its last).
    fn found_stall(&mut self, gap: u64, now_ns: u64, plant: &StatusV3) {
        let stall = SupervisorStall {
            from_tick: self.prev_look_tick,
            to_tick: self.tick_at(now_ns, plant),
            ms: gap as f64 * 1e-6,
        };
        self.stalls.push(stall);
        let Some(i) = self
            .supervisor_hangs
            .iter()
            .position(|f| f.tick <= stall.to_tick)
        else {
            return;
        };
        let f = self.supervisor_hangs.remove(i);
        for (signal, delivered_tick) in [("SIGSTOP", stall.from_tick), ("SIGCONT", stall.to_tick)] {
            self.delivered.push(Delivered {
                kind: f.kind.name().to_string(),
                tick: if signal == "SIGSTOP" { f.tick } else { f.end },
                delivered_tick,
                signal: signal.into(),
                target: "supervisor".into(),
            });
        }
        self.fault_wall.push((f.tick, self.prev_look_ns));
    }

    fn clear(&mut self) {
        self.latch.reset();
        self.recorded.clear();
        let w = &mut self.word;
        w.latched = 0;
        w.reason = 0;
        w.layer = 0;
        w.fault_tick = 0;
        w.trip_tick = 0;
    }

    /// Did the plant stall (a host stall) within `before` ticks before `tick` (or up to one status period,
    /// 10 ticks, after it: the status that reports a stall comes after it)?
    pub fn stall_near(&self, tick: u64, before: u64) -> bool {
        self.stall_ticks
            .iter()
            .any(|&t| t + before >= tick && t <= tick + 10)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decision_table_enumerated() {
        for bits in 0u8..32 {
            let v = ChildView {
                exited_early: bits & 1 != 0,
                heartbeat_late: bits & 2 != 0,
                reported: (bits & 4 != 0).then_some((1, 2)),
                overruns: bits & 8 != 0,
                finished: bits & 16 != 0,
            };
            let expected = if v.finished {
                None
            } else if v.exited_early {
                Some(InterlockReason::ChildExited)
            } else if v.heartbeat_late {
                Some(InterlockReason::HeartbeatMissed)
            } else if v.reported.is_some() {
                Some(InterlockReason::ProcessFault)
            } else if v.overruns {
                Some(InterlockReason::OverrunPolicy)
            } else {
                None
            };
            assert_eq!(decide(&v), expected, "{v:?}");
        }
    }

    #[test]
    fn the_heartbeat_watch_counts_silence_from_the_last_move_or_excuse() {
        let mut w = HeartbeatWatch::default();
        w.excuse(100);
        assert_eq!(w.silent_ns(PLANT, 150), 50);
        // A first status moves the heartbeat from 0; the same heartbeat again does not.
        assert!(w.observe(PLANT, &status(0, 1), 200));
        assert!(!w.observe(PLANT, &status(1, 1), 300));
        assert_eq!(w.silent_ns(PLANT, 350), 150);
        assert_eq!(w.heartbeat(PLANT), 1);
        // The other child is untouched by the plant's statuses.
        assert_eq!(w.silent_ns(CONTROL, 350), 250);
        // An excuse restarts both.
        w.excuse(400);
        assert_eq!(w.silent_ns(PLANT, 450), 50);
        assert_eq!(w.silent_ns(CONTROL, 450), 50);
        // Finished follows the newest status's state, heartbeat moved or not.
        let exited = StatusV3 {
            heartbeat: 1,
            state: ProcessState::Exited.as_u32(),
            ..StatusV3::default()
        };
        assert!(!w.observe(PLANT, &exited, 500));
        assert_eq!(w.finished(), [true, false]);
        let fault = StatusV3 {
            heartbeat: 9,
            state: ProcessState::Fault.as_u32(),
            ..StatusV3::default()
        };
        assert!(w.observe(CONTROL, &fault, 600));
        assert_eq!(w.finished(), [true, true]);
        assert!(!w.observe(PLANT, &status(2, 1), 700));
        assert_eq!(w.finished(), [false, true]);
    }

    #[test]
    fn a_finished_child_that_exits_is_not_a_cause() {
        let mut g = Guard::new(
            &InterlockPolicy::default(),
            &ProcessFaultPlan::default(),
            100_000,
        );
        g.start(0);
        let done = StatusV3 {
            heartbeat: 1,
            state: ProcessState::Exited.as_u32(),
            ..StatusV3::default()
        };
        let running = status(0, 1);
        assert!(!g.look(1_000_000, [Some(&done), Some(&running)], [true, false]));
        assert!(g.trips.is_empty());
        assert!(g.look(2_000_000, [Some(&done), Some(&running)], [true, true]));
        assert_eq!(g.trips[0].trip.reason, InterlockReason::ChildExited);
        assert_eq!(g.trips[0].child, CONTROL);
    }

    fn status(tick: u64, heartbeat: u64) -> StatusV3 {
        StatusV3 {
            tick,
            heartbeat,
            ..StatusV3::default()
        }
    }

    #[test]
    fn heartbeat_deadline_latches_once_and_a_scenario_reset_clears_it() {
        let policy = InterlockPolicy {
            heartbeat_deadline_ms: 10,
            resets_s: vec![1.0],
            ..InterlockPolicy::default()
        };
        let mut g = Guard::new(&policy, &ProcessFaultPlan::default(), 100_000);
        g.start(0);
        let p = status(0, 1);
        let ms = 1_000_000u64;
        let mut latched_at = None;
        for i in 1..=20u64 {
            // The plant's heartbeat moves, the controller's stops after 5 ms.
            let p = status(i * 10, i + 1);
            let c = if i <= 5 {
                status(i * 10, i + 1)
            } else {
                status(50, 6)
            };
            if g.look(i * ms, [Some(&p), Some(&c)], [false; 2]) {
                assert!(latched_at.is_none());
                latched_at = Some(i);
            }
        }
        // Last change at 5 ms, deadline 10 ms: latched at the first look past 15 ms.
        assert_eq!(latched_at, Some(16));
        let t = g.trips[0];
        assert_eq!(t.trip.reason, InterlockReason::HeartbeatMissed);
        assert_eq!(t.child, CONTROL);
        assert_eq!(g.word.latched, 1);
        // The scenario reset at 1 s clears it (no reset_seq: the processes reset themselves).
        let _ = p;
        let p = status(10_000, 100);
        g.look(1000 * ms + 1, [Some(&p), Some(&p)], [false; 2]);
        assert_eq!(g.word.latched, 0);
        assert_eq!(g.word.reset_seq, 0);
    }

    #[test]
    fn the_timeline_comes_from_the_newest_running_status_not_the_ready_one() {
        let mut g = Guard::new(
            &InterlockPolicy::default(),
            &ProcessFaultPlan::default(),
            100_000,
        );
        let anchor = 1_000_000_000;
        g.start(anchor);
        // The Ready status was published 50 ms before the anchor: not the timeline.
        let ready = StatusV3 {
            publish_ns: anchor - 50_000_000,
            ..StatusV3::default()
        };
        assert_eq!(g.wall_of(528, &ready), anchor + 528 * 100_000);
        assert_eq!(g.tick_at(anchor + 52_850_000, &ready), 528);
        // A running status at tick 1000 published 1.2 ms after its release (a stall shifted it).
        let running = StatusV3 {
            tick: 1000,
            publish_ns: anchor + 101_200_000,
            ..StatusV3::default()
        };
        assert_eq!(g.tick_at(anchor + 101_200_000 + 350_000, &running), 1003);
        assert_eq!(g.wall_of(1010, &running), anchor + 101_200_000 + 1_000_000);
    }

    #[test]
    fn a_supervisor_stall_is_not_held_against_the_children() {
        let policy = InterlockPolicy {
            heartbeat_deadline_ms: 10,
            ..InterlockPolicy::default()
        };
        let mut g = Guard::new(&policy, &ProcessFaultPlan::default(), 100_000);
        g.start(0);
        let s = status(0, 1);
        assert!(!g.look(1_000_000, [Some(&s), Some(&s)], [false; 2]));
        // The supervisor's next look comes 50 ms later (it was frozen with everyone): no trip.
        assert!(!g.look(51_000_000, [Some(&s), Some(&s)], [false; 2]));
        assert!(g.trips.is_empty());
    }

    #[test]
    fn rearm_resets_after_the_hold_time_and_counts() {
        let policy = InterlockPolicy {
            rearm: true,
            rearm_after_ms: 5,
            ..InterlockPolicy::default()
        };
        let mut g = Guard::new(&policy, &ProcessFaultPlan::default(), 100_000);
        g.start(0);
        let s = status(0, 1);
        assert!(g.look(1_000_000, [Some(&s), Some(&s)], [false, true]));
        assert_eq!(g.trips[0].trip.reason, InterlockReason::ChildExited);
        g.look(3_000_000, [Some(&s), Some(&s)], [false, false]);
        assert_eq!(g.word.latched, 1);
        g.look(7_000_000, [Some(&s), Some(&s)], [false, false]);
        assert_eq!(g.word.latched, 0);
        assert_eq!(g.word.reset_seq, 1);
    }
}
