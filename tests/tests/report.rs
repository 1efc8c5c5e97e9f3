//! What a run reports, on the release binaries: a diverged plant is a failed run with its reason and null
//! metrics, in process and in lockstep alike; a run without a declared bound is `ran`, not `pass`; the
//! checks and the injected faults are in report.json and in the summary, without Rust `Debug` formatting.

use std::path::Path;

use serde_json::Value;
use tests::{Finished, TempDir};

/// `eha ARGS --out OUT` (the summary on stdout), with the report it wrote.
fn run(args: &[&str], out: &Path) -> (Finished, Value) {
    tests::run_with_report(args, out)
}

/// A scenario file in `dir`: a short step with `extra` appended.
fn scenario(dir: &Path, name: &str, extra: &str) -> String {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!(
            "name = \"{name}\"\nduration_s = 0.3\n\n[flight]\naltitude_m = 5000.0\nairspeed_kmh = 500.0\n\n\
             [setpoint]\ninitial_deg = 4.0\nsegments = [{{ kind = \"step\", t_s = 0.05, target_deg = 8.0 }}]\n\n{extra}"
        ),
    )
    .unwrap();
    path.display().to_string()
}

/// A plant that diverges with valid parameters: the user's stiff case (`bulk_modulus_pa = 1e11`) is now
/// refused by the parameter ranges of the default step, but the ranges hold for that step only; one RK4
/// step per 250 us tick, at the top of the bulk modulus range, is not stable (non-finite near tick 190).
const STIFF: &str = "[timing]\nperiod = \"250us\"\n\n[params.plant.integrator]\nsubsteps_per_tick = 1\n\n\
                     [params.plant.hydraulic]\nbulk_modulus_pa = 1.5e9\n\n[expect]\nsettling_time_max_s = 0.2\n";

/// No measured value of a diverged run is a number (0.0 least of all).
fn assert_metrics_null(rep: &Value) {
    for sp in rep["setpoints"].as_array().unwrap() {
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
            "chirp",
        ] {
            assert!(sp[key].is_null(), "{key}: {sp}");
        }
    }
}

#[test]
fn a_diverging_plant_fails_with_its_reason_in_process_and_in_lockstep() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-diverge").unwrap();
    let file = scenario(base.path(), "stiff", STIFF);
    let (sim, rs) = run(&["sim", &file], &base.path().join("sim"));
    assert_eq!(sim.status.code(), Some(1), "{}", sim.stdout);
    assert_eq!(rs["result"], "fail");
    let tick = rs["divergence"]["tick"].as_u64().expect("divergence.tick");
    let signal = rs["divergence"]["signal"].as_str().unwrap().to_string();
    assert_ne!(signal, "unknown");
    let reason = format!("plant diverged at tick {tick} ({signal})");
    assert_eq!(rs["failures"][0], reason.as_str(), "{}", rs["failures"]);
    assert!(sim.stdout.contains(&reason), "{}", sim.stdout);
    assert!(sim.stdout.contains("PLANT DIVERGED"), "{}", sim.stdout);
    assert!(!sim.stdout.contains("every expectation met"));
    assert_metrics_null(&rs);
    assert_eq!(
        rs["checks"].as_array().unwrap().len(),
        0,
        "nothing evaluated"
    );
    // The plant layer latched its own trip with the distinct reason, at the divergence tick.
    let events = rs["interlock"]["events"].as_array().unwrap();
    let own = events
        .iter()
        .find(|e| e["reason"] == "plant-diverged")
        .unwrap_or_else(|| panic!("{events:?}"));
    assert_eq!(own["layer"], "plant");
    assert_eq!(own["trip_tick"].as_u64(), Some(tick));
    assert!(
        events.iter().all(|e| e["attribution"] == "plant_diverged"),
        "{events:?}"
    );

    // Lockstep: two processes, the same physics, bit for bit, and the same reason.
    let (ls, rl) = run(
        &["run", &file, "--mode", "lockstep"],
        &base.path().join("lockstep"),
    );
    assert_eq!(ls.status.code(), Some(1), "{}\n{}", ls.stdout, ls.stderr);
    assert_eq!(rl["mode"], "lockstep");
    assert_eq!(rl["result"], "fail");
    assert_eq!(rl["failures"][0], reason.as_str(), "{}", rl["failures"]);
    assert_eq!(rl["divergence"], rs["divergence"]);
    assert_eq!(rl["trace_blake3"], rs["trace_blake3"], "contract 1");
    assert_metrics_null(&rl);
    // Both processes ran to the end: the physics stopped, the run did not.
    assert_eq!(rl["ticks"], rs["ticks"]);
    assert_eq!(
        rl["timing"]["merge"]["rows"], rl["ticks"],
        "{}",
        rl["timing"]
    );
    assert!(ls.stdout.contains(&reason), "{}", ls.stdout);
}

