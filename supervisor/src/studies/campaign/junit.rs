//! The JUnit XML of a campaign (`eha campaign run --junit`, `eha campaign merge --junit`), built from its
//! rows alone (so a merge writes the same file as the unsharded run, wall-clock times aside): one
//! testsuite named for the campaign (and the shard), one testcase per entry, in entry order.
//!
//! - name `<id> <fault> <magnitude> at <t> s` (`<id> none` without a fault), classname the fault kind;
//! - the entry's outcome, expectation, detecting layer and reason, detection latency in ticks and ms, error
//!   after the fault, trace hash and parameters as properties (a null field left out), and the same in one
//!   line of system-out;
//! - expectation `not_met`: a `<failure>` (type: the outcome) whose message says the outcome, the outcomes
//!   expected, and what was measured against which bound (`outcome missed, expected detected|tolerated:
//!   no trip, max error after fault 0.820 deg > bound 0.5 deg`);
//! - outcome `error` (the entry could not run): an `<error>` with its error text.
//!
//! An entry whose expectation is `met` passes, whatever its outcome (a known gap, `expect = ["missed"]`,
//! passes). Failures count the entries `--fail-on unexpected` names, errors the entries that exit 1 anyway.

use quick_junit::{NonSuccessKind, Property, Report, TestCase, TestCaseStatus, TestSuite};

use super::results::ShardInfo;
use super::run::Row;
use crate::outputs::fixed;

/// A testcase's name: `<id> <fault> <magnitude> at <t> s`, or `<id> none`.
pub fn case_name(r: &Row) -> String {
    let mut name = format!("{} {}", r.entry_id, r.fault);
    if let Some(m) = r.magnitude {
        name.push_str(&format!(" {m}"));
    }
    if let Some(t) = r.t_inject_s {
        name.push_str(&format!(" at {t} s"));
    }
    name
}

fn deg(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |x| format!("{} deg", fixed(x, 3)))
}

/// The first detection: `plant-watchdog by the plant layer at tick 6010, latency 9 ticks (0.9 ms)`.
fn detection(r: &Row) -> String {
    let latency = match (r.detection_latency_ticks, r.detection_latency_ms) {
        (Some(t), Some(ms)) => format!(", latency {t} ticks ({ms} ms)"),
        (Some(t), None) => format!(", latency {t} ticks"),
        _ => String::new(),
    };
    format!(
        "{} by the {} layer at tick {}{latency}",
        r.reason.as_deref().unwrap_or("unknown"),
        r.layer.as_deref().unwrap_or("unknown"),
        r.trip_tick.map_or("-".to_string(), |k| k.to_string())
    )
}

/// What was measured against which bound, for the message of an entry whose expectation is not met.
fn measured_against_bound(r: &Row, tolerated: f64) -> String {
    match r.outcome.as_str() {
        "missed" => match r.max_error_after_fault_deg {
            Some(e) => format!(
                "no trip, max error after fault {} deg > bound {tolerated} deg",
                fixed(e, 3)
            ),
            None => format!("no trip, no sample after the fault (bound {tolerated} deg)"),
        },
        "tolerated" => format!(
            "no trip, max error after fault {} <= bound {tolerated} deg",
            deg(r.max_error_after_fault_deg)
        ),
        "detected" => format!("tripped: {}", detection(r)),
        "false_trip" => match r.t_inject_s {
            Some(t) => format!("tripped before the fault at {t} s: {}", detection(r)),
            None => format!("tripped with no fault injected: {}", detection(r)),
        },
        "failed" => format!(
            "no trip, but the base scenario's own checks failed (max hold error {})",
            deg(r.max_hold_error_deg)
        ),
        _ => "no trip, the base scenario's own checks passed".to_string(),
    }
}

/// The failure message of an entry whose expectation is `not_met`.
pub fn not_met_message(r: &Row, tolerated: f64) -> String {
    format!(
        "outcome {}, expected {}: {}",
        r.outcome,
        r.expected_outcomes,
        measured_against_bound(r, tolerated)
    )
}

/// One line of what happened, for system-out.
fn account(r: &Row) -> String {
    let mut s = format!(
        "outcome {} (expected {}: {})",
        r.outcome, r.expected_outcomes, r.expectation
    );
    if r.trip_tick.is_some() {
        s.push_str(&format!("; detected: {}", detection(r)));
    }
    if r.max_error_after_fault_deg.is_some() {
        s.push_str(&format!(
            "; max error after fault {}",
            deg(r.max_error_after_fault_deg)
        ));
    }
    s.push_str(&format!("; trips {}\n", r.trips));
    s
}

