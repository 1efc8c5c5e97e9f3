//! The speed loop (1 kHz): a PI on the motor-pump speed producing the torque set point Cem_ref, clamped at
//! +-30 N m, and the q current set point `isq_ref = Cem_ref / (p km)` (paper eq. 12, Ld = Lq so the
//! reluctance term of eq. 3 is dropped), clamped at the current limit (isd_ref = 0, so |isq| <= Imax).
//!
//! The caller may narrow the isq range further (the machine's voltage envelope at speed,
//! [`crate::current_loop::isq_voltage_envelope`]); the torque clamp then follows it, so the anti-windup knows
//! the torque that will really be delivered.
//!
//! PI in the same backward-Euler form as the current loop; anti-windup by conditional integration against
//! the torque limit (an error pushing further into the limit is not integrated) and the integrator held
//! within the torque limit.

use crate::gains::PiGains;
use crate::nominal::NominalModel;

/// Output of one speed-loop update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpeedOutput {
    /// Electromagnetic torque set point, N m, after the clamp.
    pub cem_ref_nm: f64,
    /// q current set point, A (eq. 12, clamped).
    pub isq_ref_a: f64,
    /// The torque or current limit was reached.
    pub saturated: bool,
}

/// The speed PI with its state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLoop {
    gains: PiGains,
    /// Torque limit: the clamp, and the current limit through eq. 12, whichever is smaller, N m.
    cem_max_nm: f64,
    kt_nm_per_a: f64,
    i_max_a: f64,
    integ_nm: f64,
}

impl SpeedLoop {
    pub fn new(gains: &PiGains, nominal: &NominalModel) -> Self {
        let kt = nominal.torque_constant_nm_per_a();
        Self {
            gains: *gains,
            cem_max_nm: nominal.torque_max_nm.min(kt * nominal.i_max_a),
            kt_nm_per_a: kt,
            i_max_a: nominal.i_max_a,
            integ_nm: 0.0,
        }
    }

    /// Sets the integrator (N m), e.g. to the holding torque of a trimmed operating point.
    pub fn set_integrator(&mut self, cem_nm: f64) {
        self.integ_nm = cem_nm.clamp(-self.cem_max_nm, self.cem_max_nm);
    }

    pub fn integrator_nm(&self) -> f64 {
        self.integ_nm
    }

    /// The torque limit in force, N m.
    pub fn cem_max_nm(&self) -> f64 {
        self.cem_max_nm
    }

    /// One update from the speed set point and the measured speed (mechanical, rad/s), with the full torque
    /// range.
    pub fn update(&mut self, omega_ref_rad_s: f64, omega_rad_s: f64) -> SpeedOutput {
        self.update_within(
            omega_ref_rad_s,
            omega_rad_s,
            f64::NEG_INFINITY,
            f64::INFINITY,
        )
    }

