//! What both real-time processes do around their loop: read the run configuration, ask for a death signal
//! when the parent dies, and turn SIGTERM / SIGINT into a flag the loop polls (no work in the handler).
//!
//! - [`watch`]: the processes' watch of the supervisor, one [`WatchDecision`] per look.
//! - [`status`]: the status a process publishes, its record ring and its allocation counts ([`StatusOut`]).
//! - [`hang_harness`]: the harness side of a supervisor hang (stop and resume the supervisor at a tick).
//! - [`error`]: why the code around the loop failed ([`ProcessError`]).

pub mod error;
pub mod hang_harness;
pub mod status;
pub mod watch;

pub use error::ProcessError;
pub use status::StatusOut;
pub use watch::{SupervisorWatch, WatchDecision};

use std::sync::atomic::{AtomicBool, Ordering};

use crate::contract::run_config::RunConfig;

static STOP: AtomicBool = AtomicBool::new(false);
static PARENT_DIED: AtomicBool = AtomicBool::new(false);

/// The death signal asked for: its own signal, so a dead supervisor is told apart from a stop request
/// (comparing getppid is not enough: a dying multi-threaded parent first hands its children to one of its
/// own threads, so getppid can still name it when the signal comes).
pub const DEATH_SIGNAL: libc::c_int = libc::SIGUSR2;

extern "C" fn on_signal(sig: libc::c_int) {
    if sig == DEATH_SIGNAL {
        PARENT_DIED.store(true, Ordering::Relaxed);
    }
    STOP.store(true, Ordering::Relaxed);
}

/// True once the death signal came (the supervisor died).
#[inline]
pub fn parent_died() -> bool {
    PARENT_DIED.load(Ordering::Relaxed)
}

/// Installs the SIGTERM/SIGINT handler and asks for [`DEATH_SIGNAL`] when the parent (the supervisor) dies
/// (PR_SET_PDEATHSIG): a dead supervisor makes the process go safe and exit. Returns false if the parent was
/// already gone (the death signal would never come).
pub fn install_stop_signals() -> bool {
    // SAFETY: the handler only stores to an atomic; prctl and getppid have no memory preconditions.
    unsafe {
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(DEATH_SIGNAL, on_signal as *const () as libc::sighandler_t);
        libc::prctl(libc::PR_SET_PDEATHSIG, DEATH_SIGNAL);
        libc::getppid() != 1
    }
}

/// The parent's pid now (getppid): compared with the one at start, it tells a dead supervisor (the death
/// signal) from a stop request. A syscall: call it only after [`stop_requested`].
pub fn parent_pid() -> u32 {
    // SAFETY: getppid has no preconditions.
    unsafe { libc::getppid() as u32 }
}

/// True once SIGTERM or SIGINT arrived (or the parent died).
#[inline]
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Reads `--config FILE` from the arguments and loads it. Errors are one line.
pub fn load_config(program: &str) -> Result<RunConfig, ProcessError> {
    let mut args = std::env::args().skip(1);
    let mut path = None;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--config" => path = args.next(),
            "--help" | "-h" => {
                return Err(ProcessError::Usage {
                    program: program.to_string(),
                })
            }
            other => {
                return Err(ProcessError::UnknownArgument {
                    program: program.to_string(),
                    arg: other.to_string(),
                })
            }
        }
    }
    let path = path.ok_or_else(|| ProcessError::MissingConfig {
        program: program.to_string(),
    })?;
    let text = read_file(&path)?;
    RunConfig::from_toml(&text).map_err(|source| ProcessError::RunConfig {
        path: path.into(),
        source,
    })
}

/// Reads a file the supervisor wrote, naming it in the error.
pub fn read_file(path: &str) -> Result<String, ProcessError> {
    std::fs::read_to_string(path).map_err(|e| ProcessError::file(path, e))
}

/// The summaries of `<who>.histograms.json`, one member per histogram in the loop's order, each
/// [`latency::summary::Summary`] with a mean of 0 where it is not finite (an empty histogram).
struct HistogramSummaries(Vec<(String, latency::summary::Summary)>);

