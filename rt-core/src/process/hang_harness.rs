//! The harness side of a `supervisor_hang` (docs/FAULTS.md): a stopped supervisor cannot resume itself, so
//! whoever starts the run (a test, `eha campaign run`) stops and resumes it. The run's `pids.json`,
//! written after the start, gives the supervisor's pid and the run's time base (tick 0's release on
//! CLOCK_MONOTONIC and the period); [`hang`] sleeps to a tick's time, sends SIGSTOP, sleeps the
//! duration and sends SIGCONT. `eha run` refuses a real-time supervisor hang unless
//! [`HARNESS_ENV`] is set in its environment, which says such a harness is there.

use std::path::Path;
use std::time::{Duration, Instant};

/// Set (to any value) in `eha run`'s environment by a harness that delivers supervisor hangs.
pub const HARNESS_ENV: &str = "EHA_HANG_HARNESS";

/// What `pids.json` says of a started run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
pub struct RunPids {
    pub supervisor: u32,
    pub plant: u32,
    pub control: u32,
    /// Tick 0's release, CLOCK_MONOTONIC ns.
    pub anchor_ns: u64,
    pub period_ns: u64,
}

/// Why a hang could not be delivered.
#[derive(Debug, thiserror::Error)]
pub enum HarnessError {
    #[error(
        "{path}: no pids.json with the run's anchor within {waited_s} s (the run did not start)"
    )]
    NoPids { path: String, waited_s: u64 },
    #[error("kill({pid}, {signal}): {source}")]
    Signal {
        pid: u32,
        signal: &'static str,
        source: std::io::Error,
    },
}

/// Waits (polling) for `dir/pids.json` with the anchor, for at most `timeout`; `alive` says whether the
/// run is still going (its process not exited), so a run that fails early is not waited for.
pub fn await_pids(
    dir: &Path,
    timeout: Duration,
    mut alive: impl FnMut() -> bool,
) -> Result<RunPids, HarnessError> {
    let path = dir.join("pids.json");
    let t0 = Instant::now();
    loop {
        if let Some(p) = std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<RunPids>(&t).ok())
        {
            return Ok(p);
        }
        if t0.elapsed() > timeout || !alive() {
            return Err(HarnessError::NoPids {
                path: path.display().to_string(),
                waited_s: timeout.as_secs(),
            });
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn signal(pid: u32, sig: i32, name: &'static str) -> Result<(), HarnessError> {
    // SAFETY: a signal to a pid the run wrote down (the caller's own grandchild).
    if unsafe { libc::kill(pid as libc::pid_t, sig) } != 0 {
        return Err(HarnessError::Signal {
            pid,
            signal: name,
            source: std::io::Error::last_os_error(),
        });
    }
    Ok(())
}

/// Stops `pid` at tick `tick` of the run's time base (anchor + tick T) and resumes it `duration_ns` later.
/// The plant's timeline may have shifted by the stalls it re-anchored over; the hang is placed on the
/// nominal one. Returns the CLOCK_MONOTONIC times of the SIGSTOP and the SIGCONT.
pub fn hang(
    pid: u32,
    pids: &RunPids,
    tick: u64,
    duration_ns: u64,
) -> Result<(u64, u64), HarnessError> {
    use crate::exec::clock::{Clock, MonotonicClock};
    latency::baseline::sleep_until_ns(pids.anchor_ns + tick * pids.period_ns);
    let stop = MonotonicClock.now_ns();
    signal(pid, libc::SIGSTOP, "SIGSTOP")?;
    latency::baseline::sleep_until_ns(stop + duration_ns);
    let cont = MonotonicClock.now_ns();
    signal(pid, libc::SIGCONT, "SIGCONT")?;
    Ok((stop, cont))
}