#[test]
fn a_run_without_a_declared_bound_is_ran_not_pass() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-ran").unwrap();
    // The user's second case: a soft fluid, no bound: the surface ends short and nothing says it passed
    // (1e6 Pa is now below the range; its lowest end, 1e8 Pa, is soft enough to show it).
    let file = scenario(
        base.path(),
        "soft",
        "[params.plant.hydraulic]\nbulk_modulus_pa = 1e8\n",
    );
    let (r, rep) = run(&["sim", &file], &base.path().join("run"));
    assert_eq!(r.status.code(), Some(0), "{}", r.stdout);
    assert_eq!(rep["result"], "ran");
    assert!(rep["divergence"].is_null());
    assert!(
        r.stdout.contains("result: ran (no bound declared"),
        "{}",
        r.stdout
    );
    assert!(!r.stdout.contains("every expectation met"));
    assert!(!r.stdout.contains("result: pass"));
    // What was evaluated is listed: the default no-trip rule, which is not a declared bound.
    let checks = rep["checks"].as_array().unwrap();
    assert_eq!(checks.len(), 1, "{checks:?}");
    assert_eq!(checks[0]["name"], "interlock");
    assert_eq!(checks[0]["result"], "pass");
    assert_eq!(checks[0]["declared"], false);
    assert!(r.stdout.contains("checks:"), "{}", r.stdout);
}

#[test]
fn checks_are_a_table_of_measured_values_and_bounds() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-checks").unwrap();
    let file = scenario(
        base.path(),
        "bounds",
        "[expect]\nsteady_state_error_max_deg = 0.05\nsettling_time_max_s = 0.01\novershoot_max_pct = 50.0\n",
    );
    let (r, rep) = run(&["sim", &file], &base.path().join("run"));
    assert_eq!(r.status.code(), Some(1), "{}", r.stdout);
    assert_eq!(rep["result"], "fail");
    let checks = rep["checks"].as_array().unwrap();
    let find = |name: &str| {
        checks
            .iter()
            .filter(|c| c["name"] == name)
            .collect::<Vec<_>>()
    };
    // The trim and the step: steady-state error each; the step alone: settling and overshoot.
    assert_eq!(find("steady_state_error").len(), 2, "{checks:?}");
    let settle = find("settling_time");
    assert_eq!(settle.len(), 1);
    let s = settle[0];
    assert_eq!(s["result"], "fail", "{s}");
    assert_eq!(s["bound"], 0.01);
    assert_eq!(s["unit"], "s");
    assert_eq!(s["condition"], "<= 0.01 s");
    assert!(s["measured"].as_f64().unwrap() > 0.01, "{s}");
    let o = find("overshoot")[0];
    assert_eq!(o["result"], "pass");
    assert_eq!(find("interlock")[0]["result"], "pass");
    // The summary: one row per check with its measured value, bound and result; the failure line names
    // the check, the value and the bound.
    assert!(r.stdout.contains("checks:"), "{}", r.stdout);
    let rows: Vec<&str> = r
        .stdout
        .lines()
        .filter(|l| l.trim_start().starts_with("settling_time "))
        .collect();
    assert_eq!(rows.len(), 1, "{}", r.stdout);
    assert!(
        rows[0].contains("<= 0.01 s") && rows[0].trim_end().ends_with("FAIL"),
        "{}",
        rows[0]
    );
    let f = rep["failures"][0].as_str().unwrap();
    assert!(
        f.starts_with("set point 1 (step to 8 deg at 0.05 s): settling time ")
            && f.ends_with("s, expected <= 0.01 s"),
        "{f}"
    );
    for text in [r.stdout.as_str(), f] {
        assert!(!text.contains("Some(") && !text.contains("None"), "{text}");
    }
}

