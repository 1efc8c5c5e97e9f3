//! What a real-time process asks of the OS (the executor, [`crate::exec`], only runs the loop): the setup of
//! a thread (and of its process, for memory locking), each step verified by reading the state back from the
//! OS and reported as *requested* vs *in effect*, and the PM QoS request it holds while it runs.
//!
//! - [`request`]: what a thread asks for ([`RtRequest`]) and its validation ([`validate`], [`RtSetupError`]).
//! - [`setup`]: the steps ([`apply_to_current_thread`]), applied and read back.
//! - [`report`]: what came of each step ([`RtReport`], [`RtStep`], [`Verdict`]).
//! - [`probe`]: reading the OS state back (CPUs online and allowed, scheduling policy, timer slack, limits,
//!   capabilities, page faults).
//! - [`cpu_list`]: the kernel's CPU list syntax (`0-3,5`), parsed and written.
//! - [`pm_qos`]: the PM QoS request (`/dev/cpu_dma_latency` held at 0 us) a real-time process keeps while it
//!   runs, reported as requested vs in effect.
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

pub mod cpu_list;
pub mod pm_qos;
pub mod probe;
pub mod report;
pub mod request;
pub mod setup;

pub use cpu_list::{format_cpu_list, parse_cpu_list, CpuListError};
pub use probe::{
    available_cpus, current_thread_sched, current_thread_sched_text, current_timer_slack_ns,
    online_cpus, policy_name, process_allowed_cpus, thread_allowed_cpus, CpuProbeError,
};
pub use report::{rt_report_line, RtReport, RtStep, Verdict};
pub use request::{validate, RtRequest, RtSetupError, FIFO_PRIORITY_MAX, FIFO_PRIORITY_MIN};
pub use setup::apply_to_current_thread;
