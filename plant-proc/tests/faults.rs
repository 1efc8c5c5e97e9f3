//! Each physical fault of the catalogue, driven open loop, changes the response the way its physics says.
//! Expected numbers are computed here from the parameter values.

use plant_proc::sensors::{FLAG_BRIDGE_TRIPPED, FLAG_CHOPPER_ON};
use plant_proc::{Inputs, Plant, PlantFault as F};
use rt_core::contract::params::EhaParams;
use std::f64::consts::TAU;

const RPM: f64 = TAU / 60.0;

fn params() -> EhaParams {
    EhaParams::nominal()
}

fn run(plant: &mut Plant, n: usize, mut f: impl FnMut(&Plant) -> Inputs) {
    for _ in 0..n {
        let u = f(plant);
        plant.tick(&u);
    }
}

fn hold(plant: &Plant) -> Inputs {
    plant.trim_inputs().expect("trimmed plant")
}

/// The trim's inputs with the shaft speed imposed at `omega` and the bridge off.
fn imposed(plant: &Plant, omega: f64) -> Inputs {
    Inputs {
        drive_enable: false,
        motor_speed_override_rad_s: Some(omega),
        ..hold(plant)
    }
}

/// Paper case at 13.5 deg, held by imposing the healthy trim's pump speed.
fn paper_hold() -> (Plant, f64) {
    let plant = Plant::trimmed(&params(), 13.5, 5000.0, 500.0).unwrap();
    let w = plant.trim_point().unwrap().omega_m_rad_s;
    (plant, w)
}

fn theta_deg(plant: &Plant) -> f64 {
    plant.state().x.theta_el_rad.to_degrees()
}

fn dp_bar(plant: &Plant) -> f64 {
    let x = plant.state().x;
    (x.p1_pa - x.p2_pa) / 1e5
}

/// Constant dq voltage at an imposed shaft speed, valve in damping (the pump unloaded): returns per tick
/// (Cem, i_a out, i_b out).
fn constant_vdq(
    fault: Option<(F, f64)>,
    omega: f64,
    vsd: f64,
    vsq: f64,
    settle: usize,
    n: usize,
) -> Vec<(f64, f64, f64)> {
    let mut plant = Plant::new(&params()).unwrap();
    if let Some((f, m)) = fault {
        plant.inject(f, m).unwrap();
    }
    let drive = |pl: &Plant| {
        let [ka, kb, kc] = pl.duties_for_dq_voltage(vsd, vsq);
        Inputs {
            ka,
            kb,
            kc,
            drive_enable: true,
            motor_speed_override_rad_s: Some(omega),
            ..Inputs::default()
        }
    };
    run(&mut plant, settle, drive);
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let u = drive(&plant);
        plant.tick(&u);
        let d = plant.diagnostics();
        out.push((d.cem_nm, d.i_out_a[0], d.i_out_a[1]));
    }
    out
}

fn crossings(xs: &[f64]) -> usize {
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    xs.windows(2)
        .filter(|w| (w[0] - mean) * (w[1] - mean) < 0.0)
        .count()
}