/// The entry's fields as properties; a null field (no trip: no layer, no latency) is left out.
fn properties(r: &Row) -> Vec<Property> {
    let text = |v: Option<&str>| v.map(str::to_string);
    let num = |v: Option<f64>| v.map(|x| x.to_string());
    let count = |v: Option<u64>| v.map(|x| x.to_string());
    let fields = [
        ("outcome", Some(r.outcome.clone())),
        ("expected_outcomes", Some(r.expected_outcomes.clone())),
        ("expectation", Some(r.expectation.clone())),
        ("layer", text(r.layer.as_deref())),
        ("reason", text(r.reason.as_deref())),
        ("fault_tick", count(r.fault_tick)),
        ("trip_tick", count(r.trip_tick)),
        ("detection_latency_ticks", count(r.detection_latency_ticks)),
        ("detection_latency_ms", num(r.detection_latency_ms)),
        (
            "max_error_after_fault_deg",
            num(r.max_error_after_fault_deg),
        ),
        ("seed", Some(r.seed.to_string())),
        (
            "trace_blake3",
            (!r.trace_blake3.is_empty()).then(|| r.trace_blake3.clone()),
        ),
        (
            "run_dir",
            (!r.run_dir.is_empty()).then(|| r.run_dir.clone()),
        ),
    ];
    let mut p: Vec<Property> = fields
        .into_iter()
        .filter_map(|(k, v)| v.map(|v| Property::new(k, v)))
        .collect();
    p.extend(
        r.params
            .iter()
            .map(|(k, v)| Property::new(format!("param.{k}"), v.to_string())),
    );
    p
}

fn entry_case(r: &Row, tolerated: f64) -> TestCase {
    let status = if r.outcome == "error" {
        let mut s = TestCaseStatus::non_success(NonSuccessKind::Error);
        s.set_message(r.error.as_str()).set_type("error");
        s
    } else if r.expectation == "not_met" {
        let mut s = TestCaseStatus::non_success(NonSuccessKind::Failure);
        s.set_message(not_met_message(r, tolerated))
            .set_type(r.outcome.as_str());
        s
    } else {
        TestCaseStatus::success()
    };
    let mut t = TestCase::new(case_name(r), status);
    t.set_classname(r.fault.as_str())
        .set_time(std::time::Duration::from_secs_f64(r.wall_s.max(0.0)))
        .add_properties(properties(r))
        .set_system_out(account(r));
    t
}

