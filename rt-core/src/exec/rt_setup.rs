//! Real-time setup of a thread (and of its process, for memory locking), each step verified by reading the
//! state back from the OS and reported as *requested* vs *in effect*.
//!
//! Every real-time binary and the bench call [`validate`] on what the user asked for (bad input is an error:
//! exit code 2), then [`apply_to_current_thread`] from the thread that will run the loop. Applying never fails
//! and never panics: a step the OS does not permit (not root, no CAP_SYS_NICE, RLIMIT_RTPRIO 0, RLIMIT_MEMLOCK
//! too small, a CPU outside the cgroup's cpuset) is reported with its verdict and a one-line warning, and the
//! program goes on with what it got. The report never claims what the readback did not show.
//!
//! Steps, in the order they are applied (only the requested ones run and appear in the report):
//!
//! | step | how | read back with |
//! |---|---|---|
//! | `affinity` | `sched_setaffinity` of the calling thread | `sched_getaffinity` |
//! | `mlockall` | `mlockall(MCL_CURRENT \| MCL_FUTURE)` (process-wide) | its return and `VmLck` of `/proc/self/status` |
//! | `stack_prefault` | touch N bytes of this thread's stack (bounded by the room the stack has) | minor faults of a second touch |
//! | `heap_prefault` | glibc: `M_MMAP_MAX=0`, `M_TRIM_THRESHOLD=-1`, then allocate, touch, free N bytes | minor faults of a second allocate+touch |
//! | `sched_fifo` | SCHED_FIFO at the priority (thread-priority crate), RLIMIT_RTPRIO fallback | `pthread_getschedparam` |
//! | `timer_slack` | `prctl(PR_SET_TIMERSLACK)` | `prctl(PR_GET_TIMERSLACK)` |
//!
//! Affinity comes first so that memory is touched from the CPU the loop runs on; memory is locked before it is
//! touched so the touched pages stay; SCHED_FIFO comes after the prefaults so that touching memory does not
//! run at real-time priority; timer slack is read back last because recent kernels keep no slack for real-time
//! threads (it reads back 0, which is reported as such).
//!
//! The heap prefault changes glibc's allocator for the whole process: with `M_MMAP_MAX=0` large blocks come from
//! the heap instead of their own mappings, and with `M_TRIM_THRESHOLD=-1` freed memory is never returned to
//! the OS, so the touched (and, after `mlockall`, locked) pages are the ones later allocations reuse. The second
//! allocate+touch checks it: zero page faults means the allocator kept the memory. On other C libraries no
//! option is set and the readback tells what happened.

use serde::Serialize;
use std::fmt;

/// Lowest SCHED_FIFO priority on Linux.
pub const FIFO_PRIORITY_MIN: u8 = 1;
/// Highest SCHED_FIFO priority on Linux.
pub const FIFO_PRIORITY_MAX: u8 = 99;
/// Stack kept untouched below the prefaulted part, so that prefaulting can never overflow the stack.
const STACK_SAFETY_MARGIN_BYTES: usize = 64 * 1024;
/// Size of one recursion frame of the stack prefault.
const STACK_CHUNK_BYTES: usize = 16 * 1024;
/// Capability bit numbers (linux/capability.h).
const CAP_IPC_LOCK: u32 = 14;
const CAP_SYS_NICE: u32 = 23;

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

/// How far a step got.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// In effect as requested (read back).
    Ok,
    /// Partly in effect (read back), e.g. a lower priority or fewer bytes than requested.
    Degraded,
    /// Not in effect: not permitted, not supported, or invalid.
    Unavailable,
}

impl Verdict {
    /// `ok`, `degraded` or `unavailable`, as in the JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Ok => "ok",
            Verdict::Degraded => "degraded",
            Verdict::Unavailable => "unavailable",
        }
    }
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One step of the setup: what was asked, what the OS reports is in effect, and why they differ.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RtStep {
    /// `sched_fifo`, `affinity`, `mlockall`, `stack_prefault`, `heap_prefault` or `timer_slack`.
    pub name: &'static str,
    pub requested: String,
    /// What the readback shows, never what was merely asked for.
    pub in_effect: String,
    pub verdict: Verdict,
    /// Why the step is degraded or unavailable (the errno and the limit that caused it), or a remark.
    pub note: Option<String>,
}

