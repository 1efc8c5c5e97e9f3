//! Control gear (lever) and transmission compliance between the jack rod and the surface (paper figure 11).
//!
//! Lever kinematics of docs/PARAMETERS.md: the lever's end moves along the jack axis by `x = r sin(theta -
//! theta_n)`, `theta_n` the neutral angle (lever perpendicular to the jack); effective arm
//! `r_eff = r cos(theta - theta_n)`. The transmission is a spring-damper between the rod and that point:
//! `F = k (x_rod - x_lever) + c (v_rod - r_eff omega)`, positive when it pushes the surface towards positive
//! deflection; the surface feels the moment `F r_eff`. A disconnected transmission carries nothing.

use rt_core::contract::params::LinkageParams;

/// The linkage constants for the inner loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linkage {
    pub arm_m: f64,
    pub neutral_rad: f64,
    pub stiffness_n_m: f64,
    pub damping_n_s_m: f64,
    pub connected: bool,
}

/// The lever's state at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lever {
    /// Displacement of the lever's end along the jack axis, m.
    pub x_m: f64,
    /// Effective arm r cos(theta - theta_n), m.
    pub r_eff_m: f64,
}

impl Linkage {
    pub fn new(l: &LinkageParams, connected: bool) -> Self {
        Linkage {
            arm_m: l.lever_arm_m,
            neutral_rad: l.neutral_angle_deg.to_radians(),
            stiffness_n_m: l.stiffness_n_m,
            damping_n_s_m: l.damping_n_s_m,
            connected,
        }
    }

    /// Lever kinematics at surface angle `theta_rad`.
    #[inline]
    pub fn lever(&self, theta_rad: f64) -> Lever {
        let (s, c) = libm::sincos(theta_rad - self.neutral_rad);
        Lever {
            x_m: self.arm_m * s,
            r_eff_m: self.arm_m * c,
        }
    }

    /// The surface angle whose lever end sits at `x_m` (inverse kinematics).
    pub fn angle_at(&self, x_m: f64) -> f64 {
        self.neutral_rad + libm::asin(x_m / self.arm_m)
    }

    /// Transmission force, N (see the module doc).
    #[inline]
    pub fn force_n(&self, lever: &Lever, x_rod_m: f64, v_rod_m_s: f64, omega_rad_s: f64) -> f64 {
        if self.connected {
            self.stiffness_n_m * (x_rod_m - lever.x_m)
                + self.damping_n_s_m * (v_rod_m_s - lever.r_eff_m * omega_rad_s)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rt_core::contract::params::EhaParams;

    #[test]
    fn stroke_covers_the_travel_of_parameters_md() {
        let l = Linkage::new(&EhaParams::nominal().linkage, true);
        // +-70 mm covers about -18 .. +36 deg.
        assert!((l.angle_at(-0.07).to_degrees() + 18.3).abs() < 0.1);
        assert!((l.angle_at(0.07).to_degrees() - 35.8).abs() < 0.1);
        let lev = l.lever(8.75_f64.to_radians());
        assert!(lev.x_m.abs() < 1e-15 && (lev.r_eff_m - 0.154).abs() < 1e-15);
        assert!((l.angle_at(l.lever(0.3).x_m) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn disconnected_carries_nothing() {
        let l = Linkage::new(&EhaParams::nominal().linkage, false);
        assert_eq!(l.force_n(&l.lever(0.1), 0.01, 0.1, 0.0), 0.0);
    }
}
