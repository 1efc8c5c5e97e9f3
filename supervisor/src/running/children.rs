//! `eha run`'s two child processes: finding the binaries (eha-plant, eha-control), starting them with the run
//! configuration, reaping them by pid, stopping them (SIGTERM, then SIGKILL), and how they ended.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::error::CliError;

/// The two binaries: next to this executable, or in `--bin-dir`.
pub struct Binaries {
    pub plant: PathBuf,
    pub control: PathBuf,
}

/// Finds both binaries; a missing one is an invalid-argument error that says how to build it.
pub fn find_binaries(bin_dir: Option<&Path>) -> Result<Binaries, CliError> {
    let dir = match bin_dir {
        Some(d) => d.to_path_buf(),
        None => std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(Path::to_path_buf))
            .ok_or_else(|| {
                CliError::infra("cannot tell where this executable is; give --bin-dir")
            })?,
    };
    let find = |name: &str| {
        let p = dir.join(name);
        if p.is_file() {
            Ok(p)
        } else {
            Err(CliError::invalid(format!(
                "missing binary {name} in {} (build with `cargo build --release --workspace`, or give --bin-dir)",
                dir.display()
            )))
        }
    };
    Ok(Binaries {
        plant: find("eha-plant")?,
        control: find("eha-control")?,
    })
}

/// The two children: spawned, watched, reaped by pid.
pub(super) struct Children {
    plant: Child,
    control: Child,
    plant_status: Option<std::process::ExitStatus>,
    control_status: Option<std::process::ExitStatus>,
}

/// How the children ended.
pub(super) struct ExitSummary {
    pub ok: bool,
    pub plant: String,
    pub control: String,
}

impl Children {
    /// Starts both with `--config CONFIG`, their output in `plant.log` and `control.log` of `dir`.
    pub(super) fn spawn(bins: &Binaries, config: &str, dir: &Path) -> Result<Children, CliError> {
        let start = |bin: &Path, log: &str| -> Result<Child, CliError> {
            let log_path = dir.join(log);
            let out = std::fs::File::create(&log_path)
                .map_err(|e| CliError::infra(format!("{}: {e}", log_path.display())))?;
            let err = out
                .try_clone()
                .map_err(|e| CliError::infra(format!("{}: {e}", log_path.display())))?;
            Command::new(bin)
                .arg("--config")
                .arg(config)
                .stdin(Stdio::null())
                .stdout(out)
                .stderr(err)
                .spawn()
                .map_err(|e| CliError::infra(format!("{}: cannot start: {e}", bin.display())))
        };
        let plant = start(&bins.plant, "plant.log")?;
        let control = match start(&bins.control, "control.log") {
            Ok(c) => c,
            Err(e) => {
                let mut plant = plant;
                let _ = plant.kill();
                let _ = plant.wait();
                return Err(e);
            }
        };
        Ok(Children {
            plant,
            control,
            plant_status: None,
            control_status: None,
        })
    }

    /// The pids (plant, control).
    pub(super) fn pids(&self) -> [u32; 2] {
        [self.plant.id(), self.control.id()]
    }

    /// Whether each has exited (plant, control), as of the last poll.
    pub(super) fn exited(&self) -> [bool; 2] {
        [self.plant_status.is_some(), self.control_status.is_some()]
    }

    /// Reaps what has exited, without waiting.
    pub(super) fn poll(&mut self) {
        if self.plant_status.is_none() {
            self.plant_status = self.plant.try_wait().ok().flatten();
        }
        if self.control_status.is_none() {
            self.control_status = self.control.try_wait().ok().flatten();
        }
    }

    pub(super) fn all_exited(&mut self) -> bool {
        self.poll();
        self.plant_status.is_some() && self.control_status.is_some()
    }

    /// One that has exited before the run (both are stopped then): which, and how.
    pub(super) fn exited_early(&mut self) -> Option<String> {
        self.poll();
        if let Some(s) = self.plant_status {
            self.stop();
            return Some(format!("eha-plant exited ({s})"));
        }
        if let Some(s) = self.control_status {
            self.stop();
            return Some(format!("eha-control exited ({s})"));
        }
        None
    }

    /// SIGTERM both, then SIGKILL what is left after 2 s; reaps both.
    pub(super) fn stop(&mut self) {
        for c in [&self.plant, &self.control] {
            // SAFETY: kill on our own child's pid.
            unsafe {
                libc::kill(c.id() as libc::pid_t, libc::SIGTERM);
            }
        }
        let t0 = Instant::now();
        while !self.all_exited() && t0.elapsed() < Duration::from_secs(2) {
            std::thread::sleep(Duration::from_millis(5));
        }
        if self.plant_status.is_none() {
            let _ = self.plant.kill();
            self.plant_status = self.plant.wait().ok();
        }
        if self.control_status.is_none() {
            let _ = self.control.kill();
            self.control_status = self.control.wait().ok();
        }
    }

    pub(super) fn exit_summary(&mut self) -> ExitSummary {
        self.poll();
        let d = |s: Option<std::process::ExitStatus>, who: &str| match s {
            Some(s) if s.success() => (true, format!("{who} exited 0")),
            Some(s) => (false, format!("{who} {s}")),
            None => (false, format!("{who} still running")),
        };
        let (a, plant) = d(self.plant_status, "eha-plant");
        let (b, control) = d(self.control_status, "eha-control");
        ExitSummary {
            ok: a && b,
            plant,
            control,
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        if !self.all_exited() {
            self.stop();
        }
    }
}
