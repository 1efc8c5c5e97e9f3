//! The loop driver: waits for each release with the configured wait strategy, applies the stall policy,
//! detects overruns, and keeps the timing records (histograms, per-cycle ring, event logs). Everything is
//! allocated in [`Executor::new`]; [`Executor::next_tick`] and [`Executor::finish`] allocate nothing and make
//! no syscall but the clock's.
//!
//! Use:
//! ```
//! # use rt_core::exec::{clock::LogicalClock, executor::{Executor, ExecConfig}};
//! let clock = LogicalClock::new(0);
//! let mut exec = Executor::new(&clock, ExecConfig::new(100_000).with_phase_ns(0)).unwrap();
//! exec.start(1_000_000, 0, Some(10));
//! while let Some(tick) = exec.next_tick() {
//!     // ... the tick's work, at tick.index ...
//!     exec.finish(&tick);
//! }
//! assert_eq!(exec.counters().ran, 10);
//! ```

use latency::hist::LatencyHist;
use latency::record::{CycleRecord, CycleRing};

use super::clock::Clock;
use super::events::{AnchorCause, AnchorChange, EventLog, StallEvent};
use super::schedule::{
    decide, default_phase_ns, is_overrun, Decision, RateGroup, ScheduleError, StallPolicy, Timeline,
};

/// At most this many rate groups per loop (a bit mask in each [`Tick`]).
pub const MAX_RATE_GROUPS: usize = 8;

/// The longest spin a sleep-then-spin wait may use: spinning is bounded, and never long.
pub const MAX_SPIN_MARGIN_NS: u64 = 100_000;

/// Per-cycle record flags (in [`CycleRecord::flags`]), defined once with the record in the `latency` crate.
pub mod flags {
    pub use latency::record::{
        FLAG_CAUGHT_UP as CAUGHT_UP, FLAG_OVERRUN as OVERRUN, FLAG_REANCHORED as REANCHORED,
        FLAG_SKIPPED_BEFORE as SKIPPED_BEFORE, FLAG_STALLED as STALLED,
    };
}

/// How a loop waits for its release.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// clock_nanosleep(TIMER_ABSTIME) to the release.
    Sleep,
    /// Sleep to `release - margin_ns`, then spin on the clock until the release (at most `margin_ns`, which
    /// is at most [`MAX_SPIN_MARGIN_NS`]). On a logical clock this is the same as `Sleep`.
    SleepThenSpin { margin_ns: u64 },
}

/// Why an executor could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ExecError {
    #[error(transparent)]
    Schedule(#[from] ScheduleError),
    #[error("spin margin {margin_ns} ns must be at most {max} ns and below half the period")]
    SpinMargin { margin_ns: u64, max: u64 },
    #[error("at most {MAX_RATE_GROUPS} rate groups per loop")]
    TooManyGroups,
}

/// Configuration of one periodic loop.
#[derive(Debug, Clone)]
pub struct ExecConfig {
    pub period_ns: u64,
    /// Offset of this process's releases from the common anchor; default a fifth of the period.
    pub phase_ns: u64,
    pub policy: StallPolicy,
    pub wait: WaitStrategy,
    pub groups: Vec<RateGroup>,
    /// Per-cycle records kept (the newest; older ones are overwritten and counted).
    pub record_capacity: usize,
    /// Stall and anchor-change events kept (further ones are counted as dropped).
    pub event_capacity: usize,
    /// Largest latency the histograms resolve; larger values are clamped and counted.
    pub hist_highest_ns: u64,
}

impl ExecConfig {
    /// A loop of the given period with the defaults: phase a fifth of the period, re-anchor on stalls,
    /// sleep to the release, 1 s of cycle records at this rate (at most 2^20), 4096 events, histograms to 10 s.
    pub fn new(period_ns: u64) -> Self {
        ExecConfig {
            period_ns,
            phase_ns: default_phase_ns(period_ns),
            policy: StallPolicy::ReAnchor,
            wait: WaitStrategy::Sleep,
            groups: Vec::new(),
            record_capacity: (1_000_000_000 / period_ns.max(1)).clamp(16, 1 << 20) as usize,
            event_capacity: 4096,
            hist_highest_ns: 10_000_000_000,
        }
    }
    pub fn with_phase_ns(mut self, phase_ns: u64) -> Self {
        self.phase_ns = phase_ns;
        self
    }
    pub fn with_policy(mut self, policy: StallPolicy) -> Self {
        self.policy = policy;
        self
    }
    pub fn with_wait(mut self, wait: WaitStrategy) -> Self {
        self.wait = wait;
        self
    }
    pub fn with_group(mut self, group: RateGroup) -> Self {
        self.groups.push(group);
        self
    }
    pub fn with_record_capacity(mut self, n: usize) -> Self {
        self.record_capacity = n.max(1);
        self
    }
    pub fn with_event_capacity(mut self, n: usize) -> Self {
        self.event_capacity = n;
        self
    }
}

