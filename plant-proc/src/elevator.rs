//! The control surface (elevator) on its hinge (paper figure 12): inertia about the hinge line, viscous and
//! (smoothed) Coulomb friction, travel stops, the actuator's moment and the aerodynamic hinge torque.
//!
//! `J domega/dt = M_link + C_aero + C_gust - B omega - Cc sign(omega) + M_stop + M_jam`.
//! Stops: stiff rotational springs beyond the travel, damped while in contact (the damping rises over the first
//! 0.01 deg, so there is no torque step at contact). A jam holds the surface near the angle where it seized
//! with a stiff spring-damper.

use crate::smooth;
use rt_core::contract::params::ElevatorParams;

/// Penetration over which the stop damping rises to its full value, rad.
const STOP_DAMPING_RAMP_RAD: f64 = 1.745e-4;

/// The surface's constants for the inner loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Elevator {
    pub inv_inertia: f64,
    pub viscous_nm_s_rad: f64,
    pub coulomb_nm: f64,
    pub eps_rad_s: f64,
    pub travel_min_rad: f64,
    pub travel_max_rad: f64,
    pub stop_stiffness_nm_rad: f64,
    pub stop_damping_nm_s_rad: f64,
}

impl Elevator {
    pub fn new(e: &ElevatorParams) -> Self {
        Elevator {
            inv_inertia: 1.0 / e.inertia_kg_m2,
            viscous_nm_s_rad: e.viscous_nm_s_rad,
            coulomb_nm: e.coulomb_nm,
            eps_rad_s: e.coulomb_smoothing_rad_s,
            travel_min_rad: e.travel_min_deg.to_radians(),
            travel_max_rad: e.travel_max_deg.to_radians(),
            stop_stiffness_nm_rad: e.stop_stiffness_nm_rad,
            stop_damping_nm_s_rad: e.stop_damping_nm_s_rad,
        }
    }

    /// Hinge friction, N m, opposing `omega`.
    #[inline]
    pub fn friction_nm(&self, omega_rad_s: f64) -> f64 {
        self.viscous_nm_s_rad * omega_rad_s
            + self.coulomb_nm * smooth::sign(omega_rad_s, self.eps_rad_s)
    }

    /// Travel-stop torque, N m (pushes back into the travel, never pulls).
    #[inline]
    pub fn stop_torque_nm(&self, theta_rad: f64, omega_rad_s: f64) -> f64 {
        let over = theta_rad - self.travel_max_rad;
        let under = self.travel_min_rad - theta_rad;
        if over > 0.0 {
            let c = self.stop_damping_nm_s_rad * (over / STOP_DAMPING_RAMP_RAD).min(1.0);
            (-self.stop_stiffness_nm_rad * over - c * omega_rad_s).min(0.0)
        } else if under > 0.0 {
            let c = self.stop_damping_nm_s_rad * (under / STOP_DAMPING_RAMP_RAD).min(1.0);
            (self.stop_stiffness_nm_rad * under - c * omega_rad_s).max(0.0)
        } else {
            0.0
        }
    }

    /// Angular acceleration, rad/s2; `external_nm` = actuator moment + aero + gust + jam.
    #[inline]
    pub fn acceleration(&self, theta_rad: f64, omega_rad_s: f64, external_nm: f64) -> f64 {
        (external_nm - self.friction_nm(omega_rad_s) + self.stop_torque_nm(theta_rad, omega_rad_s))
            * self.inv_inertia
    }
}

/// Torque of a jammed hinge holding the surface at `theta_jam_rad`, N m.
#[inline]
pub fn jam_torque_nm(
    theta_rad: f64,
    omega_rad_s: f64,
    theta_jam_rad: f64,
    k_nm_rad: f64,
    c_nm_s_rad: f64,
) -> f64 {
    -k_nm_rad * (theta_rad - theta_jam_rad) - c_nm_s_rad * omega_rad_s
}

#[cfg(test)]
mod tests {
    use super::*;
    use rt_core::contract::params::EhaParams;

    #[test]
    fn stops_and_friction() {
        let e = Elevator::new(&EhaParams::nominal().elevator);
        assert_eq!(e.stop_torque_nm(0.1, 1.0), 0.0);
        assert!(e.stop_torque_nm(e.travel_max_rad + 0.001, 0.0) < 0.0);
        assert!(e.stop_torque_nm(e.travel_min_rad - 0.001, 0.0) > 0.0);
        assert_eq!(e.stop_torque_nm(e.travel_max_rad + 1e-6, -100.0), 0.0);
        assert!(
            (e.friction_nm(1.0) - (100.0 + 50.0 * (1.0 / (1.0f64 + 1e-6).sqrt()))).abs() < 1e-9
        );
        assert!(jam_torque_nm(0.2, 0.0, 0.1, 1e7, 0.0) < 0.0);
    }
}
