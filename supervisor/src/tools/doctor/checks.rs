//! `eha doctor`'s items about the kernel and the process's rights: kernel, preemption model, real-time
//! throttling, SCHED_FIFO, mlockall, CPU affinity, CPUs, isolated CPUs, clocksource, timer slack. Rights are
//! tried, not guessed: each request is applied in a throwaway thread through [`rt_core::os`] and read back from
//! the OS (mlockall is process-wide and is undone with munlockall at once).

use rt_core::os::{self, RtReport, RtRequest, Verdict};

use super::measure::MEASURE_STACK_BYTES;
use super::{item, Item};
use crate::machine::{read_trimmed, MachineInfo, Preemption};

/// `sched_rt_runtime_us` at or above this fraction (per mille) of `sched_rt_period_us` is `ok`: the default
/// 95 % throttle never touches a loop that sleeps between ticks.
const RT_RUNTIME_OK_PER_MILLE: i64 = 900;

pub(super) fn kernel_item(m: &MachineInfo) -> Item {
    if m.kernel.is_empty() {
        return item("kernel", Verdict::Unavailable, "uname failed".into(), None);
    }
    item(
        "kernel",
        Verdict::Ok,
        format!("Linux {} {} {}", m.kernel, m.kernel_version, m.arch),
        None,
    )
}

pub(super) fn preemption_item(p: &Preemption) -> Item {
    let dynamic = if p.dynamic { "PREEMPT_DYNAMIC, " } else { "" };
    let value = format!("{} ({dynamic}from {})", p.model, p.source);
    let (verdict, note) = match p.model.as_str() {
        "rt" => (Verdict::Ok, None),
        "full" | "lazy" => (
            Verdict::Degraded,
            Some("preemptible but not PREEMPT_RT: wake-ups wait for non-preemptible kernel sections".into()),
        ),
        "none" | "voluntary" => (
            Verdict::Degraded,
            Some("kernel code is not preempted: a wake-up can wait for a long system call of another task".into()),
        ),
        _ => (Verdict::Degraded, Some("cannot tell whether the kernel is preemptible".into())),
    };
    item("preemption", verdict, value, note)
}

