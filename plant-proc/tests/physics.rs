//! Plant-level physics against the independent numbers of docs/PARAMETERS.md. Every expected
//! value is computed here from the parameter values and first principles, not read back from the model.

use plant_proc::{Inputs, Plant};
use rt_core::contract::params::EhaParams;
use std::f64::consts::{PI, TAU};

const RPM: f64 = TAU / 60.0;

fn params() -> EhaParams {
    EhaParams::nominal()
}

/// Runs `n` ticks with `f(plant) -> inputs` and returns the plant.
fn run(plant: &mut Plant, n: usize, mut f: impl FnMut(&Plant) -> Inputs) {
    for _ in 0..n {
        let u = f(plant);
        plant.tick(&u);
    }
}

fn hold(plant: &Plant) -> Inputs {
    plant.trim_inputs().expect("trimmed plant")
}

/// Open-loop inputs imposing shaft speed `omega` with the valve active and the bridge off.
fn imposed(plant: &Plant, omega: f64) -> Inputs {
    let mut u = hold(plant);
    u.drive_enable = false;
    u.motor_speed_override_rad_s = Some(omega);
    u
}

fn deg(x: f64) -> f64 {
    x.to_degrees()
}

#[test]
fn static_balance_in_the_paper_case() {
    let p = params();
    let area = p.jack.area_m2();
    for (d, dp_bar) in [(4.0, 21.0), (8.75, 46.0), (13.5, 70.0)] {
        let mut plant = Plant::trimmed(&p, d, 5000.0, 500.0).unwrap();
        run(&mut plant, 200, hold);
        let x = plant.state().x;
        // Independent hinge torque (eq. 14-19 by hand): 0.25 C0 q S sqrt(Cz^2 + Cx^2).
        let rho = 1.225 * 15000.0 / 25000.0;
        let q = 0.5 * rho * (500.0 / 3.6_f64).powi(2);
        let lambda = 25.0 / 4.0;
        let cz = 2.0 * PI * x.theta_el_rad * lambda / (2.0 + lambda);
        let cx = cz * cz / (PI * lambda);
        let hinge = 0.25 * 0.8 * q * 4.0 * (cz * cz + cx * cx).sqrt();
        let r_eff = 0.154 * (x.theta_el_rad - 8.75_f64.to_radians()).cos();
        let dp = x.p1_pa - x.p2_pa;
        let moment = area * dp * r_eff;
        assert!(
            (moment - hinge).abs() / hinge < 0.01,
            "{d} deg: A dp r_eff {moment} vs hinge {hinge}"
        );
        assert!(
            (dp / 1e5 - dp_bar).abs() < 1.0,
            "{d} deg: dp {} bar vs {dp_bar}",
            dp / 1e5
        );
        // The trim is an equilibrium: 20 ms of holding moves nothing.
        assert!(
            (deg(x.theta_el_rad) - d).abs() < 1e-3,
            "{d}: {}",
            deg(x.theta_el_rad)
        );
        // About 44 A to hold 13.5 deg (docs/PARAMETERS.md).
        if d == 13.5 {
            assert!((x.isq_a - 44.0).abs() < 1.0, "isq {}", x.isq_a);
        }
    }
}

#[test]
fn no_load_surface_rate_at_10000_rpm_is_about_50_deg_s() {
    let p = params();
    // A 30 ms ramp to 10000 rpm (a step would ring the 59 Hz surface-on-actuator mode for long), 30 ms to
    // settle, then the mean rate over 60 ms, a window centred on the lever's neutral angle.
    let mut plant = Plant::trimmed(&p, 5.25, 0.0, 0.0).unwrap();
    let full = 10000.0 * RPM;
    let mut k = 0;
    run(&mut plant, 600, |pl| {
        k += 1;
        imposed(pl, full * (k as f64 / 300.0).min(1.0))
    });
    let t0 = plant.state().x.theta_el_rad;
    run(&mut plant, 600, |pl| imposed(pl, full));
    let rate = deg(plant.state().x.theta_el_rad - t0) / 0.06;
    // 48 L/min over A = 58.9 cm2 gives 0.136 m/s; on r = 0.154 m about the lever's neutral: 50.5 deg/s.
    let q = 4.8e-6 * 10000.0 / 60.0;
    let expect = deg(q / p.jack.area_m2() / 0.154);
    assert!((expect - 50.5).abs() < 0.2);
    assert!(
        (rate - expect).abs() / expect < 0.03,
        "{rate} deg/s vs {expect}"
    );
}

