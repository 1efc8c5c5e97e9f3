//! The follower: a loop released by its leader's samples instead of a timer (the controller, released by
//! the plant's `sample-ready` notification, as a drive's current loop is started by its ADC's
//! end-of-conversion interrupt; docs/DESIGN.md section 2).
//!
//! The follower waits through a [`SampleSource`] (a data queue plus a blocking wait with an absolute
//! deadline), so the same code runs on the monotonic clock over iceoryx2 and on a logical clock in tests. It
//! knows nothing about the channels: the executor does not import `ipc`.
//!
//! Each call of [`Follower::next`] returns one [`Step`]:
//!
//! | situation | step | counted |
//! |---|---|---|
//! | a sample newer than the newest answered is queued | `Answer`: compute for it | skips: the ticks it jumps over |
//! | the run's last tick is answered or passed | `End` | |
//! | the supervisor look interval has passed | `Look` (then call again) | |
//! | the stale deadline passed | `Silent` once (until [`Follower::clear_silence`]) | |
//! | a wait woke a period or more after its end | the follower's own stall: deadline >= now + T | own stall |
//! | a period or more passed outside `next` (the compute) | deadline >= now + T | |
//! | no sample for `give_up_ns` | `GaveUp` | |
//! | the wait was interrupted (EINTR) | `Interrupted` (check the stop flag, call again) | interruption |
//! | a wake with no new sample (coalesced, early, stale) | waits again | empty wake |
//!
//! The notification is a hint, never a count: after every wake the queue is looked at, and a wake that
//! finds nothing new is neither a sample nor a silent period. The stale deadline is counted from the newest
//! sample's release: samples y_{n+1} .. y_{n+N} missing (N = `stale_ticks`) is a silent plant, declared at
//! `release_n + (N + 1) T` (one period of slack for y_{n+N}'s own wake-up), with fault tick n + 1 and trip
//! tick n + N (as the plant's watchdog counts: trip = fault + N - 1). Before the first sample nothing is
//! stale (start-up is not staleness).
//!
//! [`Follower::finish`] ends the tick: execution time, and an overrun when the compute ended more than a
//! period after the sample's publication (`publish + T`: a leader that woke and published late does not make
//! the follower overrun); with the follower above the leader on one CPU an overrun freezes the leader too,
//! which is why the leader's stall attribution asks for the compute interval.

use latency::hist::LatencyHist;

use super::clock::Clock;

/// What the follower needs to know of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Arrival {
    /// Logical tick of the sample.
    pub tick: u64,
    /// The leader's release of that tick (its timeline after any re-anchor), ns.
    pub release_ns: u64,
    /// When the leader published it, ns.
    pub publish_ns: u64,
}

/// Why a wait ended. A hint only: the follower looks at the queue after every one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    Notified,
    TimedOut,
    Interrupted,
}

/// The follower's input: a queue of samples and a blocking wait for the next one.
pub trait SampleSource {
    type Sample: Copy;
    type Error;
    /// The tick and times of a sample.
    fn arrival(sample: &Self::Sample) -> Arrival;
    /// The newest queued sample (older ones consumed), without blocking.
    fn take_newest(&mut self) -> Result<Option<Self::Sample>, Self::Error>;
    /// Blocks until a notification, the absolute instant `deadline_ns` of the follower's clock, or a signal.
    fn wait_until(&mut self, deadline_ns: u64) -> Result<Wake, Self::Error>;
}

/// Configuration of a follower.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FollowerConfig {
    /// The leader's period, ns.
    pub period_ns: u64,
    /// Periods without a sample that make a silent leader (the stale-sample limit).
    pub stale_ticks: u32,
    /// How often [`Step::Look`] is returned (the supervisor's word, its heartbeat), ns.
    pub look_every_ns: u64,
    /// The run ends once a tick at or past `end_tick - 1` is answered.
    pub end_tick: u64,
    /// No sample for this long (own stalls not discounted): [`Step::GaveUp`].
    pub give_up_ns: u64,
}

/// A sample to answer, as [`Follower::next`] hands it out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Release<S> {
    pub sample: S,
    pub arrival: Arrival,
    /// The first tick not answered before this one: ticks `skipped_from .. arrival.tick` are skipped.
    pub skipped_from: u64,
    /// When the follower started computing (read once it had the sample), ns.
    pub start_ns: u64,
}

impl<S> Release<S> {
    /// Ticks skipped just before this one.
    pub fn skipped(&self) -> u64 {
        self.arrival.tick - self.skipped_from
    }
    /// The follower's wake-up lateness: from the sample's publication to the compute start, ns.
    pub fn lateness_ns(&self) -> u64 {
        self.start_ns.saturating_sub(self.arrival.publish_ns)
    }
    /// The sample's age at the compute start, from the leader's release, ns.
    pub fn age_ns(&self) -> u64 {
        self.start_ns.saturating_sub(self.arrival.release_ns)
    }
}

