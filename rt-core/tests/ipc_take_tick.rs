//! The lookup of the sample of a given tick over a real channel: found, missing, older, newer, and the
//! bounded wait.

mod ipc_common;

use ipc_common::run_id;
use rt_core::contract::channels::Channel;
use rt_core::contract::payloads::CommandsV2;
use rt_core::ipc::{Publisher, Role, RunNode, TickSubscriber, WaitPolicy};

fn cmd(tick: u64) -> CommandsV2 {
    CommandsV2 {
        tick,
        ka: tick as f64 * 0.01,
        ..Default::default()
    }
}

fn pair(node: &RunNode) -> (Publisher<CommandsV2>, TickSubscriber<CommandsV2>) {
    let sub = node
        .tick_subscriber::<CommandsV2>(Channel::Commands)
        .unwrap();
    let publisher = node.publisher::<CommandsV2>(Channel::Commands).unwrap();
    (publisher, sub)
}

#[test]
fn finds_the_tick_and_reports_older_and_newer() {
    let run = run_id("take-tick");
    let node = RunNode::open(&run, Role::Tool).unwrap();
    let (mut p, mut s) = pair(&node);
    for k in 1..=3 {
        p.send(&cmd(k)).unwrap();
    }
    let l = s.take_tick(2).unwrap();
    assert_eq!(l.found.map(|c| (c.tick, c.ka)), Some((2, 0.02)));
    assert_eq!(l.newest_older.map(|c| c.tick), Some(1));
    assert_eq!(l.older_dropped, 1);
    assert_eq!(l.newest_newer_tick, Some(3));
    assert!(l.newer_seen());
    // Tick 3 was drained by the first lookup and kept for this one.
    let l = s.take_tick(3).unwrap();
    assert_eq!(l.found.map(|c| c.tick), Some(3));
    assert!(!l.newer_seen());
    assert_eq!(s.received(), 3);
}

#[test]
fn a_missing_tick_then_a_late_older_one() {
    let run = run_id("missing-tick");
    let node = RunNode::open(&run, Role::Tool).unwrap();
    let (mut p, mut s) = pair(&node);
    p.send(&cmd(1)).unwrap();
    p.send(&cmd(2)).unwrap();
    assert!(s.take_tick(2).unwrap().is_found());
    // u_3 never comes; u_5 does: tick 4 is missing, a newer one exists.
    p.send(&cmd(5)).unwrap();
    let l = s.take_tick(4).unwrap();
    assert_eq!(l.found, None);
    assert_eq!(l.newest_older, None);
    assert_eq!(l.newest_newer_tick, Some(5));
    // u_4 arrives late, after u_5; at tick 6 both are older: the newest of them is what a hold wants.
    p.send(&cmd(4)).unwrap();
    let l = s.take_tick(6).unwrap();
    assert_eq!(l.found, None);
    assert_eq!(l.newest_older.map(|c| c.tick), Some(5));
    assert_eq!(l.older_dropped, 2);
    assert!(!l.newer_seen());
    // The sequence received was 1, 2, 5, 4: ticks 3 and 4 missing at the time 5 arrived.
    assert_eq!(s.tick_gaps(), 2);
}

#[test]
fn a_queue_overrun_loses_the_oldest_only() {
    let run = run_id("overrun");
    let node = RunNode::open(&run, Role::Tool).unwrap();
    let (mut p, mut s) = pair(&node);
    let queue = Channel::Commands.spec().subscriber_buffer as u64;
    for k in 0..10 {
        p.send(&cmd(k)).unwrap();
    }
    // The queue kept the newest `queue` samples; older ones were overwritten in shared memory.
    let l = s.take_tick(10 - queue).unwrap();
    assert!(l.is_found());
    assert_eq!(l.older_dropped, 0);
    assert_eq!(s.received(), queue);
    assert_eq!(s.tick_gaps(), 0, "nothing received before the first sample");
    assert_eq!(s.take_newest().unwrap().map(|c| c.tick), Some(9));
    assert_eq!(s.take_newest().unwrap(), None);
}

#[test]
fn wait_tick_is_bounded_and_finds_what_comes() {
    let run = run_id("wait-tick");
    let node = RunNode::open(&run, Role::Tool).unwrap();
    let (mut p, mut s) = pair(&node);
    // Nothing there: the wait ends at its timeout with nothing found.
    let (l, waited_ns) = s
        .wait_tick(7, &WaitPolicy::spin_then_sleep(100_000, 50_000, 2_000_000))
        .unwrap();
    assert!(!l.is_found());
    assert!(waited_ns >= 2_000_000);
    // Already there: found at the first poll.
    p.send(&cmd(6)).unwrap();
    p.send(&cmd(7)).unwrap();
    let (l, _) = s
        .wait_tick(7, &WaitPolicy::sleeping(10_000, 1_000_000_000))
        .unwrap();
    assert_eq!(l.found.map(|c| c.tick), Some(7));
    assert_eq!(l.newest_older.map(|c| c.tick), Some(6));
}

#[test]
fn newest_available_tick_consumes_nothing() {
    let run = run_id("peek-tick");
    let node = RunNode::open(&run, Role::Tool).unwrap();
    let (mut p, mut s) = pair(&node);
    assert_eq!(s.newest_available_tick().unwrap(), None);
    p.send(&cmd(3)).unwrap();
    p.send(&cmd(4)).unwrap();
    assert_eq!(s.newest_available_tick().unwrap(), Some(4));
    assert_eq!(s.take_tick(3).unwrap().found.map(|c| c.tick), Some(3));
    assert_eq!(s.take_tick(4).unwrap().found.map(|c| c.tick), Some(4));
}