#[test]
fn pump_stopped_valve_active_holds_with_leakage_limited_creep() {
    let p = params();
    let mut plant = Plant::trimmed(&p, 13.5, 5000.0, 500.0).unwrap();
    let x0 = plant.state().x;
    // The stop rings the surface-on-actuator mode: let it decay, then take the mean over 0.1 s.
    run(&mut plant, 1000, |pl| imposed(pl, 0.0));
    let t1 = plant.state().x.theta_el_rad;
    run(&mut plant, 1000, |pl| imposed(pl, 0.0));
    let rate = deg(plant.state().x.theta_el_rad - t1) / 0.1;
    // Leakage out of chamber 1 with the pump stopped: pump internal + port external + cross-piston.
    let dp = x0.p1_pa - x0.p2_pa;
    let q = 1.0e-12 * dp + 0.25e-12 * (x0.p1_pa - 10e5) + 0.2e-12 * dp;
    let expect = -deg(q / p.jack.area_m2() / 0.154);
    assert!(rate < 0.0 && rate.abs() < 1.0, "creep {rate} deg/s");
    assert!(
        (rate - expect).abs() / expect.abs() < 0.15,
        "creep {rate} vs leakage {expect} deg/s"
    );
}

#[test]
fn damping_mode_floats_at_about_5_deg_s() {
    let p = params();
    let mut plant = Plant::trimmed(&p, 13.5, 5000.0, 500.0).unwrap();
    let damping = |pl: &Plant| Inputs {
        mode_valve_active: false,
        drive_enable: false,
        ..hold(pl)
    };
    // 30 ms valve travel, then 10 ms to settle.
    run(&mut plant, 400, damping);
    let a = plant.state().x;
    run(&mut plant, 400, damping);
    let b = plant.state().x;
    let rate = deg(b.theta_el_rad - a.theta_el_rad) / 0.04;
    // Independent: surface speed v = F G / A^2 with F the link force holding the hinge torque, plus the
    // hinge friction; G the orifice and cross-piston conductances.
    let mid = 0.5 * (a.theta_el_rad + b.theta_el_rad);
    let rho = 0.735;
    let q = 0.5 * rho * (500.0 / 3.6_f64).powi(2);
    let cz = 2.0 * PI * mid * 6.25 / 8.25;
    let hinge = 0.25 * 0.8 * q * 4.0 * cz * (1.0 + (cz / (PI * 6.25)).powi(2)).sqrt();
    let r_eff = 0.154 * (mid - 8.75_f64.to_radians()).cos();
    let g = 1.16e-11 + 0.2e-12;
    let a2 = p.jack.area_m2().powi(2);
    // omega = -(hinge - friction) / r_eff * G / A^2 / r_eff, friction = 100 |omega| + 50.
    let c_eq = a2 / g * r_eff * r_eff;
    let omega = -(hinge - 50.0) / (c_eq + 100.0);
    assert!(rate < -4.0 && rate > -6.0, "{rate} deg/s");
    assert!(
        (rate - deg(omega)).abs() / deg(omega).abs() < 0.05,
        "{rate} vs {}",
        deg(omega)
    );
}

