//! The `[sensors]` parameters: the sensors of the plant (noise, quantisation, bias of each channel, the noise
//! seed), and their valid ranges.

use super::error::ParamError;
use super::range::{check, nonneg, Range};
use serde::{Deserialize, Serialize};

/// The bound of the sensor values (noise, quantum, |bias|): large, only to refuse the absurd.
const BIG: f64 = 1e12;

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

impl SensorParams {
    /// Checks every value of the `[sensors]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let s = self;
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
        Ok(())
    }
}
