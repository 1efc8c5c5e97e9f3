//! `eha sim` against independent numbers: the paper's case tolerances, the compliance estimate, the rate
//! limit, the current loop against its discrete model, and the determinism of the trace hash.

use control_proc::CurrentLoopModel;

use super::evaluate::evaluate;
use super::scenarios::{from_bytes, load, Loaded};
use super::sim::{run_in_process, SimOptions, SimRun};
use crate::outputs::report::InterlockReport;

/// Hinge torque (eq. 19, signed: it opposes the deflection) at a flight condition, N m.
fn hinge_torque_nm(l: &Loaded, altitude_m: f64, airspeed_kmh: f64, theta_rad: f64) -> f64 {
    let rho = plant_proc::atmosphere::density_kg_m3(&l.plant.aero, altitude_m);
    plant_proc::aero::load(&l.plant.aero, rho, airspeed_kmh / 3.6, theta_rad).hinge_torque_nm
}

fn opts(decimate: u32) -> SimOptions {
    SimOptions {
        decimate,
        records: false,
        out_dir: None,
        progress: false,
    }
}

fn run(l: &mut Loaded) -> SimRun {
    run_in_process(l, &opts(10)).unwrap()
}

#[test]
fn paper_case_meets_its_tolerances() {
    let mut l = load(Some("paper-case")).unwrap();
    let r = run(&mut l);
    assert!(r.events.is_empty(), "no interlock: {:?}", r.events);
    let e = evaluate(
        &r.trace.data,
        &l.scenario,
        &l.plant,
        &InterlockReport::default(),
    )
    .unwrap();
    assert!(e.failures.is_empty(), "{:?}", e.failures);
    let steps: Vec<_> = e.setpoints.iter().filter(|s| s.kind == "step").collect();
    assert_eq!(steps.len(), 2);
    let k =
        1.0 / (1.0 / l.plant.jack.anchorage_stiffness_n_m + 1.0 / l.plant.linkage.stiffness_n_m);
    assert!((k - 1.2e8).abs() < 1.0, "series stiffness {k}");
    let r_arm = l.plant.linkage.lever_arm_m;
    for (s, target) in steps.iter().zip([13.5, 8.0]) {
        let m = &s.step;
        assert_eq!(m.target_deg, target);
        assert!(m.steady_state_error_deg.unwrap().abs() <= 0.02, "{m:?}");
        assert!(m.settling_time_s.unwrap() <= 0.5, "{m:?}");
        assert!(m.overshoot_pct.unwrap() <= 5.0, "{m:?}");
        // The surface sits off by the compliance: hinge torque / (k r^2), within 20 %. The hinge torque at
        // the target comes from the paper's case (PARAMETERS.md: 6.37 kN m at 13.5 deg; at 8 deg the law of
        // eq. 19 scales it by the angle ratio to first order, computed here from the aero module).
        let q = hinge_torque_nm(&l, 5000.0, 500.0, target.to_radians());
        let estimate = -(q.abs() / (k * r_arm * r_arm)).to_degrees();
        let surf = m.surface_error_deg.unwrap() - m.steady_state_error_deg.unwrap();
        assert!(
            (surf - estimate).abs() <= 0.2 * estimate.abs(),
            "surface offset {surf} deg vs compliance estimate {estimate} deg at {target} deg"
        );
    }
    // At 13.5 deg the estimate is the paper's 0.13 deg.
    let q = hinge_torque_nm(&l, 5000.0, 500.0, 13.5f64.to_radians());
    assert!((q.abs() - 6370.0).abs() < 0.01 * 6370.0, "hinge torque {q}");
}

#[test]
fn sea_level_800_kmh_holds_within_005_deg() {
    let mut l = load(Some("corner-0km-800kmh")).unwrap();
    let r = run(&mut l);
    let e = evaluate(
        &r.trace.data,
        &l.scenario,
        &l.plant,
        &InterlockReport::default(),
    )
    .unwrap();
    let hold = e.setpoints.iter().find(|s| s.kind == "step").unwrap();
    assert!(hold.hold_error_max_deg.unwrap() <= 0.05, "{hold:?}");
    assert!(e.failures.is_empty(), "{:?}", e.failures);
}

