//! The JUnit XML of one run (`eha sim --junit`, `eha run --junit`): one testsuite named for the scenario
//! and the mode, one testcase per check of its report (the criteria of report.json `checks`, in order), a
//! failed check a `<failure>` whose message is its failure line (what was measured, where, and the bound).
//!
//! Two testcases stand for what is not a check:
//! - `run`: the run itself failed (the plant diverged, the records are incomplete, a process hung, the run
//!   was interrupted); an `<error>` whose message is those failure lines. Present only then.
//! - `ran`: nothing was checked (no check at all, and the run did not fail); it passes. Present only then.
//!
//! So the testcases are the report's checks, plus one of these at most, and the suite fails exactly when
//! the report's `result` is `fail`. The suite's properties name the run: scenario, mode, result, trace hash,
//! run directory, seed, revision, the interlock's first trip.

use std::path::Path;

use quick_junit::{NonSuccessKind, Property, Report, TestCase, TestCaseStatus, TestSuite};

use super::sim_cmd::RunReport;
use crate::outputs::report::Check;

/// The name of the testcase that stands for a failure of the run itself.
pub const RUN_CASE: &str = "run";
/// The name of the testcase of a run that checked nothing.
pub const RAN_CASE: &str = "ran";

/// A testcase's name: the check's name, then where it was measured (`steady_state_error: set point 1
/// (step to 13.5 deg at 0.2 s)`); the check's name alone when it is measured over the run.
pub fn case_name(c: &Check) -> String {
    match &c.at {
        Some(at) => format!("{}: {at}", c.name),
        None => c.name.to_string(),
    }
}

fn check_case(classname: &str, c: &Check) -> TestCase {
    let status = if c.passed() {
        TestCaseStatus::success()
    } else {
        let mut s = TestCaseStatus::non_success(NonSuccessKind::Failure);
        s.set_message(c.failure_line())
            .set_type(c.name)
            .set_description(format!(
                "measured: {}\nbound: {}\n",
                measured_with_unit(c),
                c.condition()
            ));
        s
    };
    let mut t = TestCase::new(case_name(c), status);
    t.set_classname(classname);
    t.add_properties([
        Property::new("measured", measured_with_unit(c)),
        Property::new("bound", c.condition()),
        Property::new(
            "declared",
            if c.declared {
                "true"
            } else {
                "false (the default rule: a trip fails the run)"
            },
        ),
    ]);
    t
}

/// The measured value as the summary prints it, with the unit where it is a number.
fn measured_with_unit(c: &Check) -> String {
    use crate::outputs::report::Measured;
    match (&c.measured, c.unit) {
        (Measured::Number(_) | Measured::Count(_), Some(u)) => format!("{} {u}", c.measured.text()),
        _ => c.measured.text(),
    }
}

/// The interlock as one property value: `not tripped`, or the first trip and the count of detections.
fn interlock_text(r: &RunReport) -> String {
    let il = &r.interlock;
    if !il.tripped {
        return "not tripped".into();
    }
    format!(
        "tripped: {} by the {} layer at tick {} ({})",
        il.reason.as_deref().unwrap_or("unknown"),
        il.layer.as_deref().unwrap_or("unknown"),
        il.trip_tick.map_or("-".to_string(), |k| k.to_string()),
        crate::outputs::count(il.events.len(), "detection")
    )
}

