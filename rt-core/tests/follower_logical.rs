//! The follower (the sample-triggered controller's cycle) on a logical clock, exactly: scripted leaders that
//! publish late, stall, fall silent or send empty notifications, and a follower that is interrupted, stalls
//! or overruns. Each case checks the steps and every counter.

use std::collections::VecDeque;

use rt_core::exec::clock::{Clock, LogicalClock};
use rt_core::exec::follower::{
    Arrival, Follower, FollowerConfig, FollowerCounters, Outcome, SampleSource, Step, Wake,
};

const T: u64 = 100_000;
const ANCHOR: u64 = 1_000_000_000;
/// The leader's publication after its release (its own wake-up and the sample's preparation).
const PUB: u64 = 20_000;
/// The follower's compute time per tick.
const EXEC: u64 = 10_000;

/// What the scripted world does at a time.
#[derive(Debug, Clone, Copy)]
enum Ev {
    /// The leader publishes this sample (and notifies).
    Sample(Arrival),
    /// A notification with no sample behind it.
    EmptyNotify,
    /// A signal interrupts the wait.
    Signal,
}

/// A leader and a host, scripted: events by time, and waits of the follower that the host delays.
struct Script<'c> {
    clock: &'c LogicalClock,
    events: VecDeque<(u64, Ev)>,
    queue: Vec<Arrival>,
    /// (the first wait that begins at or after this time, is woken this much later).
    frozen: VecDeque<(u64, u64)>,
    waits: u64,
}

impl<'c> Script<'c> {
    fn new(clock: &'c LogicalClock) -> Self {
        Script {
            clock,
            events: VecDeque::new(),
            queue: Vec::new(),
            frozen: VecDeque::new(),
            waits: 0,
        }
    }
    fn push(&mut self, t: u64, ev: Ev) {
        let i = self.events.partition_point(|&(te, _)| te <= t);
        self.events.insert(i, (t, ev));
    }
    /// The leader publishes ticks `ticks` at `release(k) + PUB`, releases `ANCHOR + shift + k T`.
    fn leader(&mut self, ticks: std::ops::Range<u64>, shift: u64) {
        for k in ticks {
            let r = ANCHOR + shift + k * T;
            self.push(
                r + PUB,
                Ev::Sample(Arrival {
                    tick: k,
                    release_ns: r,
                    publish_ns: r + PUB,
                }),
            );
        }
    }
    /// Delivers what is due by now into the queue; true if a notification came.
    fn deliver(&mut self) -> (bool, bool) {
        let now = self.clock.now_ns();
        let (mut notified, mut signal) = (false, false);
        while self.events.front().is_some_and(|&(t, _)| t <= now) {
            match self.events.pop_front().map(|(_, e)| e) {
                Some(Ev::Sample(a)) => {
                    self.queue.push(a);
                    notified = true;
                }
                Some(Ev::EmptyNotify) => notified = true,
                Some(Ev::Signal) => signal = true,
                None => {}
            }
        }
        (notified, signal)
    }
}

impl SampleSource for Script<'_> {
    type Sample = Arrival;
    type Error = ();
    fn arrival(s: &Arrival) -> Arrival {
        *s
    }
    fn take_newest(&mut self) -> Result<Option<Arrival>, ()> {
        self.deliver();
        let newest = self.queue.iter().copied().max_by_key(|a| a.tick);
        self.queue.clear();
        Ok(newest)
    }
    fn wait_until(&mut self, deadline_ns: u64) -> Result<Wake, ()> {
        self.waits += 1;
        let now = self.clock.now_ns();
        let first_event = self.events.front().map_or(u64::MAX, |&(t, _)| t);
        self.clock.set(deadline_ns.min(first_event).max(now));
        if self.frozen.front().is_some_and(|&(t, _)| now >= t) {
            let (_, extra) = self.frozen.pop_front().unwrap_or_default();
            self.clock.advance(extra);
        }
        let (notified, signal) = self.deliver();
        Ok(if signal {
            Wake::Interrupted
        } else if notified {
            Wake::Notified
        } else {
            Wake::TimedOut
        })
    }
}

fn config(end_tick: u64) -> FollowerConfig {
    FollowerConfig {
        period_ns: T,
        stale_ticks: 10,
        look_every_ns: 1_000_000,
        end_tick,
        give_up_ns: 1_000_000_000,
    }
}

/// What a run of the follower saw, step by step (answers by tick, with their skips and outcomes).
#[derive(Debug, Default, PartialEq)]
struct Seen {
    answers: Vec<(u64, u64, Outcome)>,
    looks: u64,
    silences: Vec<(u64, u64)>,
    interrupted: u64,
    end: Option<&'static str>,
}

