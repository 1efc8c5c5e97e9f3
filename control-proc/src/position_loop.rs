//! The position loop (1 kHz): elevator angle set point -> pump speed set point, saturated at the maximum
//! speed.
//!
//! As on the paper's bench it closes by default on the jack position sensor (rod relative to body): the
//! measured jack position is turned into the angle it means through the lever kinematics
//! `x = r sin(theta - theta_n)` (docs/PARAMETERS.md geometry), so the gain K = 25 1/s acts on the surface angle
//! exactly, at every deflection. [`PositionFeedback::SurfaceAngle`] closes on the surface angle sensor instead.
//! Under load the surface then sits off its set point by the compliance of anchorage and transmission, which
//! the jack sensor does not see: physics, reported by whoever records both, not hidden here.
//!
//! Law, with `e = theta_ref - theta_meas` and the effective arm `r_eff = r cos(theta_meas - theta_n)`:
//! - jack velocity set point `xdot_ref = r_eff (K e + I) + xdot_leak`;
//! - pump speed set point `omega_ref = A xdot_ref 2 pi / D`, clamped at +-omega_max.
//!
//! The leakage-driven error of a P-only loop (0.02 deg at 70 bar) is designed out twice:
//! - a leakage feed-forward from the measured chamber pressures: `xdot_leak = C_total (p1 - p2) / A`, the
//!   flow lost from the high-pressure side through the pump's cross-port and external leaks and the jack's
//!   cross-piston leak (nominal coefficients; the low side sits at the accumulator pressure);
//! - an integral `I` (rad/s) for what the feed-forward misses (model mismatch, seal wear), integrating only
//!   when: the hydraulics are in active mode, |e| is inside a band (it captures the small leakage residual, not
//!   the transient of a step), and the output is not saturated in the direction the error pushes (no wind-up
//!   during the rate-limited slew). It is held within a fraction of the maximum surface rate.
//!
//! Sign conventions assumed from docs/PARAMETERS.md: positive pump speed feeds chamber 1, which extends the jack
//! (+x), which deflects the surface positively; leakage flows from the high-pressure chamber to the other.

use crate::gains::PositionGains;
use crate::nominal::NominalModel;

/// Which sensor the position loop closes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PositionFeedback {
    /// The jack position sensor (rod relative to body), through the lever kinematics: the paper's bench.
    #[default]
    JackPosition,
    /// The elevator (surface) angle sensor.
    SurfaceAngle,
}

/// The integrator is held within this fraction of the maximum surface rate (leakage at 345 bar needs ~6 %).
pub const INTEGRAL_LIMIT_FRACTION: f64 = 0.2;

/// Inputs of one position-loop update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionInput {
    /// Elevator angle set point, rad.
    pub theta_ref_rad: f64,
    /// Measured jack position, m.
    pub x_jack_m: f64,
    /// Measured elevator angle, rad.
    pub elevator_angle_rad: f64,
    /// Measured chamber pressures, Pa (absolute).
    pub p1_pa: f64,
    pub p2_pa: f64,
    /// The mode valve reads active (the pump drives the jack); the integral is frozen otherwise.
    pub hydraulics_active: bool,
}

/// Output of one position-loop update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PositionOutput {
    /// Set point used, rad.
    pub theta_ref_rad: f64,
    /// The controlled angle (from the sensor the loop closes on), rad.
    pub theta_meas_rad: f64,
    /// Jack position set point through the kinematics, m.
    pub x_ref_m: f64,
    /// Leakage feed-forward, jack velocity, m/s.
    pub xdot_leak_m_s: f64,
    /// Pump / motor speed set point, rad/s (mechanical), after the clamp.
    pub omega_ref_rad_s: f64,
    /// The speed clamp was reached.
    pub saturated: bool,
}

/// The position loop with its state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionLoop {
    gains: PositionGains,
    nominal: NominalModel,
    feedback: PositionFeedback,
    leakage_feedforward: bool,
    omega_max_rad_s: f64,
    pump_rad_per_m: f64,
    integ_limit_rad_s: f64,
    integ_rad_s: f64,
}

