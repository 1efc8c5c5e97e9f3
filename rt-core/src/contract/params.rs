//! The EHA parameter set: one TOML file (`rt-core/params/default.toml`, embedded here as the default), one
//! struct tree, every value checked against its valid range.
//!
//! Loading is three steps, each of which names the offending key by its full path (`jack.bore_m`):
//! 1. shape: the file is parsed and compared key by key with the embedded default file, so an unknown key, a
//!    missing key or a wrong type is refused with its path (and overrides are merged over a base table, any key,
//!    unknown keys refused);
//! 2. the table is deserialised into [`EhaParams`] (`deny_unknown_fields` everywhere, a second guard);
//! 3. [`EhaParams::validate`] checks each value (finite, inside its range) and the relations between values
//!    (crack below full flow, travel inside the stroke...), naming the key, the value and the valid range.
//!
//! Units are SI and carried by the key names; pressures are gauge. See the file's comments for the sources.

use serde::{Deserialize, Serialize};
use std::fmt;

/// The default parameter file, shipped with the project and embedded in every binary.
pub const DEFAULT_TOML: &str = include_str!("../../params/default.toml");

/// Why a parameter file (or an override) was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("parameter file is not valid TOML: {0}")]
    Syntax(String),
    #[error("unknown parameter key `{path}` (see `eha params` for the keys)")]
    UnknownKey { path: String },
    #[error("missing parameter key `{path}`")]
    MissingKey { path: String },
    #[error("parameter `{path}` has the wrong type: expected {expected}, found {found}")]
    WrongType {
        path: String,
        expected: &'static str,
        found: &'static str,
    },
    #[error("parameter `{path}` = {} is not a finite number (valid: {range})", fmt_num(*.value))]
    NotFinite {
        path: String,
        value: f64,
        range: String,
    },
    #[error("parameter `{path}` = {} is out of range (valid: {range})", fmt_num(*.value))]
    OutOfRange {
        path: String,
        value: f64,
        range: String,
    },
    #[error("parameters inconsistent: {0}")]
    Inconsistent(String),
}

/// A valid range `lo ..= hi` with open or closed ends, printed as `0 < x <= 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    pub lo_closed: bool,
    pub hi_closed: bool,
}

impl Range {
    /// `lo < x <= hi`.
    pub const fn above(lo: f64, hi: f64) -> Self {
        Range {
            lo,
            hi,
            lo_closed: false,
            hi_closed: true,
        }
    }
    /// `lo <= x <= hi`.
    pub const fn within(lo: f64, hi: f64) -> Self {
        Range {
            lo,
            hi,
            lo_closed: true,
            hi_closed: true,
        }
    }
    /// `lo < x < hi`.
    pub const fn strictly(lo: f64, hi: f64) -> Self {
        Range {
            lo,
            hi,
            lo_closed: false,
            hi_closed: false,
        }
    }
    /// Whether `x` is inside (false for NaN).
    pub fn contains(&self, x: f64) -> bool {
        let lo_ok = if self.lo_closed {
            x >= self.lo
        } else {
            x > self.lo
        };
        let hi_ok = if self.hi_closed {
            x <= self.hi
        } else {
            x < self.hi
        };
        lo_ok && hi_ok
    }
    /// The range written for a key, e.g. `0 < jack.bore_m <= 1`.
    pub fn describe(&self, name: &str) -> String {
        format!(
            "{} {} {} {} {}",
            fmt_num(self.lo),
            if self.lo_closed { "<=" } else { "<" },
            name,
            if self.hi_closed { "<=" } else { "<" },
            fmt_num(self.hi)
        )
    }
}

/// A number as messages print it: plain, or with an exponent when very large or small (`1e300`, never
/// 301 digits).
pub fn fmt_num(x: f64) -> String {
    if x != 0.0 && (x.abs() >= 1e6 || x.abs() < 1e-3) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.describe("x"))
    }
}

/// Checks one value: finite and inside its range.
pub fn check(path: &str, value: f64, range: Range) -> Result<(), ParamError> {
    if !value.is_finite() {
        return Err(ParamError::NotFinite {
            path: path.to_string(),
            value,
            range: range.describe(path),
        });
    }
    if !range.contains(value) {
        return Err(ParamError::OutOfRange {
            path: path.to_string(),
            value,
            range: range.describe(path),
        });
    }
    Ok(())
}

fn check_int(path: &str, value: u64, lo: u64, hi: u64) -> Result<(), ParamError> {
    if value < lo || value > hi {
        return Err(ParamError::OutOfRange {
            path: path.to_string(),
            value: value as f64,
            range: format!("{lo} <= {path} <= {hi} (integer)"),
        });
    }
    Ok(())
}

