//! The output stage: the dq voltage command to the inverter's switching functions, compensating the time the
//! command takes to reach the machine.
//!
//! The command computed from the sample of tick k (rotor at theta_k) is applied, with Ka, Kb, Kc held, over
//! [t_{k+1}, t_{k+2}) (one tick of LET transport and the zero-order hold, docs/DESIGN.md section 2). Over that
//! interval a voltage vector fixed in the stator frame is seen in the rotor frame turning by `-omega_e T`; its
//! average is the vector at the interval's mid-point, theta_k + 1.5 omega_e T, shortened by
//! `sinc(omega_e T / 2)`. So the inverse Park transform uses the angle advanced by 1.5 periods of electrical
//! rotation (about 36 electrical degrees at 10000 rpm), and optionally the length is divided by that sinc
//! (0.7 % at 10000 rpm) so the average voltage the machine sees is the one the current loop asked for. The
//! voltage limit is reduced by the same factor, so the compensated vector stays in SVPWM's linear range.

use crate::svpwm::{svpwm, SvpwmOutput};
use crate::transforms::{inverse_park, AlphaBeta, Dq, SinCos};
use std::f64::consts::FRAC_1_SQRT_2;

/// Configuration of the output stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Modulator {
    /// Base period, s.
    pub period_s: f64,
    /// Advance of the inverse-Park angle, in base periods of electrical rotation (1.5: transport + hold).
    pub advance_periods: f64,
    /// Divide the voltage by sinc(omega_e T / 2), the hold's averaging of a rotating vector.
    pub zoh_compensation: bool,
    /// Fraction of the linear limit E / sqrt(2) the current loop may use (1.0: all of it).
    pub modulation_fraction: f64,
}

impl Modulator {
    fn sinc_half_tick(&self, omega_e_rad_s: f64) -> f64 {
        if !self.zoh_compensation {
            return 1.0;
        }
        // |x| is ~0.24 at the overspeed limit; clamp so a nonsense speed cannot blow the factor up.
        let x = (0.5 * omega_e_rad_s * self.period_s).clamp(-1.0, 1.0);
        if x.abs() < 1e-6 {
            1.0 - x * x / 6.0
        } else {
            libm::sin(x) / x
        }
    }

    /// Radius of the voltage circle the current loop must stay in, V: `fraction * E / sqrt(2)`, times the
    /// hold's sinc when compensating it. 0 for a bus voltage that is not positive or not finite.
    pub fn voltage_limit_v(&self, e_bus_v: f64, omega_e_rad_s: f64) -> f64 {
        if !(e_bus_v.is_finite() && e_bus_v > 0.0) {
            return 0.0;
        }
        self.modulation_fraction * e_bus_v * FRAC_1_SQRT_2 * self.sinc_half_tick(omega_e_rad_s)
    }

    /// The advanced angle used by the inverse Park transform, rad.
    pub fn advanced_angle_rad(&self, theta_e_rad: f64, omega_e_rad_s: f64) -> f64 {
        theta_e_rad + omega_e_rad_s * self.advance_periods * self.period_s
    }

    /// dq command (already limited) -> alpha-beta reference -> Ka, Kb, Kc.
    pub fn modulate(
        &self,
        v: Dq,
        theta_e_rad: f64,
        omega_e_rad_s: f64,
        e_bus_v: f64,
    ) -> SvpwmOutput {
        let sc = SinCos::of(self.advanced_angle_rad(theta_e_rad, omega_e_rad_s));
        let vab = inverse_park(v, sc);
        let g = 1.0 / self.sinc_half_tick(omega_e_rad_s);
        svpwm(
            AlphaBeta {
                alpha: vab.alpha * g,
                beta: vab.beta * g,
            },
            e_bus_v,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transforms::{clarke, park, Abc};

    fn modulator() -> Modulator {
        Modulator {
            period_s: 1e-4,
            advance_periods: 1.5,
            zoh_compensation: true,
            modulation_fraction: 1.0,
        }
    }

    #[test]
    fn average_voltage_over_the_applied_interval_is_the_command() {
        // Rotor at theta_k now; the duties are held over [t+T, t+2T] while the rotor turns. The average of the
        // rotor-frame voltage over that interval must equal the command (advance + sinc compensation).
        let m = modulator();
        let e = 270.0;
        let omega_e = 4.0 * 1047.2;
        let theta_k = 0.4;
        let cmd = Dq { d: -30.0, q: 150.0 };
        let out = m.modulate(cmd, theta_k, omega_e, e);
        assert!(!out.clamped);
        let ph = out.duty.phase_voltages(e);
        let vab = clarke(Abc {
            a: ph[0],
            b: ph[1],
            c: ph[2],
        });
        let n = 10_000;
        let (mut d, mut q) = (0.0, 0.0);
        for j in 0..n {
            let t = 1e-4 * (1.0 + (j as f64 + 0.5) / n as f64);
            let v = park(vab, SinCos::of(theta_k + omega_e * t));
            d += v.d / n as f64;
            q += v.q / n as f64;
        }
        assert!(
            (d - cmd.d).abs() < 1e-4 && (q - cmd.q).abs() < 1e-4,
            "{d} {q}"
        );

        // Without the compensations the average is off by the rotation (about 36 deg at 10000 rpm).
        let naive = Modulator {
            advance_periods: 0.0,
            zoh_compensation: false,
            ..m
        };
        let out = naive.modulate(cmd, theta_k, omega_e, e);
        let ph = out.duty.phase_voltages(e);
        let vab = clarke(Abc {
            a: ph[0],
            b: ph[1],
            c: ph[2],
        });
        let v = park(vab, SinCos::of(theta_k + omega_e * 1.5e-4));
        assert!((v.q - cmd.q).abs() > 10.0);
    }

    #[test]
    fn voltage_limit() {
        let m = modulator();
        assert!((m.voltage_limit_v(270.0, 0.0) - 190.9188).abs() < 1e-3);
        assert!(m.voltage_limit_v(270.0, 4188.8) < 190.9188 * 0.995);
        assert_eq!(m.voltage_limit_v(-1.0, 0.0), 0.0);
        assert_eq!(m.voltage_limit_v(f64::NAN, 0.0), 0.0);
        let half = Modulator {
            modulation_fraction: 0.5,
            ..m
        };
        assert!((half.voltage_limit_v(270.0, 0.0) - 95.4594).abs() < 1e-3);
    }
}
