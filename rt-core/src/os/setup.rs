//! The steps of the real-time setup of a thread ([`apply_to_current_thread`]), each applied and then verified
//! by reading the state back (the order and the reasons for it are in the [module doc](super)).

use super::cpu_list::format_cpu_list;
use super::probe::{
    current_thread_sched, current_thread_sched_text, current_timer_slack_ns, euid, has_capability,
    is_realtime_thread, page_size, soft_rlimit, stack_room_bytes, status_kb, thread_allowed_cpus,
    thread_minor_faults,
};
use super::report::{RtReport, RtStep, Verdict};
use super::request::{RtRequest, FIFO_PRIORITY_MAX, FIFO_PRIORITY_MIN, TIMER_SLACK_MAX_NS};

/// Stack kept untouched below the prefaulted part, so that prefaulting can never overflow the stack.
const STACK_SAFETY_MARGIN_BYTES: usize = 64 * 1024;
/// Size of one recursion frame of the stack prefault.
const STACK_CHUNK_BYTES: usize = 16 * 1024;
/// Capability bit numbers (linux/capability.h).
const CAP_IPC_LOCK: u32 = 14;
const CAP_SYS_NICE: u32 = 23;

/// Applies the requested steps to the calling thread (and, for `mlockall`, to the process), reading each back.
/// Never fails: what could not be done is in the report, with its warning.
pub fn apply_to_current_thread(req: &RtRequest) -> RtReport {
    let mut steps = Vec::new();
    if let Some(cpus) = &req.cpus {
        steps.push(step_affinity(cpus));
    }
    if req.lock_memory {
        steps.push(step_mlockall());
    }
    if req.prefault_stack_bytes > 0 {
        steps.push(step_stack_prefault(req.prefault_stack_bytes));
    }
    if req.prefault_heap_bytes > 0 {
        steps.push(step_heap_prefault(req.prefault_heap_bytes));
    }
    if let Some(p) = req.fifo_priority {
        steps.push(step_fifo(p));
    }
    if let Some(ns) = req.timer_slack_ns {
        steps.push(step_timer_slack(ns));
    }
    RtReport { steps }
}

fn step_affinity(cpus: &[usize]) -> RtStep {
    let mut wanted = cpus.to_vec();
    wanted.sort_unstable();
    wanted.dedup();
    let requested = format_cpu_list(&wanted);
    let in_effect_now = || {
        thread_allowed_cpus()
            .map(|c| format_cpu_list(&c))
            .unwrap_or_else(|e| format!("unknown ({e})"))
    };
    let unavailable = |note: String| RtStep {
        name: "affinity",
        requested: requested.clone(),
        in_effect: in_effect_now(),
        verdict: Verdict::Unavailable,
        note: Some(note),
    };
    if wanted.is_empty() {
        return unavailable("empty CPU list".to_string());
    }
    if let Some(cpu) = wanted.iter().find(|&&c| c >= libc::CPU_SETSIZE as usize) {
        return unavailable(format!(
            "CPU {cpu} is beyond CPU_SETSIZE {}",
            libc::CPU_SETSIZE
        ));
    }
    // SAFETY: cpu_set_t is plain data; zeroed is the empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &cpu in &wanted {
        // SAFETY: cpu < CPU_SETSIZE, checked above.
        unsafe { libc::CPU_SET(cpu, &mut set) };
    }
    // SAFETY: the pointer and size describe `set`; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    let set_error = (rc != 0).then(std::io::Error::last_os_error);
    let readback = thread_allowed_cpus();
    let (in_effect, verdict, note) = match (&set_error, readback) {
        (_, Err(e)) => (
            format!("unknown ({e})"),
            Verdict::Unavailable,
            Some("cannot read the affinity back".to_string()),
        ),
        (Some(e), Ok(now)) => (
            format_cpu_list(&now),
            Verdict::Unavailable,
            Some(format!(
                "sched_setaffinity: {e} (CPUs outside the cgroup's cpuset or offline are refused)"
            )),
        ),
        (None, Ok(now)) if now == wanted => (format_cpu_list(&now), Verdict::Ok, None),
        (None, Ok(now)) if !now.is_empty() && now.iter().all(|c| wanted.contains(c)) => (
            format_cpu_list(&now),
            Verdict::Degraded,
            Some("the kernel kept only part of the set (cpuset)".to_string()),
        ),
        (None, Ok(now)) => (
            format_cpu_list(&now),
            Verdict::Unavailable,
            Some("the affinity read back is not the one set".to_string()),
        ),
    };
    RtStep {
        name: "affinity",
        requested,
        in_effect,
        verdict,
        note,
    }
}

