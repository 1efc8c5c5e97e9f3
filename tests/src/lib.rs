//! Helpers of the cross-process tests: find the release binaries, name runs uniquely, and end every process
//! a test starts, even when the test fails.
//!
//! The tests run the release binaries, which `cargo build --release` builds first (`.ci/run` does): a debug
//! build cannot keep a 10 kHz loop, and `cargo test` does not build another package's binaries.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The directory cargo builds into: `$CARGO_TARGET_DIR` if set (a relative one is taken from the workspace
/// root, where cargo is run), else `<workspace>/target`.
pub fn target_dir() -> PathBuf {
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) if !dir.is_empty() => {
            let dir = PathBuf::from(dir);
            if dir.is_absolute() {
                dir
            } else {
                workspace.join(dir)
            }
        }
        _ => workspace.join("target"),
    }
}

/// The path of release binary `name` (`eha`, `eha-plant`, `eha-control`).
///
/// # Panics
/// When the binary is missing, with the command that builds it.
pub fn release_bin(name: &str) -> PathBuf {
    let path = target_dir().join("release").join(name);
    if !path.is_file() {
        panic!(
            "release binary {name} missing at {}: run `cargo build --release` first (.ci/run does)",
            path.display()
        );
    }
    path
}

/// A run id no other test of this machine uses at the same time: `t<pid>-<n>-<µs since the epoch>`, letters,
/// digits and dashes only (usable in iceoryx2 service names and file names).
pub fn unique_run_id() -> String {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let micros = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros());
    format!("t{}-{n}-{micros}", std::process::id())
}

/// Owns a child process: kills it (SIGKILL, by pid) and reaps it when dropped, so a failing test leaves
/// nothing running.
#[derive(Debug)]
pub struct ChildGuard {
    child: Option<Child>,
}

impl ChildGuard {
    /// Spawns `cmd` under a guard.
    pub fn spawn(cmd: &mut Command) -> std::io::Result<ChildGuard> {
        Ok(ChildGuard {
            child: Some(cmd.spawn()?),
        })
    }

    /// Guards a child already spawned.
    pub fn new(child: Child) -> ChildGuard {
        ChildGuard { child: Some(child) }
    }

    /// The child's pid.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// The child itself, e.g. to take its pipes.
    pub fn child_mut(&mut self) -> &mut Child {
        self.child.as_mut().expect("child already reaped")
    }

    /// Waits up to `timeout` for the child to exit (polling every 10 ms). `None`: still running; the guard
    /// still owns it and kills it when dropped.
    pub fn wait_timeout(&mut self, timeout: Duration) -> std::io::Result<Option<ExitStatus>> {
        let deadline = Instant::now() + timeout;
        let child = self.child_mut();
        loop {
            if let Some(status) = child.try_wait()? {
                return Ok(Some(status));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Kills the child now (SIGKILL by pid) and reaps it.
    pub fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            if let Ok(None) = child.try_wait() {
                if let Ok(pid) = libc::pid_t::try_from(child.id()) {
                    // SAFETY: `pid` is our own unreaped child, so it cannot have been reused.
                    unsafe { libc::kill(pid, libc::SIGKILL) };
                }
            }
            let _ = child.wait();
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        self.kill();
    }
}

/// What a finished child printed and how it ended.
#[derive(Debug)]
pub struct Finished {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

/// Runs `cmd` to completion with stdout and stderr captured; kills it and panics if it runs past
/// `timeout`.
pub fn run_with_timeout(cmd: &mut Command, timeout: Duration) -> Finished {
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut guard = ChildGuard::spawn(cmd).unwrap_or_else(|e| panic!("cannot start {cmd:?}: {e}"));
    let drain = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut text = String::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_string(&mut text);
            }
            text
        })
    };
    let out = drain(guard.child_mut().stdout.take().map(|p| Box::new(p) as _));
    let err = drain(guard.child_mut().stderr.take().map(|p| Box::new(p) as _));
    let status = match guard.wait_timeout(timeout) {
        Ok(Some(s)) => s,
        Ok(None) => {
            guard.kill();
            panic!("{cmd:?} still running after {timeout:?}: killed");
        }
        Err(e) => panic!("waiting for {cmd:?}: {e}"),
    };
    Finished {
        status,
        stdout: out.join().unwrap_or_default(),
        stderr: err.join().unwrap_or_default(),
    }
}

/// The `report.json` a run wrote into `dir`.
pub fn report(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("report.json")).expect("report.json written");
    serde_json::from_str(&text).expect("report.json is JSON")
}

/// `eha ARGS --out OUT` (release binary) to its end, with the report it wrote: it did not panic and it
/// wrote `report.json`.
pub fn run_with_report(args: &[&str], out: &Path) -> (Finished, serde_json::Value) {
    let r = run_with_timeout(
        Command::new(release_bin("eha"))
            .args(args)
            .arg("--out")
            .arg(out),
        Duration::from_secs(300),
    );
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    assert!(
        out.join("report.json").is_file(),
        "{args:?}: {} {}",
        r.stdout,
        r.stderr
    );
    let rep = report(out);
    (r, rep)
}

/// The lines of a refusal on stderr: one line of ours (`eha: error: ...`), or clap's own message for a
/// command-line mistake (`error: ...`, then its tip and usage lines, as clap writes them). Either way the
/// first line says what is wrong.
pub fn refusal_lines(stderr: &str) -> Vec<&str> {
    let lines: Vec<&str> = stderr.lines().collect();
    if lines.first().is_some_and(|l| l.starts_with("error: ")) {
        return lines.into_iter().take(1).collect();
    }
    lines
}

/// A directory removed (with its contents) when dropped.
#[derive(Debug)]
pub struct TempDir {
    path: PathBuf,
}

