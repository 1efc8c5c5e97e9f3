//! Counting proof (docs/DESIGN.md section 8): recording allocates nothing.
//!
//! This test binary installs the counting allocator; each test counts the allocations of its own
//! thread around one million calls.

use latency::alloc::{count_thread_allocs, counting_active, CountingAlloc};
use latency::baseline::bare_loop;
use latency::record::{CycleRecord, CycleRing, FLAG_OVERRUN};
use latency::LatencyHist;

#[global_allocator]
static A: CountingAlloc = CountingAlloc;

const CALLS: u64 = 1_000_000;

#[test]
fn positive_control_the_counter_counts() {
    assert!(counting_active());
    let (v, n) = count_thread_allocs(|| {
        let mut v = Vec::new();
        for i in 0..1000_u64 {
            v.push(i);
        }
        v
    });
    assert_eq!(v.len(), 1000);
    // A Vec growing to 1000 u64 reallocates at least log2(1000 / 4) times.
    assert!(n >= 8, "counted {n} allocations for a growing Vec");
    let bytes_before = latency::alloc::thread_alloc_bytes();
    let (_, allocs) = count_thread_allocs(|| std::hint::black_box(vec![0_u8; 4096]));
    assert_eq!(allocs, 1);
    assert!(latency::alloc::thread_alloc_bytes() - bytes_before >= 4096);
    assert!(latency::alloc::global_allocs() >= n);
}

#[test]
fn record_allocates_nothing() {
    let mut h = LatencyHist::new(10_000_000);
    let (_, n) = count_thread_allocs(|| {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..CALLS {
            // xorshift: values across the whole range and beyond it (clamped)
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            h.record(x % 20_000_000);
        }
    });
    assert_eq!(n, 0, "LatencyHist::record allocated {n} times");
    assert_eq!(h.count(), CALLS);
    assert!(h.clamped() > 0, "the clamping path was exercised");
}

#[test]
fn add_missed_allocates_nothing() {
    let mut h = LatencyHist::new(1_000_000);
    let (_, n) = count_thread_allocs(|| {
        for _ in 0..CALLS {
            h.add_missed(1);
        }
    });
    assert_eq!(n, 0, "LatencyHist::add_missed allocated {n} times");
    assert_eq!(h.missed(), CALLS);
}

#[test]
fn ring_push_allocates_nothing() {
    let mut ring = CycleRing::with_capacity(4096);
    let (_, n) = count_thread_allocs(|| {
        for t in 0..CALLS {
            ring.push(CycleRecord {
                tick: t,
                release_ns: t * 100_000,
                wake_ns: t * 100_000 + 5_000,
                end_ns: t * 100_000 + 20_000,
                flags: if t % 7 < 1 { FLAG_OVERRUN } else { 0 },
                _pad: 0,
            });
        }
    });
    assert_eq!(n, 0, "CycleRing::push allocated {n} times");
    assert_eq!(ring.len(), 4096);
    assert_eq!(ring.overwritten(), CALLS - 4096);
}

#[test]
fn summary_and_same_config_add_allocate_nothing() {
    let mut a = LatencyHist::new(1_000_000);
    let mut b = LatencyHist::new(1_000_000);
    for v in 0..10_000 {
        a.record(v * 37);
        b.record(v * 11);
    }
    let ((), n) = count_thread_allocs(|| {
        for _ in 0..100 {
            a.add(&b);
            std::hint::black_box(a.summary());
        }
    });
    assert_eq!(n, 0, "add + summary allocated {n} times");
}

#[test]
fn bare_loop_allocates_nothing() {
    let mut h = LatencyHist::new(1_000_000_000);
    let (stats, n) = count_thread_allocs(|| bare_loop(100_000, 50, &mut h));
    assert_eq!(n, 0, "bare_loop allocated {n} times");
    assert_eq!(stats.cycles_run, 50);
}
