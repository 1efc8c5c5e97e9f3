//! The executor on the logical clock: exact release times, rate groups, and the documented sequences and
//! counts of every stall policy and of overruns. All exact: nothing here depends on the host's timing.

use rt_core::exec::clock::{Clock, LogicalClock};
use rt_core::exec::events::{AnchorCause, AnchorChange};
use rt_core::exec::executor::{flags, Counters, ExecConfig, Executor, TickKind};
use rt_core::exec::schedule::{Decision, RateGroup, StallPolicy};

const T: u64 = 100_000; // 10 kHz
const A: u64 = 1_000_000; // anchor

/// What a scripted run did: (index, kind) of every tick run, the counters, the anchor changes, and
/// (tick, release, wake, flags) of every cycle record.
type Outcome = (
    Vec<(u64, TickKind)>,
    Counters,
    Vec<AnchorChange>,
    Vec<(u64, u64, u64, u32)>,
);

/// One run of `n` ticks under `policy`; `script(k)` says how long tick k's body takes and how late the wake
/// after it is. Returns (index, kind) of every tick run, and the executor.
fn run_scripted(policy: StallPolicy, n: u64, script: impl Fn(u64) -> (u64, u64)) -> Outcome {
    let clock = LogicalClock::new(0);
    let cfg = ExecConfig::new(T).with_phase_ns(0).with_policy(policy);
    let mut exec = Executor::new(&clock, cfg).unwrap();
    exec.start(A, 0, Some(n));
    let mut ran = Vec::new();
    while let Some(tick) = exec.next_tick() {
        ran.push((tick.index, tick.kind));
        let (body_ns, wake_delay_ns) = script(tick.index);
        clock.advance(body_ns);
        clock.delay_next_wake(wake_delay_ns);
        exec.finish(&tick);
    }
    let records = exec
        .records()
        .iter()
        .map(|r| (r.tick, r.release_ns, r.wake_ns, r.flags))
        .collect();
    (
        ran,
        *exec.counters(),
        exec.anchor_changes().as_slice().to_vec(),
        records,
    )
}

/// A host stall: the wake after tick 5 comes 3.5 periods late.
fn stall_after_5(k: u64) -> (u64, u64) {
    (10_000, if k == 5 { 3 * T + T / 2 } else { 0 })
}

#[test]
fn releases_are_exact_over_a_million_ticks() {
    let clock = LogicalClock::new(0);
    let cfg = ExecConfig::new(T)
        .with_phase_ns(20_000)
        .with_record_capacity(1 << 20);
    let mut exec = Executor::new(&clock, cfg).unwrap();
    let n = 1_000_000;
    exec.start(A, 0, Some(n));
    while let Some(tick) = exec.next_tick() {
        assert_eq!(tick.release_ns, A + 20_000 + tick.index * T);
        assert_eq!(tick.wake_ns, tick.release_ns);
        clock.advance(7_000);
        exec.finish(&tick);
    }
    let c = exec.counters();
    assert_eq!(c.ran, n);
    assert_eq!(c.accounted(), n);
    assert_eq!((c.stalls, c.overruns, c.skipped, c.caught_up), (0, 0, 0, 0));
    assert_eq!(exec.records().len(), 1_000_000);
    for (k, r) in exec.records().iter().enumerate() {
        let k = k as u64;
        assert_eq!(
            (r.tick, r.release_ns, r.end_ns),
            (k, A + 20_000 + k * T, A + 20_000 + k * T + 7_000)
        );
    }
    // The last release is exactly 10^6 periods after the first: no drift.
    assert_eq!(clock.now_ns(), A + 20_000 + (n - 1) * T + 7_000);
    assert_eq!(exec.exec_hist().count(), n);
    assert_eq!(exec.wake_hist().summary().max_ns, 0);
}

