//! The current loop's step response against the discrete model's prediction (`predict_current_step`), with
//! the LET delay: the command computed from sample k is applied over [t_{k+1}, t_{k+2}).

mod common;

use common::{Plant, PlantParams};
use control_proc::current_loop::CurrentLoop;
use control_proc::gains::{design, DesignTargets};
use control_proc::modulator::Modulator;
use control_proc::transforms::{clarke_ab, park, Dq, SinCos};
use control_proc::{predict_current_step, CommandOutput, FaultCode, NominalModel, VoltageLimit};

/// A tiny R-L branch, exact discretisation for a voltage held over the tick:
/// i(t + T) = i e^{-RT/L} + (1 - e^{-RT/L}) v / R.
struct RlBranch {
    r: f64,
    l: f64,
    t: f64,
    i: f64,
}

impl RlBranch {
    fn advance(&mut self, v: f64) {
        let a = libm::exp(-self.r * self.t / self.l);
        self.i = self.i * a + (1.0 - a) * v / self.r;
    }
}

#[test]
fn standstill_step_matches_the_prediction_and_settles() {
    let n = NominalModel::default();
    let g = design(&n, &DesignTargets::default()).unwrap();
    let mut cl = CurrentLoop::new(&g.current, &n, VoltageLimit::Proportional, true);
    let (i0, step) = (5.0, 40.0);
    cl.set_integrators(Dq {
        d: 0.0,
        q: n.ra_ohm * i0,
    });
    let mut q = RlBranch {
        r: n.ra_ohm,
        l: n.lq_h,
        t: 1e-4,
        i: i0,
    };
    let mut d = RlBranch { i: 0.0, ..q };
    let mut applied = Dq {
        d: 0.0,
        q: n.ra_ohm * i0,
    };
    let samples = 200;
    let mut measured = Vec::new();
    for _ in 0..samples {
        measured.push(q.i);
        let out = cl.update(
            Dq {
                d: 0.0,
                q: i0 + step,
            },
            Dq { d: d.i, q: q.i },
            0.0,
            190.0,
        );
        // LET: the branch sees the previous command during this tick.
        q.advance(applied.q);
        d.advance(applied.d);
        applied = out.v;
    }
    let predicted = predict_current_step(&n, &g.current, i0, step, samples);
    for (k, (m, p)) in measured.iter().zip(&predicted).enumerate() {
        assert!((m - p).abs() < 1e-9 * step, "sample {k}: {m} vs {p}");
    }
    // Two samples of delay, then the documented shape: bounded overshoot, settled within 2 % by 1 ms.
    assert_eq!(measured[1], i0);
    let peak = measured.iter().cloned().fold(f64::MIN, f64::max);
    assert!(peak < i0 + 1.05 * step, "{peak}");
    assert!(measured[10..]
        .iter()
        .all(|i| (i - i0 - step).abs() < 0.02 * step));
}

/// The full path at a constant speed: Park of the phase currents, current loop, angle-advanced inverse Park,
/// SVPWM, the PMSM of `common` fed from the switching functions. Returns the worst |isq - prediction| as a
/// fraction of the step and the worst |isd| (A).
fn step_at_speed(omega: f64, predictive: bool, advance: f64) -> (f64, f64) {
    let n = NominalModel::default();
    let g = design(&n, &DesignTargets::default()).unwrap();
    let mut cl = CurrentLoop::new(&g.current, &n, VoltageLimit::Proportional, predictive);
    let m = Modulator {
        period_s: 1e-4,
        advance_periods: advance,
        zoh_compensation: advance > 0.0,
        modulation_fraction: 1.0,
    };
    let prm = PlantParams {
        j: 1e12, // the speed stays where it is put
        q_dyn: 0.0,
        ..PlantParams::default()
    };
    let mut plant = Plant::trimmed(prm, prm.theta_n);
    plant.omega = omega;
    let (i0, step) = (10.0, 40.0);
    plant.iq = i0;
    // Settle at i0 first, then step.
    let settle = 300;
    let samples = 100;
    let mut prev: Option<CommandOutput> = None;
    let mut measured = Vec::new();
    let mut id_max: f64 = 0.0;
    for k in 0..(settle + samples) {
        let s = plant.sample(k as u64, 0.0);
        let th = s.rotor_angle_rad;
        let i = park(clarke_ab(s.i_a_a, s.i_b_a), SinCos::of(th));
        if k >= settle {
            measured.push(i.q);
            id_max = id_max.max(i.d.abs());
        }
        let r = if k >= settle { i0 + step } else { i0 };
        let we = 4.0 * s.omega_motor_rad_s;
        let out = cl.update(
            Dq { d: 0.0, q: r },
            i,
            s.omega_motor_rad_s,
            m.voltage_limit_v(s.e_bus_v, we),
        );
        let pwm = m.modulate(out.v, th, we, s.e_bus_v);
        let mut u = CommandOutput::safe(k as u64, FaultCode::None);
        u.ka = pwm.duty.ka;
        u.kb = pwm.duty.kb;
        u.kc = pwm.duty.kc;
        u.drive_enable = true;
        u.mode_valve_active = true;
        plant.advance(&prev.unwrap_or(u));
        prev = Some(u);
    }
    let predicted = predict_current_step(&n, &g.current, measured[0], step, samples);
    let worst = measured
        .iter()
        .zip(&predicted)
        .map(|(m, p)| (m - p).abs() / step)
        .fold(0.0, f64::max);
    (worst, id_max)
}

#[test]
fn step_at_speed_matches_the_prediction_within_5_percent() {
    for omega in [0.0, 300.0, 900.0, -900.0] {
        let (worst, id_max) = step_at_speed(omega, true, 1.5);
        eprintln!(
            "omega {omega}: worst {:.2} % of the step, |isd| <= {id_max:.2} A",
            100.0 * worst
        );
        assert!(worst < 0.05, "omega {omega}: {worst}");
        assert!(id_max < 0.05 * 40.0, "omega {omega}: isd {id_max}");
    }
}

#[test]
fn without_angle_advance_and_prediction_the_match_at_speed_is_lost() {
    // The same test fails when the compensations of the delay are removed: it can fail.
    let (worst, id_max) = step_at_speed(900.0, false, 0.0);
    eprintln!(
        "uncompensated: worst {:.1} %, |isd| <= {id_max:.1} A",
        100.0 * worst
    );
    assert!(worst > 0.05 || id_max > 2.0);
}
