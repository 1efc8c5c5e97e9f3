//! The controller's own nominal model of the EHA: the numbers its gains are designed from and its feed-forwards
//! use. A scenario may set them apart from the plant's true parameters (robustness studies), so the controller
//! never reads the plant's parameters directly. `Default` holds docs/PARAMETERS.md's values; the lead maps the
//! parameter file onto this struct.
//!
//! Conventions (docs/PARAMETERS.md): power-invariant (Concordia) dq frame, so `km` is `sqrt(3/2) psi_pm` and the
//! current limit is a limit on `|Idq|`; speeds are mechanical unless a name says `elec`.

use std::f64::consts::PI;

/// Degrees to radians.
pub(crate) const DEG: f64 = PI / 180.0;

/// Nominal parameters seen by the controller. Every field is SI unless its name says otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalModel {
    // --- PMSM (power-invariant dq, paper eq. 1-4) ---
    /// Stator resistance per phase Ra, ohm.
    pub ra_ohm: f64,
    /// d-axis inductance Ld, H.
    pub ld_h: f64,
    /// q-axis inductance Lq, H.
    pub lq_h: f64,
    /// Back-EMF / flux constant km (power-invariant: sqrt(3/2) psi_pm), Wb; torque constant is p km.
    pub km_wb: f64,
    /// Pole pairs p.
    pub pole_pairs: u32,
    /// Inertia of motor + pump J, kg m2.
    pub j_kg_m2: f64,
    /// Viscous friction B, N m s/rad.
    pub viscous_nm_s_per_rad: f64,
    /// Coulomb friction, N m.
    pub coulomb_nm: f64,
    /// Nominal DC bus voltage E, V (the measured bus voltage is used for limiting and PWM).
    pub e_bus_v: f64,
    /// Current limit on |Idq|, A.
    pub i_max_a: f64,
    /// Maximum motor speed, rpm (mechanical).
    pub speed_max_rpm: f64,
    /// Electromagnetic torque set-point clamp, N m.
    pub torque_max_nm: f64,

    // --- Pump, jack, linkage ---
    /// Pump displacement D, m3 per revolution.
    pub pump_displacement_m3_per_rev: f64,
    /// Jack piston area A (balanced jack: both sides), m2.
    pub jack_area_m2: f64,
    /// Half stroke of the jack (x in [-half, +half], 0 at mid-stroke), m.
    pub jack_half_stroke_m: f64,
    /// Control gear (lever) arm r, m.
    pub lever_arm_m: f64,
    /// Lever neutral angle theta_n (lever perpendicular to the jack), rad.
    pub lever_neutral_rad: f64,
    /// Mechanical travel of the elevator, lower end, rad.
    pub travel_min_rad: f64,
    /// Mechanical travel of the elevator, upper end, rad.
    pub travel_max_rad: f64,

    // --- Leakage (laminar, flow = coefficient x pressure difference) ---
    /// Pump internal (cross-port) leakage, m3/(s Pa).
    pub pump_internal_leak_m3_per_s_pa: f64,
    /// Pump external leakage per port (to case / accumulator), m3/(s Pa).
    pub pump_external_leak_m3_per_s_pa: f64,
    /// Jack cross-piston leakage, m3/(s Pa).
    pub jack_cross_leak_m3_per_s_pa: f64,

    // --- Compliance and fluid (the monitors' cross-checks; no gain uses them) ---
    /// Stiffness of the linkage between the rod and the lever, N/m.
    pub linkage_stiffness_n_m: f64,
    /// Stiffness of the jack body's anchorage, N/m.
    pub anchorage_stiffness_n_m: f64,
    /// Effective bulk modulus of the oil, Pa.
    pub bulk_modulus_pa: f64,
    /// Dead volume of each chamber (the volume at its end of the stroke), m3.
    pub dead_volume_m3: f64,
    /// Crack pressure of the cross-port relief valves (a pressure difference), Pa.
    pub relief_crack_pa: f64,
    /// The low-pressure accumulator's nominal pressure, Pa absolute.
    pub accumulator_abs_pa: f64,

    // --- Periods the design is made for ---
    /// Base period (current loop, PWM update), ns. 100 us = 10 kHz.
    pub base_period_ns: u64,
    /// Period of the speed and position loops, ns; an exact multiple of the base period. 1 ms = 1 kHz.
    pub slow_period_ns: u64,
}

