//! Clarke and Park transforms, power-invariant (Concordia), the plant's convention (docs/PARAMETERS.md).
//!
//! Definitions (theta = electrical angle of the d axis from the phase-a axis, q leads d by 90 deg):
//! - Clarke: `[alpha, beta] = sqrt(2/3) [[1, -1/2, -1/2], [0, sqrt(3)/2, -sqrt(3)/2]] [a, b, c]`;
//! - Park: `d = alpha cos(theta) + beta sin(theta)`, `q = -alpha sin(theta) + beta cos(theta)`.
//!
//! Both are orthonormal, so `v . i` is the same in abc, alpha-beta and dq: the instantaneous power, which is why
//! the paper's eq. 1-4 are power-consistent in this frame only (`Vsq isq = Cem Omega` with `Cem = p km isq`).
//! Then `|Idq| = sqrt(3/2) I_phase_peak`.

/// sqrt(3/2).
pub(crate) const SQRT_3_2: f64 = 1.224_744_871_391_589;
/// sqrt(2/3).
pub(crate) const SQRT_2_3: f64 = 0.816_496_580_927_726;
/// 1/sqrt(2).
const INV_SQRT_2: f64 = std::f64::consts::FRAC_1_SQRT_2;
/// sqrt(3)/2.
const SQRT3_2: f64 = 0.866_025_403_784_438_6;

/// A vector in the stationary alpha-beta frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AlphaBeta {
    pub alpha: f64,
    pub beta: f64,
}

/// A vector in the rotating dq frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Dq {
    pub d: f64,
    pub q: f64,
}

impl Dq {
    /// Magnitude |(d, q)|.
    pub fn magnitude(&self) -> f64 {
        libm::sqrt(self.d * self.d + self.q * self.q)
    }
}

/// Three phase quantities.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Abc {
    pub a: f64,
    pub b: f64,
    pub c: f64,
}

/// sin and cos of an angle, computed once per tick and shared by the transforms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinCos {
    pub sin: f64,
    pub cos: f64,
}

impl SinCos {
    /// sin and cos of `theta_rad` (libm, for bit-reproducibility across machines).
    pub fn of(theta_rad: f64) -> Self {
        let (sin, cos) = libm::sincos(theta_rad);
        Self { sin, cos }
    }
}

/// Power-invariant Clarke transform of a three-phase set (no zero-sequence assumption).
pub fn clarke(x: Abc) -> AlphaBeta {
    AlphaBeta {
        alpha: SQRT_2_3 * (x.a - 0.5 * x.b - 0.5 * x.c),
        beta: SQRT_2_3 * SQRT3_2 * (x.b - x.c),
    }
}

/// Power-invariant Clarke transform from the two measured phase currents a and b, with c = -a - b
/// (star connection, no neutral): `alpha = sqrt(3/2) a`, `beta = (a + 2 b) / sqrt(2)`.
pub fn clarke_ab(a: f64, b: f64) -> AlphaBeta {
    AlphaBeta {
        alpha: SQRT_3_2 * a,
        beta: INV_SQRT_2 * (a + 2.0 * b),
    }
}

/// Inverse power-invariant Clarke transform (zero sequence zero).
pub fn inverse_clarke(v: AlphaBeta) -> Abc {
    let a = SQRT_2_3 * v.alpha;
    let h = -0.5 * SQRT_2_3 * v.alpha;
    let k = SQRT_2_3 * SQRT3_2 * v.beta;
    Abc {
        a,
        b: h + k,
        c: h - k,
    }
}

/// Park rotation alpha-beta -> dq at the electrical angle whose sin / cos are given.
pub fn park(v: AlphaBeta, sc: SinCos) -> Dq {
    Dq {
        d: v.alpha * sc.cos + v.beta * sc.sin,
        q: -v.alpha * sc.sin + v.beta * sc.cos,
    }
}

/// Inverse Park rotation dq -> alpha-beta.
pub fn inverse_park(v: Dq, sc: SinCos) -> AlphaBeta {
    AlphaBeta {
        alpha: v.d * sc.cos - v.q * sc.sin,
        beta: v.d * sc.sin + v.q * sc.cos,
    }
}