/// Runs the follower to its end; `exec(tick)` is the compute time of each answered tick; `on_silence` runs
/// after each silence report.
fn run(
    clock: &LogicalClock,
    script: &mut Script<'_>,
    cfg: FollowerConfig,
    exec: impl Fn(u64) -> u64,
    mut on_silence: impl FnMut(&mut Follower<&LogicalClock>),
) -> (Seen, FollowerCounters) {
    let mut f = Follower::new(clock, cfg, 10_000_000_000);
    let mut seen = Seen::default();
    for _ in 0..100_000 {
        match f.next(script).unwrap() {
            Step::Answer(r) => {
                clock.advance(exec(r.arrival.tick));
                let out = f.finish();
                seen.answers.push((r.arrival.tick, r.skipped(), out));
            }
            Step::Look => seen.looks += 1,
            Step::Silent {
                fault_tick,
                trip_tick,
            } => {
                seen.silences.push((fault_tick, trip_tick));
                on_silence(&mut f);
            }
            Step::Interrupted => seen.interrupted += 1,
            Step::End => {
                seen.end = Some("end");
                break;
            }
            Step::GaveUp => {
                seen.end = Some("gave up");
                break;
            }
        }
    }
    (seen, *f.counters())
}

fn on_time(ticks: std::ops::Range<u64>) -> Vec<(u64, u64, Outcome)> {
    ticks.map(|k| (k, 0, Outcome::OnTime)).collect()
}

#[test]
fn nominal_every_sample_answered_at_its_publication() {
    let clock = LogicalClock::new(ANCHOR - 5 * T);
    let mut s = Script::new(&clock);
    s.leader(0..50, 0);
    let mut f = Follower::new(&clock, config(50), 10_000_000_000);
    let mut starts = Vec::new();
    loop {
        match f.next(&mut s).unwrap() {
            Step::Answer(r) => {
                starts.push((r.start_ns, r.lateness_ns(), r.age_ns()));
                clock.advance(EXEC);
                assert_eq!(f.finish(), Outcome::OnTime);
            }
            Step::Look => {}
            Step::End => break,
            other => panic!("unexpected {other:?}"),
        }
    }
    assert_eq!(starts.len(), 50);
    for (k, &(start, late, age)) in starts.iter().enumerate() {
        // Released by the sample itself: the compute starts at the publication, exactly.
        assert_eq!(start, ANCHOR + k as u64 * T + PUB);
        assert_eq!((late, age), (0, PUB));
    }
    let c = f.counters();
    assert_eq!((c.answered, c.skips, c.overruns, c.silences), (50, 0, 0, 0));
    assert_eq!((c.empty_wakes, c.own_stalls, c.interruptions), (0, 0, 0));
    // One wait per sample (none polls), plus the waits that ended at a look.
    assert_eq!(f.wake_hist().summary().max_ns, 0);
    assert!(s.waits <= 50 + 6, "{} waits", s.waits);
}

#[test]
fn late_samples_are_answered_without_skips_or_silence() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    s.leader(0..5, 0);
    // Tick 5 published 1.5 periods late, 6.. on time again (a late wake of the leader, no re-anchor).
    s.push(
        ANCHOR + 5 * T + 3 * T / 2,
        Ev::Sample(Arrival {
            tick: 5,
            release_ns: ANCHOR + 5 * T,
            publish_ns: ANCHOR + 5 * T + 3 * T / 2,
        }),
    );
    s.leader(6..20, 0);
    let (seen, c) = run(&clock, &mut s, config(20), |_| EXEC, |_| {});
    // y_5 comes at 6.5 T, after y_6 (6.2 T): y_6 is answered with tick 5 skipped, and y_5, older than the
    // newest answered, is ignored when it comes.
    let mut want = on_time(0..5);
    want.extend(on_time(6..20));
    want[5].1 = 1;
    assert_eq!(seen.answers, want);
    assert_eq!((c.skips, c.stale_samples, c.silences), (1, 1, 0));
    assert_eq!(seen.end, Some("end"));
}

#[test]
fn a_wake_without_a_sample_is_neither_a_sample_nor_a_silent_period() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    s.leader(0..20, 0);
    s.push(ANCHOR + 7 * T + PUB + EXEC + 1_000, Ev::EmptyNotify);
    s.push(ANCHOR + 9 * T + PUB + EXEC + 1_000, Ev::EmptyNotify);
    let (seen, c) = run(&clock, &mut s, config(20), |_| EXEC, |_| {});
    assert_eq!(seen.answers, on_time(0..20));
    assert_eq!((c.empty_wakes, c.skips, c.silences), (2, 0, 0));
}