impl serde::Serialize for HistogramSummaries {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().map(|(name, summary)| (name, summary)))
    }
}

/// At exit, outside the loop: the loop's histograms (wake-up latency, execution time, sample age, round
/// trip, ...), each as an HdrHistogram percentile file `<dir>/<who>.<name>.percentiles.txt` and one interval
/// of `<dir>/<who>.hlog` (tagged by name), all of them as columns of a cyclictest-format
/// `<dir>/<who>.histogram.txt`, and their summaries in `<dir>/<who>.histograms.json` for the report.
pub fn write_loop_histograms(
    dir: &str,
    who: &str,
    start: std::time::SystemTime,
    length: std::time::Duration,
    hists: &[(&str, &latency::LatencyHist)],
) -> Result<(), ProcessError> {
    use latency::export::{cyclictest, interval_log::IntervalLogWriter, percentiles};
    let dir = std::path::Path::new(dir);
    let err = |p: &std::path::Path, e: std::io::Error| ProcessError::file(p, e);
    let mut summaries = HistogramSummaries(Vec::with_capacity(hists.len()));
    let log_path = dir.join(format!("{who}.hlog"));
    let log_file = std::fs::File::create(&log_path).map_err(|e| err(&log_path, e))?;
    let mut log = IntervalLogWriter::new(std::io::BufWriter::new(log_file), start)
        .map_err(|e| err(&log_path, e))?;
    for (name, h) in hists {
        let path = dir.join(format!("{who}.{name}.percentiles.txt"));
        let mut buf = Vec::new();
        percentiles::write_percentiles(h, &mut buf).map_err(|e| err(&path, e))?;
        std::fs::write(&path, buf).map_err(|e| err(&path, e))?;
        log.write_interval(name, std::time::Duration::ZERO, length, h)
            .map_err(|e| err(&log_path, e))?;
        let s = h.summary();
        let mean_ns = if s.mean_ns.is_finite() {
            s.mean_ns
        } else {
            0.0
        };
        summaries
            .0
            .push((name.to_string(), latency::summary::Summary { mean_ns, ..s }));
    }
    log.flush().map_err(|e| err(&log_path, e))?;
    let hist_path = dir.join(format!("{who}.histogram.txt"));
    let cols: Vec<&latency::LatencyHist> = hists.iter().map(|(_, h)| *h).collect();
    let mut buf = Vec::new();
    cyclictest::write_cyclictest_hist(&cols, 10_000, &mut buf).map_err(|e| err(&hist_path, e))?;
    std::fs::write(&hist_path, buf).map_err(|e| err(&hist_path, e))?;
    let json_path = dir.join(format!("{who}.histograms.json"));
    let text = serde_json::to_string(&summaries).map_err(|source| ProcessError::Json {
        path: json_path.clone(),
        source,
    })?;
    std::fs::write(&json_path, text).map_err(|e| err(&json_path, e))
}

/// The PM QoS request of this process, held from [`setup_thread`] until the process ends (never dropped: the
/// kernel drops the request when the process's files close, however it ends).
static PM_QOS: std::sync::OnceLock<crate::os::pm_qos::PmQos> = std::sync::OnceLock::new();

/// The PM QoS request this process holds, if [`setup_thread`] made one.
pub fn pm_qos() -> Option<&'static crate::os::pm_qos::PmQos> {
    PM_QOS.get()
}

