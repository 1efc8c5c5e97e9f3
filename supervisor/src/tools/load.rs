//! Background load for `eha bench --load`: the built-in generator or stress-ng, both at normal priority
//! (SCHED_OTHER, nice 0), started before the measurement and stopped (threads joined, stress-ng killed by
//! pid) when the bench ends, whatever happens.
//!
//! The built-in generator has three kinds of threads, none pinned (the scheduler spreads them over every
//! CPU, the bench's included):
//! - one CPU spinner per available CPU: integer arithmetic in a loop, checking the stop flag;
//! - one memory streamer: writes one byte per 64-byte cache line over a [`MEM_BYTES`] buffer, again and
//!   again (evicts the caches and the TLB the measured loops use);
//! - one syscall thread: getpid, nanosleep(0) and a 64-byte write to /dev/null in a loop (kernel entries,
//!   scheduler passes).

use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use serde::Serialize;

use crate::error::CliError;

/// Buffer the memory streamer walks over: far above the last-level cache of this class of machine.
pub const MEM_BYTES: usize = 64 << 20;
/// Stride of the memory streamer: one cache line.
const CACHE_LINE: usize = 64;

/// Which background load.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoadKind {
    None,
    Builtin,
    StressNg,
}

impl LoadKind {
    /// Parses `--load`; the error names the flag and the valid values.
    pub fn parse(text: &str) -> Result<LoadKind, CliError> {
        match text {
            "none" => Ok(LoadKind::None),
            "builtin" => Ok(LoadKind::Builtin),
            "stress-ng" => Ok(LoadKind::StressNg),
            other => Err(CliError::invalid(format!(
                "--load {other}: not a load (valid none, builtin, stress-ng)"
            ))),
        }
    }
}

/// What load ran, for the report.
#[derive(Debug, Clone, Serialize)]
pub struct LoadDescription {
    pub kind: LoadKind,
    /// Human-readable: threads or the stress-ng command line.
    pub what: String,
    pub cpu_threads: usize,
    pub memory_bytes: usize,
    pub syscall_threads: usize,
    /// Work done, counted by the built-in threads when stopped (spinner loops, lines written, syscalls).
    pub spins: u64,
    pub lines_touched: u64,
    pub syscalls: u64,
}

/// A running load; [`Load::stop`] (or Drop) ends it.
pub struct Load {
    desc: LoadDescription,
    stop: Arc<AtomicBool>,
    counters: Arc<[AtomicU64; 3]>,
    threads: Vec<JoinHandle<()>>,
    child: Option<Child>,
}

/// Where stress-ng is, if installed (searched on PATH).
pub fn stress_ng_path() -> Option<std::path::PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join("stress-ng"))
        .find(|p| p.is_file())
}

impl Load {
    /// Checks that the load can start (stress-ng installed) before anything runs.
    pub fn check(kind: LoadKind) -> Result<(), CliError> {
        if kind == LoadKind::StressNg && stress_ng_path().is_none() {
            return Err(CliError::invalid(
                "--load stress-ng: stress-ng is not installed (not on PATH); valid here: none, builtin",
            ));
        }
        Ok(())
    }

    /// Starts `kind` on `cpus` CPUs' worth of spinners; `max_s` bounds stress-ng's own run time.
    pub fn start(kind: LoadKind, cpus: usize, max_s: u64) -> Result<Load, CliError> {
        let stop = Arc::new(AtomicBool::new(false));
        let counters: Arc<[AtomicU64; 3]> = Arc::new(Default::default());
        let mut load = Load {
            desc: LoadDescription {
                kind,
                what: "none".into(),
                cpu_threads: 0,
                memory_bytes: 0,
                syscall_threads: 0,
                spins: 0,
                lines_touched: 0,
                syscalls: 0,
            },
            stop,
            counters,
            threads: Vec::new(),
            child: None,
        };
        match kind {
            LoadKind::None => {}
            LoadKind::Builtin => load.start_builtin(cpus.max(1))?,
            LoadKind::StressNg => load.start_stress_ng(cpus.max(1), max_s)?,
        }
        Ok(load)
    }

    fn spawn(&mut self, name: String, f: impl FnOnce() + Send + 'static) -> Result<(), CliError> {
        let h = std::thread::Builder::new()
            .name(name)
            .spawn(move || {
                normal_priority();
                f()
            })
            .map_err(|e| CliError::infra(format!("cannot start a load thread: {e}")))?;
        self.threads.push(h);
        Ok(())
    }

    fn start_builtin(&mut self, cpus: usize) -> Result<(), CliError> {
        for i in 0..cpus {
            let (stop, c) = (self.stop.clone(), self.counters.clone());
            self.spawn(format!("eha-load-cpu{i}"), move || spin(&stop, &c[0]))?;
        }
        let (stop, c) = (self.stop.clone(), self.counters.clone());
        self.spawn("eha-load-mem".into(), move || stream_memory(&stop, &c[1]))?;
        let (stop, c) = (self.stop.clone(), self.counters.clone());
        self.spawn("eha-load-sys".into(), move || syscalls(&stop, &c[2]))?;
        self.desc.what = format!(
            "built-in at normal priority: {cpus} CPU spinner(s), 1 memory streamer over {} MiB, 1 syscall thread \
             (getpid, nanosleep(0), write to /dev/null)",
            MEM_BYTES >> 20
        );
        self.desc.cpu_threads = cpus;
        self.desc.memory_bytes = MEM_BYTES;
        self.desc.syscall_threads = 1;
        Ok(())
    }

