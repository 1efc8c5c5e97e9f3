//! The dq current loops (10 kHz): two PIs on eq. 8-9, the link terms of eq. 6-7 and 10-11 compensated with
//! the signs docs/PARAMETERS.md corrects, the voltage limited to SVPWM's linear range, anti-windup.
//!
//! - PI (backward-Euler integrator, the form the discrete design of [`crate::gains`] models):
//!   `I_k = I_{k-1} + Ki T e_k`, `Vs1_k = Kp e_k + I_k`.
//! - Decoupling: from eq. 1-2, `Vsd = Vsd1 - p Omega Lq isq` and `Vsq = Vsq1 + p Omega Ld isd + p km Omega`
//!   (the paper's eq. 7 with eq. 11 as printed has the opposite signs, which contradicts eq. 2). Omega is the
//!   mechanical speed, p Omega the electrical one.
//! - Predictive decoupling (default): the command acts over [t_{k+1}, t_{k+2}), 1.5 periods after the
//!   currents were measured, and at full speed `p Omega L` is about 1 ohm, so during a fast isq change a
//!   decoupling on the measured isq is off by tens of volts on the d axis. The link terms therefore use the
//!   currents the nominal discrete model (see [`crate::gains`]) predicts over that interval:
//!   `i_{k+1} = a i_k + b Vs1_{k-1}` (the command being applied now is known), `i_{k+2} = a i_{k+1} + b Vs1_k`,
//!   and their mean. The PI outputs do not depend on the link terms, so this is explicit.
//! - isd_ref = 0 (the controller passes 0; no field weakening is needed: the back-EMF at 10000 rpm is 150 V,
//!   under the 191 V linear limit).
//! - Voltage limit: `|Vdq| <= Vmax` (a circle, E / sqrt(2) with SVPWM). [`VoltageLimit::Proportional`]
//!   (default) scales the whole vector, keeping its direction, so both currents keep moving the way the loops
//!   asked; [`VoltageLimit::QPriority`] gives q what it asks up to Vmax and d what remains of the circle.
//! - Anti-windup by conditional integration: an axis whose voltage was cut by the limit does not integrate an
//!   error that would push it further out (the increment `Ki T e` has the sign of the cut part); every
//!   integrator is also held within `+-Vmax`, the most the inverter can deliver.

use crate::gains::CurrentGains;
use crate::nominal::NominalModel;
use crate::transforms::Dq;

/// How the voltage vector is brought back into the circle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum VoltageLimit {
    /// Scale d and q together (direction kept).
    #[default]
    Proportional,
    /// q first, d gets what remains.
    QPriority,
}

/// Output of one current-loop update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CurrentLoopOutput {
    /// The dq voltage command after the decoupling and the limit, V: what the modulator applies.
    pub v: Dq,
    /// The link terms added to the PI outputs (eq. 6-7 with the corrected signs), V.
    pub decoupling: Dq,
    /// The limit cut the command.
    pub saturated: bool,
}

/// The two current PIs with their state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentLoop {
    gains: CurrentGains,
    ld_h: f64,
    lq_h: f64,
    km_wb: f64,
    pole_pairs: f64,
    limit: VoltageLimit,
    predictive: bool,
    /// Discrete R-L model per axis: i_{k+1} = a i_k + b v1_k.
    a: Dq,
    b: Dq,
    integ: Dq,
    /// The PI part of the command applied now (previous tick's command minus its link terms), V.
    v1_prev: Dq,
}

impl CurrentLoop {
    /// A current loop with the given gains, the nominal model's inductances and km for the decoupling;
    /// `predictive` selects the predictive decoupling (module doc).
    pub fn new(
        gains: &CurrentGains,
        nominal: &NominalModel,
        limit: VoltageLimit,
        predictive: bool,
    ) -> Self {
        let t = nominal.base_period_s();
        let r = nominal.ra_ohm;
        let a = |l: f64| libm::exp(-r * t / l);
        let (ad, aq) = (a(nominal.ld_h), a(nominal.lq_h));
        Self {
            gains: *gains,
            ld_h: nominal.ld_h,
            lq_h: nominal.lq_h,
            km_wb: nominal.km_wb,
            pole_pairs: f64::from(nominal.pole_pairs),
            limit,
            predictive,
            a: Dq { d: ad, q: aq },
            b: Dq {
                d: (1.0 - ad) / r,
                q: (1.0 - aq) / r,
            },
            integ: Dq::default(),
            v1_prev: Dq::default(),
        }
    }

