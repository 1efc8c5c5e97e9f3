//! Permanent-magnet synchronous machine in the power-invariant dq frame (paper eq. 1-4).
//!
//! - eq. 1: `Vsd = Ra isd + Ld disd/dt - p Omega Lq isq`
//! - eq. 2: `Vsq = Ra isq + Lq disq/dt + p Omega Ld isd + p km Omega`
//! - eq. 3: `Cem = p (Ld - Lq) isd isq + p km isq` (reluctance term kept: a scenario may set Ld != Lq)
//! - eq. 4: `J dOmega/dt = Cem - Cr`, here with the motor's viscous and (smoothed) Coulomb friction on top of
//!   the pump torque Cr.
//!
//! Asymmetric faults need the phase domain. With one phase open (or, bridge off, two terminals shorted and
//! the third phase carrying nothing) the stator current is confined to one direction `u` of abc space
//! (`u = (1, -1, 0)/sqrt 2` for phase c open): the current is `i_u u`, and projecting the stator voltage
//! equation on `u` gives one loop equation, [`loop_current_rates`]. The dq currents stay the state; they are
//! re-projected on the line after each substep so round-off cannot leave it.
//!
//! An inter-turn short of a fraction `sigma` of phase a's turns through a contact resistance `Rf` is a lumped
//! R-L loop, a first approximation (the turn-fault models of the literature, e.g. B.-G. Gu, J.-H. Choi and
//! I.-S. Jung, "Development and Analysis of Interturn Short Fault Model of PMSMs With Series and Parallel
//! Winding Connections", IEEE, April 2014, also keep the shorted section's flux coupling with the healthy
//! windings, a fourth-order model; this one keeps the section's own loop only): the shorted turns carry the
//! loop current `i_f`, driven by their share of phase a's back-EMF `sigma e_a`, through their own resistance
//! `sigma Ra`, the contact `Rf` and their inductance `L_f = sigma^2 L_loop` (`L_loop`:
//! `faults.inter_turn_loop_inductance_h`, the whole phase winding's self inductance as a section sees it):
//!
//! `L_f di_f/dt = sigma e_a - (sigma Ra + Rf) i_f` ([`Motor::inter_turn_loop_current_rate`]),
//!
//! and brake the rotor with the power they dissipate, `T = sigma e_a i_f / Omega = sigma k_a i_f`
//! ([`Motor::inter_turn_drag_nm`], no division by the speed). The stator's reaction to the loop current (its
//! mutual coupling into isd, isq, the flux the shorted turns take from the healthy ones) is neglected: the
//! dq currents do not see the loop. When the loop's time constant `tau_f = L_f / (sigma Ra + Rf)` is below
//! the step rule's 36 us (`rt_core::contract::params::step_limited::MIN_TIME_CONSTANT_S`; at the default
//! `Rf` = 0.05 ohm, `sigma` below 0.111) the integrator would not carry it, and the singular-perturbation
//! limit `L_f -> 0` is taken instead: `i_f = sigma e_a / (sigma Ra + Rf)` algebraically, the drag
//! [`Motor::inter_turn_short_torque_nm`] ([`inter_turn_is_dynamic`] decides). At constant speed the dynamic
//! loop's mean drag is the quasi-static one divided by `1 + (p Omega tau_f)^2`.

use crate::park::{abc_to_dq, Angle, SQRT_2_3};
use crate::smooth;
use rt_core::contract::params::step_limited::MIN_TIME_CONSTANT_S;
use rt_core::contract::params::PmsmParams;

/// The time constant of an inter-turn short's loop, s: `tau_f = sigma^2 L_loop / (sigma Ra + Rf)`.
#[inline]
pub fn inter_turn_time_constant_s(sigma: f64, ra_ohm: f64, rf_ohm: f64, l_loop_h: f64) -> f64 {
    sigma * sigma * l_loop_h / (sigma * ra_ohm + rf_ohm)
}

/// Whether an inter-turn short's loop is integrated (its time constant is at least the step rule's
/// [`MIN_TIME_CONSTANT_S`]); otherwise its current is the quasi-static (singular-perturbation) value.
#[inline]
pub fn inter_turn_is_dynamic(sigma: f64, ra_ohm: f64, rf_ohm: f64, l_loop_h: f64) -> bool {
    sigma > 0.0
        && inter_turn_time_constant_s(sigma, ra_ohm, rf_ohm, l_loop_h) >= MIN_TIME_CONSTANT_S
}

