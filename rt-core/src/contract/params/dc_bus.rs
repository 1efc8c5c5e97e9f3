//! The `[dc_bus]` parameters: the DC bus (source, DC-link capacitor, brake chopper), and their valid ranges.

use super::error::ParamError;
use super::range::{check, pos, Range};
use super::step_limited as sl;
use serde::{Deserialize, Serialize};

/// DC bus: source, DC-link capacitor, brake chopper.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DcBusParams {
    pub source_voltage_v: f64,
    pub source_resistance_ohm: f64,
    pub capacitance_f: f64,
    pub chopper_on_v: f64,
    pub chopper_off_v: f64,
    pub chopper_resistance_ohm: f64,
}

impl DcBusParams {
    /// Checks every value of the `[dc_bus]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let d = self;
        check("dc_bus.source_voltage_v", d.source_voltage_v, pos(2000.0))?;
        check(
            "dc_bus.source_resistance_ohm",
            d.source_resistance_ohm,
            sl::SOURCE_RESISTANCE_OHM,
        )?;
        check("dc_bus.capacitance_f", d.capacitance_f, sl::CAPACITANCE_F)?;
        check(
            "dc_bus.chopper_off_v",
            d.chopper_off_v,
            Range::strictly(d.source_voltage_v, 5000.0),
        )?;
        check(
            "dc_bus.chopper_on_v",
            d.chopper_on_v,
            Range::strictly(d.chopper_off_v, 5000.0),
        )?;
        check(
            "dc_bus.chopper_resistance_ohm",
            d.chopper_resistance_ohm,
            Range::above(1e-3, 1e4),
        )?;
        Ok(())
    }
}