/// What the follower's caller does next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step<S> {
    /// Compute the answer to this sample, publish it, then call [`Follower::finish`].
    Answer(Release<S>),
    /// Look at the supervisor, then call [`Follower::next`] again.
    Look,
    /// The leader has been silent for the stale-sample limit: report it (once until cleared).
    Silent { fault_tick: u64, trip_tick: u64 },
    /// A signal interrupted the wait: check the stop flag, then call again.
    Interrupted,
    /// The run's last tick has been answered.
    End,
    /// No sample for `give_up_ns`.
    GaveUp,
}

/// How a tick ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    OnTime,
    /// The compute ended this long after the leader's next release.
    Overrun {
        past_ns: u64,
    },
}

/// Every step and every timing event, counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FollowerCounters {
    /// Samples answered.
    pub answered: u64,
    /// Ticks jumped over (never answered) before an answered one.
    pub skips: u64,
    /// Ticks whose compute ended more than a period after the sample's publication.
    pub overruns: u64,
    /// Overruns in a row up to the newest answered tick.
    pub miss_run: u64,
    /// Waits the follower woke from a period or more past its deadline (the host froze it).
    pub own_stalls: u64,
    /// Silent-leader reports.
    pub silences: u64,
    /// Wakes that found no new sample.
    pub empty_wakes: u64,
    /// Waits interrupted by a signal.
    pub interruptions: u64,
    /// Samples not newer than the newest answered (duplicates), ignored.
    pub stale_samples: u64,
}

/// The sample-triggered loop on clock `C`.
pub struct Follower<C: Clock> {
    clock: C,
    cfg: FollowerConfig,
    newest: Option<Arrival>,
    /// The stale deadline (None before the first sample and while a silence is reported).
    deadline_ns: Option<u64>,
    next_look_ns: u64,
    /// The newest sample's arrival, or the start: the give-up clock.
    quiet_since_ns: u64,
    silent_reported: bool,
    /// When the follower's newest own stall ended (0: none): a supervisor watch discounts it.
    own_late_until_ns: u64,
    /// When the follower last looked at the clock on its way out of `next` (a compute runs from there).
    last_seen_ns: u64,
    current: Option<Release<()>>,
    counters: FollowerCounters,
    wake_hist: LatencyHist,
    age_hist: LatencyHist,
    exec_hist: LatencyHist,
}

impl<C: Clock> Follower<C> {
    /// A follower starting now; the histograms resolve up to `hist_highest_ns`. Allocates here only.
    pub fn new(clock: C, cfg: FollowerConfig, hist_highest_ns: u64) -> Self {
        let now = clock.now_ns();
        Follower {
            clock,
            cfg,
            newest: None,
            deadline_ns: None,
            next_look_ns: now,
            quiet_since_ns: now,
            silent_reported: false,
            own_late_until_ns: 0,
            last_seen_ns: now,
            current: None,
            counters: FollowerCounters::default(),
            wake_hist: LatencyHist::new(hist_highest_ns),
            age_hist: LatencyHist::new(hist_highest_ns),
            exec_hist: LatencyHist::new(hist_highest_ns),
        }
    }

    /// Waits for what comes next (see the module table). Allocates nothing; the only syscalls are the
    /// source's.
    pub fn next<Src: SampleSource>(
        &mut self,
        src: &mut Src,
    ) -> Result<Step<Src::Sample>, Src::Error> {
        let period = self.cfg.period_ns;
        // Time the follower was not watching (its caller's compute, a freeze in it) is not the leader's
        // silence either: a leader below it on its CPU could not run meanwhile.
        let now = self.clock.now_ns();
        if now.saturating_sub(self.last_seen_ns) >= period {
            self.postpone_deadline(now + period);
        }
        // A notified wake that finds nothing new is an empty wake (coalesced or stale notification).
        let mut notified = false;
        loop {
            if self.next_tick() >= self.cfg.end_tick {
                return Ok(Step::End);
            }
            if let Some(s) = src.take_newest()? {
                let a = Src::arrival(&s);
                if self.newest.is_none_or(|n| a.tick > n.tick) {
                    return Ok(Step::Answer(self.release(s, a)));
                }
                self.counters.stale_samples += 1;
            }
            if std::mem::take(&mut notified) {
                self.counters.empty_wakes += 1;
            }
            let now = self.clock.now_ns();
            if now >= self.next_look_ns {
                self.next_look_ns = now + self.cfg.look_every_ns;
                self.last_seen_ns = now;
                return Ok(Step::Look);
            }
            if now.saturating_sub(self.quiet_since_ns) >= self.cfg.give_up_ns {
                return Ok(Step::GaveUp);
            }
            if self.deadline_ns.is_some_and(|d| now >= d) {
                let n = self.newest.map_or(0, |n| n.tick);
                self.deadline_ns = None;
                self.silent_reported = true;
                self.counters.silences += 1;
                self.last_seen_ns = now;
                return Ok(Step::Silent {
                    fault_tick: n + 1,
                    trip_tick: n + u64::from(self.cfg.stale_ticks),
                });
            }
            let mut until = self.next_look_ns;
            if let Some(d) = self.deadline_ns {
                until = until.min(d);
            }
            let woke = src.wait_until(until)?;
            let now = self.clock.now_ns();
            if now.saturating_sub(until) >= period {
                // Woken a period or more past the wait's end: the host froze the follower itself. Its own
                // stall is not the leader's silence (a leader below it on its CPU could not run either):
                // the deadline is judged again a period later.
                self.counters.own_stalls += 1;
                self.own_late_until_ns = now;
                self.postpone_deadline(now + period);
            }
            self.last_seen_ns = now;
            match woke {
                Wake::Interrupted => {
                    self.counters.interruptions += 1;
                    return Ok(Step::Interrupted);
                }
                Wake::Notified => notified = true,
                Wake::TimedOut => {}
            }
        }
    }