    fn start_stress_ng(&mut self, cpus: usize, max_s: u64) -> Result<(), CliError> {
        let exe = stress_ng_path().ok_or_else(|| {
            CliError::invalid(
                "--load stress-ng: stress-ng is not installed (valid here: none, builtin)",
            )
        })?;
        let args = [
            "--cpu".to_string(),
            cpus.to_string(),
            "--vm".into(),
            "1".into(),
            "--vm-bytes".into(),
            format!("{}M", MEM_BYTES >> 20),
            "--sysinfo".into(),
            "1".into(),
            "--timeout".into(),
            format!("{max_s}s"),
            "--quiet".into(),
        ];
        let child = Command::new(&exe)
            .args(&args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| CliError::infra(format!("cannot start {}: {e}", exe.display())))?;
        self.child = Some(child);
        self.desc.what = format!("stress-ng {}", args.join(" "));
        self.desc.cpu_threads = cpus;
        self.desc.memory_bytes = MEM_BYTES;
        self.desc.syscall_threads = 1;
        Ok(())
    }

    /// Stops the load (threads joined, stress-ng killed by pid and reaped) and says what it was.
    pub fn stop(mut self) -> LoadDescription {
        self.end();
        self.desc.clone()
    }

    fn end(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for h in self.threads.drain(..) {
            let _ = h.join();
        }
        if let Some(mut c) = self.child.take() {
            let _ = c.kill(); // SIGKILL to stress-ng's pid; its workers die with their parent's group
            let _ = c.wait();
        }
        self.desc.spins = self.counters[0].load(Ordering::Relaxed);
        self.desc.lines_touched = self.counters[1].load(Ordering::Relaxed);
        self.desc.syscalls = self.counters[2].load(Ordering::Relaxed);
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.end();
    }
}

/// Load threads run at SCHED_OTHER whatever the parent inherited (a spinning SCHED_FIFO thread would
/// starve the CPU).
fn normal_priority() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_setscheduler on the calling thread (0) with a valid parameter block.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
}

fn spin(stop: &AtomicBool, count: &AtomicU64) {
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut n = 0u64;
    while !stop.load(Ordering::Relaxed) {
        for _ in 0..10_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
        }
        std::hint::black_box(x);
        n += 1;
    }
    count.store(n, Ordering::Relaxed);
}

fn stream_memory(stop: &AtomicBool, count: &AtomicU64) {
    let mut buf = vec![0u8; MEM_BYTES];
    let mut n = 0u64;
    let mut v = 0u8;
    while !stop.load(Ordering::Relaxed) {
        v = v.wrapping_add(1);
        for chunk in buf.chunks_mut(1 << 20) {
            for i in (0..chunk.len()).step_by(CACHE_LINE) {
                chunk[i] = v;
            }
            n += (chunk.len() / CACHE_LINE) as u64;
            if stop.load(Ordering::Relaxed) {
                break;
            }
        }
        std::hint::black_box(&buf);
    }
    count.store(n, Ordering::Relaxed);
}

fn syscalls(stop: &AtomicBool, count: &AtomicU64) {
    use std::io::Write as _;
    let mut null = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/null")
        .ok();
    let line = [b'x'; 64];
    let zero = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    let mut n = 0u64;
    while !stop.load(Ordering::Relaxed) {
        // SAFETY: getpid has no preconditions; nanosleep reads a valid timespec, remainder may be null.
        unsafe {
            libc::getpid();
            libc::nanosleep(&zero, std::ptr::null_mut());
        }
        if let Some(f) = null.as_mut() {
            let _ = f.write(&line);
        }
        n += 3;
    }
    count.store(n, Ordering::Relaxed);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn load_names_parse_and_bad_ones_name_the_flag() {
        assert_eq!(LoadKind::parse("none").unwrap(), LoadKind::None);
        assert_eq!(LoadKind::parse("builtin").unwrap(), LoadKind::Builtin);
        assert_eq!(LoadKind::parse("stress-ng").unwrap(), LoadKind::StressNg);
        let e = LoadKind::parse("heavy").unwrap_err();
        assert_eq!(e.exit_code(), crate::error::EXIT_INVALID);
        assert!(e.to_string().starts_with("--load heavy"), "{e}");
    }

    #[test]
    fn builtin_load_starts_works_and_stops() {
        let load = Load::start(LoadKind::Builtin, 1, 10).unwrap();
        let d = load.stop();
        assert_eq!((d.cpu_threads, d.syscall_threads), (1, 1));
        assert_eq!(d.memory_bytes, MEM_BYTES);
        assert!(d.what.contains("normal priority"));
    }

    #[test]
    fn stress_ng_is_refused_with_exit_2_when_missing() {
        match Load::check(LoadKind::StressNg) {
            Ok(()) => assert!(stress_ng_path().is_some()),
            Err(e) => {
                assert_eq!(e.exit_code(), crate::error::EXIT_INVALID);
                assert!(e.to_string().contains("stress-ng is not installed"), "{e}");
            }
        }
    }
}
