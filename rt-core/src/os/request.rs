//! What a real-time thread asks of the OS ([`RtRequest`]) and the check of a request before anything is
//! applied ([`validate`]).

use serde::Serialize;

use super::cpu_list::format_cpu_list;
use super::probe::available_cpus;

/// Lowest SCHED_FIFO priority on Linux.
pub const FIFO_PRIORITY_MIN: u8 = 1;
/// Highest SCHED_FIFO priority on Linux.
pub const FIFO_PRIORITY_MAX: u8 = 99;

/// What a real-time thread asks of the OS. `Default` asks for nothing.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RtRequest {
    /// SCHED_FIFO at this priority (1..=99); `None` leaves the scheduling policy alone.
    pub fifo_priority: Option<u8>,
    /// Pin the calling thread to these CPUs; `None` leaves the affinity alone.
    pub cpus: Option<Vec<usize>>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`: the whole process, not just this thread.
    pub lock_memory: bool,
    /// Touch this many bytes of the calling thread's stack (0: skip).
    pub prefault_stack_bytes: usize,
    /// Allocate, touch and free this many bytes of heap so that the allocator keeps them (0: skip).
    pub prefault_heap_bytes: usize,
    /// Timer slack of the calling thread in nanoseconds (1 is the least; 0 would mean "reset to default").
    pub timer_slack_ns: Option<u64>,
}

/// Why a request cannot be applied as written: the message names the value and the valid range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RtSetupError {
    #[error("priority {0} is out of range (SCHED_FIFO priorities are 1..=99)")]
    PriorityOutOfRange(u8),
    #[error("empty CPU list (name at least one of the available CPUs {available})")]
    EmptyCpuList { available: String },
    #[error("CPU {cpu} does not exist or is not available to this process (available CPUs: {available})")]
    CpuUnavailable { cpu: usize, available: String },
    #[error("cannot read this machine's CPUs: {0}")]
    CpuTopology(String),
    #[error("timer slack 0ns is not allowed: the kernel reads 0 as 'reset to the default' (valid 1ns..=1s)")]
    ZeroTimerSlack,
    #[error("timer slack {0}ns is out of range (valid 1ns..=1s)")]
    TimerSlackOutOfRange(u64),
}

/// Largest timer slack [`validate`] accepts.
pub const TIMER_SLACK_MAX_NS: u64 = 1_000_000_000;

/// Checks a request before anything is applied: priority in 1..=99, every CPU online and in the process's
/// allowed set, timer slack in 1ns..=1s. Permissions are not checked here: they are tried by
/// [`apply_to_current_thread`], which reports what it got.
pub fn validate(req: &RtRequest) -> Result<(), RtSetupError> {
    if let Some(p) = req.fifo_priority {
        if !(FIFO_PRIORITY_MIN..=FIFO_PRIORITY_MAX).contains(&p) {
            return Err(RtSetupError::PriorityOutOfRange(p));
        }
    }
    if let Some(cpus) = &req.cpus {
        let available = available_cpus().map_err(|e| RtSetupError::CpuTopology(e.to_string()))?;
        let available_text = format_cpu_list(&available);
        if cpus.is_empty() {
            return Err(RtSetupError::EmptyCpuList {
                available: available_text,
            });
        }
        if let Some(&cpu) = cpus.iter().find(|c| !available.contains(c)) {
            return Err(RtSetupError::CpuUnavailable {
                cpu,
                available: available_text,
            });
        }
    }
    match req.timer_slack_ns {
        Some(0) => return Err(RtSetupError::ZeroTimerSlack),
        Some(ns) if ns > TIMER_SLACK_MAX_NS => return Err(RtSetupError::TimerSlackOutOfRange(ns)),
        _ => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn priority_out_of_range_is_refused_with_the_range() {
        for p in [0u8, 100, 150, 255] {
            let req = RtRequest {
                fifo_priority: Some(p),
                ..RtRequest::default()
            };
            let err = validate(&req).unwrap_err();
            assert_eq!(err, RtSetupError::PriorityOutOfRange(p));
            let msg = err.to_string();
            assert!(
                msg.contains(&p.to_string()) && msg.contains("1..=99"),
                "{msg}"
            );
        }
        for p in [1u8, 50, 99] {
            let req = RtRequest {
                fifo_priority: Some(p),
                ..RtRequest::default()
            };
            assert_eq!(validate(&req), Ok(()));
        }
    }

    #[test]
    fn cpu_that_does_not_exist_is_refused_naming_the_available_ones() {
        let available = available_cpus().unwrap();
        let missing = available.iter().max().unwrap() + 1;
        let req = RtRequest {
            cpus: Some(vec![available[0], missing]),
            ..RtRequest::default()
        };
        let err = validate(&req).unwrap_err();
        assert_eq!(
            err,
            RtSetupError::CpuUnavailable {
                cpu: missing,
                available: format_cpu_list(&available)
            }
        );
        assert!(
            err.to_string().contains(&format!("CPU {missing} ")),
            "{err}"
        );

        let empty = RtRequest {
            cpus: Some(vec![]),
            ..RtRequest::default()
        };
        assert!(matches!(
            validate(&empty),
            Err(RtSetupError::EmptyCpuList { .. })
        ));

        let ok = RtRequest {
            cpus: Some(available.clone()),
            ..RtRequest::default()
        };
        assert_eq!(validate(&ok), Ok(()));
    }

    #[test]
    fn timer_slack_zero_and_huge_are_refused() {
        let zero = RtRequest {
            timer_slack_ns: Some(0),
            ..RtRequest::default()
        };
        assert_eq!(validate(&zero), Err(RtSetupError::ZeroTimerSlack));
        let huge = RtRequest {
            timer_slack_ns: Some(TIMER_SLACK_MAX_NS + 1),
            ..RtRequest::default()
        };
        assert_eq!(
            validate(&huge),
            Err(RtSetupError::TimerSlackOutOfRange(TIMER_SLACK_MAX_NS + 1))
        );
    }
}
