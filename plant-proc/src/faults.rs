//! The plant faults of the docs/FAULTS.md catalogue: every physical and sensor fault, injectable at a tick with
//! a magnitude, cleared by kind. Each kind has a stable snake_case name (scenario files name them) and a
//! documented magnitude with its unit and valid range.
//!
//! | name | magnitude | effect |
//! |---|---|---|
//! | `motor_phase_open` | phase 1 = a, 2 = b, 3 = c | that phase carries no current (loop model of the other two) |
//! | `motor_inter_turn_short` | fraction of phase a's turns, (0, 1] | shorted turns through `faults.inter_turn_short_resistance_ohm` brake the rotor: an R-L loop with its current as a state where its time constant is at least 36 us (at the defaults `sigma` >= 0.111; the catalogue's 0.2: 108 us), quasi-static below (`crate::pmsm`) |
//! | `motor_phase_to_phase_short` | resistance of the short a-b, ohm, [0, 1e4] (0: bolted) | bridge on: the inverter feeds the short (sensors and bus see it) until its current `|dK| E / R` would exceed `inverter.hardware_trip_current_a`, when the hardware overcurrent protection trips the bridge (latched until cleared); bridge off: the EMF drives a braking current through it |
//! | `inverter_switch_open` | switch 1..6 = a high, a low, b high, b low, c high, c low | that switch never conducts (its diode still does) |
//! | `inverter_shoot_through` | leg 1..3 | a conducting bridge's leg shorts the DC link until the desaturation protection turns it off (one-shot surge, [`crate::short_circuit`]); the bridge trips (all switches open, latched until cleared) |
//! | `dc_bus_sag` | fraction of the source voltage lost, (0, 1) | source at (1 - m) E |
//! | `dc_bus_loss` | ignored (write 1) | source disconnected: the capacitor alone holds the bus |
//! | `brake_chopper_failed` | ignored | the chopper never switches on |
//! | `current_sensor_offset` | A, added to the phase-a current sensor | |
//! | `current_sensor_gain` | gain factor of the phase-a current sensor, (0, 100] | |
//! | `position_sensor_bias` | m, added to the jack position sensor | |
//! | `position_sensor_drift` | m/s, bias growing from the injection tick | |
//! | `position_sensor_stuck` | ignored | reading frozen at the last value before injection |
//! | `position_sensor_noise` | standard deviation, m, on top of the configured noise | |
//! | `position_sensor_loss` | ignored | reading NaN, status flag set |
//! | `resolver_fault` | ignored | angle and speed readings NaN, status flag set |
//! | `resolver_angle_offset` | rad (mechanical), added to the resolver angle | |
//! | `pump_leakage_growth` | factor on internal and external leakage, [1, 1000] | |
//! | `jack_seal_wear` | factor on the cross-piston leakage, [1, 1e6] | |
//! | `accumulator_gas_loss` | fraction of the gas lost at injection, [0, 1) | one-shot: clearing does not bring the gas back |
//! | `accumulator_external_leak` | leak conductance to the outside, m3/(s Pa) | the LP side loses oil |
//! | `check_valve_stuck_open` | chamber 1, 2 or 3 = both | the valve passes both ways at its full-open conductance |
//! | `check_valve_stuck_closed` | chamber 1, 2 or 3 = both | no anti-cavitation feed |
//! | `relief_valve_stuck_open` | opening fraction, (0, 1] | the chambers are joined through that fraction of the full-flow conductance |
//! | `relief_valve_low_crack` | new crack pressure, Pa, (0, nominal) | both valves crack (and reach full flow) that much lower |
//! | `mode_valve_stuck_damping` | ignored | the spool goes to (stays in) damping whatever the command |
//! | `mode_valve_stuck_active` | ignored | the spool goes to (stays in) active whatever the command |
//! | `mechanical_jam` | ignored | the hinge seizes at the angle it has at injection |
//! | `disconnection` | ignored | the transmission is broken: the surface is free under its loads |
//! | `gust` | hinge torque step, N m (signed) | added to the aerodynamic torque (inject then clear for a burst) |