    /// Sets the integrators (V), e.g. from a trimmed operating point: `(0, Ra isq)` in steady state. The
    /// command being applied is taken to be the steady one (PI part equal to the integrators).
    pub fn set_integrators(&mut self, integ: Dq) {
        self.integ = integ;
        self.v1_prev = integ;
    }

    /// The integrators (PI outputs' memory), V.
    pub fn integrators(&self) -> Dq {
        self.integ
    }

    /// Link terms to add to the PI outputs, from the corrected eq. 1-2:
    /// `d: -p Omega Lq isq`, `q: +p Omega Ld isd + p km Omega`.
    pub fn decoupling(&self, i: Dq, omega_rad_s: f64) -> Dq {
        let w_e = self.pole_pairs * omega_rad_s;
        Dq {
            d: -w_e * self.lq_h * i.q,
            q: w_e * self.ld_h * i.d + w_e * self.km_wb,
        }
    }

    /// One update: references and measured currents (A), mechanical speed (rad/s), voltage limit (V).
    pub fn update(
        &mut self,
        i_ref: Dq,
        i: Dq,
        omega_rad_s: f64,
        v_max_v: f64,
    ) -> CurrentLoopOutput {
        let v_max = if v_max_v.is_finite() {
            v_max_v.max(0.0)
        } else {
            0.0
        };
        let (gd, gq) = (&self.gains.d, &self.gains.q);
        let e = Dq {
            d: i_ref.d - i.d,
            q: i_ref.q - i.q,
        };
        let cand = Dq {
            d: self.integ.d + gd.ki * gd.period_s * e.d,
            q: self.integ.q + gq.ki * gq.period_s * e.q,
        };
        let v1 = Dq {
            d: gd.kp * e.d + cand.d,
            q: gq.kp * e.q + cand.q,
        };
        let i_link = if self.predictive {
            let (a, b) = (self.a, self.b);
            let i1 = Dq {
                d: a.d * i.d + b.d * self.v1_prev.d,
                q: a.q * i.q + b.q * self.v1_prev.q,
            };
            Dq {
                d: 0.5 * (i1.d + a.d * i1.d + b.d * v1.d),
                q: 0.5 * (i1.q + a.q * i1.q + b.q * v1.q),
            }
        } else {
            i
        };
        let ff = self.decoupling(i_link, omega_rad_s);
        let v_unsat = Dq {
            d: v1.d + ff.d,
            q: v1.q + ff.q,
        };
        let v = limit_circle(v_unsat, v_max, self.limit);
        let saturated = v != v_unsat;
        // Conditional integration per axis: refuse an increment pushing into the part that was cut.
        let accept = |e: f64, unsat: f64, sat: f64| !(saturated && e * (unsat - sat) > 0.0);
        let keep = |new: f64, old: f64, ok: bool| {
            let x = if ok { new } else { old };
            x.clamp(-v_max, v_max)
        };
        self.integ = Dq {
            d: keep(cand.d, self.integ.d, accept(e.d, v_unsat.d, v.d)),
            q: keep(cand.q, self.integ.q, accept(e.q, v_unsat.q, v.q)),
        };
        let applied = Dq {
            d: v.d - ff.d,
            q: v.q - ff.q,
        };
        self.v1_prev = if applied.d.is_finite() && applied.q.is_finite() {
            applied
        } else {
            Dq::default()
        };
        CurrentLoopOutput {
            v,
            decoupling: ff,
            saturated,
        }
    }
}

/// The range of isq (A) whose steady-state voltage with isd = 0 fits in a circle of radius `v_max_v`, at the
/// mechanical speed `omega_rad_s`, for the nominal model: the machine's torque envelope at speed.
///
/// With isd = 0, eq. 1-2 in steady state give `Vsd = -p Omega Lq isq`, `Vsq = Ra isq + p km Omega`, so
/// `(Ra^2 + (p Omega Lq)^2) isq^2 + 2 Ra psi isq + psi^2 <= Vmax^2` with `psi = p km Omega`. At 10000 rpm
/// and E = 270 V this allows about 105 A motoring and 120 A braking, not the 210 A of the current limit:
/// asking for more saturates the voltage and lets isd run away (the current vector leaves the limit circle).
/// The speed loop clamps its torque to this range. When the back-EMF alone exceeds the circle the range
/// collapses to the isq that minimises |V|.
pub fn isq_voltage_envelope(nominal: &NominalModel, omega_rad_s: f64, v_max_v: f64) -> (f64, f64) {
    let p = f64::from(nominal.pole_pairs);
    let r = nominal.ra_ohm;
    let x = p * omega_rad_s * nominal.lq_h;
    let psi = p * nominal.km_wb * omega_rad_s;
    let a = r * r + x * x;
    let vm = if v_max_v.is_finite() {
        v_max_v.max(0.0)
    } else {
        0.0
    };
    let disc = r * r * psi * psi - a * (psi * psi - vm * vm);
    let centre = -r * psi / a;
    if !(disc.is_finite() && centre.is_finite()) {
        return (0.0, 0.0);
    }
    let half = libm::sqrt(disc.max(0.0)) / a;
    (centre - half, centre + half)
}