/// How a tick came to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickKind {
    /// Woke less than a period after its release.
    OnTime,
    /// Woke a period or more late; the stall policy decided what ran.
    Stalled,
    /// Run back-to-back after a stall (catch-up), without waiting.
    CaughtUp,
}

/// One tick to run, as [`Executor::next_tick`] hands it out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// Logical tick number.
    pub index: u64,
    /// This tick's release as scheduled when the loop began to wait (before a re-anchor at this tick).
    pub release_ns: u64,
    /// When the loop woke for it (for a caught-up tick: when it started).
    pub wake_ns: u64,
    /// Measured wake-up latency of the wait that led to this tick: wake minus the release waited for (for
    /// skip-to-latest, the release of the first skipped tick). 0 for a caught-up tick (it did not wait).
    pub wake_latency_ns: u64,
    pub kind: TickKind,
    /// Ticks skipped just before this one.
    pub skipped_before: u64,
    groups: u8,
}

impl Tick {
    /// True if rate group `i` (in the order of [`ExecConfig::groups`]) runs on this tick.
    #[inline]
    pub fn fires(&self, group: usize) -> bool {
        self.groups & (1 << group) != 0
    }
}

/// Every tick and every timing event, counted. `ran + caught_up + skipped` = ticks in the run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Ticks run after waiting for their own release (on time or late).
    pub ran: u64,
    /// Ticks run back-to-back after a stall (catch-up).
    pub caught_up: u64,
    /// Ticks not run (skip-to-latest).
    pub skipped: u64,
    /// Times the anchor moved by the loop's own re-anchor policy.
    pub reanchors: u64,
    /// Times the anchor was set from outside.
    pub external_anchor_changes: u64,
    /// Wakes a period or more late.
    pub stalls: u64,
    pub stall_ns_total: u64,
    pub stall_ns_max: u64,
    /// Ticks that started before the next release and ended after it.
    pub overruns: u64,
    /// Longest wake-up latency so far, ns.
    pub wake_latency_ns_max: u64,
    /// Ticks that ran past the next release only because of the time a peer held the CPU inside them
    /// ([`Executor::finish_after_peer`]).
    pub peer_overruns: u64,
}

impl Counters {
    /// Ticks accounted for: run, caught up or skipped.
    pub fn accounted(&self) -> u64 {
        self.ran + self.caught_up + self.skipped
    }
}

/// A periodic loop on clock `C`.
pub struct Executor<C: Clock> {
    clock: C,
    timeline: Timeline,
    policy: StallPolicy,
    wait: WaitStrategy,
    groups: [RateGroup; MAX_RATE_GROUPS],
    n_groups: usize,
    next: u64,
    end: Option<u64>,
    catch_up_left: u64,
    counters: Counters,
    wake_hist: LatencyHist,
    exec_hist: LatencyHist,
    records: CycleRing,
    stalls: EventLog<StallEvent>,
    anchors: EventLog<AnchorChange>,
    pending_flags: u32,
    miss_run: u64,
}

/// How a tick ended ([`Executor::finish`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickOutcome {
    /// Ended by the next release.
    OnTime,
    /// Started before the next release and ended after it.
    Overrun,
    /// Ended after the next release only because of the time a higher-priority peer on the same CPU held
    /// the CPU inside the tick ([`Executor::finish_after_peer`]): the peer's, not this loop's overrun.
    PeerOverrun,
}

impl<C: Clock> Executor<C> {
    /// Validates the configuration and allocates every record buffer.
    pub fn new(clock: C, cfg: ExecConfig) -> Result<Self, ExecError> {
        let timeline = Timeline::new(0, cfg.phase_ns, cfg.period_ns)?;
        if let WaitStrategy::SleepThenSpin { margin_ns } = cfg.wait {
            if margin_ns > MAX_SPIN_MARGIN_NS || margin_ns * 2 >= cfg.period_ns {
                return Err(ExecError::SpinMargin {
                    margin_ns,
                    max: MAX_SPIN_MARGIN_NS.min(cfg.period_ns / 2),
                });
            }
        }
        if cfg.groups.len() > MAX_RATE_GROUPS {
            return Err(ExecError::TooManyGroups);
        }
        let mut groups = [RateGroup::every(1, 0)?; MAX_RATE_GROUPS];
        groups[..cfg.groups.len()].copy_from_slice(&cfg.groups);
        Ok(Executor {
            clock,
            timeline,
            policy: cfg.policy,
            wait: cfg.wait,
            groups,
            n_groups: cfg.groups.len(),
            next: 0,
            end: Some(0),
            catch_up_left: 0,
            counters: Counters::default(),
            wake_hist: LatencyHist::new(cfg.hist_highest_ns),
            exec_hist: LatencyHist::new(cfg.hist_highest_ns),
            records: CycleRing::with_capacity(cfg.record_capacity),
            stalls: EventLog::with_capacity(cfg.event_capacity),
            anchors: EventLog::with_capacity(cfg.event_capacity),
            pending_flags: 0,
            miss_run: 0,
        })
    }

