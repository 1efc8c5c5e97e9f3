//! `eha sim` against independent numbers: the paper's case tolerances, the compliance estimate, the rate
//! limit, the current loop against its discrete model, the determinism of the trace hash, and what
//! `--monitors-off` changes (nothing in a run that trips nothing; every layer's trip otherwise).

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
        progress: crate::outputs::progress::Shown::Quiet,
        threaded_recorder: true,
        monitors_off: false,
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
        None,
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
        // the target comes from the paper's case (docs/PARAMETERS.md: 6.37 kN m at 13.5 deg; at 8 deg the law of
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
        None,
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
    // docs/PARAMETERS.md: 10000 rpm no load = about 50 deg/s; under the paper's load a little less.
    assert!(
        (40.0..=56.0).contains(&peak),
        "peak surface rate {peak} deg/s"
    );
    // The slew lasts: over 0.1 s above 90 % of the peak (saturated, not a spike).
    let dt = t[1] - t[0];
    let long = rate.iter().filter(|r| **r > 0.9 * peak).count() as f64 * dt;
    assert!(long > 0.1, "rate-limited for {long} s");
    let e = evaluate(d, &l.scenario, &l.plant, &InterlockReport::default(), None).unwrap();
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
        .trace_blake3;
    let hb = run_in_process(&mut b, &opts(1)).unwrap().trace.trace_blake3;
    assert_eq!(ha, hb, "same scenario twice, other decimation: same hash");
    let text = super::scenarios::BUILTINS[0].1.replace(
        "[expect]",
        "[params.plant.pump]\ninternal_leakage_m3_s_pa = 1.1e-12\n\n[expect]",
    );
    let mut c = from_bytes(text.as_bytes(), "changed").unwrap();
    let hc = run_in_process(&mut c, &opts(10))
        .unwrap()
        .trace
        .trace_blake3;
    assert_ne!(ha, hc, "a changed parameter changes the hash");
}

/// A short scenario with `extra` appended (parameter overrides, an `[expect]` table, faults).
fn short(extra: &str) -> Loaded {
    short_for(0.05, extra)
}

/// A plant that diverges with valid parameters (the ranges hold for the default step only): one RK4 step
/// per 250 us tick at the top of the bulk modulus range goes non-finite near tick 190 (0.048 s).
const DIVERGING: &str =
    "[timing]\nperiod = \"250us\"\n\n[params.plant.integrator]\nsubsteps_per_tick = 1\n\n\
                         [params.plant.hydraulic]\nbulk_modulus_pa = 1.5e9\n";

/// `short`, `duration_s` long.
fn short_for(duration_s: f64, extra: &str) -> Loaded {
    let text = format!(
        "name = \"short\"\nduration_s = {duration_s}\n\n[setpoint]\ninitial_deg = 4.0\nsegments = [{{ kind = \"step\", t_s = 0.01, target_deg = 5.0 }}]\n\n{extra}"
    );
    from_bytes(text.as_bytes(), "short.toml").unwrap()
}

#[test]
fn a_diverging_plant_stops_goes_safe_and_fails_with_the_signal() {
    let mut l = short_for(0.1, DIVERGING);
    let r = run_in_process(&mut l, &opts(1)).unwrap();
    let dv = r.divergence.clone().expect("the plant diverged");
    assert!(dv.tick < 400, "non-finite within 0.1 s: {dv:?}");
    assert!(
        plant_proc::ContinuousState::NAMES.contains(&dv.signal.as_str()),
        "{dv:?}"
    );
    // The plant layer latched its own trip, reason plant-diverged, at the divergence tick, first.
    let first = r.events.iter().find(|e| e.layer == "plant").unwrap();
    assert_eq!(first.reason, "plant-diverged");
    assert_eq!(first.trip_tick, dv.tick);
    assert_eq!(first.fault_tick, Some(dv.tick));
    assert_eq!(first.attribution, "plant_diverged");
    // Every later trip is the divergence's too.
    assert!(
        r.events.iter().all(|e| e.attribution == "plant_diverged"),
        "{:?}",
        r.events
    );
    // Safe from the divergence to the end, and the physics stopped: the state no longer moves.
    let d = &r.trace.data;
    let safe = d.column("safe_state").unwrap();
    let k = dv.tick as usize;
    assert!(safe[k..].iter().all(|&v| v == 1.0));
    assert!(safe[..k].iter().all(|&v| v == 0.0));
    let drive = d.column("drive_enabled").unwrap();
    assert!(drive[k..].iter().all(|&v| v == 0.0));
    let x = d.column("x_rod_m").unwrap();
    assert!(x[k..]
        .windows(2)
        .all(|w| w[0].to_bits() == w[1].to_bits() || (w[0].is_nan() && w[1].is_nan())));
    let trips = d.column("plant_trip_now").unwrap();
    let code = f64::from(rt_core::contract::payloads::InterlockReason::PlantDiverged.as_u32());
    assert_eq!(trips[k], code);
    // The report: fail, the reason, every metric null, no check.
    let rep = super::sim_cmd::build_report(&l, &r, "in-process").unwrap();
    assert_eq!(rep.result, "fail");
    assert_eq!(
        rep.failures,
        vec![format!(
            "plant diverged at tick {} ({})",
            dv.tick, dv.signal
        )]
    );
    assert!(rep.checks.is_empty());
    let v = serde_json::to_value(&rep.setpoints).unwrap();
    for sp in v.as_array().unwrap() {
        for key in [
            "final_deg",
            "steady_state_error_deg",
            "rise_time_s",
            "settling_time_s",
            "overshoot_pct",
            "surface_error_deg",
            "hold_error_max_deg",
            "surface_error_estimate_deg",
            "tracking",
        ] {
            assert!(sp[key].is_null(), "{key} of a diverged run: {sp}");
        }
    }
}