/// Brings `v` into the circle of radius `v_max`.
pub fn limit_circle(v: Dq, v_max: f64, how: VoltageLimit) -> Dq {
    let mag = v.magnitude();
    if !mag.is_finite() {
        return Dq::default();
    }
    if mag <= v_max {
        return v;
    }
    match how {
        VoltageLimit::Proportional => {
            let s = v_max / mag;
            Dq {
                d: v.d * s,
                q: v.q * s,
            }
        }
        VoltageLimit::QPriority => {
            let q = v.q.clamp(-v_max, v_max);
            let d_room = libm::sqrt((v_max * v_max - q * q).max(0.0));
            Dq {
                d: v.d.clamp(-d_room, d_room),
                q,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gains::{design, DesignTargets};

    fn loop_() -> (CurrentLoop, NominalModel) {
        let n = NominalModel::default();
        let g = design(&n, &DesignTargets::default()).unwrap();
        (
            CurrentLoop::new(&g.current, &n, VoltageLimit::Proportional, false),
            n,
        )
    }

    /// The dq motor equations (paper eq. 1-2), steady state: the voltage that holds the currents at a speed.
    fn steady_voltage(n: &NominalModel, i: Dq, omega: f64) -> Dq {
        let w_e = f64::from(n.pole_pairs) * omega;
        Dq {
            d: n.ra_ohm * i.d - w_e * n.lq_h * i.q,
            q: n.ra_ohm * i.q + w_e * n.ld_h * i.d + w_e * n.km_wb,
        }
    }

    #[test]
    fn decoupling_cancels_the_motor_cross_terms_and_back_emf() {
        // With the PI outputs eq. 8-9 (R i in steady state), the decoupled command must be exactly the voltage
        // eq. 1-2 need at speed: the link terms carry the right signs.
        let (cl, n) = loop_();
        for (i, omega) in [
            (Dq { d: 0.0, q: 58.0 }, 1047.0),
            (
                Dq {
                    d: -12.0,
                    q: -150.0,
                },
                -600.0,
            ),
            (Dq { d: 7.0, q: 20.0 }, 300.0),
        ] {
            let ff = cl.decoupling(i, omega);
            let v = Dq {
                d: n.ra_ohm * i.d + ff.d,
                q: n.ra_ohm * i.q + ff.q,
            };
            let want = steady_voltage(&n, i, omega);
            assert!(
                (v.d - want.d).abs() < 1e-9 && (v.q - want.q).abs() < 1e-9,
                "{v:?} {want:?}"
            );
        }
        // The paper's printed signs would be off by twice the back-EMF: 2 * 4 * 1047 * 0.0358 = 300 V.
        let ff = cl.decoupling(Dq { d: 0.0, q: 0.0 }, 1047.0);
        assert!((ff.q - 4.0 * 1047.0 * 0.0358).abs() < 1e-9);
    }

    #[test]
    fn steady_state_at_speed_holds_the_current() {
        // Integrator trimmed at R isq, measured current on the reference: the command is the steady voltage
        // and nothing moves.
        let (mut cl, n) = loop_();
        let i = Dq { d: 0.0, q: 44.0 };
        cl.set_integrators(Dq {
            d: 0.0,
            q: n.ra_ohm * i.q,
        });
        let out = cl.update(i, i, 900.0, 190.0);
        let want = steady_voltage(&n, i, 900.0);
        assert!(!out.saturated);
        assert!((out.v.d - want.d).abs() < 1e-9 && (out.v.q - want.q).abs() < 1e-9);
        assert_eq!(cl.integrators().q, n.ra_ohm * i.q);
    }

    #[test]
    fn voltage_envelope_at_speed() {
        let n = NominalModel::default();
        let vmax = 270.0 / std::f64::consts::SQRT_2;
        let w = n.omega_max_rad_s();
        let (lo, hi) = isq_voltage_envelope(&n, w, vmax);
        // About 105 A motoring, 121 A braking at 10000 rpm (see the doc).
        assert!(
            (hi - 105.0).abs() < 2.0 && (lo + 121.0).abs() < 2.0,
            "{lo} {hi}"
        );
        // On the boundary the steady voltage is exactly on the circle.
        for iq in [lo, hi] {
            let v = steady_voltage(&n, Dq { d: 0.0, q: iq }, w);
            assert!((v.magnitude() - vmax).abs() < 1e-9);
        }
        // Mirror for negative speed; at standstill far beyond the current limit.
        let (lo2, hi2) = isq_voltage_envelope(&n, -w, vmax);
        assert!((lo2 + hi).abs() < 1e-9 && (hi2 + lo).abs() < 1e-9);
        let (lo0, hi0) = isq_voltage_envelope(&n, 0.0, vmax);
        assert!(hi0 > 1000.0 && lo0 < -1000.0);
        // Back-EMF beyond the circle: collapses to a point.
        let (a, b) = isq_voltage_envelope(&n, 5.0 * w, vmax);
        assert_eq!(a, b);
    }

    #[test]
    fn limits_to_the_circle() {
        let v = Dq { d: 120.0, q: 200.0 };
        let p = limit_circle(v, 190.0, VoltageLimit::Proportional);
        assert!((p.magnitude() - 190.0).abs() < 1e-9);
        assert!((p.d / p.q - 0.6).abs() < 1e-12);
        let q = limit_circle(v, 190.0, VoltageLimit::QPriority);
        assert_eq!(q.q, 190.0);
        assert!((q.magnitude() - 190.0).abs() < 1e-9);
        let q = limit_circle(Dq { d: 50.0, q: 100.0 }, 190.0, VoltageLimit::QPriority);
        assert_eq!(q, Dq { d: 50.0, q: 100.0 });
        assert_eq!(
            limit_circle(
                Dq {
                    d: f64::NAN,
                    q: 1.0
                },
                190.0,
                VoltageLimit::Proportional
            ),
            Dq::default()
        );
    }

    /// Runs the q axis on an R-L branch at standstill (exact ZOH, one tick of transport delay): 30 ms with a
    /// 2 V limit (a sagged bus) then 30 ms with the normal limit. `pi` returns the voltage applied.
    /// Returns (largest |integrator| while saturated, peak current after release, final current).
    fn saturate_then_release(mut pi: impl FnMut(f64, f64, f64) -> (f64, f64)) -> (f64, f64, f64) {
        let n = NominalModel::default();
        let t = n.base_period_s();
        let a = libm::exp(-n.ra_ohm * t / n.lq_h);
        let b = (1.0 - a) / n.ra_ohm;
        let (mut i, mut u_prev) = (0.0, 0.0);
        let (mut max_integ, mut peak) = (0.0f64, 0.0f64);
        for k in 0..600 {
            let v_max = if k < 300 { 2.0 } else { 190.0 };
            let (u, integ) = pi(I_REF, i, v_max);
            assert!(u.abs() <= v_max + 1e-12);
            if k < 300 {
                max_integ = max_integ.max(integ.abs());
            } else {
                peak = peak.max(i);
            }
            let inew = a * i + b * u_prev;
            u_prev = u;
            i = inew;
        }
        (max_integ, peak, i)
    }

    /// Needs 3.6 V; the 2 V limit allows 33 A at most.
    const I_REF: f64 = 60.0;

    #[test]
    fn anti_windup_bounds_the_integrator_and_the_overshoot_on_release() {
        let (mut cl, _) = loop_();
        let (max_integ, peak, last) = saturate_then_release(|r, i, v_max| {
            let out = cl.update(Dq { d: 0.0, q: r }, Dq { d: 0.0, q: i }, 0.0, v_max);
            (out.v.q, cl.integrators().q)
        });
        // The integrator never exceeded what the inverter could give.
        assert!(max_integ <= 2.0 + 1e-12, "{max_integ}");
        // On release the current rises from ~33 A to 60 A with the normal small overshoot.
        assert!(peak < I_REF * 1.05, "{peak}");
        assert!((last - I_REF).abs() < 0.5, "{last}");

        // The same test on a naive PI (output clamped, integrator free) fails both bounds.
        let g = design(&NominalModel::default(), &DesignTargets::default())
            .unwrap()
            .current
            .q;
        let mut integ = 0.0;
        let (max_integ, peak, _) = saturate_then_release(|r, i, v_max| {
            let e = r - i;
            integ += g.ki * g.period_s * e;
            ((g.kp * e + integ).clamp(-v_max, v_max), integ)
        });
        assert!(
            max_integ > 100.0 && peak > I_REF * 1.5,
            "{max_integ} {peak}"
        );
    }
}
