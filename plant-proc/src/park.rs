//! The power-invariant (Concordia) Clarke-Park transform, the convention of docs/PARAMETERS.md under which the
//! paper's eq. 1-4 are power-consistent: `va ia + vb ib + vc ic = vd id + vq iq` for zero-sequence-free
//! quantities, `|Vdq| = sqrt(3/2) V_phase_peak`.
//!
//! `d = sqrt(2/3) (a cos(th) + b cos(th - 2pi/3) + c cos(th + 2pi/3))`,
//! `q = -sqrt(2/3) (a sin(th) + b sin(th - 2pi/3) + c sin(th + 2pi/3))`, `th` the electrical angle.
//! The rows are orthonormal, so the inverse is the transpose and dot products in abc equal those in dq.

/// sqrt(2/3).
pub const SQRT_2_3: f64 = 0.816_496_580_927_726;
/// sqrt(3)/2.
const SQRT3_2: f64 = 0.866_025_403_784_438_6;

/// An electrical angle as its cosines and sines at 0, -120 and +120 deg (one libm `sincos`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Angle {
    cos: [f64; 3],
    sin: [f64; 3],
}

impl Angle {
    /// From the electrical angle in rad.
    #[inline]
    pub fn new(theta_e_rad: f64) -> Self {
        let (s, c) = libm::sincos(theta_e_rad);
        Angle {
            cos: [c, -0.5 * c + SQRT3_2 * s, -0.5 * c - SQRT3_2 * s],
            sin: [s, -0.5 * s - SQRT3_2 * c, -0.5 * s + SQRT3_2 * c],
        }
    }
    /// cos and sin of the angle itself.
    #[inline]
    pub fn cos_sin(&self) -> (f64, f64) {
        (self.cos[0], self.sin[0])
    }
}

/// abc -> dq.
#[inline]
pub fn abc_to_dq(abc: &[f64; 3], a: &Angle) -> (f64, f64) {
    let d = SQRT_2_3 * (abc[0] * a.cos[0] + abc[1] * a.cos[1] + abc[2] * a.cos[2]);
    let q = -SQRT_2_3 * (abc[0] * a.sin[0] + abc[1] * a.sin[1] + abc[2] * a.sin[2]);
    (d, q)
}

/// dq -> abc (zero sequence 0).
#[inline]
pub fn dq_to_abc(d: f64, q: f64, a: &Angle) -> [f64; 3] {
    [
        SQRT_2_3 * (d * a.cos[0] - q * a.sin[0]),
        SQRT_2_3 * (d * a.cos[1] - q * a.sin[1]),
        SQRT_2_3 * (d * a.cos[2] - q * a.sin[2]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_power_invariance() {
        for th in [0.0, 0.3, 2.0, -4.0, 10.0] {
            let a = Angle::new(th);
            let i = dq_to_abc(3.0, -7.0, &a);
            assert!((i[0] + i[1] + i[2]).abs() < 1e-12);
            let (d, q) = abc_to_dq(&i, &a);
            assert!((d - 3.0).abs() < 1e-12 && (q + 7.0).abs() < 1e-12);
            let v = dq_to_abc(11.0, 5.0, &a);
            let p_abc = v[0] * i[0] + v[1] * i[1] + v[2] * i[2];
            assert!((p_abc - (11.0 * 3.0 - 5.0 * 7.0)).abs() < 1e-11);
        }
    }

    #[test]
    fn magnitude_is_sqrt_3_2_of_the_phase_peak() {
        // A balanced set of peak 1: |dq| = sqrt(3/2).
        let th = 0.7;
        let a = Angle::new(th);
        let abc = [
            libm::cos(th),
            libm::cos(th - 2.094_395_102_393_195),
            libm::cos(th + 2.094_395_102_393_195),
        ];
        let (d, q) = abc_to_dq(&abc, &a);
        assert!((d - libm::sqrt(1.5)).abs() < 1e-12 && q.abs() < 1e-12);
        // A common-mode voltage vanishes.
        let (d0, q0) = abc_to_dq(&[5.0, 5.0, 5.0], &a);
        assert!(d0.abs() < 1e-12 && q0.abs() < 1e-12);
    }
}
