//! Aerodynamic hinge load on the elevator, paper eq. 14-19 with the errata of docs/PARAMETERS.md.
//!
//! - Aspect ratio lambda = L^2 / S with S = L C0 (rectangular surface).
//! - Lifting-line coefficients: Cz = 2 pi theta lambda / (2 + lambda) (theta in rad, Cz carries the sign of
//!   theta), Cx = Cz^2 / (pi lambda) (always >= 0). The paper's text swaps the names "drag" and "lift"; the
//!   formulas are what counts.
//! - Resultant (eq. 18): F = q S sqrt(Cz^2 + Cx^2), q = rho V^2 / 2, a magnitude.
//! - Hinge torque (eq. 19): |C| = 0.25 C0 F. Sign: torques on the surface are positive in the direction of
//!   positive deflection; the aerodynamic torque opposes the deflection, so C = -sign(theta) |C|.

use rt_core::contract::params::AeroParams;
use std::f64::consts::PI;

/// km/h to m/s.
pub const KMH_TO_M_S: f64 = 1.0 / 3.6;

/// Everything eq. 14-19 give at one flight condition and deflection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AeroLoad {
    /// Dynamic pressure rho V^2 / 2, Pa.
    pub q_pa: f64,
    /// Aspect ratio L^2 / S.
    pub lambda: f64,
    /// Coefficient Cz (sign of the deflection).
    pub cz: f64,
    /// Coefficient Cx (>= 0).
    pub cx: f64,
    /// Resultant force magnitude (eq. 18), N.
    pub force_n: f64,
    /// Hinge torque on the surface (eq. 19), N m, positive in the direction of positive deflection.
    pub hinge_torque_nm: f64,
}

/// Surface area S = L C0, m2.
#[inline]
pub fn area_m2(aero: &AeroParams) -> f64 {
    aero.span_m * aero.chord_m
}

/// Aspect ratio lambda = L^2 / S.
#[inline]
pub fn aspect_ratio(aero: &AeroParams) -> f64 {
    aero.span_m * aero.span_m / area_m2(aero)
}

/// Dynamic pressure rho V^2 / 2, Pa.
#[inline]
pub fn dynamic_pressure_pa(rho_kg_m3: f64, airspeed_m_s: f64) -> f64 {
    0.5 * rho_kg_m3 * airspeed_m_s * airspeed_m_s
}

/// The full load at density `rho_kg_m3`, airspeed `airspeed_m_s` and deflection `theta_rad` (eq. 14-19).
pub fn load(aero: &AeroParams, rho_kg_m3: f64, airspeed_m_s: f64, theta_rad: f64) -> AeroLoad {
    let lambda = aspect_ratio(aero);
    let q_pa = dynamic_pressure_pa(rho_kg_m3, airspeed_m_s);
    let cz = 2.0 * PI * theta_rad * lambda / (2.0 + lambda);
    let cx = cz * cz / (PI * lambda);
    let force_n = q_pa * area_m2(aero) * libm::sqrt(cz * cz + cx * cx);
    let magnitude = aero.pressure_centre_chord_fraction * aero.chord_m * force_n;
    let hinge_torque_nm = if theta_rad > 0.0 {
        -magnitude
    } else if theta_rad < 0.0 {
        magnitude
    } else {
        0.0
    };
    AeroLoad {
        q_pa,
        lambda,
        cz,
        cx,
        force_n,
        hinge_torque_nm,
    }
}

/// Precomputed constants of the hinge torque for the plant's inner loop: `torque(theta)` costs one sqrt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HingeTorqueLaw {
    /// dCz/dtheta = 2 pi lambda / (2 + lambda), 1/rad.
    cz_per_rad: f64,
    /// 1 / (pi lambda).
    inv_pi_lambda: f64,
    /// 0.25 C0 q S, N m (per unit resultant coefficient).
    scale_nm: f64,
}

impl HingeTorqueLaw {
    /// The law at dynamic pressure `q_pa`.
    pub fn new(aero: &AeroParams, q_pa: f64) -> Self {
        let lambda = aspect_ratio(aero);
        HingeTorqueLaw {
            cz_per_rad: 2.0 * PI * lambda / (2.0 + lambda),
            inv_pi_lambda: 1.0 / (PI * lambda),
            scale_nm: aero.pressure_centre_chord_fraction * aero.chord_m * q_pa * area_m2(aero),
        }
    }