/// Jammed hinge at the neutral angle, no air load, the pump driven hard at 10000 rpm: chamber 1 is pumped
/// against a closed volume, chamber 2 emptied.
fn driven_against_a_jam(check_closed: bool) -> (f64, f64, f64, f64) {
    let p = params();
    let mut plant = Plant::trimmed(&p, 8.75, 0.0, 0.0).unwrap();
    plant
        .inject(plant_proc::PlantFault::MechanicalJam, 1.0)
        .unwrap();
    if check_closed {
        plant
            .inject(plant_proc::PlantFault::CheckValveStuckClosed, 2.0)
            .unwrap();
    }
    let (mut min_p2, mut max_dp) = (f64::MAX, f64::MIN);
    let theta0 = plant.state().x.theta_el_rad;
    for _ in 0..1500 {
        let u = imposed(&plant, 10000.0 * RPM);
        plant.tick(&u);
        let x = plant.state().x;
        min_p2 = min_p2.min(x.p2_pa);
        max_dp = max_dp.max(x.p1_pa - x.p2_pa);
    }
    let x = plant.state().x;
    (
        min_p2,
        max_dp,
        x.p1_pa - x.p2_pa,
        deg(x.theta_el_rad - theta0),
    )
}

#[test]
fn relief_valves_cap_the_pressure_and_check_valves_feed() {
    let (min_p2, max_dp, end_dp, moved) = driven_against_a_jam(false);
    // Full pump flow through a relief valve: between its crack (380 bar) and its full-flow pressure (400 bar).
    assert!(max_dp < 400.5e5, "peak {} bar", max_dp / 1e5);
    assert!(
        end_dp > 380e5 && end_dp < 400.5e5,
        "end {} bar",
        end_dp / 1e5
    );
    // The anti-cavitation feed holds chamber 2 near the accumulator: 10 bar, less about 1 bar for the
    // accumulator's own drop (it delivers the ~30 mL that compress chamber 1 to 390 bar) and 1 bar across
    // the fully open valve.
    assert!(min_p2 > 7e5, "p2 {} bar", min_p2 / 1e5);
    // The jam holds the surface.
    assert!(moved.abs() < 0.1, "{moved} deg");
}

#[test]
fn cavitation_floor_holds_without_anti_cavitation_feed() {
    let p = params();
    let (min_p2, _, _, _) = driven_against_a_jam(true);
    let floor = p.hydraulic.cavitation_floor_pa;
    assert!(
        min_p2 >= floor - 100.0,
        "p2 {} bar below the floor {}",
        min_p2 / 1e5,
        floor / 1e5
    );
    assert!(
        min_p2 < floor + 0.3e5,
        "the floor was reached: p2 {} bar",
        min_p2 / 1e5
    );
}

/// Jack position over a 4 -> 13.5 deg manoeuvre under an open-loop speed profile, every tick.
fn manoeuvre(substeps: u32) -> Vec<f64> {
    let mut p = params();
    p.integrator.substeps_per_tick = substeps;
    let mut plant = Plant::trimmed(&p, 4.0, 5000.0, 500.0).unwrap();
    let hold_speed = plant.trim_point().unwrap().omega_m_rad_s;
    let full = 10000.0 * RPM;
    let mut out = Vec::with_capacity(2500);
    for k in 0..2500 {
        let t = k as f64 * 1e-4;
        // Trapezoid: 20 ms up, 170 ms at 10000 rpm, 20 ms down, then the leakage speed of the start.
        let w = if t < 0.02 {
            hold_speed + (full - hold_speed) * t / 0.02
        } else if t < 0.19 {
            full
        } else if t < 0.21 {
            hold_speed + (full - hold_speed) * (0.21 - t) / 0.02
        } else {
            hold_speed
        };
        let u = imposed(&plant, w);
        plant.tick(&u);
        out.push(plant.state().x.x_jack_m());
    }
    out
}

