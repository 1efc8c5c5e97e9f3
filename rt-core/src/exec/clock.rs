//! The clock abstraction: the same loop code runs on the monotonic clock (real time) and on a logical clock
//! advanced by the program (lockstep, in-process and tests).
//!
//! Only CLOCK_MONOTONIC is read for timing (docs/DESIGN.md section 1): a step of the wall clock cannot matter.

use std::cell::Cell;

/// A source of time in integer nanoseconds, and a way to wait for an absolute instant.
pub trait Clock {
    /// The current time, ns.
    fn now_ns(&self) -> u64;
    /// Returns at or after `t_ns` (absolute). Returns at once if `t_ns` is in the past.
    fn sleep_until_ns(&self, t_ns: u64);
    /// True when busy-waiting on this clock makes sense (a real clock). A logical clock never advances by
    /// itself, so spinning on it would never end: the executor sleeps instead.
    fn is_real(&self) -> bool;
}

impl<C: Clock + ?Sized> Clock for &C {
    fn now_ns(&self) -> u64 {
        (**self).now_ns()
    }
    fn sleep_until_ns(&self, t_ns: u64) {
        (**self).sleep_until_ns(t_ns)
    }
    fn is_real(&self) -> bool {
        (**self).is_real()
    }
}

/// CLOCK_MONOTONIC, waited on with `clock_nanosleep(TIMER_ABSTIME)` (EINTR retried). The same two calls as
/// the bare baseline loop of the `latency` crate, so the executor and the baseline share their syscalls.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    #[inline]
    fn now_ns(&self) -> u64 {
        latency::baseline::monotonic_now_ns()
    }
    #[inline]
    fn sleep_until_ns(&self, t_ns: u64) {
        latency::baseline::sleep_until_ns(t_ns)
    }
    fn is_real(&self) -> bool {
        true
    }
}

/// A logical clock: time moves only when the program moves it.
///
/// `sleep_until_ns(t)` sets the time to `t` (if later), plus a one-shot delay armed by [`delay_next_wake`]
/// (a host stall, injected); [`advance`] moves time forward from inside a tick (execution time, an overrun).
/// Interior mutability (`Cell`) lets a test body hold `&LogicalClock` while the executor holds another.
///
/// [`delay_next_wake`]: LogicalClock::delay_next_wake
/// [`advance`]: LogicalClock::advance
#[derive(Debug, Default)]
pub struct LogicalClock {
    now: Cell<u64>,
    next_wake_delay: Cell<u64>,
}

impl LogicalClock {
    /// A logical clock reading `start_ns`.
    pub fn new(start_ns: u64) -> Self {
        LogicalClock {
            now: Cell::new(start_ns),
            next_wake_delay: Cell::new(0),
        }
    }
    /// Moves time forward by `ns` (the time a tick's body takes).
    pub fn advance(&self, ns: u64) {
        self.now.set(self.now.get() + ns);
    }
    /// Sets the time, which may not go backwards (a monotonic clock).
    pub fn set(&self, t_ns: u64) {
        self.now.set(self.now.get().max(t_ns));
    }
    /// The next sleep wakes `ns` after its target: an injected wake-up latency or host stall.
    pub fn delay_next_wake(&self, ns: u64) {
        self.next_wake_delay.set(self.next_wake_delay.get() + ns);
    }
}

impl Clock for LogicalClock {
    fn now_ns(&self) -> u64 {
        self.now.get()
    }
    fn sleep_until_ns(&self, t_ns: u64) {
        let delay = self.next_wake_delay.replace(0);
        self.now.set(self.now.get().max(t_ns) + delay);
    }
    fn is_real(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logical_clock_moves_only_when_told() {
        let c = LogicalClock::new(1_000);
        assert_eq!(c.now_ns(), 1_000);
        c.sleep_until_ns(5_000);
        assert_eq!(c.now_ns(), 5_000);
        c.sleep_until_ns(4_000); // in the past: returns at once
        assert_eq!(c.now_ns(), 5_000);
        c.advance(250);
        assert_eq!(c.now_ns(), 5_250);
        c.delay_next_wake(30);
        c.sleep_until_ns(6_000);
        assert_eq!(c.now_ns(), 6_030);
        c.sleep_until_ns(7_000); // the delay was one-shot
        assert_eq!(c.now_ns(), 7_000);
        c.set(1); // never backwards
        assert_eq!(c.now_ns(), 7_000);
    }

    #[test]
    fn monotonic_clock_is_monotonic_and_sleeps_to_target() {
        let c = MonotonicClock;
        let t0 = c.now_ns();
        let target = t0 + 200_000;
        c.sleep_until_ns(target);
        let t1 = c.now_ns();
        assert!(t1 >= target, "woke before the target: {t1} < {target}");
    }
}
