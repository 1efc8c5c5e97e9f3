//! Space-vector PWM by min-max (zero-sequence) injection: switching functions Ka, Kb, Kc in [0, 1] from the
//! voltage reference and the measured bus voltage.
//!
//! The inverter (paper eq. 5, docs/PARAMETERS.md): `[Van Vbn Vcn] = E/3 [[2,-1,-1],[-1,2,-1],[-1,-1,2]] [Ka Kb Kc]`.
//! Any common offset of the K's cancels there, so with the phase references `v_x` (zero sum) and the offset
//! `v0 = -(max + min) / 2`, `Kx = 1/2 + (v_x + v0) / E` reproduces `Vxn = v_x` exactly as long as
//! `max - min <= E`: for a balanced set of peak `V` that is `sqrt(3) V <= E`, i.e. `|Vdq| <= E / sqrt(2)`
//! (power-invariant frame). Beyond, the reference is scaled down along its own direction until `max - min = E`
//! (the phase of the voltage vector is kept, its length clamped), so every K stays in [0, 1].

use crate::transforms::{inverse_clarke, AlphaBeta};

/// Switching functions (duty cycles) of the three inverter legs, each in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Duty {
    pub ka: f64,
    pub kb: f64,
    pub kc: f64,
}

impl Duty {
    /// Zero output voltage: every leg at 1/2.
    pub const NEUTRAL: Duty = Duty {
        ka: 0.5,
        kb: 0.5,
        kc: 0.5,
    };

    /// Phase voltages through the inverter equation (paper eq. 5).
    pub fn phase_voltages(&self, e_bus_v: f64) -> [f64; 3] {
        let k = e_bus_v / 3.0;
        [
            k * (2.0 * self.ka - self.kb - self.kc),
            k * (-self.ka + 2.0 * self.kb - self.kc),
            k * (-self.ka - self.kb + 2.0 * self.kc),
        ]
    }
}

/// Result of the modulator: the duties, and whether the reference had to be clamped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SvpwmOutput {
    pub duty: Duty,
    /// The reference was beyond the linear range (or the bus voltage / reference was not usable).
    pub clamped: bool,
}

