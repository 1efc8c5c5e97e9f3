//! Fixed-displacement, variable-speed pump (the motor's load Cr of eq. 4).
//!
//! Port a delivers to line 1 when the shaft turns positively: geometric flow `D Omega / (2 pi)` from port b to
//! port a, less the internal (cross-port) leakage `G_int (p_a - p_b)` and each port's external leakage to the
//! case `G_ext (p_port - p_case)` (the case drains to the LP accumulator). Torque: `D dp / (2 pi eta)` while
//! pumping and `D dp eta / (2 pi)` while the fluid drives the shaft, blended smoothly through zero speed:
//! `D/(2 pi) [c0 dp + c1 |dp| sign(Omega)]`, `c0 = (1/eta + eta)/2`, `c1 = (1/eta - eta)/2`.
//! The shaft's friction belongs to the motor model (J and the friction are those of motor + pump).

use crate::smooth;
use rt_core::contract::params::PumpParams;
use std::f64::consts::TAU;

/// The pump's constants for the inner loop (leakage already multiplied by any fault factor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pump {
    /// D / (2 pi), m3/rad.
    pub d_per_rad_m3: f64,
    pub internal_leakage_m3_s_pa: f64,
    pub external_leakage_m3_s_pa: f64,
    c0: f64,
    c1: f64,
    eps_rad_s: f64,
}

/// Flows and torque of the pump at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PumpFlows {
    /// Out of port a into line 1, m3/s.
    pub q_a_m3_s: f64,
    /// Out of port b into line 2, m3/s.
    pub q_b_m3_s: f64,
    /// Into the case (external leakage of both ports), m3/s.
    pub q_case_m3_s: f64,
    /// Torque the pump needs at the shaft (Cr), N m.
    pub torque_nm: f64,
}

impl Pump {
    /// From the parameters, with the leakage multiplied by `leak_factor` (1 = healthy).
    pub fn new(p: &PumpParams, leak_factor: f64) -> Self {
        let eta = p.hydromechanical_efficiency;
        Pump {
            d_per_rad_m3: p.displacement_m3_rev / TAU,
            internal_leakage_m3_s_pa: p.internal_leakage_m3_s_pa * leak_factor,
            external_leakage_m3_s_pa: p.external_leakage_m3_s_pa * leak_factor,
            c0: 0.5 * (1.0 / eta + eta),
            c1: 0.5 * (1.0 / eta - eta),
            eps_rad_s: p.efficiency_smoothing_rad_s,
        }
    }

    /// Flows and torque at shaft speed `omega_m_rad_s` with port pressures `p_a`, `p_b` and case `p_case`.
    #[inline]
    pub fn flows(&self, omega_m_rad_s: f64, p_a_pa: f64, p_b_pa: f64, p_case_pa: f64) -> PumpFlows {
        let q_geo = self.d_per_rad_m3 * omega_m_rad_s;
        let dp = p_a_pa - p_b_pa;
        let q_int = self.internal_leakage_m3_s_pa * dp;
        let q_ext_a = self.external_leakage_m3_s_pa * (p_a_pa - p_case_pa);
        let q_ext_b = self.external_leakage_m3_s_pa * (p_b_pa - p_case_pa);
        PumpFlows {
            q_a_m3_s: q_geo - q_int - q_ext_a,
            q_b_m3_s: -q_geo + q_int - q_ext_b,
            q_case_m3_s: q_ext_a + q_ext_b,
            torque_nm: self.d_per_rad_m3
                * (self.c0 * dp + self.c1 * dp.abs() * smooth::sign(omega_m_rad_s, self.eps_rad_s)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rt_core::contract::params::EhaParams;

    #[test]
    fn numbers_of_parameters_md() {
        let pump = Pump::new(&EhaParams::nominal().pump, 1.0);
        let omega = 10000.0 * TAU / 60.0;
        // 48 L/min at 10000 rpm with no pressure.
        let f = pump.flows(omega, 0.0, 0.0, 0.0);
        assert!((f.q_a_m3_s * 60_000.0 - 48.0).abs() < 1e-9);
        // 29.3 N m at 345 bar while pumping.
        let f = pump.flows(omega, 345e5, 0.0, 0.0);
        assert!((f.torque_nm - 29.28).abs() < 0.01, "{}", f.torque_nm);
        // Motoring: the fluid gives back only eta of its power.
        let f = pump.flows(-omega, 345e5, 0.0, 0.0);
        assert!(
            (f.torque_nm - 4.8e-6 / TAU * 345e5 * 0.9).abs() < 1e-3,
            "{}",
            f.torque_nm
        );
    }

    #[test]
    fn flows_are_conserved_and_leakage_scales() {
        let p = EhaParams::nominal().pump;
        let pump = Pump::new(&p, 1.0);
        let f = pump.flows(100.0, 70e5, 10e5, 10e5);
        assert!((f.q_a_m3_s + f.q_b_m3_s + f.q_case_m3_s).abs() < 1e-18);
        let worn = Pump::new(&p, 10.0);
        let g = worn.flows(0.0, 70e5, 10e5, 10e5);
        assert!((g.q_a_m3_s - 10.0 * pump.flows(0.0, 70e5, 10e5, 10e5).q_a_m3_s).abs() < 1e-15);
    }
}
