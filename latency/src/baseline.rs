//! The bare timer loop (cyclictest's method) and the two clock calls it shares with the
//! executor's monotonic clock, so both loops measure through the same syscalls (docs/DESIGN.md
//! section 8: the executor's wake-up latency is judged against this loop, in the same run).
//!
//! Unlike cyclictest, periods skipped because the loop woke after the next release are counted
//! (`missed`) instead of silently dropped.

use crate::hist::LatencyHist;

const NS_PER_S: u64 = 1_000_000_000;

/// CLOCK_MONOTONIC now, in nanoseconds.
pub fn monotonic_now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux, so the
    // call cannot fail and leaves `ts` set.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * NS_PER_S + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reads at least `t_ns`: `clock_nanosleep(CLOCK_MONOTONIC,
/// TIMER_ABSTIME)`, retried on EINTR. Returns at once when `t_ns` has passed.
pub fn sleep_until_ns(t_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (t_ns / NS_PER_S) as libc::time_t,
        tv_nsec: (t_ns % NS_PER_S) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec with tv_nsec < 1e9; the remainder pointer may be null
        // with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        // clock_nanosleep returns the error number itself (0 on success), not -1 and errno.
        if rc != libc::EINTR {
            return;
        }
    }
}

/// What one [`bare_loop`] run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BareLoopStats {
    /// Cycles executed (each recorded one latency sample).
    pub cycles_run: u64,
    /// Releases skipped because the loop woke at or after them.
    pub missed: u64,
    /// From the first clock read to the last wake-up.
    pub elapsed_ns: u64,
}

/// Runs `cycles` cycles of cyclictest's measurement loop at `period_ns` and records each wake-up
/// latency (wake - release, in ns) into `hist`; skipped releases go to `hist.add_missed`.
///
/// Allocates nothing. For every run, `elapsed_ns` lies in
/// `[(cycles_run + missed) * period_ns, (cycles_run + missed + 1) * period_ns)`. A zero period
/// is treated as 1 ns.
pub fn bare_loop(period_ns: u64, cycles: u64, hist: &mut LatencyHist) -> BareLoopStats {
    let period = period_ns.max(1);
    let start = monotonic_now_ns();
    let mut next = start + period;
    let mut now = start;
    let mut missed = 0;
    for _ in 0..cycles {
        sleep_until_ns(next);
        now = monotonic_now_ns();
        hist.record(now.saturating_sub(next));
        next += period;
        let mut skipped = 0;
        while next <= now {
            next += period;
            skipped += 1;
        }
        hist.add_missed(skipped);
        missed += skipped;
    }
    BareLoopStats {
        cycles_run: cycles,
        missed,
        elapsed_ns: now - start,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_does_not_go_back() {
        let a = monotonic_now_ns();
        let b = monotonic_now_ns();
        assert!(b >= a);
    }

    #[test]
    fn sleep_until_returns_no_earlier_than_the_target() {
        let target = monotonic_now_ns() + 200_000;
        sleep_until_ns(target);
        assert!(monotonic_now_ns() >= target);
    }

    #[test]
    fn sleep_until_a_past_time_returns() {
        sleep_until_ns(0);
        sleep_until_ns(monotonic_now_ns());
    }
}