    /// Hinge torque at deflection `theta_rad`, N m (eq. 19, opposing the deflection).
    /// sqrt(Cz^2 + Cx^2) = |Cz| sqrt(1 + (Cz / (pi lambda))^2), so -sign(theta) |C| = -Cz sqrt(...) scale.
    #[inline]
    pub fn torque_nm(&self, theta_rad: f64) -> f64 {
        let cz = self.cz_per_rad * theta_rad;
        let r = cz * self.inv_pi_lambda;
        -self.scale_nm * cz * libm::sqrt(1.0 + r * r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::atmosphere::density_kg_m3;
    use rt_core::contract::params::EhaParams;

    fn torque_knm(z: f64, v_kmh: f64, deg: f64) -> f64 {
        let a = EhaParams::nominal().aero;
        load(
            &a,
            density_kg_m3(&a, z),
            v_kmh * KMH_TO_M_S,
            deg.to_radians(),
        )
        .hinge_torque_nm
            / 1e3
    }

    #[test]
    fn hinge_torque_table_of_parameters_md_to_0_1_percent() {
        // docs/PARAMETERS.md, hinge torque at 13.5 deg in kN m (rows altitude, columns km/h). The table is printed
        // to 2 decimals: the tolerance is 0.1 % or the rounding of the printed value, whichever is larger.
        let speeds = [200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0];
        let table = [
            (0.0, [1.70, 3.82, 6.80, 10.62, 15.29, 20.81, 27.18]),
            (5000.0, [1.02, 2.29, 4.08, 6.37, 9.17, 12.49, 16.31]),
            (11000.0, [0.49, 1.11, 1.97, 3.08, 4.44, 6.04, 7.89]),
        ];
        for (z, row) in table {
            for (v, expect) in speeds.iter().zip(row) {
                let got = -torque_knm(z, *v, 13.5);
                let tol = (expect * 1e-3_f64).max(0.005);
                assert!(
                    (got - expect).abs() <= tol,
                    "Z {z} V {v}: {got} vs {expect}"
                );
            }
        }
    }

    #[test]
    fn worst_case_and_paper_case_numbers() {
        let a = EhaParams::nominal().aero;
        let l = load(&a, 1.225, 800.0 * KMH_TO_M_S, 13.5_f64.to_radians());
        assert!((l.q_pa - 30247.0).abs() < 0.5, "{}", l.q_pa);
        assert!((l.lambda - 6.25).abs() < 1e-12);
        assert!((l.cz - 1.1215).abs() < 5e-5, "{}", l.cz);
        assert!((l.cx - 0.0641).abs() < 5e-5, "{}", l.cx);
        assert!((l.force_n - 135.9e3).abs() < 0.05e3, "{}", l.force_n);
        assert!(
            (l.hinge_torque_nm + 27.18e3).abs() < 0.01e3,
            "{}",
            l.hinge_torque_nm
        );
        // Paper case: 5000 m, 500 km/h: q = 7089 Pa, 1.88 / 4.13 / 6.37 kN m.
        let l = load(
            &a,
            density_kg_m3(&a, 5000.0),
            500.0 * KMH_TO_M_S,
            4.0_f64.to_radians(),
        );
        assert!((l.q_pa - 7089.0).abs() < 0.5, "{}", l.q_pa);
        for (deg, knm) in [(4.0, 1.88), (8.75, 4.13), (13.5, 6.37)] {
            let got = -torque_knm(5000.0, 500.0, deg);
            assert!((got - knm).abs() < 0.005, "{deg}: {got}");
        }
    }

    #[test]
    fn signs_oppose_the_deflection() {
        let a = EhaParams::nominal().aero;
        let up = load(&a, 1.0, 100.0, 0.1);
        let down = load(&a, 1.0, 100.0, -0.1);
        assert!(up.hinge_torque_nm < 0.0 && down.hinge_torque_nm > 0.0);
        assert!(up.cz > 0.0 && down.cz < 0.0);
        assert!(up.cx > 0.0 && down.cx > 0.0);
        assert!(up.force_n > 0.0 && down.force_n > 0.0);
        assert_eq!(up.hinge_torque_nm, -down.hinge_torque_nm);
        assert_eq!(load(&a, 1.0, 100.0, 0.0).hinge_torque_nm, 0.0);
    }

    #[test]
    fn fast_law_equals_the_full_formula() {
        let a = EhaParams::nominal().aero;
        let q = dynamic_pressure_pa(0.735, 500.0 * KMH_TO_M_S);
        let law = HingeTorqueLaw::new(&a, q);
        for deg in [-17.0, -3.0, 0.0, 4.0, 13.5, 30.0] {
            let t = deg_to_rad(deg);
            let full = load(&a, 0.735, 500.0 * KMH_TO_M_S, t).hinge_torque_nm;
            assert!(
                (law.torque_nm(t) - full).abs() <= 1e-9 * full.abs().max(1.0),
                "{deg}"
            );
        }
    }

    fn deg_to_rad(d: f64) -> f64 {
        d.to_radians()
    }
}