/// Min-max injection SVPWM of the alpha-beta (power-invariant) voltage reference on a bus of `e_bus_v`.
/// A non-finite reference or a bus voltage that is not positive gives [`Duty::NEUTRAL`], flagged clamped.
pub fn svpwm(v: AlphaBeta, e_bus_v: f64) -> SvpwmOutput {
    if !(e_bus_v.is_finite() && e_bus_v > 0.0 && v.alpha.is_finite() && v.beta.is_finite()) {
        return SvpwmOutput {
            duty: Duty::NEUTRAL,
            clamped: true,
        };
    }
    let abc = inverse_clarke(v);
    let max = abc.a.max(abc.b).max(abc.c);
    let min = abc.a.min(abc.b).min(abc.c);
    let spread = max - min;
    let (scale, clamped) = if spread > e_bus_v {
        (e_bus_v / spread, true)
    } else {
        (1.0, false)
    };
    let v0 = -0.5 * (max + min);
    let k = |x: f64| (0.5 + scale * (x + v0) / e_bus_v).clamp(0.0, 1.0);
    SvpwmOutput {
        duty: Duty {
            ka: k(abc.a),
            kb: k(abc.b),
            kc: k(abc.c),
        },
        clamped,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transforms::{clarke, inverse_park, Abc, Dq, SinCos};
    use std::f64::consts::SQRT_2;

    const E: f64 = 270.0;

    fn reference(vd: f64, vq: f64, theta: f64) -> AlphaBeta {
        inverse_park(Dq { d: vd, q: vq }, SinCos::of(theta))
    }

    #[test]
    fn linear_up_to_e_over_sqrt2() {
        let vmax = E / SQRT_2; // 190.9 V
        for mag in [0.0, 10.0, 100.0, 0.999_999 * vmax] {
            for k in 0..72 {
                let theta = k as f64 * 0.0872;
                let vab = reference(0.3 * mag, 0.953_939_2 * mag, theta);
                let out = svpwm(vab, E);
                assert!(!out.clamped, "{mag} {theta}");
                let ph = out.duty.phase_voltages(E);
                let want = inverse_clarke(vab);
                for (got, want) in ph.iter().zip([want.a, want.b, want.c]) {
                    assert!((got - want).abs() < 1e-9, "{mag} {theta}: {got} vs {want}");
                }
                for d in [out.duty.ka, out.duty.kb, out.duty.kc] {
                    assert!((0.0..=1.0).contains(&d));
                }
                // Back to alpha-beta through the power-invariant Clarke: the reference itself.
                let back = clarke(Abc {
                    a: ph[0],
                    b: ph[1],
                    c: ph[2],
                });
                assert!(
                    (back.alpha - vab.alpha).abs() < 1e-9 && (back.beta - vab.beta).abs() < 1e-9
                );
            }
        }
    }

    #[test]
    fn the_limit_is_reached_exactly_at_e_over_sqrt2() {
        // At |Vdq| = E / sqrt(2) some angle puts a duty at 0 and another at 1; a little beyond it clamps.
        let vmax = E / SQRT_2;
        let mut touches = false;
        for k in 0..3600 {
            let out = svpwm(reference(0.0, vmax, k as f64 * 0.001_745_33), E);
            let d = out.duty;
            let hi = d.ka.max(d.kb).max(d.kc);
            let lo = d.ka.min(d.kb).min(d.kc);
            touches |= hi > 1.0 - 1e-9 && lo < 1e-9;
        }
        assert!(touches);
        let out = svpwm(reference(0.0, 1.01 * vmax, 0.0), E);
        assert!(out.clamped);
    }

    #[test]
    fn clamps_beyond_the_linear_range_keeping_the_direction() {
        let vmax = E / SQRT_2;
        for k in 0..50 {
            let theta = k as f64 * 0.13;
            let vab = reference(-50.0, 300.0, theta);
            let out = svpwm(vab, E);
            assert!(out.clamped);
            for d in [out.duty.ka, out.duty.kb, out.duty.kc] {
                assert!((0.0..=1.0).contains(&d), "{d}");
            }
            let ph = out.duty.phase_voltages(E);
            let got = clarke(Abc {
                a: ph[0],
                b: ph[1],
                c: ph[2],
            });
            // Same direction as the reference, length between the linear limit and E*sqrt(2/3)... at most the
            // hexagon: |V| <= sqrt(2/3) E.
            let cross = got.alpha * vab.beta - got.beta * vab.alpha;
            let dot = got.alpha * vab.alpha + got.beta * vab.beta;
            assert!(cross.abs() < 1e-6 * dot.abs() && dot > 0.0);
            let len = libm::sqrt(got.alpha * got.alpha + got.beta * got.beta);
            assert!(len >= vmax - 1e-9 && len <= E * 0.816_496_6 + 1e-9, "{len}");
        }
    }

    #[test]
    fn unusable_inputs_give_neutral() {
        for (v, e) in [
            (
                AlphaBeta {
                    alpha: 1.0,
                    beta: 0.0,
                },
                0.0,
            ),
            (
                AlphaBeta {
                    alpha: 1.0,
                    beta: 0.0,
                },
                -5.0,
            ),
            (
                AlphaBeta {
                    alpha: f64::NAN,
                    beta: 0.0,
                },
                E,
            ),
            (
                AlphaBeta {
                    alpha: 1.0,
                    beta: 0.0,
                },
                f64::INFINITY,
            ),
        ] {
            let out = svpwm(v, e);
            assert_eq!(out.duty, Duty::NEUTRAL);
            assert!(out.clamped);
        }
    }
}