impl PositionLoop {
    pub fn new(
        gains: &PositionGains,
        nominal: &NominalModel,
        feedback: PositionFeedback,
        leakage_feedforward: bool,
    ) -> Self {
        let omega_max = nominal.omega_max_rad_s();
        let pump_rad_per_m = nominal.pump_rad_per_m();
        // Maximum surface rate at the neutral angle (largest arm): omega_max / (A 2 pi / D) / r.
        let max_rate = omega_max / pump_rad_per_m / nominal.lever_arm_m;
        Self {
            gains: *gains,
            nominal: *nominal,
            feedback,
            leakage_feedforward,
            omega_max_rad_s: omega_max,
            pump_rad_per_m,
            integ_limit_rad_s: INTEGRAL_LIMIT_FRACTION * max_rate,
            integ_rad_s: 0.0,
        }
    }

    pub fn integrator_rad_s(&self) -> f64 {
        self.integ_rad_s
    }

    /// The angle the loop controls, from the sensor it closes on, rad.
    pub fn measured_angle_rad(&self, x_jack_m: f64, elevator_angle_rad: f64) -> f64 {
        match self.feedback {
            PositionFeedback::JackPosition => self.nominal.elevator_angle_rad(x_jack_m),
            PositionFeedback::SurfaceAngle => elevator_angle_rad,
        }
    }

    /// Leakage feed-forward (jack velocity, m/s) for the measured pressures; 0 when disabled.
    pub fn leakage_feedforward_m_s(&self, p1_pa: f64, p2_pa: f64) -> f64 {
        if !self.leakage_feedforward {
            return 0.0;
        }
        let v = self.nominal.total_leak_m3_per_s_pa() * (p1_pa - p2_pa) / self.nominal.jack_area_m2;
        if v.is_finite() {
            v
        } else {
            0.0
        }
    }

    /// Trims the integrator so that, at zero error, the speed set point is `omega_hold_rad_s` (the pump speed
    /// that makes up the leakage at the operating point) given the feed-forward at that point.
    pub fn trim(&mut self, omega_hold_rad_s: f64, theta_rad: f64, p1_pa: f64, p2_pa: f64) {
        let xdot_hold = omega_hold_rad_s / self.pump_rad_per_m;
        let r_eff = self.nominal.effective_arm_m(theta_rad);
        let i = (xdot_hold - self.leakage_feedforward_m_s(p1_pa, p2_pa)) / r_eff;
        self.integ_rad_s = if i.is_finite() {
            i.clamp(-self.integ_limit_rad_s, self.integ_limit_rad_s)
        } else {
            0.0
        };
    }

    /// Clears the integrator.
    pub fn reset(&mut self) {
        self.integ_rad_s = 0.0;
    }