/// Wraps an angle to [-pi, pi] (deterministic: no platform fmod).
pub fn wrap_pi(x: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    x - tau * libm::round(x / tau)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn balanced(peak: f64, phase: f64) -> Abc {
        Abc {
            a: peak * libm::cos(phase),
            b: peak * libm::cos(phase - 2.0 * PI / 3.0),
            c: peak * libm::cos(phase + 2.0 * PI / 3.0),
        }
    }

    #[test]
    fn power_is_invariant_abc_alphabeta_dq() {
        // Arbitrary unbalanced-in-phase but zero-sum sets, several angles.
        for (k, theta) in [0.0, 0.3, 1.7, -2.9, 12.0].into_iter().enumerate() {
            let v = balanced(150.0 + k as f64, 0.4 + theta * 0.1);
            let i = Abc {
                a: 30.0 + k as f64,
                b: -47.0,
                c: 17.0 - k as f64,
            };
            let p_abc = v.a * i.a + v.b * i.b + v.c * i.c;
            let sc = SinCos::of(theta);
            let (va, ia) = (clarke(v), clarke_ab(i.a, i.b));
            let p_ab = va.alpha * ia.alpha + va.beta * ia.beta;
            let (vd, id) = (park(va, sc), park(ia, sc));
            let p_dq = vd.d * id.d + vd.q * id.q;
            assert!(
                (p_abc - p_ab).abs() < 1e-9 * p_abc.abs().max(1.0),
                "{p_abc} {p_ab}"
            );
            assert!(
                (p_abc - p_dq).abs() < 1e-9 * p_abc.abs().max(1.0),
                "{p_abc} {p_dq}"
            );
        }
    }

    #[test]
    fn two_current_clarke_equals_three_phase_clarke() {
        let i = Abc {
            a: 12.5,
            b: -40.0,
            c: 27.5,
        };
        let x = clarke(i);
        let y = clarke_ab(i.a, i.b);
        assert!((x.alpha - y.alpha).abs() < 1e-12 && (x.beta - y.beta).abs() < 1e-12);
    }

    #[test]
    fn round_trip_abc_dq_abc() {
        let theta = 0.77;
        let sc = SinCos::of(theta);
        let i = balanced(100.0, 1.1);
        let dq = park(clarke(i), sc);
        let back = inverse_clarke(inverse_park(dq, sc));
        assert!((back.a - i.a).abs() < 1e-10);
        assert!((back.b - i.b).abs() < 1e-10);
        assert!((back.c - i.c).abs() < 1e-10);
        let again = park(inverse_park(Dq { d: 3.0, q: -4.0 }, sc), sc);
        assert!((again.d - 3.0).abs() < 1e-12 && (again.q + 4.0).abs() < 1e-12);
    }

    #[test]
    fn amplitude_scaling_and_frame_orientation() {
        // A balanced set of peak I at phase theta is the dq vector (sqrt(3/2) I, 0) at angle theta:
        // |Idq| = sqrt(3/2) I_peak, and the d axis points along the current when aligned.
        let theta = 0.9;
        let i = balanced(10.0, theta);
        let dq = park(clarke(i), SinCos::of(theta));
        assert!((dq.d - SQRT_3_2 * 10.0).abs() < 1e-10, "{dq:?}");
        assert!(dq.q.abs() < 1e-10);
        // A set lagging the d axis by -90 deg (i.e. leading by 90) is a pure q vector.
        let i = balanced(10.0, theta + PI / 2.0);
        let dq = park(clarke(i), SinCos::of(theta));
        assert!(
            dq.d.abs() < 1e-10 && (dq.q - SQRT_3_2 * 10.0).abs() < 1e-10,
            "{dq:?}"
        );
    }

    #[test]
    fn wrap_pi_is_in_range() {
        for x in [-20.0, -PI, -1.0, 0.0, 3.0, 7.0, 100.0] {
            let w = wrap_pi(x);
            assert!(w.abs() <= PI + 1e-12);
            assert!((libm::sin(w) - libm::sin(x)).abs() < 1e-9);
        }
    }
}