use std::fmt;
use std::str::FromStr;

macro_rules! plant_faults {
    ($($variant:ident => $name:literal,)*) => {
        /// A plant fault kind of the docs/FAULTS.md catalogue.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum PlantFault {
            $($variant,)*
        }
        impl PlantFault {
            /// Every kind, in declaration order.
            pub const ALL: &'static [PlantFault] = &[$(PlantFault::$variant,)*];
            /// The stable snake_case name scenario files use.
            pub const fn name(self) -> &'static str {
                match self {
                    $(PlantFault::$variant => $name,)*
                }
            }
        }
    };
}

plant_faults! {
    MotorPhaseOpen => "motor_phase_open",
    MotorInterTurnShort => "motor_inter_turn_short",
    MotorPhaseToPhaseShort => "motor_phase_to_phase_short",
    InverterSwitchOpen => "inverter_switch_open",
    InverterShootThrough => "inverter_shoot_through",
    DcBusSag => "dc_bus_sag",
    DcBusLoss => "dc_bus_loss",
    BrakeChopperFailed => "brake_chopper_failed",
    CurrentSensorOffset => "current_sensor_offset",
    CurrentSensorGain => "current_sensor_gain",
    PositionSensorBias => "position_sensor_bias",
    PositionSensorDrift => "position_sensor_drift",
    PositionSensorStuck => "position_sensor_stuck",
    PositionSensorNoise => "position_sensor_noise",
    PositionSensorLoss => "position_sensor_loss",
    ResolverFault => "resolver_fault",
    ResolverAngleOffset => "resolver_angle_offset",
    PumpLeakageGrowth => "pump_leakage_growth",
    JackSealWear => "jack_seal_wear",
    AccumulatorGasLoss => "accumulator_gas_loss",
    AccumulatorExternalLeak => "accumulator_external_leak",
    CheckValveStuckOpen => "check_valve_stuck_open",
    CheckValveStuckClosed => "check_valve_stuck_closed",
    ReliefValveStuckOpen => "relief_valve_stuck_open",
    ReliefValveLowCrack => "relief_valve_low_crack",
    ModeValveStuckDamping => "mode_valve_stuck_damping",
    ModeValveStuckActive => "mode_valve_stuck_active",
    MechanicalJam => "mechanical_jam",
    Disconnection => "disconnection",
    Gust => "gust",
}

/// Number of fault kinds.
pub const FAULT_KINDS: usize = PlantFault::ALL.len();

// The active set is a 64-bit mask.
const _: () = assert!(FAULT_KINDS <= 64);

/// What a magnitude may be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MagnitudeSpec {
    /// Any finite value; not used by the fault.
    Ignored,
    /// An integer selector in `lo..=hi` (a phase, a switch, a chamber).
    Selector(u32, u32),
    /// A number in the range, with its unit.
    Value {
        lo: f64,
        hi: f64,
        lo_closed: bool,
        hi_closed: bool,
        unit: &'static str,
    },
}

const fn value(
    lo: f64,
    hi: f64,
    lo_closed: bool,
    hi_closed: bool,
    unit: &'static str,
) -> MagnitudeSpec {
    MagnitudeSpec::Value {
        lo,
        hi,
        lo_closed,
        hi_closed,
        unit,
    }
}

impl MagnitudeSpec {
    /// Whether `m` is acceptable.
    pub fn accepts(&self, m: f64) -> bool {
        if !m.is_finite() {
            return false;
        }
        match *self {
            MagnitudeSpec::Ignored => true,
            MagnitudeSpec::Selector(lo, hi) => {
                m == libm::round(m) && m >= f64::from(lo) && m <= f64::from(hi)
            }
            MagnitudeSpec::Value {
                lo,
                hi,
                lo_closed,
                hi_closed,
                ..
            } => {
                (if lo_closed { m >= lo } else { m > lo })
                    && (if hi_closed { m <= hi } else { m < hi })
            }
        }
    }
}