    /// Starts (or restarts) the timeline: tick `first_tick` releases at `anchor_ns + phase + first_tick *
    /// period`; the run ends before `end_tick` (None: runs until the caller stops asking).
    pub fn start(&mut self, anchor_ns: u64, first_tick: u64, end_tick: Option<u64>) {
        self.timeline.anchor_ns = anchor_ns;
        self.next = first_tick;
        self.end = end_tick;
        self.catch_up_left = 0;
    }

    /// Waits for the next tick to run and returns it; `None` when the run's last tick has been accounted for.
    pub fn next_tick(&mut self) -> Option<Tick> {
        let mut k = self.next;
        if self.end.is_some_and(|e| k >= e) {
            return None;
        }
        let period = self.timeline.period_ns;
        let mut release = self.timeline.release_ns(k);
        let mut skipped_before = 0;
        let (wake, wake_latency, kind) = if self.catch_up_left > 0 {
            self.catch_up_left -= 1;
            self.counters.caught_up += 1;
            self.pending_flags = flags::CAUGHT_UP;
            (self.clock.now_ns(), 0, TickKind::CaughtUp)
        } else {
            let wake = self.wait_until(release);
            let lateness = wake.saturating_sub(release);
            self.wake_hist.record(lateness);
            self.counters.wake_latency_ns_max = self.counters.wake_latency_ns_max.max(lateness);
            self.counters.ran += 1;
            self.pending_flags = 0;
            let decision = decide(self.policy, release, period, wake);
            let kind = match decision {
                Decision::OnTime => TickKind::OnTime,
                Decision::CatchUp { behind } => {
                    self.catch_up_left = self.bounded_by_end(k + 1, behind);
                    TickKind::Stalled
                }
                Decision::Skip { skipped } => {
                    // The ticks skipped replace tick k; one of the released ticks is still run.
                    let skipped = self.bounded_by_end(k + 1, skipped);
                    self.counters.skipped += skipped;
                    skipped_before = skipped;
                    k += skipped;
                    release = self.timeline.release_ns(k);
                    self.pending_flags |= flags::SKIPPED_BEFORE;
                    TickKind::Stalled
                }
                Decision::ReAnchor { shift_ns } => {
                    let old = self.timeline.anchor_ns;
                    self.timeline.anchor_ns += shift_ns;
                    self.counters.reanchors += 1;
                    self.anchors.push(AnchorChange {
                        from_tick: k,
                        old_anchor_ns: old,
                        new_anchor_ns: self.timeline.anchor_ns,
                        cause: AnchorCause::ReAnchor,
                    });
                    self.pending_flags |= flags::REANCHORED;
                    TickKind::Stalled
                }
            };
            if kind == TickKind::Stalled {
                let behind = lateness / period;
                self.wake_hist.add_missed(behind);
                self.counters.stalls += 1;
                self.counters.stall_ns_total += lateness;
                self.counters.stall_ns_max = self.counters.stall_ns_max.max(lateness);
                self.stalls.push(StallEvent {
                    tick: self.next,
                    lateness_ns: lateness,
                    decision,
                });
                self.pending_flags |= flags::STALLED;
            }
            (wake, lateness, kind)
        };
        self.next = k + 1;
        let mut groups = 0u8;
        for (i, g) in self.groups[..self.n_groups].iter().enumerate() {
            if g.fires(k) {
                groups |= 1 << i;
            }
        }
        Some(Tick {
            index: k,
            release_ns: release,
            wake_ns: wake,
            wake_latency_ns: wake_latency,
            kind,
            skipped_before,
            groups,
        })
    }

    /// Ends `tick`: records its execution time and its cycle record, counts an overrun (and the run of
    /// overruns in a row), and says how the tick ended.
    pub fn finish(&mut self, tick: &Tick) -> TickOutcome {
        self.finish_after_peer(tick, 0)
    }