impl Default for NominalModel {
    /// docs/PARAMETERS.md's default set.
    fn default() -> Self {
        let bore_m = 0.100;
        let rod_m = 0.050;
        Self {
            ra_ohm: 0.06,
            ld_h: 0.25e-3,
            lq_h: 0.25e-3,
            km_wb: 35.8e-3,
            pole_pairs: 4,
            j_kg_m2: 1.2e-3,
            viscous_nm_s_per_rad: 2e-3,
            coulomb_nm: 0.3,
            e_bus_v: 270.0,
            i_max_a: 210.0,
            speed_max_rpm: 10_000.0,
            torque_max_nm: 30.0,
            pump_displacement_m3_per_rev: 4.8e-6,
            jack_area_m2: PI / 4.0 * (bore_m * bore_m - rod_m * rod_m),
            jack_half_stroke_m: 0.070,
            lever_arm_m: 0.154,
            lever_neutral_rad: 8.75 * DEG,
            travel_min_rad: -17.0 * DEG,
            travel_max_rad: 30.0 * DEG,
            pump_internal_leak_m3_per_s_pa: 1.0e-12,
            pump_external_leak_m3_per_s_pa: 0.25e-12,
            jack_cross_leak_m3_per_s_pa: 0.2e-12,
            linkage_stiffness_n_m: 3.0e8,
            anchorage_stiffness_n_m: 2.0e8,
            bulk_modulus_pa: 700.0e6,
            dead_volume_m3: 0.12e-3,
            relief_crack_pa: 380.0e5,
            accumulator_abs_pa: 10.0e5 + 1.01325e5,
            base_period_ns: 100_000,
            slow_period_ns: 1_000_000,
        }
    }
}

impl NominalModel {
    /// Maximum motor speed, rad/s (mechanical).
    pub fn omega_max_rad_s(&self) -> f64 {
        self.speed_max_rpm * 2.0 * PI / 60.0
    }

    /// Torque constant p km, N m/A (paper eq. 3 with Ld = Lq, eq. 12).
    pub fn torque_constant_nm_per_a(&self) -> f64 {
        f64::from(self.pole_pairs) * self.km_wb
    }

    /// Largest |isq| set point: the current limit, and the torque clamp through eq. 12, whichever is smaller.
    pub fn isq_max_a(&self) -> f64 {
        self.i_max_a
            .min(self.torque_max_nm / self.torque_constant_nm_per_a())
    }

    /// Pump speed (rad/s) per unit of jack velocity (m/s): omega = A xdot 2 pi / D.
    pub fn pump_rad_per_m(&self) -> f64 {
        self.jack_area_m2 * 2.0 * PI / self.pump_displacement_m3_per_rev
    }

    /// Total leakage coefficient between the two sides of the actuator, m3/(s Pa): pump cross-port + jack
    /// cross-piston + the external leak of the high-pressure port (the low side sits at the accumulator
    /// pressure, fed by its check valve, so that port's external leak is made up from the accumulator).
    pub fn total_leak_m3_per_s_pa(&self) -> f64 {
        self.pump_internal_leak_m3_per_s_pa
            + self.jack_cross_leak_m3_per_s_pa
            + self.pump_external_leak_m3_per_s_pa
    }

    /// Base period, s.
    pub fn base_period_s(&self) -> f64 {
        self.base_period_ns as f64 * 1e-9
    }

    /// Slow (speed / position) period, s.
    pub fn slow_period_s(&self) -> f64 {
        self.slow_period_ns as f64 * 1e-9
    }

    /// Jack position (m) for an elevator angle (rad): x = r sin(theta - theta_n) (docs/PARAMETERS.md geometry).
    pub fn jack_position_m(&self, theta_rad: f64) -> f64 {
        self.lever_arm_m * libm::sin(theta_rad - self.lever_neutral_rad)
    }

    /// Elevator angle (rad) for a jack position (m): the inverse kinematics theta_n + asin(x / r), x / r
    /// clamped to [-1, 1].
    pub fn elevator_angle_rad(&self, x_jack_m: f64) -> f64 {
        let s = (x_jack_m / self.lever_arm_m).clamp(-1.0, 1.0);
        self.lever_neutral_rad + libm::asin(s)
    }

    /// Effective lever arm r cos(theta - theta_n), m: dx/dtheta.
    pub fn effective_arm_m(&self, theta_rad: f64) -> f64 {
        self.lever_arm_m * libm::cos(theta_rad - self.lever_neutral_rad)
    }

    /// Series stiffness between the jack sensor and the lever, N/m: the linkage and the anchorage (the jack
    /// sensor measures rod minus body, so both deflections sit between it and the surface; the oil column
    /// does not).
    pub fn series_stiffness_n_m(&self) -> f64 {
        1.0 / (1.0 / self.linkage_stiffness_n_m + 1.0 / self.anchorage_stiffness_n_m)
    }

    /// Elevator angle (rad) predicted from the jack sensor and the chamber pressure difference: the static
    /// deflection A dp / k_s of the linkage and anchorage taken off the jack position before the inverse
    /// kinematics (docs/FAULTS.md, position disagreement).
    pub fn compliant_elevator_angle_rad(&self, x_jack_m: f64, dp_pa: f64) -> f64 {
        self.elevator_angle_rad(x_jack_m - self.jack_area_m2 * dp_pa / self.series_stiffness_n_m())
    }

    /// Chamber volumes (V1, V2) at jack position `x_jack_m`, m3 (chamber 1 grows as the jack extends).
    pub fn chamber_volumes_m3(&self, x_jack_m: f64) -> (f64, f64) {
        let a = self.jack_area_m2;
        (
            self.dead_volume_m3 + a * (self.jack_half_stroke_m + x_jack_m),
            self.dead_volume_m3 + a * (self.jack_half_stroke_m - x_jack_m),
        )
    }