#[test]
fn convergence_of_the_default_substep() {
    let p = params();
    let n = p.integrator.substeps_per_tick;
    let coarse = manoeuvre(n);
    let fine = manoeuvre(10 * n);
    let amplitude = 0.154 * 2.0 * 4.75_f64.to_radians().sin();
    let travelled = fine[fine.len() - 1] - fine[0];
    assert!(
        travelled > 0.8 * amplitude,
        "the manoeuvre covers the step: {travelled} m"
    );
    let worst = coarse
        .iter()
        .zip(&fine)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-3 * amplitude,
        "worst difference {worst} m = {} % of the step",
        100.0 * worst / amplitude
    );
}

#[test]
fn locked_rotor_through_the_inverter_gives_v_over_r() {
    let p = params();
    let mut plant = Plant::new(&p).unwrap();
    // 3 V on q at standstill: 50 A after many L/R = 4.2 ms.
    run(&mut plant, 400, |pl| {
        let [ka, kb, kc] = pl.duties_for_dq_voltage(0.0, 3.0);
        Inputs {
            ka,
            kb,
            kc,
            drive_enable: true,
            motor_speed_override_rad_s: Some(0.0),
            ..Inputs::default()
        }
    });
    let x = plant.state().x;
    assert!(
        (x.isq_a - 3.0 / 0.06).abs() < 0.05 && x.isd_a.abs() < 0.05,
        "{} {}",
        x.isd_a,
        x.isq_a
    );
    // The phase currents the sensors see: |Idq| = sqrt(3/2) I_peak, on phase a at angle 0: -sqrt(2/3) isq sin 0.
    let s = plant.sensors();
    let a = plant.state().x.theta_m_rad * 4.0;
    let ia =
        -(2.0_f64 / 3.0).sqrt() * x.isq_a * a.sin() + (2.0_f64 / 3.0).sqrt() * x.isd_a * a.cos();
    assert!((s.phase_current_a_a - ia).abs() < 1e-9);
}

#[test]
fn no_load_speed_through_the_inverter() {
    let p = params();
    // Valve in damping: the pump recirculates and loads the motor with nothing but friction.
    let mut plant = Plant::new(&p).unwrap();
    let vsq = 20.0;
    run(&mut plant, 3000, |pl| {
        let [ka, kb, kc] = pl.duties_for_dq_voltage(0.0, vsq);
        Inputs {
            ka,
            kb,
            kc,
            drive_enable: true,
            ..Inputs::default()
        }
    });
    let x = plant.state().x;
    // Steady state of eq. 1-4 with Vsd = 0: solve the 2x2 at the speed where Cem = B w + Cc.
    let (r, l, km, pp) = (0.06, 0.25e-3, 0.0358, 4.0);
    let mut w = vsq / (pp * km);
    for _ in 0..100 {
        let we = pp * w;
        let det = r * r + we * we * l * l;
        let iq = r * (vsq - we * km) / det;
        w += 0.5 * (pp * km * iq - 2e-3 * w - 0.3) / ((pp * km).powi(2) / r);
    }
    assert!(
        (x.omega_m_rad_s - w).abs() / w < 0.005,
        "{} vs {w}",
        x.omega_m_rad_s
    );
}

/// A phase-to-phase short of `r_ohm` on a motor spun at 10000 rpm, its bridge applying the back-EMF (so
/// the motor carries no current and the short sees the largest line EMF, 212 V peak, as its leg voltage
/// difference) until the hardware trip opens it; then the EMF drives the short through the windings.
/// Returns the bus voltage and the phase-a sensor current every tick, and whether the bridge tripped.
fn shorted(r_ohm: f64, substeps: u32) -> (Vec<(f64, f64)>, bool) {
    let mut p = params();
    p.integrator.substeps_per_tick = substeps;
    let mut plant = Plant::new(&p).unwrap();
    let omega = 10000.0 * RPM;
    plant.continuous_mut().omega_m_rad_s = omega;
    plant
        .inject(plant_proc::PlantFault::MotorPhaseToPhaseShort, r_ohm)
        .unwrap();
    let emf_q = 4.0 * p.pmsm.km_wb * omega;
    let mut out = Vec::with_capacity(600);
    for _ in 0..600 {
        let [ka, kb, kc] = plant.duties_for_dq_voltage(0.0, emf_q);
        let u = Inputs {
            ka,
            kb,
            kc,
            drive_enable: true,
            motor_speed_override_rad_s: Some(omega),
            ..Inputs::default()
        };
        plant.tick(&u);
        out.push((plant.state().x.v_dc_v, plant.sensors().phase_current_a_a));
    }
    (out, plant.state().bridge_tripped)
}