/// The JUnit XML of `report`, a run written to `dir`; `command` names the report (`eha sim`, `eha run`).
pub fn run_junit(command: &str, report: &RunReport, dir: &Path) -> Report {
    let classname = report.scenario.as_str();
    let mut suite = TestSuite::new(format!("{} ({})", report.scenario, report.mode));
    suite.add_properties([
        Property::new("scenario", report.scenario.as_str()),
        Property::new("scenario_source", report.scenario_source.as_str()),
        Property::new("mode", report.mode),
        Property::new("result", report.result),
        Property::new("trace_blake3", report.trace_blake3.as_str()),
        Property::new("run_dir", dir.display().to_string()),
        Property::new("ticks", report.ticks.to_string()),
        Property::new("seed", report.seed.to_string()),
        Property::new("revision", report.revision),
        Property::new("interlock", interlock_text(report)),
    ]);
    suite.add_test_cases(report.checks.iter().map(|c| check_case(classname, c)));
    // The run's failures that are not a failed check's line: the run itself failed.
    let check_lines: Vec<String> = report
        .checks
        .iter()
        .filter(|c| !c.passed())
        .map(Check::failure_line)
        .collect();
    let own: Vec<&String> = report
        .failures
        .iter()
        .filter(|f| !check_lines.contains(f))
        .collect();
    if !own.is_empty() {
        let mut s = TestCaseStatus::non_success(NonSuccessKind::Error);
        s.set_message(
            own.iter()
                .map(|f| f.as_str())
                .collect::<Vec<_>>()
                .join("; "),
        )
        .set_type(if report.divergence.is_some() {
            "diverged"
        } else {
            "run"
        });
        let mut t = TestCase::new(RUN_CASE, s);
        t.set_classname(classname);
        suite.add_test_case(t);
    } else if report.checks.is_empty() {
        let mut t = TestCase::new(RAN_CASE, TestCaseStatus::success());
        t.set_classname(classname).set_system_out(
            "no check was evaluated: no bound declared, and the interlock's expectation is `any`\n",
        );
        suite.add_test_case(t);
    }
    let time = std::time::Duration::from_secs_f64(report.wall_s.max(0.0));
    suite.set_time(time);
    let mut out = Report::new(command);
    out.set_time(time).add_test_suite(suite);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::outputs::report::{
        result_of, Bound, Counters, DivergenceReport, InterlockReport, Measured,
    };

    fn check(name: &'static str, at: Option<&str>, v: f64, bound: f64) -> Check {
        Check {
            name,
            at: at.map(str::to_string),
            measured: Measured::Number(v),
            unit: Some("deg"),
            bound: Bound::AbsMax(bound),
            pass: v.abs() <= bound,
            declared: true,
        }
    }

    fn report(checks: Vec<Check>, mut failures: Vec<String>) -> RunReport {
        failures.extend(
            checks
                .iter()
                .filter(|c| !c.passed())
                .map(Check::failure_line),
        );
        RunReport {
            schema_version: 2,
            scenario: "step-small".into(),
            scenario_source: "built-in step-small".into(),
            mode: "in-process",
            result: result_of(&failures, &checks),
            failures,
            divergence: None,
            checks,
            faults: Vec::new(),
            duration_s: 1.0,
            ticks: 10_000,
            wall_s: 0.25,
            realtime_factor: 4.0,
            trace_blake3: "abc".into(),
            monitors_off: false,
            setpoints: Vec::new(),
            interlock: InterlockReport::default(),
            monitors: None,
            counters: Counters::default(),
            timing: serde_json::Value::Null,
            machine: serde_json::Value::Null,
            seed: 7,
            revision: "r",
            files: Vec::new(),
        }
    }

    fn xml(r: &RunReport) -> String {
        run_junit("eha sim", r, Path::new("runs/x"))
            .to_string()
            .unwrap()
    }

    #[test]
    fn one_testcase_per_check_and_a_failure_says_measured_and_bound() {
        let at = "set point 1 (step to 13.5 deg at 0.2 s)";
        let r = report(
            vec![
                check("steady_state_error", Some(at), 0.01, 0.05),
                check("hold_error", Some(at), 0.08, 0.05),
            ],
            Vec::new(),
        );
        let j = run_junit("eha sim", &r, Path::new("runs/x"));
        assert_eq!(j.tests, 2);
        assert_eq!(j.failures, 1);
        assert_eq!(j.errors, 0);
        let s = &j.test_suites[0];
        assert_eq!(s.name.as_str(), "step-small (in-process)");
        let names: Vec<&str> = s.test_cases.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(
            names,
            [
                format!("steady_state_error: {at}"),
                format!("hold_error: {at}")
            ]
        );
        let TestCaseStatus::NonSuccess { message, kind, .. } = &s.test_cases[1].status else {
            panic!("hold_error fails");
        };
        assert_eq!(*kind, NonSuccessKind::Failure);
        assert_eq!(
            message.as_ref().unwrap().as_str(),
            format!("{at}: hold error 0.0800 deg, expected |x| <= 0.05 deg")
        );
        let text = xml(&r);
        for p in [
            "name=\"trace_blake3\" value=\"abc\"",
            "name=\"run_dir\" value=\"runs/x\"",
            "name=\"result\" value=\"fail\"",
            "name=\"interlock\" value=\"not tripped\"",
        ] {
            assert!(text.contains(p), "{p} in {text}");
        }
    }

    #[test]
    fn a_diverged_run_is_one_error_and_a_run_without_checks_one_pass() {
        let mut r = report(Vec::new(), Vec::new());
        let dv = DivergenceReport {
            tick: 42,
            t_s: 0.0042,
            signal: "p1_pa".into(),
        };
        r.failures = vec![dv.message()];
        r.divergence = Some(dv);
        r.result = result_of(&r.failures, &r.checks);
        let j = run_junit("eha sim", &r, Path::new("d"));
        assert_eq!((j.tests, j.failures, j.errors), (1, 0, 1));
        let t = &j.test_suites[0].test_cases[0];
        assert_eq!(t.name.as_str(), RUN_CASE);
        let TestCaseStatus::NonSuccess { message, ty, .. } = &t.status else {
            panic!("the run errs");
        };
        assert_eq!(
            message.as_ref().unwrap().as_str(),
            "plant diverged at tick 42 (p1_pa)"
        );
        assert_eq!(ty.as_ref().unwrap().as_str(), "diverged");

        let r = report(Vec::new(), Vec::new());
        let j = run_junit("eha sim", &r, Path::new("d"));
        assert_eq!((j.tests, j.failures, j.errors), (1, 0, 0));
        assert_eq!(j.test_suites[0].test_cases[0].name.as_str(), RAN_CASE);

        // A run failure beside failed checks: the checks' failures, and one error for the rest.
        let r = report(
            vec![check("hold_error", None, 1.0, 0.05)],
            vec!["interrupted (SIGINT/SIGTERM): the run stopped early".into()],
        );
        let j = run_junit("eha run", &r, Path::new("d"));
        assert_eq!((j.tests, j.failures, j.errors), (2, 1, 1));
    }
}
