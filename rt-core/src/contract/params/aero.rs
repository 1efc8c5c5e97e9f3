//! The `[aero]` parameters: aerodynamic load and atmosphere, and their valid ranges.

use super::error::ParamError;
use super::range::{check, pos, Range};
use serde::{Deserialize, Serialize};

/// Aerodynamic load and atmosphere (paper eq. 14-19, docs/PARAMETERS.md fixes the signs).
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

impl AeroParams {
    /// Checks every value of the `[aero]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let a = self;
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
        Ok(())
    }
}