// ---------------------------------------------------------------------------------------------------------
// Permissions and limits, for the notes

fn limit_text(v: Option<u64>) -> String {
    v.map_or_else(|| "unlimited".to_string(), |n| n.to_string())
}

// ---------------------------------------------------------------------------------------------------------
// SCHED_FIFO

fn set_fifo(priority: u8) -> Result<(), i32> {
    use thread_priority::{
        set_thread_priority_and_policy, thread_native_id, Error, RealtimeThreadSchedulePolicy,
        ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
    };
    let value = ThreadPriorityValue::try_from(priority).map_err(|_| libc::EINVAL)?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| match e {
        Error::OS(errno) => errno,
        _ => libc::EINVAL,
    })
}

/// Why SCHED_FIFO was refused, from what the process can see.
fn fifo_refusal_reason(errno: i32) -> String {
    let err = std::io::Error::from_raw_os_error(errno);
    let rtprio = soft_rlimit(libc::RLIMIT_RTPRIO);
    let nice_cap = has_capability(CAP_SYS_NICE);
    let mut why = format!(
        "{err}: uid {}, {}CAP_SYS_NICE, RLIMIT_RTPRIO {}",
        euid(),
        if nice_cap { "" } else { "no " },
        limit_text(rtprio)
    );
    if nice_cap && errno == libc::EPERM {
        why.push_str(
            "; refused despite CAP_SYS_NICE: the cgroup probably has no real-time runtime (cpu.rt_runtime_us 0)",
        );
    }
    why
}

fn step_fifo(priority: u8) -> RtStep {
    let requested = format!("SCHED_FIFO {priority}");
    if !(FIFO_PRIORITY_MIN..=FIFO_PRIORITY_MAX).contains(&priority) {
        return RtStep {
            name: "sched_fifo",
            requested,
            in_effect: current_thread_sched_text(),
            verdict: Verdict::Unavailable,
            note: Some(format!("priority {priority} is out of range 1..=99")),
        };
    }
    let mut note = None;
    if let Err(errno) = set_fifo(priority) {
        let reason = fifo_refusal_reason(errno);
        // An unprivileged user may have RLIMIT_RTPRIO below the request: take the highest it allows.
        let fallback = soft_rlimit(libc::RLIMIT_RTPRIO)
            .filter(|&lim| lim >= 1 && lim < u64::from(priority))
            .and_then(|lim| u8::try_from(lim).ok());
        note = Some(match fallback {
            Some(lim) if set_fifo(lim).is_ok() => {
                format!(
                    "priority {priority} refused ({reason}); took {lim}, the RLIMIT_RTPRIO maximum"
                )
            }
            _ => reason,
        });
    }
    let (in_effect, verdict) = match current_thread_sched() {
        Ok((p, prio)) if p == libc::SCHED_FIFO && prio == i32::from(priority) => {
            (format!("SCHED_FIFO {prio}"), Verdict::Ok)
        }
        Ok((p, prio)) if p == libc::SCHED_FIFO && prio > 0 => {
            (format!("SCHED_FIFO {prio}"), Verdict::Degraded)
        }
        Ok(_) => (current_thread_sched_text(), Verdict::Unavailable),
        Err(e) => (format!("unknown ({e})"), Verdict::Unavailable),
    };
    RtStep {
        name: "sched_fifo",
        requested,
        in_effect,
        verdict,
        note,
    }
}