/// The motor's constants, precomputed for the inner loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motor {
    /// Pole pairs p.
    pub p: f64,
    pub ra_ohm: f64,
    pub ld_h: f64,
    pub lq_h: f64,
    pub km_wb: f64,
    pub inertia_kg_m2: f64,
    pub viscous_nm_s_rad: f64,
    pub coulomb_nm: f64,
    pub coulomb_eps_rad_s: f64,
}

impl Motor {
    pub fn new(m: &PmsmParams) -> Self {
        Motor {
            p: f64::from(m.pole_pairs),
            ra_ohm: m.ra_ohm,
            ld_h: m.ld_h,
            lq_h: m.lq_h,
            km_wb: m.km_wb,
            inertia_kg_m2: m.inertia_kg_m2,
            viscous_nm_s_rad: m.viscous_nm_s_rad,
            coulomb_nm: m.coulomb_nm,
            coulomb_eps_rad_s: m.coulomb_smoothing_rad_s,
        }
    }

    /// eq. 3: electromagnetic torque, N m.
    #[inline]
    pub fn torque_nm(&self, isd_a: f64, isq_a: f64) -> f64 {
        self.p * ((self.ld_h - self.lq_h) * isd_a * isq_a + self.km_wb * isq_a)
    }

    /// eq. 1-2 solved for the current rates, A/s, at electrical speed `omega_e_rad_s = p Omega`.
    #[inline]
    pub fn current_rates(
        &self,
        isd_a: f64,
        isq_a: f64,
        omega_e_rad_s: f64,
        vsd_v: f64,
        vsq_v: f64,
    ) -> (f64, f64) {
        let disd = (vsd_v - self.ra_ohm * isd_a + omega_e_rad_s * self.lq_h * isq_a) / self.ld_h;
        let disq = (vsq_v
            - self.ra_ohm * isq_a
            - omega_e_rad_s * self.ld_h * isd_a
            - omega_e_rad_s * self.km_wb)
            / self.lq_h;
        (disd, disq)
    }

    /// Friction torque of motor and pump shaft (viscous + smoothed Coulomb), N m, opposing `omega`.
    #[inline]
    pub fn friction_nm(&self, omega_m_rad_s: f64) -> f64 {
        self.viscous_nm_s_rad * omega_m_rad_s
            + self.coulomb_nm * smooth::sign(omega_m_rad_s, self.coulomb_eps_rad_s)
    }

    /// eq. 4 with friction: dOmega/dt, rad/s2. `load_nm` is the pump torque Cr (plus any fault drag).
    #[inline]
    pub fn speed_rate(&self, cem_nm: f64, load_nm: f64, omega_m_rad_s: f64) -> f64 {
        (cem_nm - load_nm - self.friction_nm(omega_m_rad_s)) / self.inertia_kg_m2
    }

    /// Current rates with the stator current confined to the abc direction `u` (unit, orthogonal to
    /// (1,1,1)): one phase open, or a terminal short with the bridge off. `v_loop_v` is `u . v_abc`, the
    /// stator voltage projected on the loop. Returns (disd/dt, disq/dt).
    ///
    /// With `(ud, uq)` the dq image of `u`: `i_u = ud isd + uq isq`, loop inductance `L_u = Ld ud^2 + Lq uq^2`,
    /// `dL_u/dt = 2 omega_e (Ld - Lq) ud uq`, back-EMF `km omega_e uq`, and
    /// `v_loop = Ra i_u + L_u di_u/dt + dL_u/dt i_u + km omega_e uq`. The dq rates follow from
    /// `i_dq = (ud, uq) i_u` in the rotating frame.
    #[inline]
    pub fn loop_current_rates(
        &self,
        isd_a: f64,
        isq_a: f64,
        omega_e_rad_s: f64,
        angle: &Angle,
        u: &[f64; 3],
        v_loop_v: f64,
    ) -> (f64, f64) {
        let (ud, uq) = abc_to_dq(u, angle);
        let i_u = ud * isd_a + uq * isq_a;
        let l_u = self.ld_h * ud * ud + self.lq_h * uq * uq;
        let dl_u = 2.0 * omega_e_rad_s * (self.ld_h - self.lq_h) * ud * uq;
        let di_u =
            (v_loop_v - self.ra_ohm * i_u - dl_u * i_u - self.km_wb * omega_e_rad_s * uq) / l_u;
        (
            ud * di_u + omega_e_rad_s * isq_a,
            uq * di_u - omega_e_rad_s * isd_a,
        )
    }