#[test]
fn phase_to_phase_shorts_down_to_bolted_converge_at_the_default_step() {
    // docs/PARAMETER-RANGES.md: below the hardware trip the short adds at most I_hw / (E C) to the DC
    // link's pole, so a 10x finer substep changes the result by less than 0.1 %, from a bolted short up.
    let n = params().integrator.substeps_per_tick;
    let line_emf_peak = 3.0f64.sqrt() * (2.0f64 / 3.0).sqrt() * 4.0 * 0.0358 * 10000.0 * RPM;
    for r in [0.0, 1e-3, 0.05, 0.3, 1.0] {
        let (coarse, tripped) = shorted(r, n);
        let (fine, tripped_fine) = shorted(r, 10 * n);
        assert_eq!(tripped, tripped_fine, "R = {r}: same trip");
        assert_eq!(
            tripped,
            line_emf_peak > 600.0 * r,
            "R = {r}: trips iff the line EMF would drive more than I_hw"
        );
        let scale_v = fine.iter().map(|s| s.0).fold(0.0, f64::max);
        let scale_i = fine.iter().map(|s| s.1.abs()).fold(0.0, f64::max);
        assert!(scale_i > 10.0, "R = {r}: a real current ({scale_i} A)");
        let (mut dv, mut di) = (0.0f64, 0.0f64);
        for (a, b) in coarse.iter().zip(&fine) {
            assert!(a.0.is_finite() && a.1.is_finite(), "R = {r}: finite");
            dv = dv.max((a.0 - b.0).abs());
            di = di.max((a.1 - b.1).abs());
        }
        assert!(
            dv < 1e-3 * scale_v && di < 1e-3 * scale_i,
            "R = {r}: bus {dv} V, current {di} A of {scale_i} A"
        );
    }
}

/// An inter-turn short of `sigma` at the imposed speed `omega` (bridge off): the plant just after the
/// injection, and the inputs that hold the speed.
fn inter_turn(p: &EhaParams, sigma: f64, omega: f64) -> (Plant, Inputs) {
    let mut plant = Plant::new(p).unwrap();
    let u = Inputs {
        drive_enable: false,
        motor_speed_override_rad_s: Some(omega),
        ..Inputs::default()
    };
    plant.tick(&u);
    plant
        .inject(plant_proc::PlantFault::MotorInterTurnShort, sigma)
        .unwrap();
    (plant, u)
}

/// The inter-turn loop's constants at the defaults: (phase-a EMF constant amplitude sqrt(2/3) p km, loop
/// resistance sigma Ra + Rf, loop inductance sigma^2 (2/3) Ld).
fn inter_turn_loop(sigma: f64) -> (f64, f64, f64) {
    let k = (2.0f64 / 3.0).sqrt() * 4.0 * 0.0358;
    (k, sigma * 0.06 + 0.05, sigma * sigma * 2.0 / 3.0 * 0.25e-3)
}

/// Mean drag over one electrical period of exactly `n` ticks, after `settle` ticks, at imposed speed.
fn mean_inter_turn_drag(sigma: f64, n: usize, settle: usize) -> (f64, f64) {
    let p = params();
    let omega_e = TAU / (n as f64 * p.integrator.tick_s());
    let omega = omega_e / 4.0;
    let (mut plant, u) = inter_turn(&p, sigma, omega);
    run(&mut plant, settle, |_| u);
    let mut sum = 0.0;
    for _ in 0..n {
        plant.tick(&u);
        sum += plant.diagnostics().short_drag_nm;
    }
    (sum / n as f64, omega)
}