/// The outcome of [`apply_to_current_thread`]: one [`RtStep`] per requested step.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RtReport {
    pub steps: Vec<RtStep>,
}

impl RtReport {
    /// One line per step that is not fully in effect, ready to print to stderr.
    pub fn warnings(&self) -> impl Iterator<Item = String> + '_ {
        self.steps
            .iter()
            .filter(|s| s.verdict != Verdict::Ok)
            .map(|s| {
                let mut line = format!(
                    "warning: rt setup: {} {}: requested {}, in effect {}",
                    s.name, s.verdict, s.requested, s.in_effect
                );
                if let Some(n) = &s.note {
                    line.push_str(": ");
                    line.push_str(n);
                }
                line
            })
    }

    /// True when every requested step is in effect as requested (also when nothing was requested).
    pub fn fully_applied(&self) -> bool {
        self.steps.iter().all(|s| s.verdict == Verdict::Ok)
    }

    /// The step of that name, if it was requested.
    pub fn step(&self, name: &str) -> Option<&RtStep> {
        self.steps.iter().find(|s| s.name == name)
    }
}

/// One table line per step: `verdict name requested -> in effect (note)`.
impl fmt::Display for RtReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.steps.is_empty() {
            return writeln!(f, "rt setup: nothing requested");
        }
        for s in &self.steps {
            write!(
                f,
                "{:<11} {:<14} requested {} -> in effect {}",
                s.verdict.as_str(),
                s.name,
                s.requested,
                s.in_effect
            )?;
            if let Some(n) = &s.note {
                write!(f, " ({n})")?;
            }
            writeln!(f)?;
        }
        Ok(())
    }
}