impl fmt::Display for MagnitudeSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            MagnitudeSpec::Ignored => f.write_str("any finite number (ignored)"),
            MagnitudeSpec::Selector(lo, hi) => write!(f, "an integer {lo} ..= {hi}"),
            MagnitudeSpec::Value {
                lo,
                hi,
                lo_closed,
                hi_closed,
                unit,
            } => write!(
                f,
                "{lo} {} magnitude {} {hi} ({unit})",
                if lo_closed { "<=" } else { "<" },
                if hi_closed { "<=" } else { "<" }
            ),
        }
    }
}

impl PlantFault {
    /// The valid magnitudes of this kind (see the module table).
    pub fn magnitude_spec(self) -> MagnitudeSpec {
        use PlantFault as F;
        match self {
            F::MotorPhaseOpen => MagnitudeSpec::Selector(1, 3),
            F::MotorInterTurnShort => value(0.0, 1.0, false, true, "fraction of phase a's turns"),
            F::MotorPhaseToPhaseShort => value(0.0, 1e4, true, true, "ohm"),
            F::InverterSwitchOpen => MagnitudeSpec::Selector(1, 6),
            F::InverterShootThrough => MagnitudeSpec::Selector(1, 3),
            F::DcBusSag => value(
                0.0,
                1.0,
                false,
                false,
                "fraction of the source voltage lost",
            ),
            F::CurrentSensorOffset => value(-1e4, 1e4, true, true, "A"),
            F::CurrentSensorGain => value(0.0, 100.0, false, true, "gain factor"),
            F::PositionSensorBias => value(-1.0, 1.0, true, true, "m"),
            F::PositionSensorDrift => value(-1.0, 1.0, true, true, "m/s"),
            F::PositionSensorNoise => value(0.0, 1.0, true, true, "m, standard deviation"),
            F::ResolverAngleOffset => value(-7.0, 7.0, true, true, "rad, mechanical"),
            F::PumpLeakageGrowth => value(1.0, 1000.0, true, true, "leakage factor"),
            F::JackSealWear => value(1.0, 1e6, true, true, "leakage factor"),
            F::AccumulatorGasLoss => value(0.0, 1.0, true, false, "fraction of the gas lost"),
            F::AccumulatorExternalLeak => value(0.0, 1e-6, false, true, "m3/(s Pa)"),
            F::CheckValveStuckOpen | F::CheckValveStuckClosed => MagnitudeSpec::Selector(1, 3),
            F::ReliefValveStuckOpen => value(0.0, 1.0, false, true, "opening fraction"),
            F::ReliefValveLowCrack => value(0.0, 1e9, false, true, "Pa, below the nominal crack"),
            F::Gust => value(-1e6, 1e6, true, true, "N m"),
            F::DcBusLoss
            | F::BrakeChopperFailed
            | F::PositionSensorStuck
            | F::PositionSensorLoss
            | F::ResolverFault
            | F::ModeValveStuckDamping
            | F::ModeValveStuckActive
            | F::MechanicalJam
            | F::Disconnection => MagnitudeSpec::Ignored,
        }
    }

    /// Whether this fault acts on a sensor reading only (the physics is untouched).
    pub fn is_sensor_fault(self) -> bool {
        use PlantFault as F;
        matches!(
            self,
            F::CurrentSensorOffset
                | F::CurrentSensorGain
                | F::PositionSensorBias
                | F::PositionSensorDrift
                | F::PositionSensorStuck
                | F::PositionSensorNoise
                | F::PositionSensorLoss
                | F::ResolverFault
                | F::ResolverAngleOffset
        )
    }
}

impl fmt::Display for PlantFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a fault could not be injected or named.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultError {
    #[error("unknown plant fault `{0}` (known: {known})", known = known_names())]
    UnknownName(String),
    #[error("fault `{fault}`: magnitude {magnitude} is invalid (valid: {spec})")]
    BadMagnitude {
        fault: PlantFault,
        magnitude: f64,
        spec: MagnitudeSpec,
    },
}