    /// One update with isq further restricted to `[isq_min_a, isq_max_a]` (e.g. the voltage envelope).
    /// The range always contains 0 after intersection with the torque clamp.
    pub fn update_within(
        &mut self,
        omega_ref_rad_s: f64,
        omega_rad_s: f64,
        isq_min_a: f64,
        isq_max_a: f64,
    ) -> SpeedOutput {
        let kt = self.kt_nm_per_a;
        let lo = (isq_min_a * kt).clamp(-self.cem_max_nm, 0.0);
        let hi = (isq_max_a * kt).clamp(0.0, self.cem_max_nm);
        let (lo, hi) = (
            if lo.is_nan() { 0.0 } else { lo },
            if hi.is_nan() { 0.0 } else { hi },
        );
        let e = omega_ref_rad_s - omega_rad_s;
        let cand = self.integ_nm + self.gains.ki * self.gains.period_s * e;
        let unsat = self.gains.kp * e + cand;
        let cem = unsat.clamp(lo, hi);
        let saturated = cem != unsat;
        if !(saturated && e * (unsat - cem) > 0.0) && cand.is_finite() {
            self.integ_nm = cand.clamp(-self.cem_max_nm, self.cem_max_nm);
        }
        let cem = if cem.is_finite() { cem } else { 0.0 };
        let isq = (cem / kt).clamp(-self.i_max_a, self.i_max_a);
        SpeedOutput {
            cem_ref_nm: cem,
            isq_ref_a: isq,
            saturated,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gains::{design, DesignTargets};

    fn speed_loop() -> (SpeedLoop, NominalModel, PiGains) {
        let n = NominalModel::default();
        let g = design(&n, &DesignTargets::default()).unwrap();
        (SpeedLoop::new(&g.speed.pi, &n), n, g.speed.pi)
    }

    #[test]
    fn torque_and_current_clamps_and_eq12() {
        let (mut s, n, _) = speed_loop();
        let out = s.update(1000.0, 0.0);
        assert!(out.saturated);
        assert_eq!(out.cem_ref_nm, 30.0);
        assert!((out.isq_ref_a - 30.0 / n.torque_constant_nm_per_a()).abs() < 1e-12);
        assert!(out.isq_ref_a <= n.i_max_a);
        let out = s.update(-1000.0, 0.0);
        assert_eq!(out.cem_ref_nm, -30.0);
        // Small error: linear, isq_ref = Cem_ref / (p km).
        let (mut s, n, g) = speed_loop();
        let out = s.update(10.0, 9.0);
        assert!(!out.saturated);
        let want = g.kp * 1.0 + g.ki * g.period_s * 1.0;
        assert!((out.cem_ref_nm - want).abs() < 1e-12);
        assert!((out.isq_ref_a * n.torque_constant_nm_per_a() - want).abs() < 1e-12);
    }

    #[test]
    fn a_narrower_isq_range_clamps_the_torque() {
        let (mut s, n, _) = speed_loop();
        let kt = n.torque_constant_nm_per_a();
        let out = s.update_within(1000.0, 900.0, -120.0, 100.0);
        assert!(out.saturated);
        assert!((out.isq_ref_a - 100.0).abs() < 1e-9);
        assert!((out.cem_ref_nm - 100.0 * kt).abs() < 1e-9);
        let out = s.update_within(0.0, 900.0, -120.0, 100.0);
        assert!((out.isq_ref_a + 120.0).abs() < 1e-9);
        // A range not containing 0 is widened to contain it (the loop can always ask for no torque).
        let out = s.update_within(900.0, 900.0, 10.0, 20.0);
        assert!(out.cem_ref_nm >= 0.0 && out.cem_ref_nm <= 20.0 * kt);
    }

    #[test]
    fn current_limit_binds_when_tighter_than_the_torque_clamp() {
        let n = NominalModel {
            i_max_a: 100.0,
            ..NominalModel::default()
        };
        let g = design(&n, &DesignTargets::default()).unwrap();
        let mut s = SpeedLoop::new(&g.speed.pi, &n);
        let out = s.update(1000.0, 0.0);
        assert!((out.isq_ref_a - 100.0).abs() < 1e-9);
        assert!((out.cem_ref_nm - 100.0 * n.torque_constant_nm_per_a()).abs() < 1e-9);
    }

    /// Motor inertia J with viscous friction, driven by the torque set point; a large speed step saturates the
    /// torque for ~40 ms.
    fn accelerate(mut s: SpeedLoop, n: &NominalModel, naive: Option<PiGains>) -> (f64, f64) {
        let (mut w, mut peak, mut max_integ) = (0.0, 0.0f64, 0.0f64);
        let target = 1000.0;
        let mut integ = 0.0;
        let mut torque = 0.0;
        for _ in 0..300 {
            let cem = match naive {
                None => {
                    let o = s.update(target, w);
                    max_integ = max_integ.max(s.integrator_nm().abs());
                    o.cem_ref_nm
                }
                Some(g) => {
                    let e = target - w;
                    integ += g.ki * g.period_s * e;
                    max_integ = max_integ.max(integ.abs());
                    (g.kp * e + integ).clamp(-30.0, 30.0)
                }
            };
            // The current loop brings the torque in about 0.4 ms (LET delay + its response).
            for j in 0..10 {
                if j == 4 {
                    torque = cem;
                }
                w += 1e-4 / n.j_kg_m2 * (torque - n.viscous_nm_s_per_rad * w);
            }
            peak = peak.max(w);
        }
        ((peak - target) / target, max_integ)
    }

    #[test]
    fn no_windup_during_a_torque_limited_acceleration() {
        let (s, n, g) = speed_loop();
        let (overshoot, max_integ) = accelerate(s, &n, None);
        assert!(max_integ <= 30.0);
        assert!(overshoot < 0.05, "{overshoot}");
        // A naive integrator overshoots far more: the test can fail.
        let (overshoot_naive, _) = accelerate(s, &n, Some(g));
        assert!(overshoot_naive > 0.15, "{overshoot_naive}");
    }
}