#[test]
fn inter_turn_loop_in_steady_state_gives_the_quasi_static_drag() {
    // The loop's steady state at constant speed: i_f = sigma e_a / Z, mean drag
    // sigma^2 k^2 Omega R / 2 / (R^2 + (p Omega L_f)^2), the quasi-static sigma^2 k^2 Omega / (2 R) divided
    // by 1 + (p Omega tau_f)^2. Where p Omega tau_f < 0.022 (sigma = 0.2 at 188 rpm: 0.008) that is the
    // quasi-static drag within 0.1 %; at 3000 rpm the reactance shows and the formula with it holds.
    for sigma in [0.2, 0.5, 1.0] {
        let (k, r, l) = inter_turn_loop(sigma);
        let tau = l / r;
        for n in [800usize, 50] {
            let (mean, omega) = mean_inter_turn_drag(sigma, n, 300 + (50.0 * tau / 1e-4) as usize);
            let quasi_static = sigma * sigma * k * k * omega / (2.0 * r);
            let x = 4.0 * omega * tau;
            let dynamic = quasi_static / (1.0 + x * x);
            eprintln!(
                "sigma {sigma}, {omega:.1} rad/s, p Omega tau_f {x:.4}: mean {mean:.6} N m, formula {:.4} %, quasi-static {:.4} %",
                100.0 * (mean / dynamic - 1.0),
                100.0 * (mean / quasi_static - 1.0)
            );
            assert!(
                (mean - dynamic).abs() < 1e-3 * dynamic,
                "sigma {sigma}, {omega} rad/s: {mean} vs {dynamic} N m"
            );
            if x * x < 5e-4 {
                assert!(
                    (mean - quasi_static).abs() < 1e-3 * quasi_static,
                    "sigma {sigma}: {mean} vs quasi-static {quasi_static} N m"
                );
            }
        }
    }
}

#[test]
fn inter_turn_loop_responds_to_the_injection_with_its_time_constant() {
    // i_f - i_ss decays as exp(-t / tau_f), i_ss the steady sinusoid -E / |Z| sin(theta_e - phi).
    let p = params();
    let sigma = 0.2;
    let (k, r, l) = inter_turn_loop(sigma);
    let tau = l / r;
    let omega = 3000.0 * RPM;
    let (mut plant, u) = inter_turn(&p, sigma, omega);
    let x = 4.0 * omega * l;
    let (z, phi) = ((r * r + x * x).sqrt(), (x / r).atan());
    let i_ss = |theta_m: f64| -sigma * k * omega / z * (4.0 * theta_m - phi).sin();
    let t0 = plant.time_s();
    let d0 = plant.state().x.i_f_a - i_ss(plant.state().x.theta_m_rad);
    let mut transient = Vec::new();
    for _ in 0..4 {
        plant.tick(&u);
        let x = &plant.state().x;
        transient.push((plant.time_s() - t0, x.i_f_a - i_ss(x.theta_m_rad)));
    }
    assert!(d0.abs() > 1.0, "a real transient: {d0} A");
    for &(t, d) in &transient {
        let tau_seen = -t / (d / d0).ln();
        eprintln!("t {t:.4e} s: tau_f seen {tau_seen:.4e} s, expected {tau:.4e} s");
        assert!(
            (tau_seen - tau).abs() < 0.02 * tau,
            "at {t} s: tau {tau_seen} s vs {tau} s"
        );
    }
}

/// Loop current and drag, per tick, of an inter-turn short of `sigma` at 10 000 rpm for 20 ms.
fn inter_turn_run(sigma: f64, substeps: u32) -> Vec<(f64, f64)> {
    let mut p = params();
    p.integrator.substeps_per_tick = substeps;
    let (mut plant, u) = inter_turn(&p, sigma, 10000.0 * RPM);
    (0..200)
        .map(|_| {
            plant.tick(&u);
            (plant.state().x.i_f_a, plant.diagnostics().short_drag_nm)
        })
        .collect()
}