#[test]
fn rate_groups_fire_with_their_phase() {
    let clock = LogicalClock::new(0);
    let cfg = ExecConfig::new(T)
        .with_group(RateGroup::new(T, 1_000_000, 0).unwrap()) // 1 kHz
        .with_group(RateGroup::new(T, 1_000_000, 7).unwrap()) // 1 kHz, phase 7
        .with_group(RateGroup::new(T, 500_000, 2).unwrap()); // 2 kHz, phase 2
    let mut exec = Executor::new(&clock, cfg).unwrap();
    exec.start(A, 0, Some(40));
    let mut fired = [Vec::new(), Vec::new(), Vec::new()];
    exec.run(|tick, _| {
        for (g, v) in fired.iter_mut().enumerate() {
            if tick.fires(g) {
                v.push(tick.index);
            }
        }
    });
    assert_eq!(fired[0], vec![0, 10, 20, 30]);
    assert_eq!(fired[1], vec![7, 17, 27, 37]);
    assert_eq!(fired[2], vec![2, 7, 12, 17, 22, 27, 32, 37]);
}

#[test]
fn catch_up_runs_missed_ticks_back_to_back() {
    let (ran, c, anchors, records) = run_scripted(StallPolicy::CatchUp, 20, stall_after_5);
    let idx: Vec<u64> = ran.iter().map(|r| r.0).collect();
    assert_eq!(idx, (0..20).collect::<Vec<_>>());
    assert_eq!(ran[6].1, TickKind::Stalled);
    assert_eq!(ran[7].1, TickKind::CaughtUp);
    assert_eq!(ran[8].1, TickKind::CaughtUp);
    assert_eq!(ran[9].1, TickKind::CaughtUp);
    assert_eq!(ran[10].1, TickKind::OnTime);
    assert_eq!(c.ran, 17);
    assert_eq!(c.caught_up, 3);
    assert_eq!(c.skipped, 0);
    assert_eq!(c.stalls, 1);
    assert_eq!(c.stall_ns_total, 350_000);
    assert_eq!(c.stall_ns_max, 350_000);
    assert_eq!(c.accounted(), 20);
    assert!(anchors.is_empty());
    // Releases unchanged: start + k*T for every tick, caught-up ones flagged.
    for &(k, rel, _, f) in &records {
        assert_eq!(rel, A + k * T);
        assert_eq!(f & flags::CAUGHT_UP != 0, (7..=9).contains(&k), "tick {k}");
    }
    // Tick 6 woke at r6 + 3.5T; 7, 8, 9 ran right after one another (10 us bodies); 10 waited for its release.
    assert_eq!(records[6].2, A + 6 * T + 350_000);
    assert_eq!(records[7].2, records[6].2 + 10_000);
    assert_eq!(records[9].2, records[6].2 + 30_000);
    assert_eq!(records[10].2, A + 10 * T);
}

#[test]
fn skip_to_latest_runs_only_the_newest_released_tick() {
    let (ran, c, anchors, records) = run_scripted(StallPolicy::SkipToLatest, 20, stall_after_5);
    let idx: Vec<u64> = ran.iter().map(|r| r.0).collect();
    let mut expected: Vec<u64> = (0..6).collect();
    expected.extend(9..20);
    assert_eq!(idx, expected);
    assert_eq!(ran[6], (9, TickKind::Stalled));
    assert_eq!(c.ran, 17);
    assert_eq!(c.skipped, 3);
    assert_eq!(c.caught_up, 0);
    assert_eq!(c.stalls, 1);
    assert_eq!(c.stall_ns_total, 350_000);
    assert_eq!(c.accounted(), 20);
    assert!(anchors.is_empty());
    for &(k, rel, _, _) in &records {
        assert_eq!(rel, A + k * T);
    }
    let r9 = records.iter().find(|r| r.0 == 9).unwrap();
    assert_ne!(r9.3 & flags::SKIPPED_BEFORE, 0);
    assert_eq!(r9.2, A + 6 * T + 350_000); // woke for tick 6, ran tick 9
}

