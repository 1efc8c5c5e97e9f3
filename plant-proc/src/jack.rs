//! Balanced double-acting jack with a moving body (paper figure 10): rod + piston mass M1 and body
//! (envelope) mass M on its anchorage spring-damper to the structure; chamber 1 extends the jack.
//!
//! Positions are absolute (the structure's frame): `x_rod`, `x_body`; the jack position the sensor measures
//! is `x_jack = x_rod - x_body` (0 at mid-stroke, positive extending). Chamber volumes follow it:
//! `V1 = V0 + A (h + x_jack)`, `V2 = V0 + A (h - x_jack)`, and `dp_i/dt = beta / V_i (Q_i -+ A v_rel)`.
//! Forces: `A (p1 - p2)` on the rod and its reaction on the body, seal friction (viscous + smoothed Coulomb)
//! on the relative speed, end stops at `+-h` as stiff springs with a damping that rises over the first
//! 0.1 mm of contact (no force step at contact).

use crate::smooth;
use rt_core::contract::params::JackParams;

/// The jack's constants for the inner loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jack {
    pub area_m2: f64,
    pub half_stroke_m: f64,
    pub dead_volume_m3: f64,
    pub inv_rod_mass: f64,
    pub inv_body_mass: f64,
    pub anchorage_stiffness_n_m: f64,
    pub anchorage_damping_n_s_m: f64,
    /// Cross-piston leakage, multiplied by any seal-wear factor, m3/(s Pa).
    pub cross_piston_leakage_m3_s_pa: f64,
    pub seal_coulomb_n: f64,
    pub seal_viscous_n_s_m: f64,
    pub seal_eps_m_s: f64,
    pub stop_stiffness_n_m: f64,
    pub stop_damping_n_s_m: f64,
}

/// Penetration over which the end-stop damping rises to its full value, m.
const STOP_DAMPING_RAMP_M: f64 = 1e-4;

impl Jack {
    pub fn new(j: &JackParams, seal_wear_factor: f64) -> Self {
        Jack {
            area_m2: j.area_m2(),
            half_stroke_m: j.half_stroke_m,
            dead_volume_m3: j.dead_volume_m3,
            inv_rod_mass: 1.0 / j.rod_mass_kg,
            inv_body_mass: 1.0 / j.body_mass_kg,
            anchorage_stiffness_n_m: j.anchorage_stiffness_n_m,
            anchorage_damping_n_s_m: j.anchorage_damping_n_s_m,
            cross_piston_leakage_m3_s_pa: j.cross_piston_leakage_m3_s_pa * seal_wear_factor,
            seal_coulomb_n: j.seal_coulomb_n,
            seal_viscous_n_s_m: j.seal_viscous_n_s_m,
            seal_eps_m_s: j.seal_smoothing_m_s,
            stop_stiffness_n_m: j.end_stop_stiffness_n_m,
            stop_damping_n_s_m: j.end_stop_damping_n_s_m,
        }
    }

    /// Chamber volumes (V1, V2), m3, at jack position `x_jack_m` (never below a tenth of the dead volume).
    #[inline]
    pub fn volumes_m3(&self, x_jack_m: f64) -> (f64, f64) {
        let floor = 0.1 * self.dead_volume_m3;
        let v1 = self.dead_volume_m3 + self.area_m2 * (self.half_stroke_m + x_jack_m);
        let v2 = self.dead_volume_m3 + self.area_m2 * (self.half_stroke_m - x_jack_m);
        (v1.max(floor), v2.max(floor))
    }

    /// Pressure rates (dp1/dt, dp2/dt), Pa/s, from the net flows into the chambers and the relative speed.
    #[inline]
    pub fn pressure_rates(
        &self,
        bulk_pa: f64,
        x_jack_m: f64,
        q1_m3_s: f64,
        q2_m3_s: f64,
        v_rel_m_s: f64,
    ) -> (f64, f64) {
        let (v1, v2) = self.volumes_m3(x_jack_m);
        let qa = self.area_m2 * v_rel_m_s;
        (bulk_pa * (q1_m3_s - qa) / v1, bulk_pa * (q2_m3_s + qa) / v2)
    }

