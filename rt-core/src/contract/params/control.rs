//! The `[control]` parameters: the limits and design targets of the controller, and their valid ranges.

use super::error::ParamError;
use super::range::{check, check_int, pos};
use serde::{Deserialize, Serialize};

/// Limits and design targets of the controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlParams {
    pub current_limit_a: f64,
    pub speed_limit_rpm: f64,
    pub torque_limit_nm: f64,
    pub current_loop_bandwidth_hz: f64,
    pub speed_loop_natural_frequency_hz: f64,
    pub speed_loop_damping: f64,
    pub position_loop_gain_per_s: f64,
    pub outer_loop_divider: u32,
}

impl ControlParams {
    /// Checks every value of the `[control]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let c = self;
        check("control.current_limit_a", c.current_limit_a, pos(1e4))?;
        check("control.speed_limit_rpm", c.speed_limit_rpm, pos(1e5))?;
        check("control.torque_limit_nm", c.torque_limit_nm, pos(1e4))?;
        check(
            "control.current_loop_bandwidth_hz",
            c.current_loop_bandwidth_hz,
            pos(1e5),
        )?;
        check(
            "control.speed_loop_natural_frequency_hz",
            c.speed_loop_natural_frequency_hz,
            pos(1e4),
        )?;
        check(
            "control.speed_loop_damping",
            c.speed_loop_damping,
            pos(10.0),
        )?;
        check(
            "control.position_loop_gain_per_s",
            c.position_loop_gain_per_s,
            pos(1e4),
        )?;
        check_int(
            "control.outer_loop_divider",
            u64::from(c.outer_loop_divider),
            1,
            1000,
        )?;
        Ok(())
    }
}
