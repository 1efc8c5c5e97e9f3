//! Runs at 20 kHz and 50 kHz in process (`--rate`): the paper case meets its tolerances with the outer
//! loops kept at 1 kHz, every built-in fault scenario meets its expectation at 20 kHz, and a threshold
//! counted in ticks trips after the same time at 10, 20 and 50 kHz (within a tick).

use super::scenarios::{load_at, Loaded};
use super::sim::{resolve_timing, run_in_process, SimOptions};
use super::sim_cmd::build_report;

fn opts() -> SimOptions {
    SimOptions {
        decimate: 10,
        records: false,
        out_dir: None,
        progress: crate::outputs::progress::Shown::Quiet,
        threaded_recorder: true,
        monitors_off: false,
    }
}

fn at(name: &str, period_ns: u64) -> Loaded {
    load_at(Some(name), Some(period_ns)).unwrap()
}

#[test]
fn the_outer_loops_keep_1_khz_and_the_flag_wins_over_the_scenario() {
    for (period, divider) in [(100_000, 10), (50_000, 20), (20_000, 50)] {
        let mut l = at("paper-case", period);
        let t = resolve_timing(&mut l).unwrap();
        assert_eq!((t.period_ns, t.outer_loop_divider), (period, divider));
        assert_eq!(
            (t.period_from, t.divider_from),
            (
                "cli",
                if period == 100_000 {
                    "parameters"
                } else {
                    "scaled"
                }
            )
        );
    }
    // A base period that does not divide the outer loops' 1 ms is refused, naming the fix.
    let e = load_at(Some("paper-case"), Some(300_000))
        .unwrap_err()
        .to_string();
    assert!(e.contains("timing.outer_loop_divider"), "{e}");
}

#[test]
fn the_paper_case_meets_its_tolerances_at_20_and_50_khz() {
    for period in [50_000, 20_000] {
        let mut l = at("paper-case", period);
        let r = run_in_process(&mut l, &opts()).unwrap();
        let rep = build_report(&l, &r, "in-process").unwrap();
        assert_eq!(rep.result, "pass", "{period} ns: {:?}", rep.failures);
    }
}

#[test]
fn every_built_in_fault_scenario_meets_its_expectation_at_20_khz() {
    let mut failed = Vec::new();
    for c in super::fault_scenarios::CASES {
        let name = super::fault_scenarios::name_of(c.kind);
        let mut l = at(&name, 50_000);
        let r = run_in_process(&mut l, &opts()).unwrap();
        let rep = build_report(&l, &r, "in-process").unwrap();
        if rep.result != "pass" {
            failed.push(format!("{name}: {:?}", rep.failures));
        }
    }
    assert!(failed.is_empty(), "{failed:#?}");
}

#[test]
fn a_fault_is_detected_after_the_same_time_at_10_20_and_50_khz() {
    // The plant's watchdog (controller killed) and the controller's stale-sample monitor (plant killed):
    // both thresholds are counted in ticks, stated at 10 kHz.
    for (name, layer) in [
        ("fault-controller-kill", "plant"),
        ("fault-plant-kill", "controller"),
    ] {
        let mut latency_ns = Vec::new();
        for period in [100_000u64, 50_000, 20_000] {
            let mut l = at(name, period);
            let r = run_in_process(&mut l, &opts()).unwrap();
            let e = r
                .events
                .iter()
                .find(|e| e.layer == layer)
                .unwrap_or_else(|| {
                    panic!("{name} at {period} ns: no {layer} trip: {:?}", r.events)
                });
            let ticks = e.detection_latency_ticks.unwrap();
            latency_ns.push((period, ticks * period));
        }
        let (p0, t0) = latency_ns[0];
        for &(p, t) in &latency_ns[1..] {
            assert!(t0.abs_diff(t) <= p0.max(p), "{name}: {latency_ns:?}");
        }
    }
}
