//! The executor on CLOCK_MONOTONIC: a short smoke run per policy that asserts only what holds whatever the
//! host does (it may stall us at any time): every tick accounted for, releases where the arithmetic puts them
//! (start + k*T, or the recorded anchor + k*T after re-anchors), and a forced overrun counted.

use rt_core::exec::clock::{Clock, MonotonicClock};
use rt_core::exec::events::AnchorCause;
use rt_core::exec::executor::{flags, ExecConfig, Executor};
use rt_core::exec::schedule::StallPolicy;

const T: u64 = 100_000;
const N: u64 = 2_000;
/// From this tick on, the first tick that starts before its successor's release sleeps 3.5 periods: an
/// overrun and a stall on any host. (Not tick 700 itself: a host stall can make the executor skip or catch up
/// over it, or wake it more than a period late, and a tick that starts after the next release is a stall, not
/// an overrun.)
const SLOW_TICK: u64 = 700;

fn smoke(policy: StallPolicy) {
    let cfg = ExecConfig::new(T)
        .with_phase_ns(0)
        .with_policy(policy)
        .with_record_capacity(N as usize);
    let mut exec = Executor::new(MonotonicClock, cfg).unwrap();
    let start = MonotonicClock.now_ns() + 1_000_000;
    exec.start(start, 0, Some(N));
    let mut slowed = false;
    while let Some(tick) = exec.next_tick() {
        if tick.index >= SLOW_TICK && !slowed && tick.wake_ns <= tick.release_ns + T {
            slowed = true;
            std::thread::sleep(std::time::Duration::from_nanos(3 * T + T / 2));
        }
        exec.finish(&tick);
    }
    let c = *exec.counters();
    assert_eq!(c.accounted(), N, "{policy}: {c:?}");
    assert!(c.overruns >= 1, "{policy}: the slow tick is an overrun");
    assert!(
        c.stalls >= 1,
        "{policy}: the slow tick's successor woke >= 1 period late"
    );
    assert_eq!(
        c.stalls as usize,
        exec.stalls().len() + exec.stalls().dropped() as usize
    );
    assert!(
        c.stall_ns_total >= 2 * T + T / 2 - T,
        "{policy}: stall length recorded"
    );
    let changes = exec.anchor_changes().as_slice();
    match policy {
        StallPolicy::ReAnchor => {
            assert_eq!(c.reanchors as usize, changes.len());
            assert!(changes.iter().all(|a| a.cause == AnchorCause::ReAnchor));
        }
        _ => assert!(
            changes.is_empty(),
            "{policy}: only re-anchor moves the anchor"
        ),
    }
    let ticks_recorded = exec.records().len() as u64;
    assert_eq!(ticks_recorded, c.ran + c.caught_up);
    let mut prev_tick = None;
    for r in exec.records().iter() {
        // The anchor in force when tick r.tick began to wait: the last change before it (a re-anchored
        // tick keeps the release it waited for; the change applies from the next one on).
        let anchor = changes
            .iter()
            .rev()
            .find(|a| {
                a.from_tick < r.tick || (a.from_tick == r.tick && r.flags & flags::REANCHORED == 0)
            })
            .map_or(start, |a| a.new_anchor_ns);
        assert_eq!(
            r.release_ns,
            anchor + r.tick * T,
            "{policy}: tick {}",
            r.tick
        );
        if r.flags & flags::CAUGHT_UP == 0 {
            assert!(
                r.wake_ns >= r.release_ns,
                "{policy}: woke before its release"
            );
        }
        assert!(r.end_ns >= r.wake_ns);
        if let Some(p) = prev_tick {
            assert!(r.tick > p, "ticks in order");
        }
        prev_tick = Some(r.tick);
    }
    for a in changes {
        let rec = exec
            .records()
            .iter()
            .find(|r| r.tick == a.from_tick)
            .unwrap();
        assert_eq!(
            a.new_anchor_ns - a.old_anchor_ns,
            rec.wake_ns - rec.release_ns,
            "the lateness is added to the anchor exactly"
        );
    }
}

#[test]
fn real_clock_catch_up() {
    smoke(StallPolicy::CatchUp);
}

#[test]
fn real_clock_skip_to_latest() {
    smoke(StallPolicy::SkipToLatest);
}

#[test]
fn real_clock_re_anchor() {
    smoke(StallPolicy::ReAnchor);
}