#[test]
fn an_interrupted_wait_returns_once_and_loses_nothing() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    s.leader(0..20, 0);
    s.push(ANCHOR + 3 * T + PUB + EXEC + 5_000, Ev::Signal);
    let (seen, c) = run(&clock, &mut s, config(20), |_| EXEC, |_| {});
    assert_eq!(seen.answers, on_time(0..20));
    assert_eq!((seen.interrupted, c.interruptions, c.skips), (1, 1, 0));
}

#[test]
fn a_stalled_leader_that_re_anchors_is_followed_without_a_trip() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    s.leader(0..10, 0);
    // The leader stalls 8 periods at tick 10 and re-anchors: its later releases move by 8 T.
    s.leader(10..30, 8 * T);
    let (seen, c) = run(&clock, &mut s, config(30), |_| EXEC, |_| {});
    assert_eq!(seen.answers, on_time(0..30));
    assert_eq!((c.skips, c.silences, c.own_stalls), (0, 0, 0));
}

#[test]
fn a_silent_leader_is_reported_once_at_the_stale_limit_then_again_after_a_reset() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    s.leader(0..21, 0);
    // Silent from tick 21 for 40 periods, then back (re-anchored) from tick 25.
    s.leader(25..40, 40 * T);
    let mut resets = 0;
    let (seen, c) = run(
        &clock,
        &mut s,
        config(40),
        |_| EXEC,
        |f| {
            // The first report is reset at once; the still-silent leader is then reported again, and that
            // second report stays latched (no third).
            if resets == 0 {
                f.clear_silence();
                resets += 1;
            }
        },
    );
    assert_eq!(seen.silences, vec![(21, 30), (21, 30)]);
    let mut want = on_time(0..21);
    want.push((25, 4, Outcome::OnTime));
    want.extend(on_time(26..40));
    assert_eq!(seen.answers, want);
    assert_eq!((c.silences, c.skips), (2, 4));
    // Looks went on through the silence (every 1 ms of the follower's time).
    assert!(seen.looks >= 4, "{} looks", seen.looks);
}

#[test]
fn the_silence_is_declared_one_period_after_the_limit() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    s.leader(0..5, 0);
    let mut f = Follower::new(&clock, config(100), 10_000_000_000);
    loop {
        match f.next(&mut s).unwrap() {
            Step::Answer(_) => {
                clock.advance(EXEC);
                f.finish();
            }
            Step::Silent {
                fault_tick,
                trip_tick,
            } => {
                assert_eq!((fault_tick, trip_tick), (5, 14));
                // Newest sample y_4 released at ANCHOR + 4 T; N = 10: declared at + (N + 1) T.
                assert_eq!(clock.now_ns(), ANCHOR + 4 * T + 11 * T);
                break;
            }
            Step::Look => {}
            other => panic!("unexpected {other:?}"),
        }
    }
}

#[test]
fn the_followers_own_stall_skips_to_the_newest_with_one_skip_count_each() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    s.leader(0..30, 0);
    // The wait that begins after tick 9's answer is woken 3.5 periods late: y_10 .. y_13 are queued.
    s.frozen
        .push_back((ANCHOR + 9 * T + PUB + EXEC, 3 * T + T / 2));
    let (seen, c) = run(&clock, &mut s, config(30), |_| EXEC, |_| {});
    let mut want = on_time(0..10);
    want.push((13, 3, Outcome::OnTime));
    want.extend(on_time(14..30));
    assert_eq!(seen.answers, want);
    assert_eq!((c.skips, c.silences, c.answered), (3, 0, 27));
}

#[test]
fn a_stall_that_froze_both_is_the_followers_own_not_a_silence() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    s.leader(0..10, 0);
    // The leader stalls after y_9 and the host then freezes everyone until 40 T: the leader re-anchors by
    // 30 T (y_10 at 40.2 T); the follower's wait for its stale deadline (release_9 + 11 T = 20 T) returns
    // at 40 T, 20 periods past it: its own stall, judged again a period later, when y_10 is there.
    s.leader(10..30, 30 * T);
    s.frozen.push_back((ANCHOR + 9 * T + PUB + EXEC, 20 * T));
    let cfg = FollowerConfig {
        look_every_ns: 100_000_000,
        ..config(30)
    };
    let (seen, c) = run(&clock, &mut s, cfg, |_| EXEC, |_| {});
    assert_eq!(seen.silences, vec![]);
    assert_eq!(c.own_stalls, 1);
    assert_eq!(seen.answers, on_time(0..30));
}