#[test]
fn open_phase_gives_torque_ripple_at_twice_the_electrical_frequency() {
    // 50 rad/s: electrical period 2 pi / 200 = 31.4 ms = 314 ticks; 30 A of isq when healthy.
    let (omega, per) = (50.0, 314);
    // Decoupled voltages (isd = 0, isq = 30 A): Vsd = -p w Lq isq, Vsq = R isq + p w km.
    let (vsd, vsq) = (
        -4.0 * omega * 0.25e-3 * 30.0,
        0.06 * 30.0 + 4.0 * omega * 0.0358,
    );
    let healthy = constant_vdq(None, omega, vsd, vsq, 300, 2 * per);
    let cem: Vec<f64> = healthy.iter().map(|s| s.0).collect();
    let mean = cem.iter().sum::<f64>() / cem.len() as f64;
    let spread =
        cem.iter().cloned().fold(f64::MIN, f64::max) - cem.iter().cloned().fold(f64::MAX, f64::min);
    assert!((mean - 0.1432 * 30.0).abs() < 0.05, "{mean}");
    assert!(spread < 0.02 * mean, "healthy ripple {spread}");

    let open = constant_vdq(
        Some((F::MotorPhaseOpen, 3.0)),
        omega,
        vsd,
        vsq,
        per,
        2 * per,
    );
    let cem: Vec<f64> = open.iter().map(|s| s.0).collect();
    let mean_open = cem.iter().sum::<f64>() / cem.len() as f64;
    let spread =
        cem.iter().cloned().fold(f64::MIN, f64::max) - cem.iter().cloned().fold(f64::MAX, f64::min);
    assert!(
        spread > mean_open.abs(),
        "open-phase ripple {spread} around {mean_open}"
    );
    // Two electrical periods hold four ripple periods: eight crossings of the mean.
    let c = crossings(&cem);
    assert!((7..=9).contains(&c), "{c} crossings");
    // Phase c carries nothing: i_a + i_b = -i_c = 0.
    for (_, ia, ib) in &open {
        assert!((ia + ib).abs() < 1e-6, "{ia} {ib}");
    }
}

#[test]
fn open_upper_switch_clips_the_positive_half_wave() {
    let (omega, per) = (50.0, 314);
    let (vsd, vsq) = (
        -4.0 * omega * 0.25e-3 * 30.0,
        0.06 * 30.0 + 4.0 * omega * 0.0358,
    );
    let healthy = constant_vdq(None, omega, vsd, vsq, 300, per);
    let faulty = constant_vdq(
        Some((F::InverterSwitchOpen, 1.0)),
        omega,
        vsd,
        vsq,
        300,
        per,
    );
    let max = |v: &[(f64, f64, f64)]| v.iter().map(|s| s.1).fold(f64::MIN, f64::max);
    let min = |v: &[(f64, f64, f64)]| v.iter().map(|s| s.1).fold(f64::MAX, f64::min);
    let peak = max(&healthy);
    assert!(
        (peak - (2.0f64 / 3.0).sqrt() * 30.0).abs() < 1.0,
        "healthy peak {peak}"
    );
    assert!(
        max(&faulty) < 0.3 * peak,
        "positive half-wave {} vs {peak}",
        max(&faulty)
    );
    assert!(
        min(&faulty) < -0.5 * peak,
        "negative half-wave {}",
        min(&faulty)
    );
}

/// Coast-down from 1000 rad/s, bridge off, valve in damping: the speed lost in 1 ms.
fn coast_down(fault: Option<(F, f64)>) -> f64 {
    let mut plant = Plant::new(&params()).unwrap();
    if let Some((f, m)) = fault {
        plant.inject(f, m).unwrap();
    }
    plant.continuous_mut().omega_m_rad_s = 1000.0;
    // One full electrical period at 4000 rad/s is 1.57 ms: average over 16 ms.
    run(&mut plant, 160, |_| Inputs::default());
    1000.0 - plant.state().x.omega_m_rad_s
}

#[test]
fn inter_turn_short_brakes_the_rotor() {
    let healthy = coast_down(None);
    let faulty = coast_down(Some((F::MotorInterTurnShort, 0.1)));
    // Friction at ~1000 rad/s: 2e-3 * 1000 + 0.3 N m. Short (mean): sigma^2 (sqrt(2/3) p km)^2 w / 2 / (sigma R + Rf).
    let w = 1000.0 - 0.5 * healthy;
    let friction = 2e-3 * w + 0.3;
    let k = (2.0f64 / 3.0).sqrt() * 4.0 * 0.0358;
    let drag = 0.01 * k * k * w / 2.0 / (0.1 * 0.06 + 0.05);
    let expected_ratio = (friction + drag) / friction;
    let ratio = faulty / healthy;
    assert!(
        (ratio - expected_ratio).abs() / expected_ratio < 0.05,
        "{ratio} vs {expected_ratio}"
    );
}