#[test]
fn a_finite_run_takes_the_same_path_with_the_check() {
    // The check reads the state only: a run that never diverges is the golden one (tests/golden holds the
    // hashes of the built-in scenarios; here: the plant side reports nothing).
    let mut l = short("");
    let r = run_in_process(&mut l, &opts(1)).unwrap();
    assert!(r.divergence.is_none());
    assert!(r.events.is_empty(), "{:?}", r.events);
}

#[test]
fn without_a_declared_bound_the_result_is_ran_and_the_checks_say_what_was_checked() {
    // Nothing declared: only the default no-trip rule is evaluated; the result is `ran`, not `pass`.
    let mut l = short("");
    let r = run_in_process(&mut l, &opts(10)).unwrap();
    let rep = super::sim_cmd::build_report(&l, &r, "in-process").unwrap();
    assert_eq!(rep.result, "ran");
    assert!(rep.failures.is_empty());
    assert_eq!(rep.checks.len(), 1);
    let c = &rep.checks[0];
    assert_eq!((c.name, c.declared, c.pass), ("interlock", false, true));
    assert_eq!(super::sim_cmd::exit_code(rep.result), 0);

    // A bound that passes and one that fails: each is a row with its measured value and bound.
    let mut l = short("[expect]\nsteady_state_error_max_deg = 10.0\nsettling_time_max_s = 1e-6\n");
    let r = run_in_process(&mut l, &opts(10)).unwrap();
    let rep = super::sim_cmd::build_report(&l, &r, "in-process").unwrap();
    assert_eq!(rep.result, "fail");
    let v = serde_json::to_value(&rep.checks).unwrap();
    let rows = v.as_array().unwrap();
    let sse: Vec<_> = rows
        .iter()
        .filter(|c| c["name"] == "steady_state_error")
        .collect();
    assert_eq!(sse.len(), 2, "trim and step: {v}");
    for c in &sse {
        assert_eq!(c["result"], "pass");
        assert_eq!(c["bound"], 10.0);
        assert!(c["measured"].as_f64().unwrap().abs() <= 10.0);
        assert_eq!(c["unit"], "deg");
    }
    let settle = rows
        .iter()
        .find(|c| c["name"] == "settling_time")
        .expect("the step's settling time");
    assert_eq!(settle["result"], "fail");
    assert_eq!(settle["condition"], "<= 0.000001 s");
    assert!(settle["at"]
        .as_str()
        .unwrap()
        .starts_with("set point 1 (step to 5 deg"));
    assert_eq!(rep.failures.len(), 1, "{:?}", rep.failures);
    let f = &rep.failures[0];
    assert!(
        f.starts_with("set point 1 (step to 5 deg at 0.01 s): settling time "),
        "{f}"
    );
    assert!(!f.contains("Some(") && !f.contains("None"), "no Debug: {f}");

    // Every declared bound met: pass.
    let mut l = short("[expect]\nsteady_state_error_max_deg = 10.0\n");
    let r = run_in_process(&mut l, &opts(10)).unwrap();
    let rep = super::sim_cmd::build_report(&l, &r, "in-process").unwrap();
    assert_eq!(rep.result, "pass", "{:?}", rep.failures);
}