/// The report on one line, for a process's start-up banner:
/// `rt setup: affinity ok [1]; sched_fifo ok [SCHED_FIFO 80]; timer_slack ok [1ns]`.
pub fn rt_report_line(report: &RtReport) -> String {
    if report.steps.is_empty() {
        return "rt setup: nothing requested".to_string();
    }
    let parts: Vec<String> = report
        .steps
        .iter()
        .map(|s| format!("{} {} [{}]", s.name, s.verdict, s.in_effect))
        .collect();
    format!("rt setup: {}", parts.join("; "))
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
const TIMER_SLACK_MAX_NS: u64 = 1_000_000_000;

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
        let available = available_cpus().map_err(RtSetupError::CpuTopology)?;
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

// ---------------------------------------------------------------------------------------------------------
// CPUs

/// Parses a kernel CPU list (`0-3,5,7-8`; empty means none) into sorted, distinct CPU numbers.
pub fn parse_cpu_list(text: &str) -> Result<Vec<usize>, String> {
    let mut cpus = Vec::new();
    for part in text
        .trim()
        .split(',')
        .map(str::trim)
        .filter(|p| !p.is_empty())
    {
        let bad = || format!("'{part}' is not a CPU or a range of CPUs (write e.g. 0-3,5)");
        match part.split_once('-') {
            Some((a, b)) => {
                let a: usize = a.trim().parse().map_err(|_| bad())?;
                let b: usize = b.trim().parse().map_err(|_| bad())?;
                if a > b || b - a > 1 << 20 {
                    return Err(bad());
                }
                cpus.extend(a..=b);
            }
            None => cpus.push(part.parse().map_err(|_| bad())?),
        }
    }
    cpus.sort_unstable();
    cpus.dedup();
    Ok(cpus)
}

/// Writes CPU numbers the way the kernel does (`0-3,5`); the empty list is `none`.
pub fn format_cpu_list(cpus: &[usize]) -> String {
    let mut sorted = cpus.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.is_empty() {
        return "none".to_string();
    }
    let mut parts = Vec::new();
    let mut i = 0;
    while i < sorted.len() {
        let start = sorted[i];
        let mut end = start;
        while i + 1 < sorted.len() && sorted[i + 1] == end + 1 {
            i += 1;
            end = sorted[i];
        }
        parts.push(if start == end {
            start.to_string()
        } else {
            format!("{start}-{end}")
        });
        i += 1;
    }
    parts.join(",")
}

/// CPUs online (`/sys/devices/system/cpu/online`).
pub fn online_cpus() -> Result<Vec<usize>, String> {
    let path = "/sys/devices/system/cpu/online";
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    parse_cpu_list(&text).map_err(|e| format!("{path}: {e}"))
}

/// The process's allowed CPUs: the affinity of its main thread (`sched_getaffinity(getpid())`), which at
/// start-up every thread inherits.
pub fn process_allowed_cpus() -> Result<Vec<usize>, String> {
    // SAFETY: getpid has no preconditions.
    let pid = unsafe { libc::getpid() };
    getaffinity(pid).map_err(|e| format!("sched_getaffinity: {e}"))
}

/// The calling thread's allowed CPUs (`sched_getaffinity(0)`).
pub fn thread_allowed_cpus() -> Result<Vec<usize>, String> {
    getaffinity(0).map_err(|e| format!("sched_getaffinity: {e}"))
}

/// CPUs a real-time thread of this process may be pinned to: online and in the process's allowed set.
pub fn available_cpus() -> Result<Vec<usize>, String> {
    let online = online_cpus()?;
    let allowed = process_allowed_cpus()?;
    Ok(online.into_iter().filter(|c| allowed.contains(c)).collect())
}

fn getaffinity(pid: libc::pid_t) -> std::io::Result<Vec<usize>> {
    // SAFETY: cpu_set_t is plain data; zeroed is the empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: the pointer and size describe `set`.
    let rc =
        unsafe { libc::sched_getaffinity(pid, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if rc != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok((0..libc::CPU_SETSIZE as usize)
        // SAFETY: cpu < CPU_SETSIZE.
        .filter(|&cpu| unsafe { libc::CPU_ISSET(cpu, &set) })
        .collect())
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

/// A soft resource limit; `None` is unlimited (or unreadable).
fn soft_rlimit(resource: libc::__rlimit_resource_t) -> Option<u64> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `lim` is a valid rlimit to write into.
    let rc = unsafe { libc::getrlimit(resource, &mut lim) };
    if rc != 0 || lim.rlim_cur == libc::RLIM_INFINITY {
        None
    } else {
        Some(lim.rlim_cur)
    }
}

/// Whether the calling thread has the capability in its effective set (`CapEff` of /proc/thread-self/status).
fn has_capability(bit: u32) -> bool {
    read_status_field("/proc/thread-self/status", "CapEff")
        .and_then(|v| u64::from_str_radix(v.trim(), 16).ok())
        .is_some_and(|mask| mask & (1u64 << bit) != 0)
}

fn read_status_field(path: &str, field: &str) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    text.lines().find_map(|l| {
        let (k, v) = l.split_once(':')?;
        (k == field).then(|| v.trim().to_string())
    })
}

/// A `kB` field of /proc/self/status (`VmLck`, `VmSize`).
fn status_kb(field: &str) -> Option<u64> {
    read_status_field("/proc/self/status", field)?
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

fn limit_text(v: Option<u64>) -> String {
    v.map_or_else(|| "unlimited".to_string(), |n| n.to_string())
}

// ---------------------------------------------------------------------------------------------------------
// SCHED_FIFO

/// The calling thread's scheduling policy and priority, read with `pthread_getschedparam`.
pub fn current_thread_sched() -> Result<(i32, i32), std::io::Error> {
    let mut policy: libc::c_int = 0;
    // SAFETY: sched_param is plain data.
    let mut param: libc::sched_param = unsafe { std::mem::zeroed() };
    // SAFETY: pthread_self is the calling thread; the pointers are valid.
    let rc = unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
    if rc != 0 {
        return Err(std::io::Error::from_raw_os_error(rc));
    }
    Ok((policy, param.sched_priority))
}

/// `SCHED_FIFO`, `SCHED_OTHER`, ... for a policy number.
pub fn policy_name(policy: i32) -> String {
    match policy {
        libc::SCHED_OTHER => "SCHED_OTHER".to_string(),
        libc::SCHED_FIFO => "SCHED_FIFO".to_string(),
        libc::SCHED_RR => "SCHED_RR".to_string(),
        libc::SCHED_BATCH => "SCHED_BATCH".to_string(),
        libc::SCHED_IDLE => "SCHED_IDLE".to_string(),
        6 => "SCHED_DEADLINE".to_string(),
        p => format!("policy {p}"),
    }
}

/// The calling thread's policy as text: `SCHED_FIFO 80` or `SCHED_OTHER`.
pub fn current_thread_sched_text() -> String {
    match current_thread_sched() {
        Ok((p, prio)) if p == libc::SCHED_FIFO || p == libc::SCHED_RR => {
            format!("{} {prio}", policy_name(p))
        }
        Ok((p, _)) => policy_name(p),
        Err(e) => format!("unknown ({e})"),
    }
}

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

/// Minor page faults of the calling thread so far.
fn thread_minor_faults() -> Option<i64> {
    // SAFETY: rusage is plain data.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: the pointer is valid; RUSAGE_THREAD is the calling thread.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut ru) };
    (rc == 0).then_some(ru.ru_minflt)
}

fn page_size() -> usize {
    // SAFETY: sysconf has no preconditions.
    let v = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    usize::try_from(v).ok().filter(|&p| p > 0).unwrap_or(4096)
}

/// Bytes of stack left below the current frame of the calling thread, if the C library can tell.
fn stack_room_bytes() -> Option<usize> {
    // SAFETY: pthread_attr_t is plain data; pthread_getattr_np initialises it and we destroy it after use.
    unsafe {
        let mut attr: libc::pthread_attr_t = std::mem::zeroed();
        if libc::pthread_getattr_np(libc::pthread_self(), &mut attr) != 0 {
            return None;
        }
        let mut addr: *mut libc::c_void = std::ptr::null_mut();
        let mut size: libc::size_t = 0;
        let rc = libc::pthread_attr_getstack(&attr, &mut addr, &mut size);
        libc::pthread_attr_destroy(&mut attr);
        if rc != 0 || addr.is_null() {
            return None;
        }
        let marker = 0u8;
        let here = std::ptr::addr_of!(marker) as usize;
        here.checked_sub(addr as usize)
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

/// The calling thread's timer slack in nanoseconds (`prctl(PR_GET_TIMERSLACK)`).
pub fn current_timer_slack_ns() -> Option<u64> {
    // SAFETY: PR_GET_TIMERSLACK reads a value of the calling thread.
    let v = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) };
    u64::try_from(v).ok()
}

fn is_realtime_thread() -> bool {
    matches!(current_thread_sched(), Ok((p, _)) if p == libc::SCHED_FIFO || p == libc::SCHED_RR)
}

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

    #[test]
    fn cpu_lists_parse_and_print_like_the_kernel() {
        assert_eq!(parse_cpu_list("0-3,5,7-8\n"), Ok(vec![0, 1, 2, 3, 5, 7, 8]));
        assert_eq!(parse_cpu_list(""), Ok(vec![]));
        assert_eq!(parse_cpu_list("\n"), Ok(vec![]));
        assert_eq!(parse_cpu_list("3,1,1"), Ok(vec![1, 3]));
        assert!(parse_cpu_list("3-1").is_err());
        assert!(parse_cpu_list("a").is_err());
        assert_eq!(format_cpu_list(&[0, 1, 2, 3, 5, 7, 8]), "0-3,5,7-8");
        assert_eq!(format_cpu_list(&[]), "none");
        assert_eq!(format_cpu_list(&[4]), "4");
    }

    #[test]
    fn warnings_and_line_say_what_is_not_in_effect() {
        let report = RtReport {
            steps: vec![
                RtStep {
                    name: "sched_fifo",
                    requested: "SCHED_FIFO 80".into(),
                    in_effect: "SCHED_OTHER".into(),
                    verdict: Verdict::Unavailable,
                    note: Some("EPERM".into()),
                },
                RtStep {
                    name: "timer_slack",
                    requested: "1ns".into(),
                    in_effect: "1ns".into(),
                    verdict: Verdict::Ok,
                    note: None,
                },
            ],
        };
        let w: Vec<String> = report.warnings().collect();
        assert_eq!(
            w,
            vec!["warning: rt setup: sched_fifo unavailable: requested SCHED_FIFO 80, in effect SCHED_OTHER: EPERM"]
        );
        assert!(!report.fully_applied());
        assert_eq!(
            rt_report_line(&report),
            "rt setup: sched_fifo unavailable [SCHED_OTHER]; timer_slack ok [1ns]"
        );
    }
}
