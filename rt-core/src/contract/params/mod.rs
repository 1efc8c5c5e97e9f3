//! The EHA parameter set: one TOML file (`rt-core/params/default.toml`, embedded here as the default), one
//! struct tree, every value checked against its valid range.
//!
//! Loading is three steps, each of which names the offending key by its full path (`jack.bore_m`):
//! 1. shape (module `overrides`): the file is parsed and compared key by key with the embedded default file,
//!    so an unknown key, a missing key or a wrong type is refused with its path (and overrides are merged over
//!    a base table, any key, unknown keys refused);
//! 2. the table is deserialised into [`EhaParams`] (`deny_unknown_fields` everywhere, a second guard);
//! 3. [`EhaParams::validate`] checks each value (finite, inside its range) and the relations between values
//!    (crack below full flow, travel inside the stroke...), naming the key, the value and the valid range.
//!
//! Each table of the file has its struct and its checks in a file named like the plant module that uses it
//! (`plant-proc/src/`): `aero`, `elevator`, `linkage`, `jack`, `hydraulic_block` (the `[hydraulic]` table),
//! `pump`, `pmsm`, `inverter`, `dc_bus`, `sensors`, `faults`, `integrator`; `control` holds the controller's.
//! The ranges the fixed step limits, and their combinations, are in [`step_limited`]; [`Range`], [`check`]
//! and [`fmt_num`] in `range`; [`ParamError`] in `error`.
//!
//! Units are SI and carried by the key names; pressures are gauge. See the file's comments for the sources.

mod aero;
mod control;
mod dc_bus;
mod elevator;
mod error;
mod faults;
mod hydraulic_block;
mod integrator;
mod inverter;
mod jack;
mod linkage;
mod overrides;
mod pmsm;
mod pump;
mod range;
mod sensors;
pub mod step_limited;

pub use aero::AeroParams;
pub use control::ControlParams;
pub use dc_bus::DcBusParams;
pub use elevator::ElevatorParams;
pub use error::ParamError;
pub use faults::FaultModelParams;
pub use hydraulic_block::HydraulicParams;
pub use integrator::IntegratorParams;
pub use inverter::InverterParams;
pub use jack::JackParams;
pub use linkage::LinkageParams;
pub use pmsm::PmsmParams;
pub use pump::PumpParams;
pub use range::{check, fmt_num, Range};
pub use sensors::{SensorChannelParams, SensorParams};

use serde::{Deserialize, Serialize};

/// The default parameter file, shipped with the project and embedded in every binary.
pub const DEFAULT_TOML: &str = include_str!("../../../params/default.toml");

/// The whole parameter set of the emulated EHA.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EhaParams {
    pub aero: AeroParams,
    pub elevator: ElevatorParams,
    pub linkage: LinkageParams,
    pub jack: JackParams,
    pub hydraulic: HydraulicParams,
    pub pump: PumpParams,
    pub pmsm: PmsmParams,
    pub inverter: InverterParams,
    pub dc_bus: DcBusParams,
    pub sensors: SensorParams,
    pub faults: FaultModelParams,
    pub integrator: IntegratorParams,
    pub control: ControlParams,
}

impl Default for EhaParams {
    /// The embedded default file ([`DEFAULT_TOML`]).
    fn default() -> Self {
        Self::nominal()
    }
}

impl EhaParams {
    /// The embedded default set (docs/PARAMETERS.md). The file is part of the build and a unit test proves it loads,
    /// so this cannot fail at run time.
    pub fn nominal() -> Self {
        match Self::from_toml(DEFAULT_TOML) {
            Ok(p) => p,
            Err(e) => panic!("the embedded default parameter file is invalid: {e}"),
        }
    }

    /// Checks every value and the relations between them; the first failure names the key, value and range.
    /// The tables are checked in the file's order, then the combinations the fixed step limits, then the lever
    /// kinematics against the stroke.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.aero.validate()?;
        self.elevator.validate()?;
        self.linkage.validate()?;
        self.jack.validate()?;
        self.hydraulic.validate()?;
        self.pump.validate()?;
        self.pmsm.validate()?;
        self.inverter.validate()?;
        self.dc_bus.validate()?;
        self.sensors.validate()?;
        self.faults.validate()?;
        self.integrator.validate()?;
        self.control.validate()?;
        self.check_step_limited_combinations()?;
        self.linkage
            .check_travel_inside_stroke(&self.elevator, &self.jack)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_file_loads_with_the_values_of_parameters_md() {
        let p = EhaParams::from_toml(DEFAULT_TOML).expect("default file");
        assert_eq!(p.aero.span_m, 5.0);
        assert_eq!(p.jack.bore_m, 0.100);
        assert_eq!(p.hydraulic.bulk_modulus_pa, 700.0e6);
        assert_eq!(p.pmsm.pole_pairs, 4);
        assert_eq!(p.dc_bus.source_voltage_v, 270.0);
        // Derived check of docs/PARAMETERS.md: A = 58.9 cm2.
        assert!((p.jack.area_m2() - 58.9e-4).abs() < 0.05e-4);
        assert_eq!(EhaParams::nominal(), p);
    }

    #[test]
    fn out_of_range_and_nan_are_refused_naming_key_value_and_range() {
        for (over, key) in [
            ("[jack]\nrod_mass_kg = -5.0\n", "jack.rod_mass_kg"),
            ("[jack]\nbore_m = 0.0\n", "jack.bore_m"),
            ("[aero]\nchord_m = 0.0\n", "aero.chord_m"),
            ("[aero]\nchord_m = -1.0\n", "aero.chord_m"),
            ("[pmsm]\nld_h = nan\n", "pmsm.ld_h"),
            (
                "[hydraulic]\nbulk_modulus_pa = inf\n",
                "hydraulic.bulk_modulus_pa",
            ),
            ("[pmsm]\npole_pairs = 0\n", "pmsm.pole_pairs"),
        ] {
            let e = EhaParams::from_toml_with_overrides(DEFAULT_TOML, over).unwrap_err();
            let msg = e.to_string();
            assert!(msg.contains(key), "{msg}");
            assert!(
                matches!(
                    e,
                    ParamError::OutOfRange { .. } | ParamError::NotFinite { .. }
                ),
                "{msg}"
            );
        }
        let msg = EhaParams::from_toml_with_overrides(DEFAULT_TOML, "[jack]\nrod_mass_kg = -5.0\n")
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("-5") && msg.contains("0.5 <= jack.rod_mass_kg <= 10000"),
            "{msg}"
        );
    }

    #[test]
    fn relations_between_values_are_checked() {
        let e =
            EhaParams::from_toml_with_overrides(DEFAULT_TOML, "[jack]\nrod_m = 0.2\n").unwrap_err();
        assert!(e.to_string().contains("jack.rod_m"), "{e}");
        let e = EhaParams::from_toml_with_overrides(DEFAULT_TOML, "[jack]\nhalf_stroke_m = 0.03\n")
            .unwrap_err();
        assert!(matches!(e, ParamError::Inconsistent(_)), "{e}");
        let e = EhaParams::from_toml_with_overrides(
            DEFAULT_TOML,
            "[hydraulic]\nrelief_full_flow_pa = 370e5\n",
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("hydraulic.relief_full_flow_pa"),
            "{e}"
        );
    }
}