#[test]
fn injected_faults_are_reported_with_the_tick_they_took_effect() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-faults-report").unwrap();
    let file = scenario(
        base.path(),
        "leak",
        "[[faults]]\nt_s = 0.1\nkind = \"pump_leakage_growth\"\nmagnitude = 5.0\n\n\
         [[faults]]\nt_s = 0.2\nkind = \"sample_loss\"\nmagnitude = 1.0\n\n\
         [expect]\ninterlock = \"any\"\ntolerated_error_max_deg = 5.0\n",
    );
    for mode in ["sim", "lockstep"] {
        let args: Vec<&str> = match mode {
            "sim" => vec!["sim", &file],
            _ => vec!["run", &file, "--mode", "lockstep"],
        };
        let (r, rep) = run(&args, &base.path().join(mode));
        assert_eq!(r.status.code(), Some(0), "{mode}: {}", r.stdout);
        let faults = rep["faults"].as_array().unwrap();
        assert_eq!(faults.len(), 2, "{mode}: {faults:?}");
        let leak = &faults[0];
        assert_eq!(leak["kind"], "pump_leakage_growth");
        assert_eq!(leak["class"], "plant");
        assert_eq!(leak["t_s"], 0.1);
        assert_eq!(leak["magnitude"], 5.0);
        assert_eq!(leak["scheduled_tick"], 1000);
        assert_eq!(leak["effective_tick"], 1000, "{mode}: {leak}");
        assert!(leak["max_error_after_deg"].as_f64().is_some(), "{leak}");
        let loss = &faults[1];
        assert_eq!(loss["class"], "process");
        assert_eq!(loss["effective_tick"], 2000, "{mode}: {loss}");
        // The post-fault error is a check of its own (passing here), not only a failure line.
        let tol = rep["checks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == "error_after_fault")
            .cloned()
            .unwrap_or_else(|| panic!("{mode}: {}", rep["checks"]));
        assert_eq!(tol["result"], "pass");
        assert_eq!(rep["result"], "pass");
        assert!(
            r.stdout.contains("faults: 2 injected faults"),
            "{}",
            r.stdout
        );
        assert!(
            r.stdout.contains("pump_leakage_growth (plant) at 0.1 s (tick 1000), magnitude 5: took effect at tick 1000"),
            "{}",
            r.stdout
        );
    }
}

#[test]
fn a_diverging_plant_fails_with_its_reason_in_real_time() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-diverge-rt").unwrap();
    let file = scenario(base.path(), "stiff", STIFF);
    let dir = base.path().join("rt");
    let (r, rep) = run(&["run", &file], &dir);
    assert_eq!(r.status.code(), Some(1), "{}\n{}", r.stdout, r.stderr);
    assert_eq!(rep["mode"], "realtime");
    assert_eq!(rep["result"], "fail");
    // Commands may come late in real time, so the trajectory (and the tick) may differ from the logical
    // runs'; the reason's form, the plant's own trip and the null metrics may not.
    let tick = rep["divergence"]["tick"].as_u64().expect("divergence.tick");
    let signal = rep["divergence"]["signal"].as_str().unwrap();
    assert_ne!(signal, "unknown", "the plant's status named it");
    let reason = format!("plant diverged at tick {tick} ({signal})");
    assert!(
        rep["failures"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f == reason.as_str()),
        "{}",
        rep["failures"]
    );
    assert_metrics_null(&rep);
    let events = rep["interlock"]["events"].as_array().unwrap();
    assert!(
        events
            .iter()
            .any(|e| e["layer"] == "plant" && e["reason"] == "plant-diverged"),
        "{events:?}"
    );
    // The check allocates nothing in the plant's loop, diverged or not.
    let allocs: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("plant.allocs.json")).unwrap())
            .unwrap();
    assert_eq!(allocs["loop_allocs"], 0, "{allocs}");
}