/// The ranges of the stiff parameters: the ones whose fastest eigenvalue grows with them (stiffnesses,
/// dampings, valve and leakage conductances times the bulk modulus, 1/L) or with their inverse (masses,
/// inductances, the DC-link RC), so that the fixed-step integrator holds them only up to a point.
///
/// They are the ranges the default step supports: a 100 us tick in 2 RK4 substeps, `h` = 50 us. RK4 is stable
/// for `|lambda h| <= 2.785` on a real eigenvalue and `omega h <= 2.83` on an oscillatory one; each range end
/// keeps the eigenvalue it sets stable at **twice** that substep (margin 2 on the step: `|lambda| h <= 1.39`,
/// `omega h <= 1.41`, i.e. a time constant of at least 36 us), with the other parameters at their
/// defaults, and the sweeps of docs/PARAMETER-RANGES.md found every run at a range end finite (and
/// well-behaved, except where the physics fails first: large leakages, a large Lq). Parameters whose stiff term saturates (the Coulomb smoothings, the mode valve's travel, the
/// cavitation band) keep their wider ranges: the sweeps found them finite down to their ends.
///
/// Combinations are checked too: each valve or leakage conductance against the bulk modulus, the bridge-off
/// decay `(Ra + r_off) / L` and the DC link's `R C` (see [`EhaParams::validate`]). A longer step than the
/// default is outside what these ranges guarantee.
pub mod step_limited {
    use super::Range;

    /// The substep the ranges are set for, s (the default 100 us tick in 2 RK4 substeps).
    pub const SUBSTEP_S: f64 = 50e-6;
    /// The shortest time constant (1 / |lambda|) a parameter set may put on the plant, s: RK4 at twice
    /// [`SUBSTEP_S`] (2.785 / 100 us = 27 850 1/s).
    pub const MIN_TIME_CONSTANT_S: f64 = 36e-6;

    /// Effective bulk modulus. Below 1e8 the oil column is too soft to hold the corner load (tracking fails
    /// from 1.8e7); above, the open check valve's chamber time constant (95 us at 700 MPa) reaches
    /// [`MIN_TIME_CONSTANT_S`] at 1.85e9, the oil column's mode (1.4 kHz at 700 MPa) at 1e10; the sweeps go
    /// non-finite from 3.2e9 with a check valve stuck open, ring from 1.8e10 and go non-finite from 5.6e10 at
    /// the sea-level 800 km/h corner.
    pub const BULK_MODULUS_PA: Range = Range::within(1e8, 1.5e9);
    /// Check valves' full flow (at `check_valve_full_open_pa`): chamber time constant V / (beta G).
    pub const CHECK_VALVE_FULL_FLOW_M3_S: Range = Range::above(0.0, 2e-3);
    /// Relief valves' full flow (over the crack-to-full band): both chambers, V / (2 beta G).
    pub const RELIEF_FULL_FLOW_M3_S: Range = Range::above(0.0, 2e-2);
    /// Damping orifice (mode valve in damping): V / (2 beta G); the sweep went non-finite from 3.3e-8.
    pub const DAMPING_ORIFICE_M3_S_PA: Range = Range::within(0.0, 1e-8);
    /// Pump cross-port leakage. The step would hold 1e-8 (V / (2 beta G) = 38 us); the range ends at 1e-10,
    /// where the pump can still be trimmed at every corner (from 1e-9 the source cannot deliver the power the
    /// trim needs). The pump cannot hold the corner load from about 1e-11: that is the physics, not the step.
    pub const PUMP_INTERNAL_LEAKAGE_M3_S_PA: Range = Range::within(0.0, 1e-10);
    /// Pump port-to-case leakage (the step would hold 2e-8; trimmable to about 3e-10). Not 0: the trim needs
    /// the case path (with none, no chamber pressure level balances the anti-cavitation feed).
    pub const PUMP_EXTERNAL_LEAKAGE_M3_S_PA: Range = Range::above(0.0, 1e-10);
    /// Cross-piston leakage (the step would hold 1e-8; trimmable to about 3e-10).
    pub const CROSS_PISTON_LEAKAGE_M3_S_PA: Range = Range::within(0.0, 1e-10);
    /// Ld and Lq: the bridge-off decay (Ra + r_off) / L (20 200 1/s at the defaults) and, bridge on, the
    /// current loop designed for them. The sweeps went non-finite below 3.2e-5 (controller nominal) and the
    /// decay reaches [`MIN_TIME_CONSTANT_S`] at 1.82e-4.
    pub const INDUCTANCE_H: Range = Range::within(2e-4, 1e-2);
    /// Stator resistance: (Ra + r_off) / L; tracking fails from 2.45 ohm (the bus voltage no longer covers
    /// the resistive drop), non-finite from 29 ohm.
    pub const RA_OHM: Range = Range::above(0.0, 1.5);
    /// Bridge-off decay resistor (a regularisation): (Ra + r_off) / L.
    pub const OFF_STATE_DECAY_OHM: Range = Range::above(0.0, 6.0);
    /// DC-link capacitor: the source's R C (47 us at the defaults).
    pub const CAPACITANCE_F: Range = Range::within(4e-4, 10.0);
    /// Source resistance: the source's R C. (Up to 1 ohm the paper case and the corners run; at 1000 ohm,
    /// the old end, the source cannot deliver the power the trim needs.)
    pub const SOURCE_RESISTANCE_OHM: Range = Range::within(0.08, 1.0);
    /// Transmission stiffness on the rod mass (omega = sqrt((k + k_oil) / M1)); non-finite from 3.1e10.
    pub const LINKAGE_STIFFNESS_N_M: Range = Range::above(0.0, 3e9);
    /// Transmission damping on the rod mass (c / M1); non-finite from 3.6e5.
    pub const LINKAGE_DAMPING_N_S_M: Range = Range::within(0.0, 5e4);
    /// Anchorage stiffness on the body mass; non-finite at 1e11.
    pub const ANCHORAGE_STIFFNESS_N_M: Range = Range::above(0.0, 1e10);
    /// Anchorage damping on the body mass (c / M); non-finite from 2.7e6.
    pub const ANCHORAGE_DAMPING_N_S_M: Range = Range::within(0.0, 5e5);
    /// Seal viscous friction on the rod-body reduced mass; non-finite from 2.5e5.
    pub const SEAL_VISCOUS_N_S_M: Range = Range::within(0.0, 5e4);
    /// Jack end stops on the rod mass (in contact only).
    pub const END_STOP_STIFFNESS_N_M: Range = Range::above(0.0, 2e9);
    /// Jack end-stop damping.
    pub const END_STOP_DAMPING_N_S_M: Range = Range::within(0.0, 1e5);
    /// Rod + piston mass: omega = sqrt((k + k_oil) / M1); non-finite from 0.12 kg.
    pub const ROD_MASS_KG: Range = Range::within(0.5, 1e4);
    /// Body mass: omega = sqrt((k_anchorage + k_oil) / M); non-finite from 0.088 kg.
    pub const BODY_MASS_KG: Range = Range::within(0.5, 1e4);
    /// Elevator travel stops on the hinge inertia (in contact only).
    pub const TRAVEL_STOP_STIFFNESS_NM_RAD: Range = Range::above(0.0, 5e9);
    /// Elevator travel-stop damping.
    pub const TRAVEL_STOP_DAMPING_NM_S_RAD: Range = Range::within(0.0, 2e5);
    /// Jammed hinge spring (fault model).
    pub const JAM_STIFFNESS_NM_RAD: Range = Range::above(0.0, 5e9);
    /// Jammed hinge damper (fault model).
    pub const JAM_DAMPING_NM_S_RAD: Range = Range::within(0.0, 2e5);