#[test]
fn re_anchor_adds_the_lateness_to_the_anchor_exactly() {
    let (ran, c, anchors, records) = run_scripted(StallPolicy::ReAnchor, 20, stall_after_5);
    let idx: Vec<u64> = ran.iter().map(|r| r.0).collect();
    assert_eq!(idx, (0..20).collect::<Vec<_>>());
    assert_eq!(c.ran, 20);
    assert_eq!(c.reanchors, 1);
    assert_eq!(c.stalls, 1);
    assert_eq!(c.stall_ns_total, 350_000);
    assert_eq!(
        anchors,
        vec![AnchorChange {
            from_tick: 6,
            old_anchor_ns: A,
            new_anchor_ns: A + 350_000,
            cause: AnchorCause::ReAnchor
        }]
    );
    // Before the change releases are A + k T; the re-anchored tick keeps its scheduled release (woken
    // 350 us after it); after it every release is the new anchor + k T.
    for &(k, rel, wake, f) in &records {
        if k <= 6 {
            assert_eq!(rel, A + k * T, "tick {k}");
        } else {
            assert_eq!(rel, A + 350_000 + k * T, "tick {k}");
            assert_eq!(wake, rel);
        }
        assert_eq!(f & flags::REANCHORED != 0, k == 6);
    }
    assert_eq!(records[6].2 - records[6].1, 350_000);
}

#[test]
fn overruns_counted_and_long_ones_become_stalls() {
    // Tick 3 runs 1.5 periods: an overrun, the next wake is half a period late (no stall).
    // Tick 10 runs 2.5 periods: an overrun whose next wake is 1.5 periods late: a stall, re-anchored.
    let script = |k: u64| match k {
        3 => (150_000, 0),
        10 => (250_000, 0),
        _ => (5_000, 0),
    };
    let (ran, c, anchors, records) = run_scripted(StallPolicy::ReAnchor, 20, script);
    assert_eq!(ran.len(), 20);
    assert_eq!(c.overruns, 2);
    assert_eq!(c.stalls, 1);
    assert_eq!(c.stall_ns_total, 150_000);
    assert_eq!(anchors.len(), 1);
    assert_eq!(anchors[0].from_tick, 11);
    assert_eq!(records[4].2 - records[4].1, 50_000);
    for &(k, _, _, f) in &records {
        assert_eq!(f & flags::OVERRUN != 0, k == 3 || k == 10, "tick {k}");
    }
    // The same under skip-to-latest: tick 11 is skipped.
    let (ran, c, _, _) = run_scripted(StallPolicy::SkipToLatest, 20, script);
    assert_eq!(ran.len(), 19);
    assert!(!ran.iter().any(|r| r.0 == 11));
    assert_eq!((c.overruns, c.skipped, c.accounted()), (2, 1, 20));
}

#[test]
fn stall_at_the_end_never_runs_past_the_run() {
    let script = |k: u64| (1_000, if k == 7 { 10 * T } else { 0 });
    for policy in StallPolicy::ALL {
        let (ran, c, _, _) = run_scripted(policy, 10, script);
        assert_eq!(c.accounted(), 10, "{policy}");
        assert!(ran.iter().all(|r| r.0 < 10), "{policy}");
    }
    let (ran, c, _, _) = run_scripted(StallPolicy::SkipToLatest, 10, script);
    assert_eq!(ran.last().unwrap().0, 9);
    assert_eq!(c.skipped, 1); // tick 8 skipped, tick 9 run: the newest released was beyond the end
}

#[test]
fn stall_events_record_every_length() {
    let clock = LogicalClock::new(0);
    let cfg = ExecConfig::new(T)
        .with_phase_ns(0)
        .with_policy(StallPolicy::ReAnchor);
    let mut exec = Executor::new(&clock, cfg).unwrap();
    exec.start(A, 0, Some(100));
    let lengths = [(10, 120_000), (30, 500_000), (31, 100_000), (80, 2_000_000)];
    while let Some(tick) = exec.next_tick() {
        if let Some(&(_, d)) = lengths.iter().find(|(k, _)| *k == tick.index) {
            clock.delay_next_wake(d);
        }
        exec.finish(&tick);
    }
    let ev: Vec<(u64, u64)> = exec
        .stalls()
        .as_slice()
        .iter()
        .map(|e| (e.tick, e.lateness_ns))
        .collect();
    assert_eq!(
        ev,
        vec![(11, 120_000), (31, 500_000), (32, 100_000), (81, 2_000_000)]
    );
    assert!(exec
        .stalls()
        .as_slice()
        .iter()
        .all(|e| matches!(e.decision, Decision::ReAnchor { .. })));
    let c = exec.counters();
    assert_eq!(c.stall_ns_total, 2_720_000);
    assert_eq!(c.stall_ns_max, 2_000_000);
    // Missed periods are counted explicitly in the wake-up histogram: 1 + 5 + 1 + 20.
    assert_eq!(exec.wake_hist().missed(), 27);
    // The final release: anchor moved by the sum of the stalls.
    assert_eq!(exec.timeline().anchor_ns, A + 2_720_000);
}