    /// Ends `tick` like [`finish`](Self::finish), knowing that a higher-priority peer on the same CPU held
    /// the CPU for `peer_held_ns` inside it (the controller, released by this loop's sample, preempts it at
    /// the notification): a tick that ran past the next release but would have ended by it without the
    /// peer's time is the peer's miss ([`TickOutcome::PeerOverrun`], counted in `peer_overruns`), not an
    /// overrun of this loop.
    pub fn finish_after_peer(&mut self, tick: &Tick, peer_held_ns: u64) -> TickOutcome {
        let end = self.clock.now_ns();
        self.exec_hist.record(end.saturating_sub(tick.wake_ns));
        let mut f = self.pending_flags;
        self.pending_flags = 0;
        let next_release = self.timeline.release_ns(tick.index + 1);
        let outcome = if !is_overrun(tick.wake_ns, end, next_release) {
            self.miss_run = 0;
            TickOutcome::OnTime
        } else if peer_held_ns > 0 && end.saturating_sub(peer_held_ns) <= next_release {
            self.counters.peer_overruns += 1;
            TickOutcome::PeerOverrun
        } else {
            self.counters.overruns += 1;
            self.miss_run += 1;
            f |= flags::OVERRUN;
            TickOutcome::Overrun
        };
        self.records.push(CycleRecord {
            tick: tick.index,
            release_ns: tick.release_ns,
            wake_ns: tick.wake_ns,
            end_ns: end,
            flags: f,
            _pad: 0,
        });
        outcome
    }

    /// Overruns in a row up to the newest finished tick (0 when it made its deadline).
    pub fn miss_run(&self) -> u64 {
        self.miss_run
    }

    /// Moves the anchor from outside (the controller follows the plant's releases); recorded as an anchor
    /// change taking effect at the next tick. Does nothing if the anchor is unchanged.
    pub fn set_anchor(&mut self, anchor_ns: u64) {
        let old = self.timeline.anchor_ns;
        if old == anchor_ns {
            return;
        }
        self.timeline.anchor_ns = anchor_ns;
        self.counters.external_anchor_changes += 1;
        self.anchors.push(AnchorChange {
            from_tick: self.next,
            old_anchor_ns: old,
            new_anchor_ns: anchor_ns,
            cause: AnchorCause::External,
        });
    }

    /// Skips forward so that the next tick run is `k` (a reader that fell behind its input jumps to the
    /// newest sample); the ticks passed over are counted as skipped. Does nothing if `k` is not ahead.
    pub fn skip_to(&mut self, k: u64) {
        if k > self.next {
            let k = self.end.map_or(k, |e| k.min(e));
            self.counters.skipped += k - self.next;
            self.next = k;
            self.catch_up_left = 0;
        }
    }

    /// Runs `body` on every tick until the run's end (`start` must have given one, or `body` loops forever).
    pub fn run(&mut self, mut body: impl FnMut(&Tick, &C)) {
        while let Some(tick) = self.next_tick() {
            body(&tick, &self.clock);
            self.finish(&tick);
        }
    }

    /// Clamps a count of ticks after `from` so that none lies at or beyond the run's end.
    fn bounded_by_end(&self, from: u64, n: u64) -> u64 {
        match self.end {
            Some(e) => n.min(e.saturating_sub(from)),
            None => n,
        }
    }

    fn wait_until(&self, release: u64) -> u64 {
        match self.wait {
            WaitStrategy::SleepThenSpin { margin_ns } if self.clock.is_real() => {
                self.clock.sleep_until_ns(release.saturating_sub(margin_ns));
                // Bounded: the sleep returned at or after release - margin on a monotonic clock, so the spin
                // lasts at most margin_ns; the iteration cap guards against a clock that stopped.
                let mut now = self.clock.now_ns();
                let mut spins = 0u32;
                while now < release && spins < 10_000_000 {
                    std::hint::spin_loop();
                    now = self.clock.now_ns();
                    spins += 1;
                }
                now
            }
            _ => {
                self.clock.sleep_until_ns(release);
                self.clock.now_ns()
            }
        }
    }

    pub fn clock(&self) -> &C {
        &self.clock
    }
    pub fn timeline(&self) -> Timeline {
        self.timeline
    }
    pub fn counters(&self) -> &Counters {
        &self.counters
    }
    /// Wake-up latency histogram (ns); stalls add their missed periods to it.
    pub fn wake_hist(&self) -> &LatencyHist {
        &self.wake_hist
    }
    /// Execution-time histogram (ns).
    pub fn exec_hist(&self) -> &LatencyHist {
        &self.exec_hist
    }
    pub fn records(&self) -> &CycleRing {
        &self.records
    }
    pub fn stalls(&self) -> &EventLog<StallEvent> {
        &self.stalls
    }
    pub fn anchor_changes(&self) -> &EventLog<AnchorChange> {
        &self.anchors
    }
    /// The next tick number the executor will consider.
    pub fn next_index(&self) -> u64 {
        self.next
    }
    /// Clears histograms, records, events and counters (between benchmark slices); allocates nothing.
    pub fn reset_records(&mut self) {
        self.wake_hist.reset();
        self.exec_hist.reset();
        self.records.clear();
        self.stalls.clear();
        self.anchors.clear();
        self.counters = Counters::default();
    }
}