#[test]
fn phase_to_phase_short_loads_the_inverter_or_brakes_the_free_motor() {
    // Bridge off: the EMF (amplitude km p w on the a-b loop) drives a current through the loop resistance
    // R + Rs/2 and reactance p w L: mean braking power E^2 R_loop / 2 / (R_loop^2 + X^2).
    let healthy = coast_down(None);
    let shorted = coast_down(Some((F::MotorPhaseToPhaseShort, 0.1)));
    let w = 1000.0 - 0.5 * shorted;
    let (e, r_loop, x) = (0.0358 * 4.0 * w, 0.06 + 0.05, 4.0 * w * 0.25e-3);
    let drag = 0.5 * e * e * r_loop / (r_loop * r_loop + x * x) / w;
    let friction = 2e-3 * w + 0.3;
    let expected = (friction + drag) / friction;
    assert!(
        (shorted / healthy - expected).abs() / expected < 0.15,
        "{} vs {expected}",
        shorted / healthy
    );
    // Bridge on, holding 13.5 deg: the inverter feeds the short, the phase sensors see it, the motor does not.
    let mut a = Plant::trimmed(&params(), 13.5, 5000.0, 500.0).unwrap();
    let mut b = a.clone();
    b.inject(F::MotorPhaseToPhaseShort, 0.05).unwrap();
    let (mut worst, mut isq_dev) = (0.0f64, 0.0f64);
    for _ in 0..100 {
        let u = hold(&a);
        a.tick(&u);
        b.tick(&u);
        worst = worst.max((a.sensors().phase_current_a_a - b.sensors().phase_current_a_a).abs());
        isq_dev = isq_dev.max((a.state().x.isq_a - b.state().x.isq_a).abs());
    }
    assert!(worst > 50.0, "short current seen by the sensor {worst} A");
    assert!(isq_dev < 5.0, "motor current barely touched: {isq_dev} A");
    assert!(b.diagnostics().i_inverter_a > a.diagnostics().i_inverter_a + 1.0);
}

#[test]
fn shoot_through_trips_the_bridge_until_cleared() {
    let mut plant = Plant::trimmed(&params(), 13.5, 5000.0, 500.0).unwrap();
    plant.inject(F::InverterShootThrough, 1.0).unwrap();
    run(&mut plant, 500, hold);
    assert!(plant.sensors().flags & FLAG_BRIDGE_TRIPPED != 0);
    let x = plant.state().x;
    assert!(
        x.isq_a.abs() < 1.0 && x.isd_a.abs() < 1.0,
        "currents decayed: {} {}",
        x.isd_a,
        x.isq_a
    );
    // Without motor torque the load back-drives the pump: the surface falls.
    assert!(theta_deg(&plant) < 13.3, "{}", theta_deg(&plant));
    assert!(
        plant.state().x.omega_m_rad_s < -50.0,
        "back-driven pump: {}",
        plant.state().x.omega_m_rad_s
    );
    plant.clear(F::InverterShootThrough);
    run(&mut plant, 1, hold);
    assert_eq!(plant.sensors().flags & FLAG_BRIDGE_TRIPPED, 0);
}

#[test]
fn shoot_through_discharges_the_dc_link_until_the_desaturation_turn_off() {
    // The bridge conducting in the hold: a leg shorts the link, the current rises at E / L_stray to I_sc,
    // the driver turns it off after t_d; the capacitor loses Q = I_sc (t_d - L I_sc / (2 E)) at once.
    let p = params();
    let mut plant = Plant::trimmed(&p, 13.5, 5000.0, 500.0).unwrap();
    run(&mut plant, 10, hold);
    let v0 = plant.state().x.v_dc_v;
    plant.inject(F::InverterShootThrough, 2.0).unwrap();
    let inv = &p.inverter;
    let t_r = inv.dc_link_stray_inductance_h * inv.short_circuit_current_a / v0;
    let q = inv.short_circuit_current_a * (inv.desat_time_s - 0.5 * t_r);
    let v1 = plant.state().x.v_dc_v;
    assert!(
        (v0 - v1 - q / p.dc_bus.capacitance_f).abs() < 1e-9,
        "{v0} -> {v1}"
    );
    assert!(v0 - v1 > 8.0 && v0 - v1 < 10.0, "about 9 V: {}", v0 - v1);
    let d = plant.diagnostics();
    assert_eq!(d.short_circuit.peak_a, inv.short_circuit_current_a);
    assert!((d.short_circuit.charge_c - q).abs() < 1e-15);
    // A second shoot-through on a tripped bridge draws nothing.
    plant.clear(F::InverterShootThrough);
    plant.inject(F::InverterShootThrough, 1.0).unwrap();
    assert!(plant.state().bridge_tripped);
    // Not cleared by the run: the source recharges the link, the flag stays.
    run(&mut plant, 100, hold);
    assert!((plant.state().x.v_dc_v - v0).abs() < 2.0);
    assert!(plant.sensors().flags & FLAG_BRIDGE_TRIPPED != 0);
}