    /// One update.
    pub fn update(&mut self, inp: &PositionInput) -> PositionOutput {
        let g = &self.gains;
        let theta_meas = self.measured_angle_rad(inp.x_jack_m, inp.elevator_angle_rad);
        let e = inp.theta_ref_rad - theta_meas;
        let r_eff = self.nominal.effective_arm_m(theta_meas);
        let xdot_leak = self.leakage_feedforward_m_s(inp.p1_pa, inp.p2_pa);
        let omega_of =
            |integ: f64| self.pump_rad_per_m * (r_eff * (g.k_per_s * e + integ) + xdot_leak);

        let cand = self.integ_rad_s + g.ki_per_s2 * g.period_s * e;
        let unsat = omega_of(cand);
        let clamped = unsat.clamp(-self.omega_max_rad_s, self.omega_max_rad_s);
        let pushes_into_limit = clamped != unsat && e * (unsat - clamped) > 0.0;
        let integrate = g.ki_per_s2 > 0.0
            && inp.hydraulics_active
            && e.abs() < g.integral_band_rad
            && !pushes_into_limit
            && cand.is_finite();
        if integrate {
            self.integ_rad_s = cand.clamp(-self.integ_limit_rad_s, self.integ_limit_rad_s);
        }
        let unsat = omega_of(self.integ_rad_s);
        let omega_ref = unsat.clamp(-self.omega_max_rad_s, self.omega_max_rad_s);
        let omega_ref = if omega_ref.is_finite() {
            omega_ref
        } else {
            0.0
        };
        PositionOutput {
            theta_ref_rad: inp.theta_ref_rad,
            theta_meas_rad: theta_meas,
            x_ref_m: self.nominal.jack_position_m(inp.theta_ref_rad),
            xdot_leak_m_s: xdot_leak,
            omega_ref_rad_s: omega_ref,
            saturated: omega_ref != unsat,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gains::{design, DesignTargets};
    use crate::nominal::DEG;

    fn pos(feedback: PositionFeedback, ff: bool) -> (PositionLoop, NominalModel) {
        let n = NominalModel::default();
        let g = design(&n, &DesignTargets::default()).unwrap();
        (PositionLoop::new(&g.position, &n, feedback, ff), n)
    }

    fn input(n: &NominalModel, theta_ref_deg: f64, theta_deg: f64) -> PositionInput {
        PositionInput {
            theta_ref_rad: theta_ref_deg * DEG,
            x_jack_m: n.jack_position_m(theta_deg * DEG),
            elevator_angle_rad: theta_deg * DEG,
            p1_pa: 80e5,
            p2_pa: 10e5,
            hydraulics_active: true,
        }
    }

    #[test]
    fn gain_is_k_on_the_surface_angle() {
        // A small error e gives a surface rate K e: omega_ref / (A 2 pi / D) / r_eff = K e.
        let (mut p, n) = pos(PositionFeedback::JackPosition, false);
        for theta in [-10.0, 4.0, 13.5, 25.0] {
            p.reset();
            let out = p.update(&PositionInput {
                hydraulics_active: false,
                ..input(&n, theta + 0.1, theta)
            });
            let rate = out.omega_ref_rad_s / n.pump_rad_per_m() / n.effective_arm_m(theta * DEG);
            assert!((rate - 25.0 * 0.1 * DEG).abs() < 1e-9, "{theta}: {rate}");
            assert!((out.theta_meas_rad - theta * DEG).abs() < 1e-12);
            assert!((out.x_ref_m - n.jack_position_m((theta + 0.1) * DEG)).abs() < 1e-15);
        }
    }

    #[test]
    fn saturates_at_max_speed() {
        let (mut p, n) = pos(PositionFeedback::JackPosition, true);
        let out = p.update(&input(&n, 13.5, 4.0));
        assert!(out.saturated);
        assert_eq!(out.omega_ref_rad_s, n.omega_max_rad_s());
        let out = p.update(&input(&n, -15.0, 4.0));
        assert_eq!(out.omega_ref_rad_s, -n.omega_max_rad_s());
    }

    #[test]
    fn surface_feedback_uses_the_surface_sensor() {
        let (mut p, n) = pos(PositionFeedback::SurfaceAngle, false);
        let mut inp = input(&n, 10.0, 10.0);
        inp.elevator_angle_rad = 9.9 * DEG; // surface lags the jack by the compliance
        let out = p.update(&inp);
        assert!((out.theta_meas_rad - 9.9 * DEG).abs() < 1e-15);
        assert!(out.omega_ref_rad_s > 0.0);
    }

    #[test]
    fn leakage_feedforward_makes_up_the_leak_flow() {
        let (mut p, n) = pos(PositionFeedback::JackPosition, true);
        let out = p.update(&PositionInput {
            hydraulics_active: false,
            ..input(&n, 13.5, 13.5)
        });
        // Pump flow D omega / 2 pi equals the total leak C (p1 - p2) at zero error.
        let q_pump =
            n.pump_displacement_m3_per_rev * out.omega_ref_rad_s / (2.0 * std::f64::consts::PI);
        let q_leak = 1.45e-12 * 70e5;
        assert!(
            (q_pump - q_leak).abs() < 1e-12 * q_leak.max(1.0) + 1e-15,
            "{q_pump} {q_leak}"
        );
    }

    /// Surface angle driven by the pump through an ideal speed loop (first-order lag, 4 ms), with leakage
    /// from a load proportional to the deflection (paper case: 70 bar at 13.5 deg). Step from 4 to 13.5 deg.
    /// Returns (overshoot as a fraction of the step, mean error over the last 50 ms in deg, max |integrator|
    /// during the saturated slew).
    fn step_response(mut p: PositionLoop, n: &NominalModel, leak_factor: f64) -> (f64, f64, f64) {
        let c_leak = n.total_leak_m3_per_s_pa() * leak_factor;
        let dp = |th: f64| 70e5 * th / (13.5 * DEG);
        let (mut th, mut w) = (4.0 * DEG, 0.0);
        let target = 13.5 * DEG;
        let (mut peak, mut err_sum, mut err_n, mut max_integ_slew) = (th, 0.0, 0, 0.0f64);
        // Trim at 4 deg: hold speed = leak flow.
        let w_hold = c_leak * dp(th) * 2.0 * std::f64::consts::PI / n.pump_displacement_m3_per_rev;
        p.trim(w_hold, th, dp(th) + 10e5, 10e5);
        w += w_hold;
        for k in 0..1500 {
            let x = n.jack_position_m(th);
            let out = p.update(&PositionInput {
                theta_ref_rad: target,
                x_jack_m: x,
                elevator_angle_rad: th,
                p1_pa: dp(th) + 10e5,
                p2_pa: 10e5,
                hydraulics_active: true,
            });
            if out.saturated {
                max_integ_slew = max_integ_slew.max(p.integrator_rad_s().abs());
            }
            for _ in 0..10 {
                w += (out.omega_ref_rad_s - w) * (1e-4 / 4e-3);
                let xdot = w / n.pump_rad_per_m() - c_leak * dp(th) / n.jack_area_m2;
                th += xdot / n.effective_arm_m(th) * 1e-4;
            }
            peak = peak.max(th);
            if k >= 1450 {
                err_sum += (th - target) / DEG;
                err_n += 1;
            }
        }
        (
            (peak - target) / (target - 4.0 * DEG),
            err_sum / err_n as f64,
            max_integ_slew,
        )
    }

    #[test]
    fn no_leakage_error_and_no_windup_in_the_slew() {
        // P only, no feed-forward: the leakage error of docs/PARAMETERS.md (about 0.02 deg at 70 bar) remains.
        let n = NominalModel::default();
        let g = design(
            &n,
            &DesignTargets {
                position_integral_ratio: 0.0,
                ..DesignTargets::default()
            },
        )
        .unwrap();
        let p_only = PositionLoop::new(&g.position, &n, PositionFeedback::JackPosition, false);
        let (_, sse, _) = step_response(p_only, &n, 1.0);
        assert!(sse < -0.015, "{sse}");

        // Feed-forward and integral: the error is gone; the integral did not move in the slew.
        for (ff, leak_factor) in [(true, 1.0), (false, 1.0), (true, 3.0), (true, 0.0)] {
            let (p, n) = pos(PositionFeedback::JackPosition, ff);
            let (overshoot, sse, integ) = step_response(p, &n, leak_factor);
            assert!(sse.abs() < 0.005, "ff {ff} x{leak_factor}: {sse}");
            assert!(overshoot < 0.02, "ff {ff} x{leak_factor}: {overshoot}");
            assert!(integ < 0.01, "ff {ff} x{leak_factor}: {integ}");
        }
    }

    #[test]
    fn integral_frozen_in_damping_mode_and_outside_the_band() {
        let (mut p, n) = pos(PositionFeedback::JackPosition, false);
        for _ in 0..1000 {
            p.update(&PositionInput {
                hydraulics_active: false,
                ..input(&n, 10.0, 9.9)
            });
        }
        assert_eq!(p.integrator_rad_s(), 0.0);
        for _ in 0..1000 {
            p.update(&input(&n, 10.0, 9.0)); // 1 deg error: outside the 0.5 deg band
        }
        assert_eq!(p.integrator_rad_s(), 0.0);
        for _ in 0..100_000 {
            p.update(&input(&n, 10.0, 9.9)); // inside the band: integrates, held at its limit
        }
        let lim =
            INTEGRAL_LIMIT_FRACTION * n.omega_max_rad_s() / n.pump_rad_per_m() / n.lever_arm_m;
        assert!((p.integrator_rad_s() - lim).abs() < 1e-12);
    }
}