    /// Projects dq currents on the loop direction `u` (keeps a confined current on its line).
    #[inline]
    pub fn project_on_loop(
        &self,
        isd_a: f64,
        isq_a: f64,
        angle: &Angle,
        u: &[f64; 3],
    ) -> (f64, f64) {
        let (ud, uq) = abc_to_dq(u, angle);
        let i_u = ud * isd_a + uq * isq_a;
        (ud * i_u, uq * i_u)
    }

    /// Back-EMF of phase a per unit mechanical speed, V s/rad: `e_a = k_a Omega`,
    /// `k_a = -sqrt(2/3) p km sin(theta_e)` (phase-a flux `sqrt(2/3) km cos(theta_e)`).
    #[inline]
    pub fn phase_a_emf_constant(&self, angle: &Angle) -> f64 {
        let (_, s) = angle.cos_sin();
        -SQRT_2_3 * self.p * self.km_wb * s
    }

    /// `di_f/dt` of an inter-turn short's loop, A/s: `(sigma e_a - (sigma Ra + Rf) i_f) / (sigma^2 L_loop)`
    /// (see the module doc; `sigma > 0`).
    #[inline]
    pub fn inter_turn_loop_current_rate(
        &self,
        sigma: f64,
        rf_ohm: f64,
        l_loop_h: f64,
        angle: &Angle,
        omega_m_rad_s: f64,
        i_f_a: f64,
    ) -> f64 {
        let e = sigma * self.phase_a_emf_constant(angle) * omega_m_rad_s;
        (e - (sigma * self.ra_ohm + rf_ohm) * i_f_a) / (sigma * sigma * l_loop_h)
    }

    /// Drag of an inter-turn short's loop current `i_f_a`, N m (a load torque): the power `sigma e_a i_f`
    /// over the speed, written `sigma k_a i_f`.
    #[inline]
    pub fn inter_turn_drag_nm(&self, sigma: f64, angle: &Angle, i_f_a: f64) -> f64 {
        sigma * self.phase_a_emf_constant(angle) * i_f_a
    }