impl TempDir {
    /// A fresh directory `<base>/<prefix>-<unique run id>`.
    pub fn new_in(base: &Path, prefix: &str) -> std::io::Result<TempDir> {
        let path = base.join(format!("{prefix}-{}", unique_run_id()));
        std::fs::create_dir_all(&path)?;
        Ok(TempDir { path })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

/// Whether the test process runs as root (euid 0).
pub fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// True while process `pid` exists and is not a zombie (exited, not yet reaped counts as gone).
pub fn pid_alive(pid: i64) -> bool {
    if pid <= 0 {
        return false;
    }
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => !s
            .rsplit_once(')')
            .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}

/// Waits (bounded by `timeout`) until process `pid` is gone; panics naming `who` otherwise.
pub fn wait_gone(pid: i64, who: &str, timeout: std::time::Duration) {
    let t0 = std::time::Instant::now();
    while pid_alive(pid) {
        assert!(
            t0.elapsed() < timeout,
            "{who} ({pid}) ended within {timeout:?}"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Starts `eha run SCENARIO --out DIR` (release binary, output discarded) and waits, bounded, for its
/// `pids.json` (written once both processes are ready); returns the guard and the pids.
pub fn spawn_run(scenario: &str, dir: &Path) -> (ChildGuard, serde_json::Value) {
    let g = ChildGuard::spawn(
        Command::new(release_bin("eha"))
            .args(["run", scenario, "--out"])
            .arg(dir)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null()),
    )
    .expect("eha run starts");
    let t0 = std::time::Instant::now();
    while !dir.join("pids.json").is_file() {
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(60),
            "the run started"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let text = std::fs::read_to_string(dir.join("pids.json")).expect("pids.json readable");
    (g, serde_json::from_str(&text).expect("pids.json is JSON"))
}

/// The harness of a supervisor hang: starts `eha run SCENARIO --mode realtime --json --out DIR` (release
/// binary, output discarded) with the harness's variable set, waits for its `pids.json`, stops the
/// supervisor at `t_s` on the run's time base and resumes it `duration_s` later, then waits (bounded by
/// `timeout`) for the run to end. Returns how it ended and the pids; a run that does not end is killed (by
/// pid, through the guard) and the test fails.
pub fn run_with_supervisor_hang(
    scenario: &str,
    dir: &Path,
    t_s: f64,
    duration_s: f64,
    timeout: Duration,
) -> (ExitStatus, rt_core::process::hang_harness::RunPids) {
    use rt_core::process::hang_harness::{await_pids, hang, HARNESS_ENV};
    let mut g = ChildGuard::spawn(
        Command::new(release_bin("eha"))
            .args(["run", scenario, "--mode", "realtime", "--json", "--out"])
            .arg(dir)
            .env(HARNESS_ENV, "1")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null()),
    )
    .expect("eha run starts");
    let pids = await_pids(dir, Duration::from_secs(60), || {
        matches!(g.child_mut().try_wait(), Ok(None))
    })
    .expect("the run started");
    let tick = (t_s * 1e9 / pids.period_ns as f64).round() as u64;
    hang(
        pids.supervisor,
        &pids,
        tick,
        (duration_s * 1e9).round() as u64,
    )
    .expect("the supervisor stopped and resumed");
    let status = g
        .wait_timeout(timeout)
        .expect("waitable")
        .unwrap_or_else(|| panic!("the run ended within {timeout:?} of the hang"));
    (status, pids)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids_are_unique_and_plain() {
        let a = unique_run_id();
        let b = unique_run_id();
        assert_ne!(a, b);
        assert!(
            a.chars().all(|c| c.is_ascii_alphanumeric() || c == '-'),
            "{a}"
        );
    }

    #[test]
    fn missing_release_binary_panics_with_the_build_command() {
        let err = std::panic::catch_unwind(|| release_bin("no-such-binary-xyz")).unwrap_err();
        let msg = err.downcast_ref::<String>().unwrap();
        assert!(
            msg.contains("release binary no-such-binary-xyz missing"),
            "{msg}"
        );
        assert!(msg.contains("cargo build --release"), "{msg}");
    }

    #[test]
    fn guard_kills_its_child_on_drop() {
        let guard = ChildGuard::spawn(Command::new("sleep").arg("1000")).unwrap();
        let pid = guard.pid() as libc::pid_t;
        // SAFETY: signal 0 only checks that the process exists.
        assert_eq!(unsafe { libc::kill(pid, 0) }, 0);
        drop(guard);
        // Reaped by the guard: the pid no longer names our child.
        let mut status = 0;
        // SAFETY: waitpid on a pid that is no longer our child fails with ECHILD.
        let rc = unsafe { libc::waitpid(pid, &mut status, libc::WNOHANG) };
        assert_eq!(rc, -1);
        assert_eq!(
            std::io::Error::last_os_error().raw_os_error(),
            Some(libc::ECHILD)
        );
    }

    #[test]
    fn run_with_timeout_captures_output_and_status() {
        let f = run_with_timeout(
            Command::new("sh").args(["-c", "echo out; echo err >&2; exit 3"]),
            Duration::from_secs(30),
        );
        assert_eq!(f.status.code(), Some(3));
        assert_eq!(f.stdout, "out\n");
        assert_eq!(f.stderr, "err\n");
    }

    #[test]
    fn temp_dir_is_removed_on_drop() {
        let d = TempDir::new_in(&std::env::temp_dir(), "eha-lib-test").unwrap();
        let p = d.path().to_path_buf();
        std::fs::write(p.join("f"), b"x").unwrap();
        drop(d);
        assert!(!p.exists());
    }
}
