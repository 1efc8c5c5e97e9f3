//! The `[integrator]` parameters: the plant's fixed-step integration (tick and RK4 substeps), and their valid
//! ranges.

use super::error::ParamError;
use super::range::check_int;
use serde::{Deserialize, Serialize};

/// Fixed-step integration of the plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorParams {
    /// The plant's tick, integer ns (the executor's base period).
    pub tick_period_ns: u64,
    /// RK4 substeps inside one tick.
    pub substeps_per_tick: u32,
}

impl IntegratorParams {
    /// The tick in seconds.
    pub fn tick_s(&self) -> f64 {
        self.tick_period_ns as f64 * 1e-9
    }
    /// The substep in seconds.
    pub fn substep_s(&self) -> f64 {
        self.tick_s() / f64::from(self.substeps_per_tick.max(1))
    }
}

impl IntegratorParams {
    /// Checks every value of the `[integrator]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let g = self;
        check_int(
            "integrator.tick_period_ns",
            g.tick_period_ns,
            1_000,
            100_000_000,
        )?;
        check_int(
            "integrator.substeps_per_tick",
            u64::from(g.substeps_per_tick),
            1,
            10_000,
        )?;
        Ok(())
    }
}