#[test]
fn external_anchor_is_followed_and_recorded() {
    let clock = LogicalClock::new(0);
    let cfg = ExecConfig::new(T).with_phase_ns(20_000);
    let mut exec = Executor::new(&clock, cfg).unwrap();
    exec.start(A, 0, Some(10));
    let mut releases = Vec::new();
    while let Some(tick) = exec.next_tick() {
        releases.push(tick.release_ns);
        if tick.index == 4 {
            exec.set_anchor(A + 33_000); // the plant re-anchored by 33 us
        }
        exec.finish(&tick);
    }
    assert_eq!(releases[4], A + 20_000 + 4 * T);
    assert_eq!(releases[5], A + 33_000 + 20_000 + 5 * T);
    assert_eq!(exec.counters().external_anchor_changes, 1);
    assert_eq!(exec.anchor_changes().as_slice()[0].from_tick, 5);
    assert_eq!(
        exec.anchor_changes().as_slice()[0].cause,
        AnchorCause::External
    );
}

#[test]
fn spin_wait_on_a_logical_clock_is_a_sleep() {
    use rt_core::exec::executor::WaitStrategy;
    let clock = LogicalClock::new(0);
    let cfg = ExecConfig::new(T).with_wait(WaitStrategy::SleepThenSpin { margin_ns: 20_000 });
    let mut exec = Executor::new(&clock, cfg).unwrap();
    exec.start(A, 0, Some(3));
    exec.run(|t, _| assert_eq!(t.wake_ns, t.release_ns));
    assert_eq!(exec.counters().ran, 3);
    // A margin over the bound is refused.
    let bad = ExecConfig::new(T).with_wait(WaitStrategy::SleepThenSpin { margin_ns: 60_000 });
    assert!(Executor::new(&clock, bad).is_err());
}

#[test]
fn an_overrun_made_by_the_time_a_peer_held_the_cpu_is_the_peers() {
    use rt_core::exec::executor::TickOutcome;
    let clock = LogicalClock::new(0);
    let cfg = ExecConfig::new(T).with_phase_ns(0);
    let mut exec = Executor::new(&clock, cfg).unwrap();
    exec.start(A, 0, Some(6));
    let mut outcomes = Vec::new();
    while let Some(tick) = exec.next_tick() {
        // (body, time the peer held the CPU inside it). Tick 1 ends 20 us past the next release, 30 us of it
        // the peer's; tick 2 (it starts 20 us late) ends 40 us past, of which only 30 us the peer's; tick 4
        // overruns with no peer.
        let (body, held) = match tick.index {
            1 => (T + 20_000, 30_000),
            2 => (T + 20_000, 30_000),
            4 => (T + 5_000, 0),
            _ => (10_000, 5_000),
        };
        clock.advance(body);
        outcomes.push(exec.finish_after_peer(&tick, held));
    }
    assert_eq!(
        outcomes,
        [
            TickOutcome::OnTime,
            TickOutcome::PeerOverrun,
            TickOutcome::Overrun,
            TickOutcome::OnTime,
            TickOutcome::Overrun,
            TickOutcome::OnTime,
        ]
    );
    let c = exec.counters();
    assert_eq!((c.overruns, c.peer_overruns), (2, 1));
    assert_eq!(exec.miss_run(), 0);
}
