//! The applied inputs of a two-process run: every input that reached the logical timeline from outside it,
//! and the tick where it took effect (late commands, unanswered samples, the supervisor's latches and
//! resets, delivered process faults). `eha run` writes them to `schedule.json` in the run directory (the
//! file keeps that name, so run directories of every version read alike); with them `eha replay` re-executes
//! both sides in one process and must reproduce the run's trace hash (docs/DESIGN.md section 2, contract 3).
//! Not to be confused with `rt_core::exec::schedule`, the release arithmetic of the loops.

use serde::{Deserialize, Serialize};

/// What a run's timeline took from the outside world.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct AppliedInputs {
    pub schema_version: u32,
    /// Ticks of the run.
    pub ticks: u64,
    /// Ticks whose sample the controller did not answer.
    pub controller_skipped: Vec<u64>,
    /// (tick, command tick applied) where the plant applied anything but u_{k-1} (a late command: the newest
    /// older one held; -1 = the trim command).
    pub applied_exceptions: Vec<(u64, i64)>,
    /// Ticks at which the plant applied the supervisor's interlock.
    #[serde(default)]
    pub plant_interlock: Vec<u64>,
    /// Ticks at which the plant's supervisor watch tripped (heartbeat lost, or the death signal).
    #[serde(default)]
    pub plant_supervisor_lost: Vec<u64>,
    /// Ticks at which the plant applied a reset from the interlock channel (the scenario's own resets are
    /// part of the scenario, not listed).
    #[serde(default)]
    pub plant_resets: Vec<u64>,
    /// Ticks at which the controller applied the supervisor's interlock.
    #[serde(default)]
    pub control_interlock: Vec<u64>,
    /// Ticks at which the controller applied a reset from the interlock channel.
    #[serde(default)]
    pub control_resets: Vec<u64>,
    /// Process faults the supervisor delivered (signals), with the plant's tick at delivery.
    #[serde(default)]
    pub delivered: Vec<super::guard::Delivered>,
}

impl AppliedInputs {
    /// The interlock's inputs from outside the timeline, as the merged records showed them: where each
    /// process applied the supervisor's latch or a published reset (the scenario's own resets are part of
    /// the scenario, not listed), where the plant lost the supervisor.
    pub fn take_interlock_from(
        &mut self,
        seen: &super::merge::InterlockSeen,
        scenario: &rt_core::contract::scenario::Scenario,
        period_ns: u64,
    ) {
        let scenario_resets: Vec<u64> = scenario.interlock.reset_ticks(period_ns).collect();
        let lost = rt_core::contract::payloads::InterlockReason::SupervisorLost.as_u32();
        let outside = |v: &[u64]| -> Vec<u64> {
            v.iter()
                .copied()
                .filter(|k| !scenario_resets.contains(k))
                .collect()
        };
        self.plant_interlock = seen.plant_interlock.clone();
        self.plant_supervisor_lost = seen
            .plant_trips
            .iter()
            .filter(|t| t.1 == lost)
            .map(|t| t.0)
            .collect();
        self.plant_resets = outside(&seen.plant_resets);
        self.control_interlock = seen.control_interlock.clone();
        self.control_resets = outside(&seen.control_resets);
    }

    /// The command tick the plant applied at tick `k` (None: the trim command).
    pub fn applied_at(&self, k: u64, cursor: &mut usize) -> Option<u64> {
        while *cursor < self.applied_exceptions.len() && self.applied_exceptions[*cursor].0 < k {
            *cursor += 1;
        }
        match self.applied_exceptions.get(*cursor) {
            Some(&(t, a)) if t == k => u64::try_from(a).ok(),
            _ => k.checked_sub(1),
        }
    }
}