#[test]
fn large_step_is_rate_limited_near_50_deg_s_without_wind_up() {
    let mut l = load(Some("paper-case")).unwrap();
    let r = run(&mut l);
    let d = &r.trace.data;
    let rate = d.column("elevator_rate_deg_s").unwrap();
    let t = d.column("t_s").unwrap();
    let peak = t
        .iter()
        .zip(rate)
        .filter(|(t, _)| **t > 0.2 && **t < 1.0)
        .map(|(_, r)| *r)
        .fold(0.0f64, f64::max);
    // PARAMETERS.md: 10000 rpm no load = about 50 deg/s; under the paper's load a little less.
    assert!(
        (40.0..=56.0).contains(&peak),
        "peak surface rate {peak} deg/s"
    );
    // The slew lasts: over 0.1 s above 90 % of the peak (saturated, not a spike).
    let dt = t[1] - t[0];
    let long = rate.iter().filter(|r| **r > 0.9 * peak).count() as f64 * dt;
    assert!(long > 0.1, "rate-limited for {long} s");
    let e = evaluate(d, &l.scenario, &l.plant, &InterlockReport::default()).unwrap();
    let step = e.setpoints.iter().find(|s| s.kind == "step").unwrap();
    assert!(
        step.step.overshoot_pct.unwrap() < 5.0,
        "no wind-up: {step:?}"
    );
}

#[test]
fn current_loop_matches_its_discrete_model_sample_by_sample() {
    let mut l = load(Some("paper-case")).unwrap();
    let r = run_in_process(&mut l, &opts(1)).unwrap();
    let d = &r.trace.data;
    assert_eq!(d.stride_rows(), 1, "full-rate copy");
    let iref = d.column("isq_ref_a").unwrap();
    let isq = d.column("isq_a").unwrap();
    let nominal = *r_ctrl_nominal(&l);
    let gains = control_proc::gains::design(
        &nominal,
        &control_proc::side::config_for(&nominal, &l.controller, &l.scenario).targets,
    )
    .unwrap();
    // From the step at 0.2 s (tick 2000) over 60 ticks (6 ms): isq_ref climbs in 1 kHz stairs.
    let k0 = 1995;
    let mut model = CurrentLoopModel::new_q(&nominal, &gains.current, isq[k0]);
    let (lo, hi) = iref[k0..k0 + 60]
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
    let step = hi - lo;
    assert!(
        step > 20.0,
        "the window holds a real current step ({step} A)"
    );
    let mut worst = 0.0f64;
    for k in k0..k0 + 60 {
        let predicted = model.step(iref[k]);
        worst = worst.max((predicted - isq[k]).abs());
    }
    eprintln!("current loop: worst deviation {worst:.3} A over a {step:.1} A step");
    assert!(
        worst <= 0.05 * step,
        "worst deviation {worst} A over a {step} A step"
    );
}

fn r_ctrl_nominal(l: &Loaded) -> Box<control_proc::NominalModel> {
    Box::new(control_proc::side::nominal_from_params(
        &l.controller,
        l.controller.integrator.tick_period_ns,
        l.controller.control.outer_loop_divider,
    ))
}

#[test]
fn trace_hash_is_deterministic_and_sensitive() {
    let mut a = load(Some("paper-case")).unwrap();
    let mut b = load(Some("paper-case")).unwrap();
    let ha = run_in_process(&mut a, &opts(10))
        .unwrap()
        .trace
        .trace_sha256;
    let hb = run_in_process(&mut b, &opts(1)).unwrap().trace.trace_sha256;
    assert_eq!(ha, hb, "same scenario twice, other decimation: same hash");
    let text = super::scenarios::BUILTINS[0].1.replace(
        "[expect]",
        "[params.plant.pump]\ninternal_leakage_m3_s_pa = 1.1e-12\n\n[expect]",
    );
    let mut c = from_bytes(text.as_bytes(), "changed").unwrap();
    let hc = run_in_process(&mut c, &opts(10))
        .unwrap()
        .trace
        .trace_sha256;
    assert_ne!(ha, hc, "a changed parameter changes the hash");
}