    /// Quasi-static drag of an inter-turn short of a fraction `sigma` of phase a through `rf_ohm`, N m (a
    /// load torque, same sign as `omega`): `sigma^2 k_a^2 Omega / (sigma Ra + Rf)`, the loop's inductance
    /// neglected (the limit of [`Motor::inter_turn_drag_nm`] as `tau_f -> 0`). Its mean over a turn is half
    /// the peak: the drag pulsates at twice the electrical frequency.
    #[inline]
    pub fn inter_turn_short_torque_nm(
        &self,
        sigma: f64,
        rf_ohm: f64,
        angle: &Angle,
        omega_m_rad_s: f64,
    ) -> f64 {
        let k_a = self.phase_a_emf_constant(angle);
        sigma * sigma * k_a * k_a * omega_m_rad_s / (sigma * self.ra_ohm + rf_ohm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrator::rk4_integrate;
    use crate::park::dq_to_abc;
    use rt_core::contract::params::EhaParams;

    fn motor() -> Motor {
        Motor::new(&EhaParams::nominal().pmsm)
    }

    #[test]
    fn torque_constant_of_parameters_md() {
        let m = motor();
        assert!((m.torque_nm(0.0, 1.0) - 0.1432).abs() < 1e-12);
        // Back-EMF at 10000 rpm: p km Omega = 150 V < 191 V.
        let omega = 10000.0 * std::f64::consts::TAU / 60.0;
        assert!((m.p * m.km_wb * omega - 150.0).abs() < 0.1);
        // Reluctance term with Ld != Lq.
        let s = Motor { lq_h: 0.35e-3, ..m };
        assert!(
            (s.torque_nm(-10.0, 20.0) - 4.0 * ((0.25e-3 - 0.35e-3) * -200.0 + 0.0358 * 20.0)).abs()
                < 1e-12
        );
    }

    #[test]
    fn locked_rotor_current_is_v_over_r() {
        let m = motor();
        // Omega = 0, constant Vsd = 1.5 V, Vsq = 3 V: steady currents V/R = 25 A, 50 A, time constant L/R.
        let f = |x: &[f64; 2]| {
            let (a, b) = m.current_rates(x[0], x[1], 0.0, 1.5, 3.0);
            [a, b]
        };
        let x = rk4_integrate(&[0.0, 0.0], 0.05, 2000, f);
        assert!(
            (x[0] - 25.0).abs() < 1e-3 && (x[1] - 50.0).abs() < 1e-3,
            "{x:?}"
        );
        // After one time constant L/R = 4.17 ms: 1 - 1/e of the final value.
        let tau = m.ld_h / m.ra_ohm;
        let x = rk4_integrate(&[0.0, 0.0], tau, 400, f);
        assert!(
            (x[1] / 50.0 - (1.0 - libm::exp(-1.0))).abs() < 1e-6,
            "{}",
            x[1]
        );
    }

    #[test]
    fn no_load_speed_from_back_emf() {
        // With the decoupling of eq. 10 (Vsd = -p Omega Lq isq) isd stays 0, and at no load
        // Vsq = Ra isq + p km Omega with p km isq = B Omega + Cc: Omega = (Vsq - Ra Cc / (p km)) / (p km + Ra B / (p km)).
        let m = motor();
        let vsq = 100.0;
        let kt = m.p * m.km_wb;
        let expect =
            (vsq - m.ra_ohm * m.coulomb_nm / kt) / (kt + m.ra_ohm * m.viscous_nm_s_rad / kt);
        // Nearly all of the voltage is back-EMF.
        assert!((expect - vsq / kt).abs() / expect < 0.01, "{expect}");
        let f = |x: &[f64; 3]| {
            let vsd = -m.p * x[2] * m.lq_h * x[1];
            let (a, b) = m.current_rates(x[0], x[1], m.p * x[2], vsd, vsq);
            [a, b, m.speed_rate(m.torque_nm(x[0], x[1]), 0.0, x[2])]
        };
        // Mechanical time constant J R / (p km)^2 = 3.5 ms: 0.2 s is many of them.
        let x = rk4_integrate(&[0.0, 0.0, 0.0], 0.2, 20_000, f);
        assert!(
            (x[2] - expect).abs() / expect < 1e-4,
            "{} vs {expect}",
            x[2]
        );
        assert!(x[0].abs() < 1e-6, "isd {}", x[0]);
    }

    #[test]
    fn power_balance_over_a_transient_within_1_percent() {
        // State: isd, isq, omega, and the integrated energies: electric in, copper loss, friction, load.
        let m = Motor {
            lq_h: 0.3e-3,
            ..motor()
        };
        let (vsd, vsq, load) = (-5.0, 60.0, 2.0);
        let f = |x: &[f64; 7]| {
            let (id, iq, w) = (x[0], x[1], x[2]);
            let (a, b) = m.current_rates(id, iq, m.p * w, vsd, vsq);
            let cem = m.torque_nm(id, iq);
            [
                a,
                b,
                m.speed_rate(cem, load, w),
                vsd * id + vsq * iq,
                m.ra_ohm * (id * id + iq * iq),
                m.friction_nm(w) * w,
                load * w,
            ]
        };
        let x = rk4_integrate(&[0.0; 7], 0.05, 5000, f);
        let (id, iq, w) = (x[0], x[1], x[2]);
        let magnetic = 0.5 * (m.ld_h * id * id + m.lq_h * iq * iq);
        let kinetic = 0.5 * m.inertia_kg_m2 * w * w;
        let out = magnetic + kinetic + x[4] + x[5] + x[6];
        assert!(x[3] > 10.0, "a real transient: {} J", x[3]);
        assert!((x[3] - out).abs() / x[3] < 0.01, "in {} out {}", x[3], out);
        // Far tighter in fact: the model is power-consistent in the power-invariant frame.
        assert!((x[3] - out).abs() / x[3] < 1e-6, "in {} out {}", x[3], out);
    }

    #[test]
    fn loop_model_equals_the_healthy_model_along_its_line() {
        // With the voltage and current both on the loop direction, the dq model and the loop model agree.
        let m = Motor {
            lq_h: 0.3e-3,
            ..motor()
        };
        let angle = Angle::new(0.9);
        let u = [1.0 / libm::sqrt(2.0), -1.0 / libm::sqrt(2.0), 0.0];
        let (ud, uq) = abc_to_dq(&u, &angle);
        let (i_u, v_u, we) = (20.0, 40.0, 0.0);
        let (a, b) = m.loop_current_rates(ud * i_u, uq * i_u, we, &angle, &u, v_u);
        // At standstill the loop rate projects back onto u: (a, b) parallel to (ud, uq).
        assert!((a * uq - b * ud).abs() < 1e-6 * (a.abs() + b.abs()));
        let di_u = a * ud + b * uq;
        let l_u = m.ld_h * ud * ud + m.lq_h * uq * uq;
        assert!((di_u - (v_u - m.ra_ohm * i_u) / l_u).abs() < 1e-9 * di_u.abs());
        // The phase-c current of a loop current is zero.
        let i = dq_to_abc(ud * i_u, uq * i_u, &angle);
        assert!(i[2].abs() < 1e-12 && (i[0] + i[1]).abs() < 1e-12);
    }

    #[test]
    fn inter_turn_loop_at_its_quasi_static_current_gives_the_quasi_static_drag() {
        // The loop's rate vanishes at i_f = sigma e_a / (sigma Ra + Rf), whatever L_loop, and its drag there
        // is the quasi-static formula.
        let m = motor();
        let (sigma, rf, omega) = (0.2, 0.05, 700.0);
        for theta in [0.3, 1.2, 2.0, 4.4] {
            let angle = Angle::new(theta);
            let i_qs = sigma * m.phase_a_emf_constant(&angle) * omega / (sigma * m.ra_ohm + rf);
            let rate = m.inter_turn_loop_current_rate(sigma, rf, 1e-4, &angle, omega, i_qs);
            assert!(rate.abs() < 1e-9 * i_qs.abs() / 1e-4, "{rate}");
            let qs = m.inter_turn_short_torque_nm(sigma, rf, &angle, omega);
            assert!((m.inter_turn_drag_nm(sigma, &angle, i_qs) - qs).abs() < 1e-12 * qs.abs());
        }
        // The switch: sigma = 0.2 at the defaults is dynamic (108 us), 0.1 quasi-static (30 us).
        let l = 2.0 / 3.0 * m.ld_h;
        assert!((inter_turn_time_constant_s(0.2, m.ra_ohm, rf, l) - 107.5e-6).abs() < 0.1e-6);
        assert!(inter_turn_is_dynamic(0.2, m.ra_ohm, rf, l));
        assert!(!inter_turn_is_dynamic(0.1, m.ra_ohm, rf, l));
        assert!(!inter_turn_is_dynamic(0.0, m.ra_ohm, rf, l));
    }

    #[test]
    fn inter_turn_short_brakes_at_twice_the_electrical_frequency() {
        let m = motor();
        let omega = 500.0;
        let t0 = m.inter_turn_short_torque_nm(0.1, 0.05, &Angle::new(0.0), omega);
        let t90 = m.inter_turn_short_torque_nm(
            0.1,
            0.05,
            &Angle::new(std::f64::consts::FRAC_PI_2),
            omega,
        );
        let t270 =
            m.inter_turn_short_torque_nm(0.1, 0.05, &Angle::new(1.5 * std::f64::consts::PI), omega);
        assert_eq!(t0, 0.0);
        assert!(t90 > 0.0 && (t90 - t270).abs() < 1e-12 * t90);
        // Power = (sigma e_a)^2 / (sigma R + Rf) at the EMF peak.
        let e_peak = SQRT_2_3 * m.p * m.km_wb * omega;
        assert!(
            (t90 * omega - (0.1 * e_peak).powi(2) / (0.1 * m.ra_ohm + 0.05)).abs()
                < 1e-9 * t90 * omega
        );
    }
}