/// The JUnit XML of a campaign's `rows` (of `info`), written to `dir` in `wall_s`.
pub fn campaign_junit(
    info: &ShardInfo,
    rows: &[Row],
    dir: &std::path::Path,
    wall_s: f64,
) -> Report {
    let name = match info.shard {
        Some([i, n]) => format!("{} (shard {i}/{n})", info.campaign),
        None => info.campaign.clone(),
    };
    let mut suite = TestSuite::new(name);
    suite.add_properties([
        Property::new("campaign", info.campaign.as_str()),
        Property::new("description", info.description.as_str()),
        Property::new("mode", info.mode.as_str()),
        Property::new("campaign_sha256", info.campaign_sha256.as_str()),
        Property::new("entries_total", info.entries_total.to_string()),
        Property::new("seed", info.seed.to_string()),
        Property::new(
            "tolerated_error_max_deg",
            info.tolerated_error_max_deg.to_string(),
        ),
        Property::new("revision", info.revision.as_str()),
        Property::new("dir", dir.display().to_string()),
    ]);
    if let Some([i, n]) = info.shard {
        suite.add_property(Property::new("shard", format!("{i}/{n}")));
    }
    suite.add_test_cases(
        rows.iter()
            .map(|r| entry_case(r, info.tolerated_error_max_deg)),
    );
    let time = std::time::Duration::from_secs_f64(wall_s.max(0.0));
    suite.set_time(time);
    let mut report = Report::new("eha campaign");
    report.set_time(time).add_test_suite(suite);
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(id: usize, fault: &str, outcome: &str, expectation: &str) -> Row {
        Row {
            magnitude: (fault != "none").then_some(2.0),
            t_inject_s: (fault != "none").then_some(0.6),
            params: vec![("flight.airspeed_kmh".into(), 512.5)],
            trace_blake3: "h".into(),
            wall_s: 0.5,
            ..Row::for_tests(id, fault, outcome, expectation)
        }
    }

    fn info() -> ShardInfo {
        ShardInfo {
            campaign: "cat".into(),
            description: "d".into(),
            campaign_sha256: "s".into(),
            mode: "in-process".into(),
            seed: 1,
            tolerated_error_max_deg: 0.5,
            entries_total: 4,
            shard: None,
            entry_ids: vec![0, 1, 2, 3],
            param_paths: vec!["flight.airspeed_kmh".into()],
            revision: "r".into(),
        }
    }

    fn message(t: &TestCase) -> Option<(NonSuccessKind, String, String)> {
        match &t.status {
            TestCaseStatus::NonSuccess {
                kind, message, ty, ..
            } => Some((
                *kind,
                message.as_ref()?.as_str().to_string(),
                ty.as_ref()?.as_str().to_string(),
            )),
            _ => None,
        }
    }

    #[test]
    fn one_testcase_per_entry_failures_for_not_met_errors_for_error() {
        let mut detected = row(0, "controller_kill", "detected", "met");
        detected.layer = Some("plant".into());
        detected.reason = Some("plant-watchdog".into());
        detected.trip_tick = Some(6010);
        detected.detection_latency_ticks = Some(9);
        detected.detection_latency_ms = Some(0.9);
        let mut missed = row(1, "pump_leakage_growth", "missed", "not_met");
        missed.max_error_after_fault_deg = Some(0.82);
        let mut error = row(2, "gust", "error", "unknown");
        error.error = "plant diverged at tick 7 (p1_pa)".into();
        let nominal = row(3, "none", "nominal", "met");
        let rows = [detected, missed, error, nominal];
        let j = campaign_junit(&info(), &rows, std::path::Path::new("runs/c"), 2.0);
        assert_eq!((j.tests, j.failures, j.errors), (4, 1, 1));
        let s = &j.test_suites[0];
        assert_eq!(s.name.as_str(), "cat");
        let names: Vec<&str> = s.test_cases.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "0 controller_kill 2 at 0.6 s",
                "1 pump_leakage_growth 2 at 0.6 s",
                "2 gust 2 at 0.6 s",
                "3 none"
            ]
        );
        assert_eq!(
            s.test_cases[1].classname.as_ref().unwrap().as_str(),
            "pump_leakage_growth"
        );
        assert_eq!(message(&s.test_cases[0]), None);
        assert_eq!(
            message(&s.test_cases[1]).unwrap(),
            (
                NonSuccessKind::Failure,
                "outcome missed, expected detected|tolerated: no trip, max error after fault 0.820 deg > bound 0.5 deg"
                    .to_string(),
                "missed".to_string()
            )
        );
        assert_eq!(
            message(&s.test_cases[2]).unwrap(),
            (
                NonSuccessKind::Error,
                "plant diverged at tick 7 (p1_pa)".to_string(),
                "error".to_string()
            )
        );
        let xml = j.to_string().unwrap();
        assert!(
            xml.contains("latency 9 ticks (0.9 ms)"),
            "the detection is in system-out: {xml}"
        );
        assert!(xml.contains("name=\"param.flight.airspeed_kmh\" value=\"512.5\""));
    }

    #[test]
    fn a_not_met_message_says_what_was_measured_against_which_bound() {
        let mut r = row(0, "gust", "tolerated", "not_met");
        r.expected_outcomes = "detected".into();
        r.max_error_after_fault_deg = Some(0.1);
        assert_eq!(
            not_met_message(&r, 0.5),
            "outcome tolerated, expected detected: no trip, max error after fault 0.100 deg <= bound 0.5 deg"
        );
        let mut r = row(0, "gust", "false_trip", "not_met");
        r.layer = Some("controller".into());
        r.reason = Some("overcurrent".into());
        r.trip_tick = Some(12);
        assert_eq!(
            not_met_message(&r, 0.5),
            "outcome false_trip, expected detected|tolerated: tripped before the fault at 0.6 s: \
             overcurrent by the controller layer at tick 12"
        );
        let mut i = info();
        i.shard = Some([2, 3]);
        let j = campaign_junit(&i, &[], std::path::Path::new("d"), 0.0);
        assert_eq!(j.test_suites[0].name.as_str(), "cat (shard 2/3)");
    }
}
