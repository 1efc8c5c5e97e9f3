//! The `[faults]` parameters: the constants of the fault models (not the faults a scenario injects), and
//! their valid ranges.

use super::error::ParamError;
use super::range::{check, Range};
use super::step_limited as sl;
use serde::{Deserialize, Serialize};

/// Constants of the fault models.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultModelParams {
    pub inter_turn_short_resistance_ohm: f64,
    pub jam_stiffness_nm_rad: f64,
    pub jam_damping_nm_s_rad: f64,
}

impl FaultModelParams {
    /// Checks every value of the `[faults]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let f = self;
        check(
            "faults.inter_turn_short_resistance_ohm",
            f.inter_turn_short_resistance_ohm,
            Range::above(1e-4, 1e3),
        )?;
        check(
            "faults.jam_stiffness_nm_rad",
            f.jam_stiffness_nm_rad,
            sl::JAM_STIFFNESS_NM_RAD,
        )?;
        check(
            "faults.jam_damping_nm_s_rad",
            f.jam_damping_nm_s_rad,
            sl::JAM_DAMPING_NM_S_RAD,
        )?;
        Ok(())
    }
}
