//! The replay schedule of a two-process run (`schedule.json` in the run directory): every input that reached
//! the logical timeline from outside it. With it `eha replay` re-executes both sides in one process and must
//! reproduce the run's trace hash (DESIGN.md section 2, contract 3).

use serde::{Deserialize, Serialize};

/// What a run's timeline took from the outside world.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Schedule {
    pub schema_version: u32,
    /// Ticks of the run.
    pub ticks: u64,
    /// Ticks whose sample the controller did not answer.
    pub controller_skipped: Vec<u64>,
    /// (tick, command tick applied) where the plant applied anything but u_{k-1} (a late command: the newest
    /// older one held; -1 = the trim command).
    pub applied_exceptions: Vec<(u64, i64)>,
}

impl Schedule {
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