#[test]
fn bolted_phase_to_phase_short_trips_the_hardware_protection_until_cleared() {
    let mut plant = Plant::trimmed(&params(), 13.5, 5000.0, 500.0).unwrap();
    run(&mut plant, 10, hold);
    plant.inject(F::MotorPhaseToPhaseShort, 0.0).unwrap();
    run(&mut plant, 1, hold);
    assert!(
        plant.state().bridge_tripped,
        "any leg voltage difference trips"
    );
    assert!(plant.sensors().flags & FLAG_BRIDGE_TRIPPED != 0);
    run(&mut plant, 200, hold);
    let x = plant.state().x;
    assert!(x.isd_a.is_finite() && x.isq_a.is_finite() && x.v_dc_v.is_finite());
    plant.clear(F::MotorPhaseToPhaseShort);
    run(&mut plant, 1, hold);
    assert_eq!(plant.sensors().flags & FLAG_BRIDGE_TRIPPED, 0);
}

#[test]
fn dc_bus_sag_and_loss() {
    let p = params();
    // Sag 30 %: under the holding load the bus falls to 0.7 E (less the source resistance drop).
    let mut plant = Plant::trimmed(&p, 13.5, 5000.0, 500.0).unwrap();
    plant.inject(F::DcBusSag, 0.3).unwrap();
    run(&mut plant, 1500, hold);
    let v = plant.state().x.v_dc_v;
    assert!((v - 0.7 * 270.0).abs() < 1.0, "{v}");
    // Loss: the capacitor alone feeds the motor, C/2 (V0^2 - V^2) = P t.
    let mut plant = Plant::trimmed(&p, 13.5, 5000.0, 500.0).unwrap();
    let v0 = plant.state().x.v_dc_v;
    let power = plant.diagnostics_with(&hold(&plant)).i_inverter_a * v0;
    plant.inject(F::DcBusLoss, 1.0).unwrap();
    run(&mut plant, 200, hold);
    let v = plant.state().x.v_dc_v;
    let expect = (v0 * v0 - 2.0 * power * 0.02 / 470e-6).sqrt();
    assert!(
        power > 50.0 && (v - expect).abs() < 2.0,
        "{v} vs {expect} (P {power} W)"
    );
}

#[test]
fn failed_brake_chopper_leaves_the_bus_high() {
    let mut a = Plant::new(&params()).unwrap();
    a.continuous_mut().v_dc_v = 320.0;
    let mut b = a.clone();
    b.inject(F::BrakeChopperFailed, 1.0).unwrap();
    let mut seen_on = false;
    for _ in 0..30 {
        a.tick(&Inputs::default());
        b.tick(&Inputs::default());
        seen_on |= a.sensors().flags & FLAG_CHOPPER_ON != 0;
    }
    assert!(seen_on);
    // Healthy: dumped through 4.7 ohm (RC = 2.2 ms) down to the 290 V threshold; failed: nowhere to go.
    assert!(
        a.state().x.v_dc_v < 290.0 && a.state().x.v_dc_v > 285.0,
        "{}",
        a.state().x.v_dc_v
    );
    assert!(b.state().x.v_dc_v > 319.9, "{}", b.state().x.v_dc_v);
}

