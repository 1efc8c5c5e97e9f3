//! The `[pmsm]` parameters: the PMSM in the power-invariant dq frame, and their valid ranges.

use super::error::ParamError;
use super::range::{check, check_int, nonneg, pos, Range};
use super::step_limited as sl;
use serde::{Deserialize, Serialize};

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

impl PmsmParams {
    /// Checks every value of the `[pmsm]` table; the first failure names the key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let m = self;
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
        Ok(())
    }
}