    /// Seal friction on the rod, N, opposing the relative speed.
    #[inline]
    pub fn seal_friction_n(&self, v_rel_m_s: f64) -> f64 {
        self.seal_viscous_n_s_m * v_rel_m_s
            + self.seal_coulomb_n * smooth::sign(v_rel_m_s, self.seal_eps_m_s)
    }

    /// End-stop force on the rod, N (positive when it pushes the rod back from the extended stop).
    #[inline]
    pub fn end_stop_n(&self, x_jack_m: f64, v_rel_m_s: f64) -> f64 {
        let over = x_jack_m - self.half_stroke_m;
        let under = -self.half_stroke_m - x_jack_m;
        if over > 0.0 {
            let c = self.stop_damping_n_s_m * (over / STOP_DAMPING_RAMP_M).min(1.0);
            (self.stop_stiffness_n_m * over + c * v_rel_m_s).max(0.0)
        } else if under > 0.0 {
            let c = self.stop_damping_n_s_m * (under / STOP_DAMPING_RAMP_M).min(1.0);
            (-self.stop_stiffness_n_m * under + c * v_rel_m_s).min(0.0)
        } else {
            0.0
        }
    }

    /// Accelerations (rod, body), m/s2. `f_pressure_n = A (p1 - p2)`, `f_link_n` the force the rod exerts on
    /// the linkage (its reaction acts on the rod), the rest as in the module doc.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn accelerations(
        &self,
        f_pressure_n: f64,
        f_link_n: f64,
        x_jack_m: f64,
        v_rel_m_s: f64,
        x_body_m: f64,
        v_body_m_s: f64,
    ) -> (f64, f64) {
        let internal =
            f_pressure_n - self.seal_friction_n(v_rel_m_s) - self.end_stop_n(x_jack_m, v_rel_m_s);
        let anchorage =
            self.anchorage_stiffness_n_m * x_body_m + self.anchorage_damping_n_s_m * v_body_m_s;
        (
            (internal - f_link_n) * self.inv_rod_mass,
            (-internal - anchorage) * self.inv_body_mass,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rt_core::contract::params::EhaParams;

    #[test]
    fn geometry_and_oil_stiffness() {
        let j = Jack::new(&EhaParams::nominal().jack, 1.0);
        assert!((j.area_m2 - 58.905e-4).abs() < 1e-7);
        let (v1, v2) = j.volumes_m3(0.0);
        assert_eq!(v1, v2);
        assert!((v1 - (0.12e-3 + j.area_m2 * 0.07)).abs() < 1e-15);
        // Oil column stiffness at mid-stroke 2 beta A^2 / V: with transmission and anchorage in series,
        // about 5.2e7 N/m (docs/PARAMETERS.md).
        let k_oil = 2.0 * 700e6 * j.area_m2 * j.area_m2 / v1;
        let k = 1.0 / (1.0 / k_oil + 1.0 / 3.0e8 + 1.0 / 2.0e8);
        assert!((k - 5.2e7).abs() < 0.2e7, "{k}");
    }

    #[test]
    fn stops_push_back_and_never_pull() {
        let j = Jack::new(&EhaParams::nominal().jack, 1.0);
        assert_eq!(j.end_stop_n(0.0, 1.0), 0.0);
        assert!(j.end_stop_n(0.0701, 0.0) > 0.0);
        assert!(j.end_stop_n(-0.0701, 0.0) < 0.0);
        // Leaving the stop fast: no pulling force.
        assert_eq!(j.end_stop_n(0.07001, -10.0), 0.0);
        // Extending flow raises p1: the pressure rate is positive, p2 falls by the same volume.
        let (d1, d2) = j.pressure_rates(700e6, 0.0, 0.0, 0.0, 0.01);
        assert!(d1 < 0.0 && d2 > 0.0 && (d1 + d2).abs() < 1e-6 * d2);
    }
}