    /// Every step-limited key with its range (the tests run the plant at each end).
    pub const ALL: &[(&str, Range)] = &[
        ("hydraulic.bulk_modulus_pa", BULK_MODULUS_PA),
        (
            "hydraulic.check_valve_full_flow_m3_s",
            CHECK_VALVE_FULL_FLOW_M3_S,
        ),
        ("hydraulic.relief_full_flow_m3_s", RELIEF_FULL_FLOW_M3_S),
        (
            "hydraulic.damping_orifice_conductance_m3_s_pa",
            DAMPING_ORIFICE_M3_S_PA,
        ),
        (
            "pump.internal_leakage_m3_s_pa",
            PUMP_INTERNAL_LEAKAGE_M3_S_PA,
        ),
        (
            "pump.external_leakage_m3_s_pa",
            PUMP_EXTERNAL_LEAKAGE_M3_S_PA,
        ),
        (
            "jack.cross_piston_leakage_m3_s_pa",
            CROSS_PISTON_LEAKAGE_M3_S_PA,
        ),
        ("pmsm.ld_h", INDUCTANCE_H),
        ("pmsm.lq_h", INDUCTANCE_H),
        ("pmsm.ra_ohm", RA_OHM),
        ("inverter.off_state_decay_ohm", OFF_STATE_DECAY_OHM),
        ("dc_bus.capacitance_f", CAPACITANCE_F),
        ("dc_bus.source_resistance_ohm", SOURCE_RESISTANCE_OHM),
        ("linkage.stiffness_n_m", LINKAGE_STIFFNESS_N_M),
        ("linkage.damping_n_s_m", LINKAGE_DAMPING_N_S_M),
        ("jack.anchorage_stiffness_n_m", ANCHORAGE_STIFFNESS_N_M),
        ("jack.anchorage_damping_n_s_m", ANCHORAGE_DAMPING_N_S_M),
        ("jack.seal_viscous_n_s_m", SEAL_VISCOUS_N_S_M),
        ("jack.end_stop_stiffness_n_m", END_STOP_STIFFNESS_N_M),
        ("jack.end_stop_damping_n_s_m", END_STOP_DAMPING_N_S_M),
        ("jack.rod_mass_kg", ROD_MASS_KG),
        ("jack.body_mass_kg", BODY_MASS_KG),
        (
            "elevator.stop_stiffness_nm_rad",
            TRAVEL_STOP_STIFFNESS_NM_RAD,
        ),
        (
            "elevator.stop_damping_nm_s_rad",
            TRAVEL_STOP_DAMPING_NM_S_RAD,
        ),
        ("faults.jam_stiffness_nm_rad", JAM_STIFFNESS_NM_RAD),
        ("faults.jam_damping_nm_s_rad", JAM_DAMPING_NM_S_RAD),
    ];
}

/// Aerodynamic load and atmosphere (paper eq. 14-19, PARAMETERS.md fixes the signs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AeroParams {
    /// Elevator span L, m.
    pub span_m: f64,
    /// Elevator chord C0, m.
    pub chord_m: f64,
    /// rho(0) of eq. 17, kg/m3.
    pub sea_level_density_kg_m3: f64,
    /// The 20000 m of eq. 17.
    pub density_law_altitude_m: f64,
    /// Where the resultant acts, as a fraction of the chord (eq. 19: 0.25).
    pub pressure_centre_chord_fraction: f64,
    /// Upper end of the accepted altitude range, m (lower end 0).
    pub altitude_max_m: f64,
    /// Upper end of the accepted airspeed range, km/h (lower end 0).
    pub airspeed_max_kmh: f64,
}