#[test]
fn an_overrunning_follower_is_counted_and_its_run_of_misses_ends_on_time() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    s.leader(0..20, 0);
    // Ticks 5 and 6 compute for 1.5 periods: each ends after the leader's next release.
    let (seen, c) = run(
        &clock,
        &mut s,
        config(20),
        |k| if k == 5 || k == 6 { 3 * T / 2 } else { EXEC },
        |_| {},
    );
    // The budget: a period from the sample's publication.
    let ov = |k: u64, start: u64| {
        let end = start + 3 * T / 2;
        let due = ANCHOR + k * T + PUB + T;
        Outcome::Overrun { past_ns: end - due }
    };
    // y_5 at 5 T + PUB, ends 6.7 T: y_6 is already there (6.2 T) and starts at once, ends 8.2 T: y_7 (7.2 T)
    // skipped, y_8 (8.2 T) answered.
    let start5 = ANCHOR + 5 * T + PUB;
    let start6 = start5 + 3 * T / 2;
    let mut want = on_time(0..5);
    want.push((5, 0, ov(5, start5)));
    want.push((6, 0, ov(6, start6)));
    want.push((8, 1, Outcome::OnTime));
    want.extend(on_time(9..20));
    assert_eq!(seen.answers, want);
    assert_eq!((c.overruns, c.miss_run, c.skips), (2, 0, 1));
}

#[test]
fn no_sample_ever_gives_up_after_the_limit_with_looks_all_along() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    let cfg = FollowerConfig {
        give_up_ns: 20_000_000,
        ..config(10)
    };
    let (seen, c) = run(&clock, &mut s, cfg, |_| EXEC, |_| {});
    assert_eq!(seen.end, Some("gave up"));
    // Before the first sample nothing is stale.
    assert_eq!((c.silences, c.answered), (0, 0));
    // At 0, 1, .., 20 ms.
    assert_eq!(seen.looks, 21);
    assert_eq!(clock.now_ns(), ANCHOR + 20_000_000);
}

#[test]
fn coalesced_notifications_answer_the_newest() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    s.leader(0..20, 0);
    // Tick 4 computes for 2.5 periods: y_5 and y_6 are published meanwhile (two notifications, one wake).
    let (seen, c) = run(
        &clock,
        &mut s,
        config(20),
        |k| if k == 4 { 5 * T / 2 } else { EXEC },
        |_| {},
    );
    assert_eq!(seen.answers[4].0, 4);
    assert!(matches!(seen.answers[4].2, Outcome::Overrun { .. }));
    assert_eq!(seen.answers[5], (6, 1, Outcome::OnTime));
    assert_eq!((c.skips, c.answered), (1, 19));
}

#[test]
fn a_freeze_during_a_wait_for_a_look_is_the_followers_own_too() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    s.leader(0..10, 0);
    // Looks every 5 T: after y_9 the follower waits for the look at 10 T (before its stale deadline at
    // 20 T); the host freezes everyone until 20.5 T, and the leader resumes re-anchored (y_10 at 20.6 T).
    s.leader(10..30, 10 * T + 4 * T / 10);
    s.frozen
        .push_back((ANCHOR + 9 * T + PUB + EXEC, 10 * T + T / 2));
    let cfg = FollowerConfig {
        look_every_ns: 5 * T,
        ..config(30)
    };
    let (seen, c) = run(&clock, &mut s, cfg, |_| EXEC, |_| {});
    assert_eq!(seen.silences, vec![]);
    assert_eq!(c.own_stalls, 1);
    assert_eq!(seen.answers, on_time(0..30));
}

#[test]
fn a_long_compute_is_not_held_against_the_leader() {
    let clock = LogicalClock::new(ANCHOR);
    let mut s = Script::new(&clock);
    s.leader(0..10, 0);
    // Tick 9 computes (or is frozen computing) for 12 periods; the leader below it could not run and
    // resumes re-anchored just after.
    s.leader(10..30, 12 * T);
    let (seen, c) = run(
        &clock,
        &mut s,
        config(30),
        |k| if k == 9 { 12 * T } else { EXEC },
        |_| {},
    );
    assert_eq!(seen.silences, vec![]);
    assert_eq!(c.overruns, 1);
    assert_eq!(seen.answers.len(), 30);
}
