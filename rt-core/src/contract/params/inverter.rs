//! The `[inverter]` parameters: the voltage-source inverter, its hardware short-circuit protection, and their
//! valid ranges.

use super::error::ParamError;
use super::range::{check, Range};
use super::step_limited as sl;
use serde::{Deserialize, Serialize};

/// Voltage-source inverter (paper eq. 5) and the gate driver's desaturation (short-circuit) protection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InverterParams {
    pub pwm_frequency_hz: f64,
    pub switching_model: bool,
    pub off_state_decay_ohm: f64,
    pub diode_smoothing_a: f64,
    /// Hardware overcurrent (desaturation) trip: the bridge opens, latched, when a leg's short-circuit
    /// current would exceed this, A.
    #[serde(default = "default_hardware_trip_current_a")]
    pub hardware_trip_current_a: f64,
    /// Short-circuit (saturation) current of a switch, A: what a shoot-through rises to.
    #[serde(default = "default_short_circuit_current_a")]
    pub short_circuit_current_a: f64,
    /// Desaturation detection to turn-off, s: how long a short-circuit current flows.
    #[serde(default = "default_desat_time_s")]
    pub desat_time_s: f64,
    /// Stray inductance of the DC-link loop through a shorted leg, H: the rate of rise `E / L`.
    #[serde(default = "default_dc_link_stray_inductance_h")]
    pub dc_link_stray_inductance_h: f64,
}

fn default_hardware_trip_current_a() -> f64 {
    600.0
}

fn default_short_circuit_current_a() -> f64 {
    1500.0
}

fn default_desat_time_s() -> f64 {
    3e-6
}

fn default_dc_link_stray_inductance_h() -> f64 {
    50e-9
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
        check(
            "inverter.hardware_trip_current_a",
            i.hardware_trip_current_a,
            sl::HARDWARE_TRIP_CURRENT_A,
        )?;
        check(
            "inverter.short_circuit_current_a",
            i.short_circuit_current_a,
            Range::above(1.0, 1e5),
        )?;
        check(
            "inverter.desat_time_s",
            i.desat_time_s,
            Range::above(0.0, 1e-4),
        )?;
        check(
            "inverter.dc_link_stray_inductance_h",
            i.dc_link_stray_inductance_h,
            Range::above(1e-10, 1e-5),
        )?;
        Ok(())
    }
}
