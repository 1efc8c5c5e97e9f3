//! The executor's running path allocates nothing: a counting global allocator over a run with stalls,
//! overruns and every policy.

use latency::alloc::{thread_allocs, CountingAlloc};
use rt_core::exec::clock::LogicalClock;
use rt_core::exec::executor::{ExecConfig, Executor};
use rt_core::exec::schedule::{RateGroup, StallPolicy};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn running_loop_allocates_nothing() {
    const T: u64 = 100_000;
    for policy in StallPolicy::ALL {
        let clock = LogicalClock::new(0);
        let cfg = ExecConfig::new(T)
            .with_policy(policy)
            .with_group(RateGroup::every(10, 0).unwrap())
            .with_record_capacity(1000)
            .with_event_capacity(8);
        let mut exec = Executor::new(&clock, cfg).unwrap();
        exec.start(0, 0, Some(100_000));
        let before = thread_allocs();
        while let Some(tick) = exec.next_tick() {
            clock.advance(if tick.index % 1000 == 7 {
                250_000
            } else {
                3_000
            });
            if tick.index % 777 == 0 {
                clock.delay_next_wake(450_000);
            }
            exec.finish(&tick);
        }
        let after = thread_allocs();
        assert_eq!(after - before, 0, "{policy}: the loop allocated");
        // The ring overwrote, the event log overflowed: counted, still no allocation.
        assert!(exec.stalls().dropped() > 0);
        assert!(exec.records().overwritten() > 0);
        // Positive control: the counter does count on this thread.
        let v: Vec<u64> = Vec::with_capacity(4);
        assert!(thread_allocs() > after);
        drop(v);
    }
}