#[test]
fn pump_leakage_growth_raises_the_holding_speed() {
    let p = params();
    let leaky = p
        .with_overrides(
            "[pump]\ninternal_leakage_m3_s_pa = 1.0e-11\nexternal_leakage_m3_s_pa = 0.25e-11\n",
        )
        .unwrap();
    let w = Plant::trimmed(&p, 13.5, 5000.0, 500.0)
        .unwrap()
        .trim_point()
        .unwrap()
        .omega_m_rad_s;
    let w10 = Plant::trimmed(&leaky, 13.5, 5000.0, 500.0)
        .unwrap()
        .trim_point()
        .unwrap()
        .omega_m_rad_s;
    // Leakage to make up at 70.5 bar (p2 ~ 9.7 bar): pump internal + external, plus the jack's own.
    let (dp, p1) = (70.47e5, 80.14e5);
    let pump = 1e-12 * dp + 0.25e-12 * (p1 - 10e5);
    let jack = 0.2e-12 * dp;
    let expected = (10.0 * pump + jack) / (pump + jack);
    assert!(
        (w10 / w - expected).abs() / expected < 0.02,
        "{} vs {expected}",
        w10 / w
    );
    // Injected into a plant held at the healthy speed, the surface now droops.
    let (mut a, w0) = paper_hold();
    let mut b = a.clone();
    b.inject(F::PumpLeakageGrowth, 10.0).unwrap();
    run(&mut a, 1000, |pl| imposed(pl, w0));
    run(&mut b, 1000, |pl| imposed(pl, w0));
    assert!((theta_deg(&a) - 13.5).abs() < 0.01, "{}", theta_deg(&a));
    assert!(theta_deg(&b) < 13.5 - 0.2, "{}", theta_deg(&b));
}

#[test]
fn jack_seal_wear_makes_the_surface_droop() {
    let (a, w0) = paper_hold();
    let mut b = a.clone();
    b.inject(F::JackSealWear, 50.0).unwrap();
    run(&mut b, 500, |pl| imposed(pl, w0));
    let t1 = theta_deg(&b);
    run(&mut b, 500, |pl| imposed(pl, w0));
    let rate = (theta_deg(&b) - t1) / 0.05;
    // 49 extra cross-piston leakages at ~70 bar over A and r_eff.
    let expect = -(49.0 * 0.2e-12 * 70.0e5 / 58.905e-4 / 0.1535_f64).to_degrees();
    assert!(
        (rate - expect).abs() / expect.abs() < 0.2,
        "{rate} vs {expect}"
    );
}

#[test]
fn accumulator_gas_loss_and_external_leak() {
    let (mut plant, w0) = paper_hold();
    plant.inject(F::AccumulatorGasLoss, 0.5).unwrap();
    let p_acc = plant.diagnostics().p_acc_pa;
    let expect = 0.5 * (10e5 + 1.01325e5) - 1.01325e5;
    assert!((p_acc - expect).abs() < 100.0, "{p_acc} vs {expect}");
    // External leak of 1e-10 m3/(s Pa): about 0.1 L/s at 10 bar; in 0.2 s about 20 mL of the ~100 mL of oil.
    let (mut plant, _) = paper_hold();
    plant.inject(F::AccumulatorExternalLeak, 1e-10).unwrap();
    run(&mut plant, 2000, |pl| imposed(pl, w0));
    let p_acc = plant.diagnostics().p_acc_pa;
    // Gas volume at 10 bar from the 7 bar precharge of 0.5 L; polytropic expansion by the oil lost.
    let v0 = 0.5e-3 * (8.01325f64 / 11.01325).powf(1.0 / 1.4);
    let p_at = |lost: f64| 11.01325e5 * (v0 / (v0 + lost)).powf(1.4) - 1.01325e5;
    // Lower bound: the leak at a constant 10 bar; upper: at 9 bar throughout.
    assert!(
        p_acc > p_at(1e-10 * 10e5 * 0.2) && p_acc < p_at(1e-10 * 9e5 * 0.2),
        "{} bar",
        p_acc / 1e5
    );
}

