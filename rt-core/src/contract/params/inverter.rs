//! The `[inverter]` parameters: the voltage-source inverter, and their valid ranges.

use super::error::ParamError;
use super::range::{check, Range};
use super::step_limited as sl;
use serde::{Deserialize, Serialize};

/// Voltage-source inverter (paper eq. 5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InverterParams {
    pub pwm_frequency_hz: f64,
    pub switching_model: bool,
    pub off_state_decay_ohm: f64,
    pub diode_smoothing_a: f64,
}

impl InverterParams {
    /// Checks every value of the `[inverter]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let i = self;
        check(
            "inverter.pwm_frequency_hz",
            i.pwm_frequency_hz,
            Range::within(1e3, 2e5),
        )?;
        check(
            "inverter.off_state_decay_ohm",
            i.off_state_decay_ohm,
            sl::OFF_STATE_DECAY_OHM,
        )?;
        check(
            "inverter.diode_smoothing_a",
            i.diode_smoothing_a,
            Range::above(1e-3, 1e3),
        )?;
        Ok(())
    }
}