// ---------------------------------------------------------------------------------------------------------
// Memory

fn step_mlockall() -> RtStep {
    // SAFETY: mlockall has no memory-safety preconditions.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    let err = (rc != 0).then(std::io::Error::last_os_error);
    let locked_kb = status_kb("VmLck");
    let in_effect = match locked_kb {
        Some(kb) if kb > 0 && err.is_none() => format!("locked (VmLck {kb} kB)"),
        Some(kb) => format!("not locked (VmLck {kb} kB)"),
        None => "unknown (no VmLck in /proc/self/status)".to_string(),
    };
    let memlock_kb = soft_rlimit(libc::RLIMIT_MEMLOCK).map(|b| b / 1024);
    let ipc_cap = has_capability(CAP_IPC_LOCK);
    let (verdict, note) = match (&err, locked_kb) {
        (None, Some(kb)) if kb > 0 => {
            let note = match memlock_kb {
                Some(lim) if !ipc_cap => Some(format!(
                    "RLIMIT_MEMLOCK {lim} kB without CAP_IPC_LOCK: allocations beyond it will fail"
                )),
                _ => None,
            };
            (Verdict::Ok, note)
        }
        (None, _) => (
            Verdict::Unavailable,
            Some("mlockall returned 0 but VmLck does not show locked memory".to_string()),
        ),
        (Some(e), _) => {
            let why = match e.raw_os_error() {
                Some(libc::ENOMEM) => format!(
                    "the process ({} kB) exceeds RLIMIT_MEMLOCK {} kB and there is no CAP_IPC_LOCK",
                    status_kb("VmSize").map_or_else(|| "?".to_string(), |v| v.to_string()),
                    limit_text(memlock_kb)
                ),
                Some(libc::EPERM) => format!(
                    "not permitted: uid {}, no CAP_IPC_LOCK, RLIMIT_MEMLOCK {} kB",
                    euid(),
                    limit_text(memlock_kb)
                ),
                _ => String::new(),
            };
            (Verdict::Unavailable, Some(format!("mlockall: {e}; {why}")))
        }
    };
    RtStep {
        name: "mlockall",
        requested: "mlockall(MCL_CURRENT|MCL_FUTURE)".to_string(),
        in_effect,
        verdict,
        note,
    }
}

/// Touches `bytes` of stack below the caller, one chunk per frame.
#[inline(never)]
fn touch_stack(bytes: usize) {
    let mut chunk = [0u8; STACK_CHUNK_BYTES];
    std::hint::black_box(&mut chunk);
    if bytes > STACK_CHUNK_BYTES {
        touch_stack(bytes - STACK_CHUNK_BYTES);
    }
    std::hint::black_box(&chunk);
}

fn step_stack_prefault(bytes: usize) -> RtStep {
    let requested = format!("{bytes} bytes");
    let room = stack_room_bytes();
    let Some(safe) = room.map(|r| r.saturating_sub(STACK_SAFETY_MARGIN_BYTES)) else {
        return RtStep {
            name: "stack_prefault",
            requested,
            in_effect: "none".to_string(),
            verdict: Verdict::Unavailable,
            note: Some(
                "the size of this thread's stack is unknown (pthread_getattr_np)".to_string(),
            ),
        };
    };
    let n = bytes.min(safe);
    touch_stack(n);
    let before = thread_minor_faults();
    touch_stack(n);
    let faults = thread_minor_faults().zip(before).map(|(a, b)| a - b);
    let in_effect = match faults {
        Some(f) => format!("{n} bytes (re-touch: {f} page faults)"),
        None => format!("{n} bytes touched (fault count unreadable)"),
    };
    let (verdict, note) = if n < bytes {
        (
            Verdict::Degraded,
            Some(format!(
                "the thread's stack has room for {} bytes; kept {STACK_SAFETY_MARGIN_BYTES} bytes of margin",
                room.unwrap_or(0)
            )),
        )
    } else if faults.is_some_and(|f| f > 0) {
        (
            Verdict::Degraded,
            Some("touched pages faulted again: they are not staying resident".to_string()),
        )
    } else {
        (Verdict::Ok, None)
    };
    RtStep {
        name: "stack_prefault",
        requested,
        in_effect,
        verdict,
        note,
    }
}

