//! The `[pump]` parameters: the fixed-displacement, variable-speed pump, and their valid ranges.

use super::error::ParamError;
use super::range::{check, pos, Range};
use super::step_limited as sl;
use serde::{Deserialize, Serialize};

/// Fixed-displacement, variable-speed pump.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PumpParams {
    pub displacement_m3_rev: f64,
    pub max_speed_rpm: f64,
    pub internal_leakage_m3_s_pa: f64,
    pub external_leakage_m3_s_pa: f64,
    pub hydromechanical_efficiency: f64,
    pub efficiency_smoothing_rad_s: f64,
}

impl PumpParams {
    /// Checks every value of the `[pump]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let p = self;
        check("pump.displacement_m3_rev", p.displacement_m3_rev, pos(1e-3))?;
        check("pump.max_speed_rpm", p.max_speed_rpm, pos(1e5))?;
        check(
            "pump.internal_leakage_m3_s_pa",
            p.internal_leakage_m3_s_pa,
            sl::PUMP_INTERNAL_LEAKAGE_M3_S_PA,
        )?;
        check(
            "pump.external_leakage_m3_s_pa",
            p.external_leakage_m3_s_pa,
            sl::PUMP_EXTERNAL_LEAKAGE_M3_S_PA,
        )?;
        check(
            "pump.hydromechanical_efficiency",
            p.hydromechanical_efficiency,
            Range::above(0.1, 1.0),
        )?;
        check(
            "pump.efficiency_smoothing_rad_s",
            p.efficiency_smoothing_rad_s,
            Range::above(1e-6, 100.0),
        )?;
        Ok(())
    }
}