#[test]
fn inter_turn_loop_converges_at_the_default_step() {
    // A 10x finer substep changes the loop current and the drag by < 0.1 % of their peaks from the
    // catalogue's sigma = 0.2 (tau_f = 108 us) up; at the dynamic range's start (sigma = 0.12, tau_f = 42 us,
    // just above the 36 us switch) by < 0.5 % (0.30 %): stable, not as accurate.
    let n = params().integrator.substeps_per_tick;
    for (sigma, tol) in [(0.2, 1e-3), (0.5, 1e-3), (1.0, 1e-3), (0.12, 5e-3)] {
        let coarse = inter_turn_run(sigma, n);
        let fine = inter_turn_run(sigma, 10 * n);
        let scale_i = fine.iter().map(|s| s.0.abs()).fold(0.0, f64::max);
        let scale_t = fine.iter().map(|s| s.1.abs()).fold(0.0, f64::max);
        assert!(
            scale_i > 10.0,
            "sigma {sigma}: a real current ({scale_i} A)"
        );
        let (mut di, mut dt) = (0.0f64, 0.0f64);
        for (a, b) in coarse.iter().zip(&fine) {
            di = di.max((a.0 - b.0).abs());
            dt = dt.max((a.1 - b.1).abs());
        }
        eprintln!(
            "sigma {sigma}: i_f {:.4} % of {scale_i:.1} A, drag {:.4} % of {scale_t:.3} N m",
            100.0 * di / scale_i,
            100.0 * dt / scale_t
        );
        assert!(
            di < tol * scale_i && dt < tol * scale_t,
            "sigma {sigma}: i_f {di} A of {scale_i} A, drag {dt} N m of {scale_t} N m"
        );
    }
}

#[test]
fn inter_turn_loop_balances_its_energy() {
    // Over 5 ms from the injection at 3000 rpm: the EMF's work on the loop = its Joule losses + the change
    // of its magnetic energy. A 10 us tick samples the integrands finely enough for the trapezoidal rule.
    let mut p = params();
    p.integrator.tick_period_ns = 10_000;
    p.integrator.substeps_per_tick = 1;
    let sigma = 0.3;
    let (k, r, l) = inter_turn_loop(sigma);
    let omega = 3000.0 * RPM;
    let (mut plant, u) = inter_turn(&p, sigma, omega);
    let h = p.integrator.tick_s();
    let sample = |plant: &Plant| {
        let x = &plant.state().x;
        let e = -sigma * k * (4.0 * x.theta_m_rad).sin() * omega;
        (e * x.i_f_a, r * x.i_f_a * x.i_f_a, x.i_f_a)
    };
    let (mut work, mut loss) = (0.0, 0.0);
    let mut prev = sample(&plant);
    let i0 = prev.2;
    for _ in 0..500 {
        plant.tick(&u);
        let s = sample(&plant);
        work += 0.5 * h * (prev.0 + s.0);
        loss += 0.5 * h * (prev.1 + s.1);
        prev = s;
    }
    let stored = 0.5 * l * (prev.2 * prev.2 - i0 * i0);
    eprintln!(
        "work {work:.6e} J, losses {loss:.6e} J, stored {stored:.6e} J, residual {:.4} %",
        100.0 * (work - loss - stored) / work
    );
    assert!(work > 0.0);
    assert!(
        (work - loss - stored).abs() < 5e-3 * work,
        "work {work} J, losses {loss} J, stored {stored} J"
    );
    // The drag's work on the shaft is the same power: drag x Omega = sigma e_a i_f.
    let d = plant.diagnostics().short_drag_nm * omega;
    assert!(
        (d - prev.0).abs() <= 1e-9 * prev.0.abs().max(1.0),
        "{d} vs {}",
        prev.0
    );
}