fn known_names() -> String {
    PlantFault::ALL
        .iter()
        .map(|f| f.name())
        .collect::<Vec<_>>()
        .join(", ")
}

impl FromStr for PlantFault {
    type Err = FaultError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        PlantFault::ALL
            .iter()
            .copied()
            .find(|f| f.name() == s)
            .ok_or_else(|| FaultError::UnknownName(s.to_string()))
    }
}

/// The set of active faults with their magnitudes (plain data, `Copy`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSet {
    magnitude: [f64; FAULT_KINDS],
    active: u64,
}

impl Default for FaultSet {
    fn default() -> Self {
        FaultSet {
            magnitude: [0.0; FAULT_KINDS],
            active: 0,
        }
    }
}

impl FaultSet {
    /// Activates `fault` with `magnitude` (replacing an earlier magnitude of the same kind).
    pub fn insert(&mut self, fault: PlantFault, magnitude: f64) -> Result<(), FaultError> {
        let spec = fault.magnitude_spec();
        if !spec.accepts(magnitude) {
            return Err(FaultError::BadMagnitude {
                fault,
                magnitude,
                spec,
            });
        }
        self.magnitude[fault as usize] = magnitude;
        self.active |= 1 << (fault as u32);
        Ok(())
    }

    /// Deactivates `fault`.
    pub fn remove(&mut self, fault: PlantFault) {
        self.active &= !(1 << (fault as u32));
        self.magnitude[fault as usize] = 0.0;
    }

    /// The magnitude of `fault` if active.
    #[inline]
    pub fn get(&self, fault: PlantFault) -> Option<f64> {
        if self.is_active(fault) {
            Some(self.magnitude[fault as usize])
        } else {
            None
        }
    }

    #[inline]
    pub fn is_active(&self, fault: PlantFault) -> bool {
        self.active & (1 << (fault as u32)) != 0
    }

    /// Bit mask of the active kinds (bit = `PlantFault as u32`).
    pub fn mask(&self) -> u64 {
        self.active
    }

    /// The active faults with their magnitudes.
    pub fn iter(&self) -> impl Iterator<Item = (PlantFault, f64)> + '_ {
        PlantFault::ALL
            .iter()
            .copied()
            .filter_map(move |f| self.get(f).map(|m| (f, m)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_are_unique_snake_case() {
        let mut seen = std::collections::BTreeSet::new();
        for f in PlantFault::ALL {
            assert!(seen.insert(f.name()));
            assert!(
                f.name().chars().all(|c| c.is_ascii_lowercase() || c == '_'),
                "{}",
                f.name()
            );
            assert_eq!(f.name().parse::<PlantFault>(), Ok(*f));
        }
        assert!(matches!(
            "motor_phase_opn".parse::<PlantFault>(),
            Err(FaultError::UnknownName(_))
        ));
        assert_eq!(
            "motor_phase_open".parse::<PlantFault>(),
            Ok(PlantFault::MotorPhaseOpen)
        );
    }

    #[test]
    fn magnitudes_are_checked() {
        let mut s = FaultSet::default();
        assert!(s.insert(PlantFault::MotorPhaseOpen, 3.0).is_ok());
        assert!(s.insert(PlantFault::MotorPhaseOpen, 2.5).is_err());
        assert!(s.insert(PlantFault::MotorPhaseOpen, 4.0).is_err());
        assert!(s.insert(PlantFault::DcBusSag, 1.0).is_err());
        assert!(s.insert(PlantFault::PumpLeakageGrowth, f64::NAN).is_err());
        assert!(s.insert(PlantFault::MechanicalJam, 0.0).is_ok());
        let e = s.insert(PlantFault::DcBusSag, 2.0).unwrap_err().to_string();
        assert!(e.contains("dc_bus_sag") && e.contains("magnitude"), "{e}");
        assert_eq!(s.get(PlantFault::MotorPhaseOpen), Some(3.0));
        s.remove(PlantFault::MotorPhaseOpen);
        assert_eq!(s.get(PlantFault::MotorPhaseOpen), None);
        assert_eq!(s.iter().count(), 1);
    }
}