/// Control surface: inertia, friction, travel stops.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElevatorParams {
    pub travel_min_deg: f64,
    pub travel_max_deg: f64,
    pub mass_kg: f64,
    pub inertia_kg_m2: f64,
    pub viscous_nm_s_rad: f64,
    pub coulomb_nm: f64,
    pub coulomb_smoothing_rad_s: f64,
    pub stop_stiffness_nm_rad: f64,
    pub stop_damping_nm_s_rad: f64,
}

/// Control gear (lever) and transmission compliance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkageParams {
    pub lever_arm_m: f64,
    pub neutral_angle_deg: f64,
    pub stiffness_n_m: f64,
    pub damping_n_s_m: f64,
}

/// Balanced double-acting jack with a moving body on its anchorage.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JackParams {
    pub bore_m: f64,
    pub rod_m: f64,
    pub half_stroke_m: f64,
    pub dead_volume_m3: f64,
    pub rod_mass_kg: f64,
    pub body_mass_kg: f64,
    pub anchorage_stiffness_n_m: f64,
    pub anchorage_damping_n_s_m: f64,
    pub cross_piston_leakage_m3_s_pa: f64,
    pub seal_coulomb_n: f64,
    pub seal_viscous_n_s_m: f64,
    pub seal_smoothing_m_s: f64,
    pub end_stop_stiffness_n_m: f64,
    pub end_stop_damping_n_s_m: f64,
}

impl JackParams {
    /// Piston area on each side, m2.
    pub fn area_m2(&self) -> f64 {
        std::f64::consts::FRAC_PI_4 * (self.bore_m * self.bore_m - self.rod_m * self.rod_m)
    }
}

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

/// PMSM in the power-invariant dq frame (paper eq. 1-4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PmsmParams {
    pub pole_pairs: u32,
    pub ra_ohm: f64,
    pub ld_h: f64,
    pub lq_h: f64,
    pub km_wb: f64,
    pub inertia_kg_m2: f64,
    pub viscous_nm_s_rad: f64,
    pub coulomb_nm: f64,
    pub coulomb_smoothing_rad_s: f64,
}

/// Voltage-source inverter (paper eq. 5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InverterParams {
    pub pwm_frequency_hz: f64,
    pub switching_model: bool,
    pub off_state_decay_ohm: f64,
    pub diode_smoothing_a: f64,
}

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

/// One sensor's imperfections, in the sensor's unit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorChannelParams {
    /// Standard deviation of the Gaussian noise (0 = none).
    pub noise_std: f64,
    /// Quantisation step (0 = none).
    pub quantum: f64,
    /// Constant offset.
    pub bias: f64,
}

/// Sensors of the plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorParams {
    pub seed: u64,
    pub jack_position: SensorChannelParams,
    pub motor_speed: SensorChannelParams,
    pub rotor_angle: SensorChannelParams,
    pub phase_current: SensorChannelParams,
    pub dc_bus_voltage: SensorChannelParams,
    pub chamber_pressure: SensorChannelParams,
    pub elevator_angle: SensorChannelParams,
}

/// Constants of the fault models.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultModelParams {
    pub inter_turn_short_resistance_ohm: f64,
    pub jam_stiffness_nm_rad: f64,
    pub jam_damping_nm_s_rad: f64,
}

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

fn parse_table(text: &str) -> Result<toml::Table, ParamError> {
    toml::from_str::<toml::Table>(text)
        .map_err(|e| ParamError::Syntax(e.to_string().trim_end().to_string()))
}

