//! The run configuration the supervisor hands to `eha-plant` and `eha-control` (`run.toml` in the run
//! directory): what to run, how, and where to write. Floats that must reach the processes bit for bit (the
//! plant's trim, which the controller's trim starts from) travel as their IEEE-754 bits.

use serde::{Deserialize, Serialize};

/// How the two processes are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunMode {
    /// Time-triggered on CLOCK_MONOTONIC with logical execution time.
    Realtime,
    /// No wall clock: each side waits for the other's sample of the tick it needs.
    Lockstep,
}

impl RunMode {
    pub fn name(self) -> &'static str {
        match self {
            RunMode::Realtime => "realtime",
            RunMode::Lockstep => "lockstep",
        }
    }
}

/// Placement and priority of one real-time process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Placement {
    /// CPU to pin to (None: leave the affinity alone).
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority (None: normal scheduling, as lockstep always is).
    pub priority: Option<u8>,
    /// Real time: hold the PM QoS request `/dev/cpu_dma_latency` = 0 us for the process's life
    /// (`rt_core::os::pm_qos`). Files written before the request existed read as false (they held none).
    #[serde(default)]
    pub pm_qos: bool,
}

/// The plant's trim, as IEEE-754 bits in hex (TOML integers are signed 64-bit): x_jack_m,
/// elevator_angle_rad, isq_a, omega_motor_rad_s, p1_abs_pa, p2_abs_pa.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrimBits(pub Vec<String>);

impl TrimBits {
    pub fn from_values(v: [f64; 6]) -> TrimBits {
        TrimBits(v.iter().map(|x| format!("{:016x}", x.to_bits())).collect())
    }
    /// The values, or None when the field is malformed.
    pub fn values(&self) -> Option<[f64; 6]> {
        if self.0.len() != 6 {
            return None;
        }
        let mut out = [0.0; 6];
        for (o, s) in out.iter_mut().zip(&self.0) {
            *o = f64::from_bits(u64::from_str_radix(s, 16).ok()?);
        }
        Some(out)
    }
}

/// Everything a process needs besides the scenario and parameter files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub run_id: String,
    pub mode: RunMode,
    pub period_ns: u64,
    pub outer_loop_divider: u32,
    /// Logical ticks of the run.
    pub ticks: u64,
    /// The plant's stall policy in real time: "re-anchor" or "catch-up".
    pub plant_stall_policy: String,
    pub trim: TrimBits,
    pub plant: Placement,
    pub control: Placement,
    /// The resolved scenario, and the plant's and the controller's parameter files.
    pub scenario_file: String,
    pub plant_params_file: String,
    pub controller_params_file: String,
    /// The run directory (the processes write their loop histograms there at exit).
    pub run_dir: String,
    /// The shared-memory record rings the supervisor created.
    pub plant_ring: String,
    pub control_ring: String,
    /// Lockstep only: the longest wait for the peer's sample (the plant's for u_j, the controller's for
    /// y_k) before the run fails, ns.
    pub lockstep_timeout_ns: u64,
    /// Both modes: the longest wait for the peers to connect and for the supervisor's start, ns.
    pub start_timeout_ns: u64,
    /// Real time only: the controller's longest wait for the plant's next sample before the run fails (a
    /// plant silent this long is gone; the supervisor latches long before), ns. Files written before the
    /// field existed read as 0 (only `eha replay` reads them, and it runs no loop).
    #[serde(default)]
    pub realtime_sample_wait_ns: u64,
    /// Injected misses (tests, studies): the controller computes and records u_k for these ticks but does
    /// not publish it, so the plant finds it missing (a late command) exactly there. Sorted.
    #[serde(default)]
    pub withhold_command_ticks: Vec<u64>,
}

impl RunConfig {
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
    pub fn from_toml(text: &str) -> Result<RunConfig, RunConfigError> {
        toml::from_str(text).map_err(RunConfigError)
    }
}

/// Why a `run.toml` was refused: the TOML parser's message, on one line.
#[derive(Debug, thiserror::Error)]
#[error("{}", .0.message().replace('\n', " "))]
pub struct RunConfigError(#[source] toml::de::Error);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trim_bits_round_trip_exactly() {
        let v = [
            -0.0123456789,
            0.1527,
            44.000000001,
            -1e-300,
            7.1e6,
            f64::MIN_POSITIVE,
        ];
        let t = TrimBits::from_values(v);
        let back = t.values().unwrap();
        for (a, b) in v.iter().zip(back) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert!(TrimBits(vec!["zz".into()]).values().is_none());
    }

    #[test]
    fn a_placement_without_pm_qos_reads_as_not_requesting_it() {
        #[derive(Deserialize)]
        struct P {
            p: Placement,
        }
        let old: P = toml::from_str("[p]\ncpu = 1\npriority = 80\n").unwrap();
        assert!(!old.p.pm_qos);
        let new: P = toml::from_str("[p]\ncpu = 1\npriority = 80\npm_qos = true\n").unwrap();
        assert!(new.p.pm_qos);
    }
}
