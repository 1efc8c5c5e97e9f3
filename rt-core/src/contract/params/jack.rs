//! The `[jack]` parameters: the balanced double-acting jack on its anchorage, and their valid ranges.

use super::error::ParamError;
use super::range::{check, nonneg, pos, Range};
use super::step_limited as sl;
use serde::{Deserialize, Serialize};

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

impl JackParams {
    /// Checks every value of the `[jack]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let j = self;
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
        Ok(())
    }
}