/// The cgroup-v1 `cpu.rt_runtime_us` of this process's cgroup (CONFIG_RT_GROUP_SCHED), when readable.
pub(super) fn cgroup_rt_runtime_us() -> Option<i64> {
    let cgroups = read_trimmed("/proc/self/cgroup")?;
    cgroups.lines().find_map(|l| {
        let mut parts = l.splitn(3, ':');
        let (_, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
        if !controllers.split(',').any(|c| c == "cpu") {
            return None;
        }
        let file = format!("/sys/fs/cgroup/{controllers}{path}/cpu.rt_runtime_us");
        read_trimmed(file.replace("//", "/")).and_then(|t| t.parse().ok())
    })
}

pub(super) fn rt_runtime_item(m: &MachineInfo) -> Item {
    let cgroup = cgroup_rt_runtime_us();
    let cgroup_note = cgroup.map(|c| format!("this cgroup's cpu.rt_runtime_us is {c}"));
    let Some(runtime) = m.rt_runtime_us else {
        return item(
            "sched_rt_runtime",
            Verdict::Unavailable,
            "/proc/sys/kernel/sched_rt_runtime_us unreadable".into(),
            None,
        );
    };
    let period = m.rt_period_us.unwrap_or(1_000_000);
    let (verdict, value, note) = if runtime < 0 {
        (Verdict::Ok, format!("{runtime} (no throttling)"), None)
    } else if runtime == 0 {
        (
            Verdict::Unavailable,
            "0 (real-time threads get no CPU time)".to_string(),
            None,
        )
    } else {
        let per_mille = runtime.saturating_mul(1000) / period.max(1);
        let value = format!("{runtime}us of every {period}us for real-time threads");
        if per_mille >= RT_RUNTIME_OK_PER_MILLE {
            (
                Verdict::Ok,
                value,
                Some("the throttle never touches a loop that sleeps between ticks".to_string()),
            )
        } else {
            (
                Verdict::Degraded,
                value,
                Some("a busy real-time thread is paused for the rest of each period".to_string()),
            )
        }
    };
    let note = match (note, cgroup_note) {
        (Some(a), Some(b)) => Some(format!("{a}; {b}")),
        (a, b) => a.or(b),
    };
    let verdict = if cgroup == Some(0) {
        Verdict::Unavailable
    } else {
        verdict
    };
    item("sched_rt_runtime", verdict, value, note)
}

/// Applies `req` in a throwaway thread and returns its report (`None` if the thread could not run).
fn try_in_thread(req: RtRequest, undo_mlock: bool) -> Option<RtReport> {
    std::thread::Builder::new()
        .name("eha-doctor-try".into())
        .stack_size(MEASURE_STACK_BYTES)
        .spawn(move || {
            let report = os::apply_to_current_thread(&req);
            if undo_mlock {
                // SAFETY: munlockall has no memory-safety preconditions.
                unsafe { libc::munlockall() };
            }
            report
        })
        .ok()?
        .join()
        .ok()
}

/// An item from the one step of a tried request.
fn tried_item(name: &'static str, step: &str, report: Option<RtReport>) -> Item {
    match report.as_ref().and_then(|r| r.step(step)) {
        Some(s) => {
            let value = match s.verdict {
                Verdict::Ok => format!("permitted: set {}, read back {}", s.requested, s.in_effect),
                _ => format!(
                    "not permitted: asked {}, read back {}",
                    s.requested, s.in_effect
                ),
            };
            item(name, s.verdict, value, s.note.clone())
        }
        None => item(
            name,
            Verdict::Unavailable,
            "could not be tried (no thread)".into(),
            None,
        ),
    }
}

pub(super) fn fifo_item() -> Item {
    let req = RtRequest {
        fifo_priority: Some(1),
        ..RtRequest::default()
    };
    tried_item("sched_fifo", "sched_fifo", try_in_thread(req, false))
}

pub(super) fn mlockall_item() -> Item {
    let req = RtRequest {
        lock_memory: true,
        ..RtRequest::default()
    };
    let mut it = tried_item("mlockall", "mlockall", try_in_thread(req, true));
    if it.verdict == Verdict::Ok {
        it.value.push_str(", then munlockall");
    }
    it
}

pub(super) fn affinity_item(last_cpu: Option<usize>) -> Item {
    let Some(cpu) = last_cpu else {
        return item(
            "cpu_affinity",
            Verdict::Unavailable,
            "no CPU available to this process".into(),
            None,
        );
    };
    let req = RtRequest {
        cpus: Some(vec![cpu]),
        ..RtRequest::default()
    };
    let mut it = tried_item("cpu_affinity", "affinity", try_in_thread(req, false));
    it.value = it
        .value
        .replacen("set ", "set CPU ", 1)
        .replacen("asked ", "asked CPU ", 1);
    it
}

pub(super) fn cpus_item(m: &MachineInfo) -> Item {
    let value = format!(
        "{} online ({}), allowed {}",
        m.cpus_online.len(),
        os::format_cpu_list(&m.cpus_online),
        os::format_cpu_list(&m.cpus_allowed)
    );
    match m.cpus_online.len() {
        0 => item(
            "cpus",
            Verdict::Unavailable,
            value,
            Some("cannot read the online CPUs".into()),
        ),
        1 => item(
            "cpus",
            Verdict::Degraded,
            value,
            Some(
                "one CPU: the real-time loop shares it with the supervisor and the writers".into(),
            ),
        ),
        _ => item("cpus", Verdict::Ok, value, None),
    }
}

pub(super) fn isolated_item(m: &MachineInfo, last_cpu: Option<usize>) -> Item {
    let nohz = m
        .cpus_nohz_full
        .as_ref()
        .map_or_else(|| "n/a".to_string(), |c| os::format_cpu_list(c));
    let value = format!(
        "isolated {}, nohz_full {nohz}",
        os::format_cpu_list(&m.cpus_isolated)
    );
    if m.cpus_isolated.is_empty() {
        let cpu = last_cpu.map_or_else(|| "its CPU".to_string(), |c| format!("CPU {c}"));
        return item(
            "isolated_cpus",
            Verdict::Degraded,
            value,
            Some(format!(
                "no isolcpus=: the real-time loop shares {cpu} with the rest of the system"
            )),
        );
    }
    item("isolated_cpus", Verdict::Ok, value, None)
}

pub(super) fn clocksource_item(m: &MachineInfo) -> Item {
    let available = m.clocksources_available.join(" ");
    match m.clocksource.as_deref() {
        None => item(
            "clocksource",
            Verdict::Unavailable,
            "unreadable".into(),
            None,
        ),
        Some("tsc") => item(
            "clocksource",
            Verdict::Ok,
            format!("tsc (available: {available})"),
            None,
        ),
        Some(cs) => item(
            "clocksource",
            Verdict::Degraded,
            format!("{cs} (available: {available})"),
            Some("not tsc: every clock read is slower (and on a VM may exit to the host)".into()),
        ),
    }
}

pub(super) fn timer_slack_item() -> Item {
    let process = os::current_timer_slack_ns();
    let tried = try_in_thread(
        RtRequest {
            timer_slack_ns: Some(1),
            ..RtRequest::default()
        },
        false,
    );
    let process_text = process.map_or_else(|| "unknown".to_string(), |v| format!("{v}ns"));
    match tried.as_ref().and_then(|r| r.step("timer_slack")) {
        Some(s) if s.verdict == Verdict::Ok => item(
            "timer_slack",
            Verdict::Ok,
            format!(
                "process {process_text}; a thread can set {}, read back {}",
                s.requested, s.in_effect
            ),
            Some("real-time threads set 1ns through the real-time setup".into()),
        ),
        Some(s) => item(
            "timer_slack",
            s.verdict,
            format!(
                "process {process_text}; a thread asked {}, read back {}",
                s.requested, s.in_effect
            ),
            s.note.clone(),
        ),
        None => item(
            "timer_slack",
            Verdict::Unavailable,
            format!("process {process_text}; could not be tried"),
            None,
        ),
    }
}
