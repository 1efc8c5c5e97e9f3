//! What both real-time processes do around their loop: read the run configuration, ask for a death signal
//! when the parent dies, and turn SIGTERM / SIGINT into a flag the loop polls (no work in the handler).

use std::sync::atomic::{AtomicBool, Ordering};

use crate::contract::run_config::RunConfig;

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_sig: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

/// Installs the SIGTERM/SIGINT handler and asks for SIGTERM when the parent (the supervisor) dies
/// (PR_SET_PDEATHSIG): a dead supervisor makes the process go safe and exit. Returns false if the parent was
/// already gone (the death signal would never come).
pub fn install_stop_signals() -> bool {
    // SAFETY: the handler only stores to an atomic; prctl and getppid have no memory preconditions.
    unsafe {
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
        libc::getppid() != 1
    }
}

/// True once SIGTERM or SIGINT arrived (or the parent died).
#[inline]
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Reads `--config FILE` from the arguments and loads it. Errors are one line.
pub fn load_config(program: &str) -> Result<RunConfig, String> {
    let mut args = std::env::args().skip(1);
    let mut path = None;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--config" => path = args.next(),
            "--help" | "-h" => {
                return Err(format!(
                "usage: {program} --config RUN.toml (started by `eha run`, which writes the file)"
            ))
            }
            other => {
                return Err(format!(
                    "unknown argument '{other}' (usage: {program} --config RUN.toml)"
                ))
            }
        }
    }
    let path = path
        .ok_or_else(|| format!("missing --config RUN.toml (usage: {program} --config RUN.toml)"))?;
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{path}: {e}"))?;
    RunConfig::from_toml(&text).map_err(|e| format!("{path}: {e}"))
}

/// Reads a file the supervisor wrote, naming it in the error.
pub fn read_file(path: &str) -> Result<String, String> {
    std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))
}

/// At exit, outside the loop: the loop's wake-up latency and execution time as HdrHistogram percentile
/// files (`<dir>/<who>.wake.percentiles.txt`, `<who>.exec.percentiles.txt`), for the supervisor's report.
pub fn write_loop_histograms(
    dir: &str,
    who: &str,
    wake: &latency::LatencyHist,
    exec: &latency::LatencyHist,
) -> Result<(), String> {
    for (what, h) in [("wake", wake), ("exec", exec)] {
        let path = std::path::Path::new(dir).join(format!("{who}.{what}.percentiles.txt"));
        let mut buf = Vec::new();
        latency::export::percentiles::write_percentiles(h, &mut buf)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        std::fs::write(&path, buf).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}