#[test]
fn check_valve_stuck_open_vents_the_loaded_chamber() {
    let (mut plant, w0) = paper_hold();
    plant.inject(F::CheckValveStuckOpen, 1.0).unwrap();
    run(&mut plant, 200, |pl| imposed(pl, w0));
    // Chamber 1 is joined to the 10 bar accumulator: it cannot hold 70 bar, the surface is pushed back.
    assert!(
        plant.state().x.p1_pa < 30e5,
        "p1 {} bar",
        plant.state().x.p1_pa / 1e5
    );
    assert!(theta_deg(&plant) < 12.5, "{}", theta_deg(&plant));
}

#[test]
fn relief_valve_faults() {
    // Stuck open: the chambers are joined through the relief's full-flow conductance (35x the damping orifice).
    let (mut plant, w0) = paper_hold();
    plant.inject(F::ReliefValveStuckOpen, 1.0).unwrap();
    run(&mut plant, 100, |pl| imposed(pl, w0));
    let t1 = theta_deg(&plant);
    run(&mut plant, 100, |pl| imposed(pl, w0));
    let rate = (theta_deg(&plant) - t1) / 0.01;
    assert!(rate < -30.0, "{rate} deg/s");
    // Low crack at 50 bar: the jack can no longer hold 70 bar; the surface settles where it needs about 50.
    let (mut plant, w0) = paper_hold();
    plant.inject(F::ReliefValveLowCrack, 50e5).unwrap();
    run(&mut plant, 3000, |pl| imposed(pl, w0));
    assert!(
        dp_bar(&plant) < 52.0 && dp_bar(&plant) > 48.0,
        "{} bar",
        dp_bar(&plant)
    );
    assert!(theta_deg(&plant) < 11.0, "{}", theta_deg(&plant));
}

#[test]
fn mode_valve_stuck_faults() {
    // Stuck in damping while commanded active: the surface floats as in damping mode.
    let (mut plant, w0) = paper_hold();
    plant.inject(F::ModeValveStuckDamping, 1.0).unwrap();
    run(&mut plant, 400, |pl| imposed(pl, w0));
    let t1 = theta_deg(&plant);
    run(&mut plant, 400, |pl| imposed(pl, w0));
    let rate = (theta_deg(&plant) - t1) / 0.04;
    assert!(rate < -4.0 && rate > -6.0, "{rate} deg/s");
    // Stuck active while commanded to damping: the pump still holds the surface.
    let (mut plant, w0) = paper_hold();
    plant.inject(F::ModeValveStuckActive, 1.0).unwrap();
    run(&mut plant, 800, |pl| Inputs {
        mode_valve_active: false,
        ..imposed(pl, w0)
    });
    assert!(
        (theta_deg(&plant) - 13.5).abs() < 0.01,
        "{}",
        theta_deg(&plant)
    );
    assert_eq!(plant.state().x.mode_valve_position, 1.0);
}

#[test]
fn mechanical_jam_stops_the_surface() {
    let mut a = Plant::trimmed(&params(), 8.75, 0.0, 0.0).unwrap();
    let mut b = a.clone();
    b.inject(F::MechanicalJam, 1.0).unwrap();
    let mut k = 0;
    let ramp = |pl: &Plant, k: usize| imposed(pl, 10000.0 * RPM * (k as f64 / 200.0).min(1.0));
    for _ in 0..500 {
        k += 1;
        let (ua, ub) = (ramp(&a, k), ramp(&b, k));
        a.tick(&ua);
        b.tick(&ub);
    }
    // Healthy: 20 ms ramp (~0.5 deg) and 30 ms at ~50 deg/s (~1.5 deg).
    assert!(theta_deg(&a) > 8.75 + 1.5, "{}", theta_deg(&a));
    assert!((theta_deg(&b) - 8.75).abs() < 0.1, "{}", theta_deg(&b));
    assert!(
        dp_bar(&b) > 200.0,
        "the pump pressurises the jammed jack: {} bar",
        dp_bar(&b)
    );
    assert!(
        dp_bar(&a) < 10.0,
        "the free surface needs little: {} bar",
        dp_bar(&a)
    );
}