fn default_table() -> toml::Table {
    // The embedded file is part of the build, not user input; a test proves it parses.
    parse_table(DEFAULT_TOML).unwrap_or_default()
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date-time",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// Whether `given` may stand where the schema has `schema` (an integer is a valid number).
fn same_kind(schema: &toml::Value, given: &toml::Value) -> bool {
    use toml::Value as V;
    matches!(
        (schema, given),
        (V::Float(_), V::Float(_) | V::Integer(_))
            | (V::Integer(_), V::Integer(_))
            | (V::Boolean(_), V::Boolean(_))
            | (V::String(_), V::String(_))
            | (V::Table(_), V::Table(_))
    )
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Compares `given` with the `schema` table: unknown keys and wrong types always, missing keys if `complete`.
fn check_shape(
    schema: &toml::Table,
    given: &toml::Table,
    prefix: &str,
    complete: bool,
) -> Result<(), ParamError> {
    for (key, value) in given {
        let path = join(prefix, key);
        let Some(expected) = schema.get(key) else {
            return Err(ParamError::UnknownKey { path });
        };
        if !same_kind(expected, value) {
            return Err(ParamError::WrongType {
                path,
                expected: type_name(expected),
                found: type_name(value),
            });
        }
        if let (toml::Value::Table(s), toml::Value::Table(g)) = (expected, value) {
            check_shape(s, g, &path, complete)?;
        }
    }
    if complete {
        for key in schema.keys() {
            if !given.contains_key(key) {
                return Err(ParamError::MissingKey {
                    path: join(prefix, key),
                });
            }
        }
    }
    Ok(())
}

/// Writes the leaves of `over` into `base` (both already shape-checked).
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

fn from_table(table: toml::Table) -> Result<EhaParams, ParamError> {
    let params: EhaParams = table
        .try_into()
        .map_err(|e: toml::de::Error| ParamError::Syntax(e.to_string()))?;
    params.validate()?;
    Ok(params)
}

impl Default for EhaParams {
    /// The embedded default file ([`DEFAULT_TOML`]).
    fn default() -> Self {
        Self::nominal()
    }
}

impl EhaParams {
    /// The embedded default set (PARAMETERS.md). The file is part of the build and a unit test proves it loads,
    /// so this cannot fail at run time.
    pub fn nominal() -> Self {
        match Self::from_toml(DEFAULT_TOML) {
            Ok(p) => p,
            Err(e) => panic!("the embedded default parameter file is invalid: {e}"),
        }
    }

    /// A complete parameter file: every key present, no unknown key, every value in range.
    pub fn from_toml(text: &str) -> Result<Self, ParamError> {
        let given = parse_table(text)?;
        check_shape(&default_table(), &given, "", true)?;
        from_table(given)
    }

    /// A partial TOML table `overrides` merged over the complete file `base`: any key may be overridden,
    /// unknown keys and wrong types are refused, the result is validated as a whole.
    pub fn from_toml_with_overrides(base: &str, overrides: &str) -> Result<Self, ParamError> {
        let mut table = parse_table(base)?;
        check_shape(&default_table(), &table, "", true)?;
        let over = parse_table(overrides)?;
        check_shape(&table, &over, "", false)?;
        merge(&mut table, over);
        from_table(table)
    }

    /// This set with a partial TOML table merged over it.
    pub fn with_overrides(&self, overrides: &str) -> Result<Self, ParamError> {
        let mut table =
            toml::Table::try_from(self).map_err(|e| ParamError::Syntax(e.to_string()))?;
        let over = parse_table(overrides)?;
        check_shape(&default_table(), &over, "", false)?;
        merge(&mut table, over);
        from_table(table)
    }

    /// The valid range of the numeric key `path` (`hydraulic.bulk_modulus_pa`) as its errors print it, found by
    /// asking [`EhaParams::validate`] itself about an invalid value of that key (so it cannot drift from the
    /// check); `None` for a key that is not a number with a range.
    pub fn range_text(path: &str) -> Option<String> {
        let base = EhaParams::nominal();
        for probe in [
            toml::Value::Float(f64::NAN),
            toml::Value::Integer(0),
            toml::Value::Integer(i64::from(u32::MAX)),
        ] {
            let mut value = probe;
            for part in path.rsplit('.') {
                let mut t = toml::Table::new();
                t.insert(part.to_string(), value);
                value = toml::Value::Table(t);
            }
            let Ok(text) = toml::to_string(&value) else {
                return None;
            };
            match base.with_overrides(&text) {
                Err(ParamError::NotFinite { path: p, range, .. })
                | Err(ParamError::OutOfRange { path: p, range, .. })
                    if p == path =>
                {
                    return Some(range)
                }
                _ => {}
            }
        }
        None
    }

    /// The set written as a TOML file (without the comments of the default file).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks every value and the relations between them; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        const BIG: f64 = 1e12;
        let pos = |hi: f64| Range::above(0.0, hi);
        let nonneg = |hi: f64| Range::within(0.0, hi);
        use step_limited as sl;

        let a = &self.aero;
        check("aero.span_m", a.span_m, pos(100.0))?;
        check("aero.chord_m", a.chord_m, pos(50.0))?;
        check(
            "aero.sea_level_density_kg_m3",
            a.sea_level_density_kg_m3,
            pos(10.0),
        )?;
        check(
            "aero.density_law_altitude_m",
            a.density_law_altitude_m,
            Range::above(1000.0, 1e6),
        )?;
        check(
            "aero.pressure_centre_chord_fraction",
            a.pressure_centre_chord_fraction,
            Range::within(0.0, 1.0),
        )?;
        check(
            "aero.altitude_max_m",
            a.altitude_max_m,
            Range::above(0.0, a.density_law_altitude_m),
        )?;
        check("aero.airspeed_max_kmh", a.airspeed_max_kmh, pos(5000.0))?;

        let e = &self.elevator;
        check(
            "elevator.travel_min_deg",
            e.travel_min_deg,
            Range::strictly(-89.0, 0.0),
        )?;
        check(
            "elevator.travel_max_deg",
            e.travel_max_deg,
            Range::strictly(0.0, 89.0),
        )?;
        check("elevator.mass_kg", e.mass_kg, pos(1e4))?;
        check("elevator.inertia_kg_m2", e.inertia_kg_m2, pos(1e4))?;
        check("elevator.viscous_nm_s_rad", e.viscous_nm_s_rad, nonneg(1e7))?;
        check("elevator.coulomb_nm", e.coulomb_nm, nonneg(1e6))?;
        check(
            "elevator.coulomb_smoothing_rad_s",
            e.coulomb_smoothing_rad_s,
            Range::above(1e-9, 10.0),
        )?;
        check(
            "elevator.stop_stiffness_nm_rad",
            e.stop_stiffness_nm_rad,
            sl::TRAVEL_STOP_STIFFNESS_NM_RAD,
        )?;
        check(
            "elevator.stop_damping_nm_s_rad",
            e.stop_damping_nm_s_rad,
            sl::TRAVEL_STOP_DAMPING_NM_S_RAD,
        )?;

        let l = &self.linkage;
        check("linkage.lever_arm_m", l.lever_arm_m, pos(5.0))?;
        check(
            "linkage.neutral_angle_deg",
            l.neutral_angle_deg,
            Range::strictly(-89.0, 89.0),
        )?;
        check(
            "linkage.stiffness_n_m",
            l.stiffness_n_m,
            sl::LINKAGE_STIFFNESS_N_M,
        )?;
        check(
            "linkage.damping_n_s_m",
            l.damping_n_s_m,
            sl::LINKAGE_DAMPING_N_S_M,
        )?;

        let j = &self.jack;
        check("jack.bore_m", j.bore_m, pos(1.0))?;
        check("jack.rod_m", j.rod_m, Range::strictly(0.0, j.bore_m))?;
        check("jack.half_stroke_m", j.half_stroke_m, pos(2.0))?;
        check("jack.dead_volume_m3", j.dead_volume_m3, pos(0.1))?;
        check("jack.rod_mass_kg", j.rod_mass_kg, sl::ROD_MASS_KG)?;
        check("jack.body_mass_kg", j.body_mass_kg, sl::BODY_MASS_KG)?;
        check(
            "jack.anchorage_stiffness_n_m",
            j.anchorage_stiffness_n_m,
            sl::ANCHORAGE_STIFFNESS_N_M,
        )?;
        check(
            "jack.anchorage_damping_n_s_m",
            j.anchorage_damping_n_s_m,
            sl::ANCHORAGE_DAMPING_N_S_M,
        )?;
        check(
            "jack.cross_piston_leakage_m3_s_pa",
            j.cross_piston_leakage_m3_s_pa,
            sl::CROSS_PISTON_LEAKAGE_M3_S_PA,
        )?;
        check("jack.seal_coulomb_n", j.seal_coulomb_n, nonneg(1e6))?;
        check(
            "jack.seal_viscous_n_s_m",
            j.seal_viscous_n_s_m,
            sl::SEAL_VISCOUS_N_S_M,
        )?;
        check(
            "jack.seal_smoothing_m_s",
            j.seal_smoothing_m_s,
            Range::above(1e-9, 1.0),
        )?;
        check(
            "jack.end_stop_stiffness_n_m",
            j.end_stop_stiffness_n_m,
            sl::END_STOP_STIFFNESS_N_M,
        )?;
        check(
            "jack.end_stop_damping_n_s_m",
            j.end_stop_damping_n_s_m,
            sl::END_STOP_DAMPING_N_S_M,
        )?;

        let h = &self.hydraulic;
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

        let p = &self.pump;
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

        let m = &self.pmsm;
        check_int("pmsm.pole_pairs", u64::from(m.pole_pairs), 1, 64)?;
        check("pmsm.ra_ohm", m.ra_ohm, sl::RA_OHM)?;
        check("pmsm.ld_h", m.ld_h, sl::INDUCTANCE_H)?;
        check("pmsm.lq_h", m.lq_h, sl::INDUCTANCE_H)?;
        check("pmsm.km_wb", m.km_wb, pos(10.0))?;
        check("pmsm.inertia_kg_m2", m.inertia_kg_m2, pos(100.0))?;
        check("pmsm.viscous_nm_s_rad", m.viscous_nm_s_rad, nonneg(100.0))?;
        check("pmsm.coulomb_nm", m.coulomb_nm, nonneg(1e3))?;
        check(
            "pmsm.coulomb_smoothing_rad_s",
            m.coulomb_smoothing_rad_s,
            Range::above(1e-6, 100.0),
        )?;

        let i = &self.inverter;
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

        let d = &self.dc_bus;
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

        let s = &self.sensors;
        for (name, c) in [
            ("jack_position", &s.jack_position),
            ("motor_speed", &s.motor_speed),
            ("rotor_angle", &s.rotor_angle),
            ("phase_current", &s.phase_current),
            ("dc_bus_voltage", &s.dc_bus_voltage),
            ("chamber_pressure", &s.chamber_pressure),
            ("elevator_angle", &s.elevator_angle),
        ] {
            check(
                &format!("sensors.{name}.noise_std"),
                c.noise_std,
                nonneg(BIG),
            )?;
            check(&format!("sensors.{name}.quantum"), c.quantum, nonneg(BIG))?;
            check(
                &format!("sensors.{name}.bias"),
                c.bias,
                Range::within(-BIG, BIG),
            )?;
        }

        let f = &self.faults;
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

        let g = &self.integrator;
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

        let c = &self.control;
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

        self.check_step_limited_combinations()?;

        // The lever kinematics x = r sin(theta - theta_n) must reach both ends of the travel inside the stroke.
        for (key, end_deg) in [
            ("elevator.travel_min_deg", e.travel_min_deg),
            ("elevator.travel_max_deg", e.travel_max_deg),
        ] {
            let phi = (end_deg - l.neutral_angle_deg).to_radians();
            if phi.abs() >= std::f64::consts::FRAC_PI_2 {
                return Err(ParamError::Inconsistent(format!(
                    "{key} = {end_deg} is 90 deg or more from linkage.neutral_angle_deg = {}",
                    l.neutral_angle_deg
                )));
            }
            let x = l.lever_arm_m * libm::sin(phi);
            if x.abs() >= j.half_stroke_m {
                return Err(ParamError::Inconsistent(format!(
                    "{key} = {end_deg} needs a jack position of {x:.4} m, outside the stroke +-jack.half_stroke_m = {}",
                    j.half_stroke_m
                )));
            }
        }
        Ok(())
    }
}

impl EhaParams {
    /// The combinations of stiff parameters the default step must hold (see [`step_limited`]): each time
    /// constant at least [`step_limited::MIN_TIME_CONSTANT_S`].
    ///
    /// - every valve or leakage conductance G against the bulk modulus: the chamber (at mid-stroke) it drains
    ///   relaxes with `V / (n beta G)`, n = 2 for a conductance between the chambers, 1 into one chamber (the
    ///   check valves at full opening, `G = Q_full / p_full_open`; the relief valves over their band);
    /// - the bridge-off current decay `L / (Ra + r_off)` on the smaller of Ld, Lq;
    /// - the DC link's `R_source C` and `R_chopper C`.
    fn check_step_limited_combinations(&self) -> Result<(), ParamError> {
        let tau_min = step_limited::MIN_TIME_CONSTANT_S;
        let us = |t: f64| t * 1e6;
        let (h, j, p) = (&self.hydraulic, &self.jack, &self.pump);
        let v_mid = j.dead_volume_m3 + j.area_m2() * j.half_stroke_m;
        let beta = h.bulk_modulus_pa;
        for (key, g, n) in [
            (
                "hydraulic.check_valve_full_flow_m3_s / hydraulic.check_valve_full_open_pa",
                h.check_valve_full_flow_m3_s / h.check_valve_full_open_pa,
                1.0,
            ),
            (
                "hydraulic.relief_full_flow_m3_s over the relief band",
                h.relief_full_flow_m3_s / (h.relief_full_flow_pa - h.relief_crack_pa),
                2.0,
            ),
            (
                "hydraulic.damping_orifice_conductance_m3_s_pa",
                h.damping_orifice_conductance_m3_s_pa,
                2.0,
            ),
            (
                "pump.internal_leakage_m3_s_pa",
                p.internal_leakage_m3_s_pa,
                2.0,
            ),
            (
                "pump.external_leakage_m3_s_pa",
                p.external_leakage_m3_s_pa,
                1.0,
            ),
            (
                "jack.cross_piston_leakage_m3_s_pa",
                j.cross_piston_leakage_m3_s_pa,
                2.0,
            ),
        ] {
            let tau = v_mid / (n * beta * g);
            if tau < tau_min {
                return Err(ParamError::Inconsistent(format!(
                    "the chamber time constant through {key} (G = {g:e} m3/(s Pa)) at \
                     hydraulic.bulk_modulus_pa = {beta:e} is {:.1} us, below the {:.0} us the default step \
                     holds (lower the conductance or the bulk modulus; docs/PARAMETER-RANGES.md)",
                    us(tau),
                    us(tau_min)
                )));
            }
        }
        let m = &self.pmsm;
        let r_off = self.inverter.off_state_decay_ohm;
        let l_min = m.ld_h.min(m.lq_h);
        let tau = l_min / (m.ra_ohm + r_off);
        if tau < tau_min {
            return Err(ParamError::Inconsistent(format!(
                "the bridge-off current decay min(pmsm.ld_h, pmsm.lq_h) / (pmsm.ra_ohm + \
                 inverter.off_state_decay_ohm) = {l_min:e} / {} is {:.1} us, below the {:.0} us the default \
                 step holds (docs/PARAMETER-RANGES.md)",
                m.ra_ohm + r_off,
                us(tau),
                us(tau_min)
            )));
        }
        let d = &self.dc_bus;
        for (key, r) in [
            ("dc_bus.source_resistance_ohm", d.source_resistance_ohm),
            ("dc_bus.chopper_resistance_ohm", d.chopper_resistance_ohm),
        ] {
            let tau = r * d.capacitance_f;
            if tau < tau_min {
                return Err(ParamError::Inconsistent(format!(
                    "the DC link's {key} x dc_bus.capacitance_f = {r} x {:e} is {:.1} us, below the {:.0} us \
                     the default step holds (docs/PARAMETER-RANGES.md)",
                    d.capacitance_f,
                    us(tau),
                    us(tau_min)
                )));
            }
        }
        Ok(())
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
        // Derived check of PARAMETERS.md: A = 58.9 cm2.
        assert!((p.jack.area_m2() - 58.9e-4).abs() < 0.05e-4);
        assert_eq!(EhaParams::nominal(), p);
    }

    #[test]
    fn unknown_key_is_refused_with_its_path() {
        let e = EhaParams::from_toml_with_overrides(DEFAULT_TOML, "[jack]\nbore_mm = 100.0\n")
            .unwrap_err();
        assert_eq!(
            e,
            ParamError::UnknownKey {
                path: "jack.bore_mm".into()
            }
        );
        let e = EhaParams::from_toml_with_overrides(DEFAULT_TOML, "[jacks]\nbore_m = 0.1\n")
            .unwrap_err();
        assert_eq!(
            e,
            ParamError::UnknownKey {
                path: "jacks".into()
            }
        );
        let e = EhaParams::from_toml_with_overrides(
            DEFAULT_TOML,
            "[sensors.motor_speed]\nsigma = 1.0\n",
        )
        .unwrap_err();
        assert_eq!(
            e,
            ParamError::UnknownKey {
                path: "sensors.motor_speed.sigma".into()
            }
        );
    }

    #[test]
    fn missing_key_is_refused_with_its_path() {
        let text = DEFAULT_TOML.replace("rod_mass_kg = 5.0", "");
        let e = EhaParams::from_toml(&text).unwrap_err();
        assert_eq!(
            e,
            ParamError::MissingKey {
                path: "jack.rod_mass_kg".into()
            }
        );
    }

    #[test]
    fn wrong_type_is_refused_with_its_path() {
        let e = EhaParams::from_toml_with_overrides(DEFAULT_TOML, "[jack]\nbore_m = \"big\"\n")
            .unwrap_err();
        assert!(
            matches!(e, ParamError::WrongType { ref path, .. } if path == "jack.bore_m"),
            "{e}"
        );
        let e = EhaParams::from_toml_with_overrides(DEFAULT_TOML, "[pmsm]\npole_pairs = 4.5\n")
            .unwrap_err();
        assert!(
            matches!(e, ParamError::WrongType { ref path, .. } if path == "pmsm.pole_pairs"),
            "{e}"
        );
        let e = EhaParams::from_toml_with_overrides(DEFAULT_TOML, "jack = 3\n").unwrap_err();
        assert!(
            matches!(e, ParamError::WrongType { ref path, .. } if path == "jack"),
            "{e}"
        );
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

    #[test]
    fn overrides_change_only_their_keys_and_integers_stand_for_numbers() {
        let p = EhaParams::from_toml_with_overrides(
            DEFAULT_TOML,
            "[pmsm]\nlq_h = 0.3e-3\n[sensors.jack_position]\nnoise_std = 1e-6\n[jack]\nrod_mass_kg = 6\n",
        )
        .unwrap();
        let d = EhaParams::nominal();
        assert_eq!(p.pmsm.lq_h, 0.3e-3);
        assert_eq!(p.pmsm.ld_h, d.pmsm.ld_h);
        assert_eq!(p.sensors.jack_position.noise_std, 1e-6);
        assert_eq!(p.jack.rod_mass_kg, 6.0);
        let q = d.with_overrides("[pmsm]\nlq_h = 0.3e-3\n[sensors.jack_position]\nnoise_std = 1e-6\n[jack]\nrod_mass_kg = 6\n").unwrap();
        assert_eq!(p, q);
    }

    #[test]
    fn round_trips_through_toml() {
        let d = EhaParams::nominal();
        assert_eq!(EhaParams::from_toml(&d.to_toml()).unwrap(), d);
    }

    #[test]
    fn step_limited_ranges_hold_the_default_and_refuse_the_issue_12_bulk_modulus() {
        let d = EhaParams::nominal();
        assert_eq!(d.integrator.substep_s(), step_limited::SUBSTEP_S);
        let text = DEFAULT_TOML;
        for (key, range) in step_limited::ALL {
            let (section, name) = key.split_once('.').unwrap();
            // The default value is inside, and each end alone (the others nominal) is a valid set.
            let table: toml::Table = toml::from_str(text).unwrap();
            let v = table[section][name].as_float().unwrap();
            assert!(range.contains(v), "default {key} = {v} outside {range}");
            for end in [range.lo, range.hi] {
                let over = format!("[{section}]\n{name} = {end:e}\n");
                let r = d.with_overrides(&over);
                let inside = range.contains(end);
                assert_eq!(r.is_ok(), inside, "{key} = {end:e}: {r:?}");
            }
        }
        // The issue's value: refused, with the range.
        let e = d
            .with_overrides("[hydraulic]\nbulk_modulus_pa = 1e11\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("hydraulic.bulk_modulus_pa") && e.contains("1.5e9"),
            "{e}"
        );
        // A combination: each alone is inside its range, together the check valves are too fast.
        let e = d
            .with_overrides(
                "[hydraulic]\nbulk_modulus_pa = 1.5e9\ncheck_valve_full_flow_m3_s = 2e-3\n",
            )
            .unwrap_err();
        assert!(matches!(e, ParamError::Inconsistent(_)), "{e}");
        assert!(e.to_string().contains("check_valve_full_flow_m3_s"), "{e}");
        let e = d
            .with_overrides("[pmsm]\nld_h = 2e-4\n[inverter]\noff_state_decay_ohm = 6.0\n")
            .unwrap_err();
        assert!(e.to_string().contains("bridge-off"), "{e}");
        let e = d
            .with_overrides("[dc_bus]\ncapacitance_f = 4e-4\nsource_resistance_ohm = 0.08\n")
            .unwrap_err();
        assert!(
            e.to_string().contains("dc_bus.source_resistance_ohm"),
            "{e}"
        );
    }

    #[test]
    fn syntax_errors_are_reported() {
        assert!(matches!(
            EhaParams::from_toml("[jack\n"),
            Err(ParamError::Syntax(_))
        ));
    }
}