#[test]
fn the_report_lists_each_injected_fault_with_the_tick_it_took_effect() {
    let mut l = short(
        "[[faults]]\nt_s = 0.02\nkind = \"pump_leakage_growth\"\nmagnitude = 5.0\n\n[[faults]]\nt_s = 0.03\nkind = \"sample_loss\"\nmagnitude = 1.0\n\n[expect]\ninterlock = \"any\"\n",
    );
    let r = run_in_process(&mut l, &opts(10)).unwrap();
    let rep = super::sim_cmd::build_report(&l, &r, "in-process").unwrap();
    assert_eq!(rep.faults.len(), 2);
    let leak = &rep.faults[0];
    assert_eq!(
        (leak.kind.as_str(), leak.class, leak.scheduled_tick),
        ("pump_leakage_growth", "plant", 200)
    );
    assert_eq!(leak.effective_tick, Some(200));
    assert!(leak.max_error_after_deg.is_some_and(|e| e.is_finite()));
    let loss = &rep.faults[1];
    assert_eq!((loss.class, loss.effective_tick), ("process", Some(300)));
    // The trace agrees: the mask shows the plant fault from tick 200 on, not before.
    let mask = r.trace.data.column("plant_fault_mask").unwrap();
    let stride = r.trace.data.stride_rows() as usize;
    let k = |row: usize| row * stride;
    assert!((0..mask.len()).all(|i| (mask[i] != 0.0) == (k(i) >= 200)));
    // Nothing declared but `interlock = "any"`: nothing checked, the result says so.
    assert_eq!(rep.result, "ran");
    assert!(rep.checks.is_empty());
    // A fault scheduled after the plant diverged never took effect.
    let mut l = short_for(
        0.1,
        &format!("{DIVERGING}\n[[faults]]\nt_s = 0.09\nkind = \"pump_leakage_growth\"\nmagnitude = 5.0\n"),
    );
    let r = run_in_process(&mut l, &opts(10)).unwrap();
    let rep = super::sim_cmd::build_report(&l, &r, "in-process").unwrap();
    assert_eq!(rep.faults[0].effective_tick, None);
    assert_eq!(rep.faults[0].max_error_after_deg, None);
}

fn monitors_off(l: &mut Loaded) -> SimRun {
    let o = SimOptions {
        monitors_off: true,
        ..opts(10)
    };
    run_in_process(l, &o).unwrap()
}

#[test]
fn a_run_that_trips_nothing_is_its_monitors_off_run() {
    // What the campaigns' detectability relies on: a monitor that only reports changes no command.
    for name in ["paper-case", "fault-jack-seal-wear"] {
        let mut l = load(Some(name)).unwrap();
        let on = run(&mut l.clone());
        assert!(on.events.is_empty(), "{name}: {:?}", on.events);
        let off = monitors_off(&mut l);
        assert!(off.monitors_off && !on.monitors_off);
        assert_eq!(off.trace.trace_blake3, on.trace.trace_blake3, "{name}");
    }
}

#[test]
fn monitors_off_trips_no_layer_and_leaves_the_fault_undetected() {
    // Each detected on by a different layer: the controller's monitors, the plant's watchdog, the
    // plant's supervisor watch, the supervisor twin's overrun policy.
    for name in [
        "fault-position-sensor-bias",
        "fault-controller-kill",
        "fault-supervisor-kill",
        "fault-overrun-storm",
    ] {
        let mut l = load(Some(name)).unwrap();
        let on = run(&mut l.clone());
        assert!(!on.events.is_empty(), "{name}: detected with monitors on");
        let off = monitors_off(&mut l);
        assert!(off.events.is_empty(), "{name}: {:?}", off.events);
        assert_ne!(off.trace.trace_blake3, on.trace.trace_blake3, "{name}");
        // Until the fault both runs are the same.
        let t_fault = l.scenario.faults[0].t_s;
        let surf = |r: &SimRun| {
            let t = r.trace.data.column("t_s").unwrap().to_vec();
            let s = r.trace.data.column("elevator_angle_deg").unwrap().to_vec();
            t.into_iter()
                .zip(s)
                .take_while(|(t, _)| *t < t_fault)
                .map(|(_, s)| s)
                .collect::<Vec<f64>>()
        };
        assert_eq!(surf(&on), surf(&off), "{name}");
    }
}
