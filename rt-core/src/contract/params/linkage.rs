//! The `[linkage]` parameters: the control gear (lever) and the transmission compliance, and their valid
//! ranges.

use super::error::ParamError;
use super::range::{check, pos, Range};
use super::step_limited as sl;
use super::{ElevatorParams, JackParams};
use serde::{Deserialize, Serialize};

/// Control gear (lever) and transmission compliance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkageParams {
    pub lever_arm_m: f64,
    pub neutral_angle_deg: f64,
    pub stiffness_n_m: f64,
    pub damping_n_s_m: f64,
}

impl LinkageParams {
    /// Checks every value of the `[linkage]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let l = self;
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
        Ok(())
    }
}

impl LinkageParams {
    /// The lever kinematics x = r sin(theta - theta_n) must reach both ends of the `elevator`'s travel inside
    /// the `jack`'s stroke.
    pub fn check_travel_inside_stroke(
        &self,
        elevator: &ElevatorParams,
        jack: &JackParams,
    ) -> Result<(), ParamError> {
        let (e, l, j) = (elevator, self, jack);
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