    /// Checks the values the design divides by or takes roots of. Returns the name of the first bad field.
    pub fn validate(&self) -> Result<(), &'static str> {
        let positive: [(&'static str, f64); 21] = [
            ("ra_ohm", self.ra_ohm),
            ("ld_h", self.ld_h),
            ("lq_h", self.lq_h),
            ("km_wb", self.km_wb),
            ("j_kg_m2", self.j_kg_m2),
            ("e_bus_v", self.e_bus_v),
            ("i_max_a", self.i_max_a),
            ("speed_max_rpm", self.speed_max_rpm),
            ("torque_max_nm", self.torque_max_nm),
            (
                "pump_displacement_m3_per_rev",
                self.pump_displacement_m3_per_rev,
            ),
            ("jack_area_m2", self.jack_area_m2),
            ("jack_half_stroke_m", self.jack_half_stroke_m),
            ("lever_arm_m", self.lever_arm_m),
            ("base_period_ns", self.base_period_ns as f64),
            ("slow_period_ns", self.slow_period_ns as f64),
            ("linkage_stiffness_n_m", self.linkage_stiffness_n_m),
            ("anchorage_stiffness_n_m", self.anchorage_stiffness_n_m),
            ("bulk_modulus_pa", self.bulk_modulus_pa),
            ("dead_volume_m3", self.dead_volume_m3),
            ("relief_crack_pa", self.relief_crack_pa),
            ("accumulator_abs_pa", self.accumulator_abs_pa),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(name);
            }
        }
        let non_negative: [(&'static str, f64); 5] = [
            ("viscous_nm_s_per_rad", self.viscous_nm_s_per_rad),
            ("coulomb_nm", self.coulomb_nm),
            (
                "pump_internal_leak_m3_per_s_pa",
                self.pump_internal_leak_m3_per_s_pa,
            ),
            (
                "pump_external_leak_m3_per_s_pa",
                self.pump_external_leak_m3_per_s_pa,
            ),
            (
                "jack_cross_leak_m3_per_s_pa",
                self.jack_cross_leak_m3_per_s_pa,
            ),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(name);
            }
        }
        if self.pole_pairs == 0 {
            return Err("pole_pairs");
        }
        if !self.lever_neutral_rad.is_finite() {
            return Err("lever_neutral_rad");
        }
        if !(self.travel_min_rad.is_finite()
            && self.travel_max_rad.is_finite()
            && self.travel_min_rad < self.travel_max_rad)
        {
            return Err("travel_min_rad");
        }
        // The whole travel must map onto the lever without passing its dead centres (|theta - theta_n| < 90 deg).
        let half_pi = PI / 2.0;
        if (self.travel_min_rad - self.lever_neutral_rad).abs() >= half_pi
            || (self.travel_max_rad - self.lever_neutral_rad).abs() >= half_pi
        {
            return Err("travel_max_rad");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_matches_parameters_md() {
        let m = NominalModel::default();
        // Jack area 58.9 cm2 from the 100 / 50 mm bore and rod.
        assert!((m.jack_area_m2 - 58.905e-4).abs() < 1e-7);
        // Kt = p km = 0.143 N m/A.
        assert!((m.torque_constant_nm_per_a() - 0.1432).abs() < 1e-9);
        // 10000 rpm = 1047.2 rad/s.
        assert!((m.omega_max_rad_s() - 1047.1976).abs() < 1e-3);
        // No-load rod speed at 10000 rpm: 0.136 m/s (docs/PARAMETERS.md checks).
        let v = m.omega_max_rad_s() / m.pump_rad_per_m();
        assert!((v - 0.1358).abs() < 5e-4, "{v}");
        // Torque clamp through eq. 12 is the binding limit: 30 / 0.1432 = 209.5 A < 210 A.
        assert!((m.isq_max_a() - 209.497).abs() < 1e-2);
        assert!(m.validate().is_ok());
    }

    #[test]
    fn kinematics_round_trip_and_stroke_covers_travel() {
        let m = NominalModel::default();
        for deg in [-17.0, 0.0, 4.0, 8.75, 13.5, 30.0] {
            let th = deg * DEG;
            let x = m.jack_position_m(th);
            assert!((m.elevator_angle_rad(x) - th).abs() < 1e-12);
            assert!(x.abs() < m.jack_half_stroke_m, "{deg} deg -> {x} m");
        }
        assert_eq!(m.jack_position_m(m.lever_neutral_rad), 0.0);
    }

    #[test]
    fn validate_names_the_bad_field() {
        let m = NominalModel {
            lq_h: -1.0,
            ..NominalModel::default()
        };
        assert_eq!(m.validate(), Err("lq_h"));
        let m = NominalModel {
            ra_ohm: f64::NAN,
            ..NominalModel::default()
        };
        assert_eq!(m.validate(), Err("ra_ohm"));
        let m = NominalModel {
            pole_pairs: 0,
            ..NominalModel::default()
        };
        assert_eq!(m.validate(), Err("pole_pairs"));
    }
}