/// Real time: SCHED_FIFO at the placement's priority on its CPU, memory locked, stack and heap prefaulted,
/// timer slack 1 ns, each step verified (a one-line warning per step not obtained), and when the placement
/// asks for it the PM QoS request `/dev/cpu_dma_latency` = 0 us, held for the process's whole life (one
/// line: requested vs in effect, or why it was refused; the run goes on without it). Lockstep: only the CPU.
pub fn setup_thread(
    mode: crate::contract::run_config::RunMode,
    place: &crate::contract::run_config::Placement,
    who: &str,
) {
    use crate::os::{apply_to_current_thread, RtRequest};
    let req = match mode {
        crate::contract::run_config::RunMode::Realtime => RtRequest {
            fifo_priority: place.priority,
            cpus: place.cpu.map(|c| vec![c]),
            lock_memory: true,
            prefault_stack_bytes: 256 * 1024,
            prefault_heap_bytes: 4 << 20,
            timer_slack_ns: Some(1),
        },
        crate::contract::run_config::RunMode::Lockstep => RtRequest {
            cpus: place.cpu.map(|c| vec![c]),
            ..RtRequest::default()
        },
    };
    if mode == crate::contract::run_config::RunMode::Realtime && place.pm_qos {
        let q = PM_QOS.get_or_init(|| crate::os::pm_qos::PmQos::acquire(true));
        match q.warning() {
            Some(w) => eprintln!("{who}: warning: {w}"),
            None => eprintln!("{who}: {}", q.report().line()),
        }
    }
    for w in apply_to_current_thread(&req).warnings() {
        eprintln!("{who}: warning: {w}");
    }
}

/// Waits (bounded) for the supervisor's Run and returns the common anchor; a Stop, SIGTERM/SIGINT or the
/// timeout end the wait with an error.
pub fn wait_for_start(
    interlock: &mut crate::ipc::Subscriber<crate::contract::payloads::InterlockV1>,
    timeout_ns: u64,
) -> Result<u64, ProcessError> {
    use crate::contract::payloads::SupervisorCommand;
    let policy = crate::ipc::WaitPolicy::sleeping(200_000, timeout_ns);
    let (got, _) = crate::ipc::wait::wait_with(&policy, || {
        if stop_requested() {
            return Some(None);
        }
        match interlock.latest() {
            Ok(Some(m)) if m.command == SupervisorCommand::Run.as_u32() && m.anchor_ns > 0 => {
                Some(Some(m.anchor_ns))
            }
            Ok(Some(m)) if m.command == SupervisorCommand::Stop.as_u32() => Some(None),
            _ => None,
        }
    });
    match got {
        Some(Some(anchor)) => Ok(anchor),
        Some(None) => Err(ProcessError::StoppedBeforeStart),
        None => Err(ProcessError::NoStart { timeout_ns }),
    }
}

/// Ends a real-time process: exit code 0 when `outcome` is Ok; otherwise its error on one line and code 3
/// (an infrastructure failure: the supervisor reports it).
pub fn exit(program: &str, outcome: Result<(), String>) -> ! {
    let code = match outcome {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("{program}: error: {e}");
            3
        }
    };
    std::process::exit(code)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_summaries_are_one_json_object_per_histogram_in_the_loop_order() {
        let dir = std::env::temp_dir().join(format!("rt-core-hist-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut wake = latency::LatencyHist::new(1_000_000);
        for ns in [1_000, 2_000, 3_000] {
            wake.record(ns);
        }
        let exec = latency::LatencyHist::new(1_000_000);
        let start = std::time::SystemTime::now();
        let length = std::time::Duration::from_millis(1);
        let dir_s = dir.to_str().unwrap();
        write_loop_histograms(
            dir_s,
            "t",
            start,
            length,
            &[("wake", &wake), ("exec", &exec)],
        )
        .unwrap();
        let text = std::fs::read_to_string(dir.join("t.histograms.json")).unwrap();
        assert!(
            text.starts_with("{\"wake\":{\"count\":3,\"missed\":0,"),
            "{text}"
        );
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["wake"]["count"], 3);
        // (serde_json's parser may miss the last bit of a float; the writer's text is the shortest exact one.)
        let mean = v["wake"]["mean_ns"].as_f64().unwrap();
        assert!((mean - wake.summary().mean_ns).abs() < 1e-9, "{mean}");
        // An empty histogram: zeros, the mean 0 rather than a non-finite number.
        assert_eq!(v["exec"]["count"], 0);
        assert_eq!(v["exec"]["mean_ns"].as_f64(), Some(0.0));
        let keys: Vec<&String> = v["wake"].as_object().unwrap().keys().collect();
        assert_eq!(keys.len(), 11);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