/// glibc: large blocks from the heap rather than their own mappings, and freed memory never given back.
/// Returns whether the allocator accepted both settings.
fn allocator_keep_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only changes allocator tunables.
        unsafe {
            libc::mallopt(libc::M_MMAP_MAX, 0) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, -1) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

/// Allocates `bytes`, writes one byte per page, frees. Err when the allocation is refused.
fn touch_heap(bytes: usize, page: usize) -> Result<(), std::collections::TryReserveError> {
    let mut block: Vec<u8> = Vec::new();
    block.try_reserve_exact(bytes)?;
    let base = block.as_mut_ptr();
    let mut offset = 0;
    while offset < bytes {
        // SAFETY: offset < bytes <= capacity; a volatile write so that it is not optimised away.
        unsafe { std::ptr::write_volatile(base.add(offset), 1) };
        offset += page;
    }
    drop(block);
    Ok(())
}

fn step_heap_prefault(bytes: usize) -> RtStep {
    let requested = format!("{bytes} bytes");
    let page = page_size();
    let kept_by_option = allocator_keep_memory();
    if let Err(e) = touch_heap(bytes, page) {
        return RtStep {
            name: "heap_prefault",
            requested,
            in_effect: "none".to_string(),
            verdict: Verdict::Unavailable,
            note: Some(format!("allocation refused: {e}")),
        };
    }
    let before = thread_minor_faults();
    let again = touch_heap(bytes, page);
    let faults = thread_minor_faults().zip(before).map(|(a, b)| a - b);
    let pages = bytes.div_ceil(page);
    let (in_effect, verdict, note) = match (again, faults) {
        (Err(e), _) => (
            "none".to_string(),
            Verdict::Unavailable,
            Some(format!("second allocation refused: {e}")),
        ),
        (Ok(()), None) => (
            format!("{bytes} bytes touched (fault count unreadable)"),
            Verdict::Degraded,
            Some("cannot tell whether the allocator kept the memory".to_string()),
        ),
        (Ok(()), Some(0)) => (
            format!("{bytes} bytes kept by the allocator (re-allocation: 0 page faults)"),
            Verdict::Ok,
            None,
        ),
        (Ok(()), Some(f)) => (
            format!("re-allocation faulted {f} of {pages} pages"),
            Verdict::Degraded,
            Some(if kept_by_option {
                "the allocator did not hand the same memory back".to_string()
            } else {
                "this C library has no option to keep freed memory".to_string()
            }),
        ),
    };
    RtStep {
        name: "heap_prefault",
        requested,
        in_effect,
        verdict,
        note,
    }
}

// ---------------------------------------------------------------------------------------------------------
// Timer slack

