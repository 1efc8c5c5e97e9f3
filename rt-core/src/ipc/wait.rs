//! Bounded waiting for a sample: spin for a while, then sleep in short relative steps, give up at a timeout.
//! Every wait here ends; none spins without bound. The spin phase is for normal-priority loops with a CPU of
//! their own (lockstep, the IPC benchmark): a process at SCHED_FIFO must use a policy without spin, or it
//! starves whatever shares its CPU (docs/DESIGN.md section 2).

use latency::baseline::{monotonic_now_ns, sleep_until_ns};

/// How [`super::TickSubscriber::wait_tick`] waits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WaitPolicy {
    /// Poll without sleeping for this long first, ns (0: no spin).
    pub spin_ns: u64,
    /// Then sleep this long between polls, ns (at least 1 us).
    pub sleep_step_ns: u64,
    /// Give up after this long in all, ns.
    pub timeout_ns: u64,
}

impl WaitPolicy {
    /// Sleep in steps of `step_ns` between polls for at most `timeout_ns`: a wait that need not be prompt
    /// (a process waiting for the supervisor's start, `process::wait_for_start`).
    pub const fn sleeping(step_ns: u64, timeout_ns: u64) -> WaitPolicy {
        WaitPolicy {
            spin_ns: 0,
            sleep_step_ns: step_ns,
            timeout_ns,
        }
    }

    /// Spin for `spin_ns`, then sleep in steps of `step_ns`, for at most `timeout_ns`: lockstep at normal
    /// priority, one process per CPU.
    pub const fn spin_then_sleep(spin_ns: u64, step_ns: u64, timeout_ns: u64) -> WaitPolicy {
        WaitPolicy {
            spin_ns,
            sleep_step_ns: step_ns,
            timeout_ns,
        }
    }
}

/// Calls `poll` until it returns `Some`, following `policy`. Returns the value (or `None` at the timeout)
/// and the time waited, ns. `poll` is called at least once.
pub fn wait_with<R>(policy: &WaitPolicy, mut poll: impl FnMut() -> Option<R>) -> (Option<R>, u64) {
    let start = monotonic_now_ns();
    let step = policy.sleep_step_ns.max(1_000);
    loop {
        if let Some(r) = poll() {
            return (Some(r), monotonic_now_ns().saturating_sub(start));
        }
        let now = monotonic_now_ns();
        let waited = now.saturating_sub(start);
        if waited >= policy.timeout_ns {
            return (None, waited);
        }
        if waited >= policy.spin_ns {
            let remaining = policy.timeout_ns - waited;
            sleep_until_ns(now + step.min(remaining));
        } else {
            std::hint::spin_loop();
        }
    }
}

/// Polls `check` every 100 us (sleeping in between) until it says done or `timeout_ns` passed. Returns the
/// last value `check` produced and the time waited. For start-up handshakes.
pub(crate) fn poll_until<V>(timeout_ns: u64, mut check: impl FnMut() -> (bool, V)) -> (V, u64) {
    const STEP_NS: u64 = 100_000;
    let start = monotonic_now_ns();
    loop {
        let (done, v) = check();
        let waited = monotonic_now_ns().saturating_sub(start);
        if done || waited >= timeout_ns {
            return (v, waited);
        }
        sleep_until_ns(monotonic_now_ns() + STEP_NS.min(timeout_ns - waited));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn returns_the_first_value_found() {
        let mut calls = 0;
        let (v, _) = wait_with(
            &WaitPolicy::spin_then_sleep(0, 1_000, 1_000_000_000),
            || {
                calls += 1;
                (calls == 3).then_some(calls)
            },
        );
        assert_eq!(v, Some(3));
    }

    #[test]
    fn gives_up_at_the_timeout_and_polls_at_least_once() {
        let mut calls = 0;
        let (v, waited) = wait_with(&WaitPolicy::sleeping(50_000, 0), || {
            calls += 1;
            None::<()>
        });
        assert_eq!((v, calls), (None, 1));
        assert!(waited < 1_000_000_000);
        let (v, waited) = wait_with(
            &WaitPolicy::spin_then_sleep(100_000, 100_000, 2_000_000),
            || None::<()>,
        );
        assert_eq!(v, None);
        assert!(
            waited >= 2_000_000,
            "waited {waited} ns, less than the timeout"
        );
    }

    #[test]
    fn poll_until_reports_the_last_value() {
        let mut n = 0;
        let (v, _) = poll_until(1_000_000_000, || {
            n += 1;
            (n >= 2, n)
        });
        assert_eq!(v, 2);
        let (v, waited) = poll_until(1_000_000, || (false, 7));
        assert_eq!(v, 7);
        assert!(waited >= 1_000_000);
    }
}
