//! `eha doctor`'s measurement: a bare `clock_nanosleep` loop (cyclictest's method) measures the wake-up
//! latency for `--duration` at `--period`, on the last CPU, at SCHED_FIFO [`MEASURE_PRIORITY`] when that is
//! permitted (the report says which policy it got), and its verdict. The loop sleeps between wake-ups:
//! nothing spins at SCHED_FIFO.

use latency::{LatencyHist, Summary};
use rt_core::os::{self, RtReport, RtRequest, Verdict};
use rt_core::units::Ns;
use serde::Serialize;

use super::{item, Item};

/// SCHED_FIFO priority of the measured loop: cyclictest's customary 80, below the kernel's own priority-99
/// threads (migration, watchdog) and above the interrupt threads of PREEMPT_RT (50).
const MEASURE_PRIORITY: u8 = 80;
/// Top of the latency histogram: host stalls on a VM reach tens of milliseconds; a second is far beyond.
pub(super) const HIST_HIGHEST_NS: u64 = 1_000_000_000;
/// Stack prefaulted in the measuring thread (its stack is [`MEASURE_STACK_BYTES`]).
const MEASURE_PREFAULT_STACK_BYTES: usize = 128 * 1024;
/// Stack of the doctor's threads (the measuring one and the throwaway ones that try a right).
pub(super) const MEASURE_STACK_BYTES: usize = 1 << 20;
/// Latency verdict: `ok` when p99 <= 50 us, p99.9 <= 100 us and at most 1 in 1000 periods missed. At the
/// 10 kHz base rate 100 us is one period: past it a wake-up is a late command (docs/DESIGN.md section 2), and at
/// p99 50 us half of the period is still left for the tick's work. Anything worse is `degraded`; no sample
/// at all is `unavailable`.
const LATENCY_OK_P99_NS: u64 = 50_000;
const LATENCY_OK_P999_NS: u64 = 100_000;
const LATENCY_OK_MISSED_PER_MILLE: u64 = 1;

/// The measured bare loop.
#[derive(Debug, Clone, Serialize)]
pub struct LatencyRun {
    pub period_ns: u64,
    /// Wake-ups measured (missed periods come on top of them, counted in `summary.missed`).
    pub cycles: u64,
    /// From the loop's first clock read to its last wake-up.
    pub elapsed_ns: u64,
    pub cpu: Option<usize>,
    /// The policy the loop ran at, as read back: `SCHED_FIFO 80` or `SCHED_OTHER`.
    pub policy: String,
    pub rt_setup: RtReport,
    pub summary: Summary,
}

/// Runs the bare loop in its own thread, set up as a real-time thread would be (SCHED_FIFO
/// [`MEASURE_PRIORITY`] if permitted, pinned to `cpu`, memory locked if permitted, timer slack 1 ns).
pub(super) fn measure_latency(
    period_ns: u64,
    cycles: u64,
    cpu: Option<usize>,
) -> Result<LatencyRun, String> {
    let req = RtRequest {
        fifo_priority: Some(MEASURE_PRIORITY),
        cpus: cpu.map(|c| vec![c]),
        lock_memory: true,
        prefault_stack_bytes: MEASURE_PREFAULT_STACK_BYTES,
        prefault_heap_bytes: 0,
        timer_slack_ns: Some(1),
    };
    let handle = std::thread::Builder::new()
        .name("eha-doctor-loop".into())
        .stack_size(MEASURE_STACK_BYTES)
        .spawn(move || {
            // Allocated (and prefaulted by LatencyHist::new) before memory is locked and the loop starts.
            let mut hist = LatencyHist::new(HIST_HIGHEST_NS);
            let rt = os::apply_to_current_thread(&req);
            let policy = os::current_thread_sched_text();
            let stats = latency::baseline::bare_loop(period_ns, cycles, &mut hist);
            let locked = rt
                .step("mlockall")
                .is_some_and(|s| s.verdict == Verdict::Ok);
            if locked {
                // SAFETY: munlockall has no memory-safety preconditions.
                unsafe { libc::munlockall() };
            }
            LatencyRun {
                period_ns,
                cycles,
                cpu,
                policy,
                elapsed_ns: stats.elapsed_ns,
                rt_setup: rt,
                summary: hist.summary(),
            }
        })
        .map_err(|e| format!("cannot start the measuring thread: {e}"))?;
    handle
        .join()
        .map_err(|_| "the measuring thread failed".to_string())
}

/// The latency verdict of a summary of `cycles` periods (thresholds at [`LATENCY_OK_P99_NS`]).
pub(super) fn latency_verdict(s: &Summary, cycles: u64) -> (Verdict, Option<String>) {
    if s.count == 0 {
        return (Verdict::Unavailable, Some("no wake-up was measured".into()));
    }
    let missed_ok =
        s.missed.saturating_mul(1000) <= cycles.saturating_mul(LATENCY_OK_MISSED_PER_MILLE);
    let mut over = Vec::new();
    if s.p99_ns > LATENCY_OK_P99_NS {
        over.push(format!("p99 above {}", Ns(LATENCY_OK_P99_NS)));
    }
    if s.p999_ns > LATENCY_OK_P999_NS {
        over.push(format!("p99.9 above {}", Ns(LATENCY_OK_P999_NS)));
    }
    if !missed_ok {
        over.push(format!(
            "more than {LATENCY_OK_MISSED_PER_MILLE} in 1000 periods missed"
        ));
    }
    if over.is_empty() {
        (Verdict::Ok, None)
    } else {
        (Verdict::Degraded, Some(over.join(", ")))
    }
}

pub(super) fn latency_item(run: Result<&LatencyRun, &String>, period_ns: u64, cycles: u64) -> Item {
    match run {
        Err(e) => item("wakeup_latency", Verdict::Unavailable, e.clone(), None),
        Ok(r) => {
            let (verdict, note) = latency_verdict(&r.summary, cycles);
            let cpu = r
                .cpu
                .map_or_else(|| "any CPU".to_string(), |c| format!("CPU {c}"));
            let value = format!(
                "{} ({} periods of {}, {} on {cpu})",
                r.summary.line_us(),
                cycles,
                Ns(period_ns),
                r.policy
            );
            item("wakeup_latency", verdict, value, note)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(p99_us: u64, p999_us: u64, missed: u64, count: u64) -> Summary {
        Summary {
            count,
            missed,
            clamped: 0,
            min_ns: 1_000,
            p50_ns: 2_000,
            p90_ns: 3_000,
            p99_ns: p99_us * 1_000,
            p999_ns: p999_us * 1_000,
            p9999_ns: p999_us * 1_000,
            max_ns: p999_us * 1_000,
            mean_ns: 2_000.0,
        }
    }

    #[test]
    fn latency_thresholds() {
        assert_eq!(
            latency_verdict(&summary(50, 100, 20, 20_000), 20_000).0,
            Verdict::Ok
        );
        assert_eq!(
            latency_verdict(&summary(51, 100, 0, 20_000), 20_000).0,
            Verdict::Degraded
        );
        assert_eq!(
            latency_verdict(&summary(10, 101, 0, 20_000), 20_000).0,
            Verdict::Degraded
        );
        let (v, note) = latency_verdict(&summary(10, 20, 21, 20_000), 20_000);
        assert_eq!(v, Verdict::Degraded);
        assert!(note.unwrap().contains("missed"));
        assert_eq!(
            latency_verdict(&summary(0, 0, 0, 0), 20_000).0,
            Verdict::Unavailable
        );
    }
}
