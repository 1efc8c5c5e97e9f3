//! Reading the OS state back: the CPUs online and allowed, the calling thread's scheduling policy and timer
//! slack, resource limits, capabilities, `/proc` status fields and page faults. The setup steps verify
//! themselves with these; `eha doctor` and the benches report them.

use super::cpu_list::{parse_cpu_list, CpuListError};

/// Why the CPUs could not be read; the message names the file or call.
#[derive(Debug, thiserror::Error)]
pub enum CpuProbeError {
    #[error("{path}: {source}")]
    Read {
        path: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Parse {
        path: &'static str,
        #[source]
        source: CpuListError,
    },
    #[error("sched_getaffinity: {0}")]
    Affinity(#[source] std::io::Error),
}

/// CPUs online (`/sys/devices/system/cpu/online`).
pub fn online_cpus() -> Result<Vec<usize>, CpuProbeError> {
    let path = "/sys/devices/system/cpu/online";
    let text =
        std::fs::read_to_string(path).map_err(|source| CpuProbeError::Read { path, source })?;
    parse_cpu_list(&text).map_err(|source| CpuProbeError::Parse { path, source })
}

/// The process's allowed CPUs: the affinity of its main thread (`sched_getaffinity(getpid())`), which at
/// start-up every thread inherits.
pub fn process_allowed_cpus() -> Result<Vec<usize>, CpuProbeError> {
    // SAFETY: getpid has no preconditions.
    let pid = unsafe { libc::getpid() };
    getaffinity(pid).map_err(CpuProbeError::Affinity)
}

/// The calling thread's allowed CPUs (`sched_getaffinity(0)`).
pub fn thread_allowed_cpus() -> Result<Vec<usize>, CpuProbeError> {
    getaffinity(0).map_err(CpuProbeError::Affinity)
}

/// CPUs a real-time thread of this process may be pinned to: online and in the process's allowed set.
pub fn available_cpus() -> Result<Vec<usize>, CpuProbeError> {
    let online = online_cpus()?;
    let allowed = process_allowed_cpus()?;
    Ok(online.into_iter().filter(|c| allowed.contains(c)).collect())
}

pub(super) fn getaffinity(pid: libc::pid_t) -> std::io::Result<Vec<usize>> {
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

/// A soft resource limit; `None` is unlimited (or unreadable).
pub(super) fn soft_rlimit(resource: libc::__rlimit_resource_t) -> Option<u64> {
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
pub(super) fn has_capability(bit: u32) -> bool {
    read_status_field("/proc/thread-self/status", "CapEff")
        .and_then(|v| u64::from_str_radix(v.trim(), 16).ok())
        .is_some_and(|mask| mask & (1u64 << bit) != 0)
}

pub(super) fn read_status_field(path: &str, field: &str) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    text.lines().find_map(|l| {
        let (k, v) = l.split_once(':')?;
        (k == field).then(|| v.trim().to_string())
    })
}

/// A `kB` field of /proc/self/status (`VmLck`, `VmSize`).
pub(super) fn status_kb(field: &str) -> Option<u64> {
    read_status_field("/proc/self/status", field)?
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

pub(super) fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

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

/// Minor page faults of the calling thread so far.
pub(super) fn thread_minor_faults() -> Option<i64> {
    // SAFETY: rusage is plain data.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: the pointer is valid; RUSAGE_THREAD is the calling thread.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut ru) };
    (rc == 0).then_some(ru.ru_minflt)
}

pub(super) fn page_size() -> usize {
    // SAFETY: sysconf has no preconditions.
    let v = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    usize::try_from(v).ok().filter(|&p| p > 0).unwrap_or(4096)
}

/// Bytes of stack left below the current frame of the calling thread, if the C library can tell.
pub(super) fn stack_room_bytes() -> Option<usize> {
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

/// The calling thread's timer slack in nanoseconds (`prctl(PR_GET_TIMERSLACK)`).
pub fn current_timer_slack_ns() -> Option<u64> {
    // SAFETY: PR_GET_TIMERSLACK reads a value of the calling thread.
    let v = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) };
    u64::try_from(v).ok()
}

pub(super) fn is_realtime_thread() -> bool {
    matches!(current_thread_sched(), Ok((p, _)) if p == libc::SCHED_FIFO || p == libc::SCHED_RR)
}