#[test]
fn disconnection_frees_the_surface_and_unloads_the_jack() {
    let (mut plant, w0) = paper_hold();
    plant.inject(F::Disconnection, 1.0).unwrap();
    let mut min_theta = f64::MAX;
    for _ in 0..1000 {
        let u = imposed(&plant, w0);
        plant.tick(&u);
        min_theta = min_theta.min(theta_deg(&plant));
    }
    // The air load swings the free surface back through neutral (aero spring ~55 rad/s, lightly damped).
    assert!(min_theta < 2.0, "{min_theta}");
    assert!(dp_bar(&plant).abs() < 10.0, "{} bar", dp_bar(&plant));
}

#[test]
fn gust_step_shifts_the_load() {
    let (mut plant, w0) = paper_hold();
    let dp0 = dp_bar(&plant);
    plant.inject(F::Gust, 2000.0).unwrap();
    run(&mut plant, 1000, |pl| imposed(pl, w0));
    // +2000 N m towards positive deflection relieves the jack of about 2000 / (r_eff A) = 22 bar ...
    let got = dp0 - dp_bar(&plant);
    assert!(got > 18.0 && got < 23.0, "{got} bar");
    // ... and the moment balance holds with the gust: A dp r_eff + C_aero + gust = hinge friction.
    let x = plant.state().x;
    let q = 0.5 * 0.735 * (500.0 / 3.6_f64).powi(2);
    let cz = 2.0 * std::f64::consts::PI * x.theta_el_rad * 6.25 / 8.25;
    let aero =
        -0.25 * 0.8 * q * 4.0 * cz * (1.0 + (cz / (std::f64::consts::PI * 6.25)).powi(2)).sqrt();
    let w = x.omega_el_rad_s;
    let friction = 100.0 * w + 50.0 * w / (w * w + 1e-6).sqrt();
    let r_eff = 0.154 * (x.theta_el_rad - 8.75_f64.to_radians()).cos();
    let balance = 58.905e-4 * (x.p1_pa - x.p2_pa) * r_eff + aero + 2000.0 - friction;
    assert!(balance.abs() < 0.01 * aero.abs(), "residual {balance} N m");
    // The gust input adds the same way.
    let (mut a, w0) = paper_hold();
    run(&mut a, 1000, |pl| Inputs {
        gust_nm: 2000.0,
        ..imposed(pl, w0)
    });
    assert!((dp_bar(&a) - dp_bar(&plant)).abs() < 0.5);
}

#[test]
fn position_sensor_faults_through_the_plant() {
    let (mut plant, w0) = paper_hold();
    let x = plant.sensors().jack_position_m;
    plant.inject(F::PositionSensorBias, 1e-3).unwrap();
    run(&mut plant, 1, |pl| imposed(pl, w0));
    assert!((plant.sensors().jack_position_m - x - 1e-3).abs() < 1e-6);
    plant.clear(F::PositionSensorBias);
    plant.inject(F::PositionSensorLoss, 1.0).unwrap();
    run(&mut plant, 1, |pl| imposed(pl, w0));
    assert!(plant.sensors().jack_position_m.is_nan());
    // A sensor fault leaves the physics alone.
    assert!((theta_deg(&plant) - 13.5).abs() < 1e-3);
}

#[test]
fn fault_names_parse_for_every_kind() {
    for f in F::ALL {
        assert_eq!(f.name().parse::<F>().unwrap(), *f);
    }
    assert!("jam".parse::<F>().is_err());
    let mut plant = Plant::new(&params()).unwrap();
    assert!(plant.inject(F::MotorPhaseOpen, 0.0).is_err());
    assert!(plant.inject(F::DcBusSag, f64::NAN).is_err());
    assert_eq!(plant.faults().iter().count(), 0);
}