fn step_timer_slack(ns: u64) -> RtStep {
    let requested = format!("{ns}ns");
    let in_effect_text =
        |v: Option<u64>| v.map_or_else(|| "unknown".to_string(), |v| format!("{v}ns"));
    if ns == 0 || ns > TIMER_SLACK_MAX_NS {
        return RtStep {
            name: "timer_slack",
            requested,
            in_effect: in_effect_text(current_timer_slack_ns()),
            verdict: Verdict::Unavailable,
            note: Some(
                "timer slack must be 1ns..=1s (0 would reset it to the default)".to_string(),
            ),
        };
    }
    // SAFETY: PR_SET_TIMERSLACK changes a value of the calling thread.
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, ns as libc::c_ulong, 0, 0, 0) };
    let err = (rc != 0).then(std::io::Error::last_os_error);
    let now = current_timer_slack_ns();
    let (verdict, note) = match (err, now) {
        (Some(e), _) => (
            Verdict::Unavailable,
            Some(format!("prctl(PR_SET_TIMERSLACK): {e}")),
        ),
        (None, None) => (
            Verdict::Unavailable,
            Some("cannot read the timer slack back".to_string()),
        ),
        (None, Some(v)) if v == ns => (Verdict::Ok, None),
        (None, Some(v)) if v < ns && is_realtime_thread() => (
            Verdict::Ok,
            Some("the kernel keeps no timer slack for real-time threads".to_string()),
        ),
        (None, Some(v)) if v < ns => (Verdict::Ok, None),
        (None, Some(_)) => (
            Verdict::Degraded,
            Some("the kernel kept a larger slack".to_string()),
        ),
    };
    RtStep {
        name: "timer_slack",
        requested,
        in_effect: in_effect_text(now),
        verdict,
        note,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::os::probe::{available_cpus, getaffinity};
    use crate::os::report::rt_report_line;

    /// Runs `f` in a fresh thread so that per-thread settings do not leak into the test harness.
    fn in_thread<T: Send + 'static>(
        stack_bytes: usize,
        f: impl FnOnce() -> T + Send + 'static,
    ) -> T {
        std::thread::Builder::new()
            .stack_size(stack_bytes)
            .spawn(f)
            .expect("spawn test thread")
            .join()
            .expect("test thread panicked")
    }

    #[test]
    fn empty_request_does_nothing_and_reports_nothing_wrong() {
        let (report, slack_before, slack_after, sched_before, sched_after, aff_before, aff_after) =
            in_thread(1 << 20, || {
                let slack_before = current_timer_slack_ns();
                let sched_before = current_thread_sched().unwrap();
                let aff_before = thread_allowed_cpus().unwrap();
                let report = apply_to_current_thread(&RtRequest::default());
                (
                    report,
                    slack_before,
                    current_timer_slack_ns(),
                    sched_before,
                    current_thread_sched().unwrap(),
                    aff_before,
                    thread_allowed_cpus().unwrap(),
                )
            });
        assert!(report.steps.is_empty());
        assert!(report.fully_applied());
        assert_eq!(report.warnings().count(), 0);
        assert_eq!(rt_report_line(&report), "rt setup: nothing requested");
        assert_eq!(slack_before, slack_after);
        assert_eq!(sched_before, sched_after);
        assert_eq!(aff_before, aff_after);
    }

    #[test]
    fn timer_slack_is_set_and_read_back() {
        for ns in [1u64, 12_345] {
            let (report, independent) = in_thread(1 << 20, move || {
                let report = apply_to_current_thread(&RtRequest {
                    timer_slack_ns: Some(ns),
                    ..RtRequest::default()
                });
                // SAFETY: reads a value of the calling thread.
                let v = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) };
                (report, v)
            });
            assert_eq!(independent as u64, ns);
            let step = report.step("timer_slack").unwrap();
            assert_eq!(step.verdict, Verdict::Ok);
            assert_eq!(step.requested, format!("{ns}ns"));
            assert_eq!(step.in_effect, format!("{ns}ns"));
            assert!(report.fully_applied());
            assert_eq!(report.warnings().count(), 0);
        }
    }

    #[test]
    fn fifo_verdict_agrees_with_an_independent_readback() {
        // Priority 1 and the thread ends at once: nothing spins at SCHED_FIFO.
        let (report, policy, prio) = in_thread(1 << 20, || {
            let report = apply_to_current_thread(&RtRequest {
                fifo_priority: Some(1),
                ..RtRequest::default()
            });
            let mut policy = 0;
            // SAFETY: plain data, valid pointers, the calling thread.
            let mut param: libc::sched_param = unsafe { std::mem::zeroed() };
            unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
            (report, policy, param.sched_priority)
        });
        let step = report.step("sched_fifo").unwrap();
        if policy == libc::SCHED_FIFO && prio == 1 {
            assert_eq!(step.verdict, Verdict::Ok);
            assert_eq!(step.in_effect, "SCHED_FIFO 1");
            assert_eq!(report.warnings().count(), 0);
        } else {
            assert_eq!(step.verdict, Verdict::Unavailable);
            assert!(
                !step.in_effect.starts_with("SCHED_FIFO"),
                "{}",
                step.in_effect
            );
            let w: Vec<String> = report.warnings().collect();
            assert_eq!(w.len(), 1);
            assert!(w[0].contains("sched_fifo unavailable"), "{}", w[0]);
        }
    }

    #[test]
    fn affinity_is_read_back() {
        let target = *available_cpus().unwrap().last().unwrap();
        let (report, independent) = in_thread(1 << 20, move || {
            let report = apply_to_current_thread(&RtRequest {
                cpus: Some(vec![target]),
                ..RtRequest::default()
            });
            (report, getaffinity(0).unwrap())
        });
        let step = report.step("affinity").unwrap();
        assert_eq!(independent, vec![target]);
        assert_eq!(step.verdict, Verdict::Ok);
        assert_eq!(step.in_effect, target.to_string());
    }

    #[test]
    fn affinity_to_a_missing_cpu_is_unavailable_and_leaves_the_thread_as_it_was() {
        let missing = available_cpus().unwrap().iter().max().unwrap() + 1;
        let (report, before, after) = in_thread(1 << 20, move || {
            let before = getaffinity(0).unwrap();
            let report = apply_to_current_thread(&RtRequest {
                cpus: Some(vec![missing]),
                ..RtRequest::default()
            });
            (report, before, getaffinity(0).unwrap())
        });
        let step = report.step("affinity").unwrap();
        assert_eq!(step.verdict, Verdict::Unavailable);
        assert_eq!(before, after);
        assert_eq!(step.in_effect, format_cpu_list(&after));
        assert!(!report.fully_applied());
    }

    #[test]
    fn stack_prefault_never_touches_more_than_the_stack_has() {
        // A 256 KiB thread asked for 1 GiB: clamped, degraded, and alive.
        let report = in_thread(256 * 1024, || {
            apply_to_current_thread(&RtRequest {
                prefault_stack_bytes: 1 << 30,
                ..RtRequest::default()
            })
        });
        let step = report.step("stack_prefault").unwrap();
        assert_eq!(step.verdict, Verdict::Degraded);
        let touched: usize = step.in_effect.split(' ').next().unwrap().parse().unwrap();
        // The C library may hand out a larger cached stack than asked; what matters is that the thread lived
        // and that far less than the request was touched, with the reason given.
        assert!(touched < 1 << 30, "{}", step.in_effect);
        assert!(
            step.note.as_deref().unwrap_or("").contains("has room for"),
            "{step:?}"
        );

        let small = in_thread(1 << 20, || {
            apply_to_current_thread(&RtRequest {
                prefault_stack_bytes: 128 * 1024,
                ..RtRequest::default()
            })
        });
        let step = small.step("stack_prefault").unwrap();
        assert_ne!(step.verdict, Verdict::Unavailable);
        assert!(
            step.in_effect.starts_with("131072 bytes"),
            "{}",
            step.in_effect
        );
    }

    #[test]
    fn heap_prefault_of_an_impossible_size_is_unavailable_not_a_panic() {
        let report = apply_to_current_thread(&RtRequest {
            prefault_heap_bytes: usize::MAX,
            ..RtRequest::default()
        });
        let step = report.step("heap_prefault").unwrap();
        assert_eq!(step.verdict, Verdict::Unavailable);
        assert_eq!(step.in_effect, "none");

        let ok = in_thread(1 << 20, || {
            apply_to_current_thread(&RtRequest {
                prefault_heap_bytes: 1 << 20,
                ..RtRequest::default()
            })
        });
        assert_ne!(
            ok.step("heap_prefault").unwrap().verdict,
            Verdict::Unavailable
        );
    }
}