    /// Ends the answered tick at the clock's now: execution time, and an overrun when it ended more than a
    /// period after the sample's publication.
    pub fn finish(&mut self) -> Outcome {
        let Some(r) = self.current.take() else {
            return Outcome::OnTime;
        };
        let end = self.clock.now_ns();
        self.exec_hist.record(end.saturating_sub(r.start_ns));
        // The follower's budget: one period from the sample's publication (never before the leader's next
        // release). A leader that published late does not make the follower overrun.
        let due = r.arrival.publish_ns.max(r.arrival.release_ns) + self.cfg.period_ns;
        if end > due {
            self.counters.overruns += 1;
            self.counters.miss_run += 1;
            Outcome::Overrun { past_ns: end - due }
        } else {
            self.counters.miss_run = 0;
            Outcome::OnTime
        }
    }

    /// A reset of the interlock: a silent leader may be reported again.
    pub fn clear_silence(&mut self) {
        if self.silent_reported {
            self.silent_reported = false;
            if let Some(n) = self.newest {
                self.deadline_ns = Some(self.stale_deadline(&n));
            }
        }
    }

    /// True while a silence is reported and not cleared.
    pub fn silence_reported(&self) -> bool {
        self.silent_reported
    }

    /// When the follower's newest own stall ended (a wake a period or more late; 0: none).
    pub fn own_late_until_ns(&self) -> u64 {
        self.own_late_until_ns
    }

    /// The first tick not answered yet.
    pub fn next_tick(&self) -> u64 {
        self.newest.map_or(0, |n| n.tick + 1)
    }

    /// The newest sample answered.
    pub fn newest(&self) -> Option<Arrival> {
        self.newest
    }

    pub fn counters(&self) -> &FollowerCounters {
        &self.counters
    }
    /// Wake-up lateness: the sample's publication to the compute start.
    pub fn wake_hist(&self) -> &LatencyHist {
        &self.wake_hist
    }
    /// Sample age at the compute start, from the leader's release.
    pub fn age_hist(&self) -> &LatencyHist {
        &self.age_hist
    }
    /// Execution time of the answered ticks.
    pub fn exec_hist(&self) -> &LatencyHist {
        &self.exec_hist
    }
    pub fn clock(&self) -> &C {
        &self.clock
    }

    fn release<S>(&mut self, sample: S, a: Arrival) -> Release<S> {
        let start = self.clock.now_ns();
        self.last_seen_ns = start;
        let skipped_from = self.next_tick();
        self.counters.skips += a.tick - skipped_from;
        self.counters.answered += 1;
        self.newest = Some(a);
        self.quiet_since_ns = start;
        if !self.silent_reported {
            self.deadline_ns = Some(self.stale_deadline(&a));
        }
        let r = Release {
            sample,
            arrival: a,
            skipped_from,
            start_ns: start,
        };
        if r.lateness_ns() >= self.cfg.period_ns {
            self.own_late_until_ns = start;
        }
        self.wake_hist.record(r.lateness_ns());
        self.age_hist.record(r.age_ns());
        self.current = Some(Release {
            sample: (),
            arrival: a,
            skipped_from,
            start_ns: start,
        });
        r
    }

    /// Moves the stale deadline (if armed) to at least `t`.
    fn postpone_deadline(&mut self, t: u64) {
        if let Some(d) = &mut self.deadline_ns {
            *d = (*d).max(t);
        }
    }

    fn stale_deadline(&self, a: &Arrival) -> u64 {
        a.release_ns + (u64::from(self.cfg.stale_ticks) + 1) * self.cfg.period_ns
    }
}
