//! The `[faults]` parameters: the constants of the fault models (not the faults a scenario injects), and
//! their valid ranges.

use super::error::ParamError;
use super::range::{check, Range};
use super::step_limited as sl;
use serde::{Deserialize, Serialize};

/// Constants of the fault models.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultModelParams {
    pub inter_turn_short_resistance_ohm: f64,
    /// Self inductance of the whole phase winding as a shorted section sees it, H: a section of a fraction
    /// `sigma` of the turns has `sigma^2` of it. Older parameter files leave it out.
    #[serde(default = "default_inter_turn_loop_inductance_h")]
    pub inter_turn_loop_inductance_h: f64,
    pub jam_stiffness_nm_rad: f64,
    pub jam_damping_nm_s_rad: f64,
}

/// (2/3) of the default `pmsm.ld_h` (0.25 mH): the per-phase self inductance of a machine whose mutual
/// inductance between phases is half its self inductance with the opposite sign, `L_d = L_self + L_self / 2`.
fn default_inter_turn_loop_inductance_h() -> f64 {
    2.0 / 3.0 * 0.25e-3
}

impl FaultModelParams {
    /// Checks every value of the `[faults]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let f = self;
        check(
            "faults.inter_turn_short_resistance_ohm",
            f.inter_turn_short_resistance_ohm,
            Range::above(1e-4, 1e3),
        )?;
        check(
            "faults.inter_turn_loop_inductance_h",
            f.inter_turn_loop_inductance_h,
            Range::above(0.0, 1.0),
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
        Ok(())
    }
}
