//! The `[hydraulic]` parameters: the fluid and the hydraulic block (valves, accumulator, mode valve), and
//! their valid ranges.

use super::error::ParamError;
use super::range::{check, nonneg, pos, Range};
use super::step_limited as sl;
use serde::{Deserialize, Serialize};

/// Fluid and hydraulic block (valves, accumulator, mode valve).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HydraulicParams {
    pub bulk_modulus_pa: f64,
    pub max_working_pressure_pa: f64,
    pub relief_crack_pa: f64,
    pub relief_full_flow_pa: f64,
    pub relief_full_flow_m3_s: f64,
    pub accumulator_nominal_pa: f64,
    pub accumulator_precharge_pa: f64,
    pub accumulator_gas_volume_m3: f64,
    pub polytropic_index: f64,
    pub atmospheric_pa: f64,
    pub check_valve_crack_pa: f64,
    pub check_valve_full_open_pa: f64,
    pub check_valve_full_flow_m3_s: f64,
    pub damping_orifice_conductance_m3_s_pa: f64,
    pub mode_valve_switching_time_s: f64,
    pub cavitation_floor_pa: f64,
    pub cavitation_band_pa: f64,
}

impl HydraulicParams {
    /// Checks every value of the `[hydraulic]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let h = self;
        check(
            "hydraulic.bulk_modulus_pa",
            h.bulk_modulus_pa,
            sl::BULK_MODULUS_PA,
        )?;
        check(
            "hydraulic.max_working_pressure_pa",
            h.max_working_pressure_pa,
            pos(1e9),
        )?;
        check("hydraulic.relief_crack_pa", h.relief_crack_pa, pos(1e9))?;
        check(
            "hydraulic.relief_full_flow_pa",
            h.relief_full_flow_pa,
            Range::strictly(h.relief_crack_pa, 1e9),
        )?;
        check(
            "hydraulic.relief_full_flow_m3_s",
            h.relief_full_flow_m3_s,
            sl::RELIEF_FULL_FLOW_M3_S,
        )?;
        check("hydraulic.atmospheric_pa", h.atmospheric_pa, pos(1e6))?;
        check(
            "hydraulic.accumulator_precharge_pa",
            h.accumulator_precharge_pa,
            Range::strictly(-h.atmospheric_pa, 1e8),
        )?;
        check(
            "hydraulic.accumulator_nominal_pa",
            h.accumulator_nominal_pa,
            Range::strictly(h.accumulator_precharge_pa, 1e8),
        )?;
        check(
            "hydraulic.accumulator_gas_volume_m3",
            h.accumulator_gas_volume_m3,
            pos(1.0),
        )?;
        check(
            "hydraulic.polytropic_index",
            h.polytropic_index,
            Range::within(1.0, 1.7),
        )?;
        check(
            "hydraulic.check_valve_crack_pa",
            h.check_valve_crack_pa,
            nonneg(1e7),
        )?;
        check(
            "hydraulic.check_valve_full_open_pa",
            h.check_valve_full_open_pa,
            Range::strictly(h.check_valve_crack_pa, 1e7),
        )?;
        check(
            "hydraulic.check_valve_full_flow_m3_s",
            h.check_valve_full_flow_m3_s,
            sl::CHECK_VALVE_FULL_FLOW_M3_S,
        )?;
        check(
            "hydraulic.damping_orifice_conductance_m3_s_pa",
            h.damping_orifice_conductance_m3_s_pa,
            sl::DAMPING_ORIFICE_M3_S_PA,
        )?;
        check(
            "hydraulic.mode_valve_switching_time_s",
            h.mode_valve_switching_time_s,
            Range::above(1e-4, 10.0),
        )?;
        check(
            "hydraulic.cavitation_floor_pa",
            h.cavitation_floor_pa,
            Range::strictly(-h.atmospheric_pa, h.accumulator_precharge_pa),
        )?;
        check(
            "hydraulic.cavitation_band_pa",
            h.cavitation_band_pa,
            Range::above(1e2, 1e7),
        )?;
        if h.max_working_pressure_pa >= h.relief_crack_pa {
            return Err(ParamError::Inconsistent(format!(
                "hydraulic.max_working_pressure_pa = {} must stay below hydraulic.relief_crack_pa = {}",
                h.max_working_pressure_pa, h.relief_crack_pa
            )));
        }
        Ok(())
    }
}
