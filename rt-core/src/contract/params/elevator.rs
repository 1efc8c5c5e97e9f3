//! The `[elevator]` parameters: the control surface (inertia, friction, travel stops), and their valid
//! ranges.

use super::error::ParamError;
use super::range::{check, nonneg, pos, Range};
use super::step_limited as sl;
use serde::{Deserialize, Serialize};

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

impl ElevatorParams {
    /// Checks every value of the `[elevator]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let e = self;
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
        Ok(())
    }
}
