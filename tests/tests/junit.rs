//! `--junit FILE` on the release binaries, read back with roxmltree (a parser that shares no code with
//! the writer): `eha sim` of a passing built-in has one passing testcase per check of report.json; a
//! failed check is a `<failure>` whose message is the report's failure line (measured value and bound), in
//! process and in lockstep alike (the same testcases, the same trace hash); a real-time run's file holds
//! the same structure; `eha campaign run catalogue` has one testcase per entry, failures exactly its
//! `not_met` rows; a small campaign that misses its expectations says measured against bound, and its
//! shards merged with `eha campaign merge --junit` give the same testcases; an existing FILE (or a missing
//! directory) is refused with exit 2 before anything runs, the file untouched.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use serde_json::Value;
use tests::{refusal_lines, release_bin, run_with_timeout, Finished, TempDir};

const TIMEOUT: Duration = Duration::from_secs(300);

fn eha(args: &[&str]) -> Finished {
    let r = run_with_timeout(Command::new(release_bin("eha")).args(args), TIMEOUT);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    r
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 temporary path")
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A `<failure>` or `<error>`: its message and type.
#[derive(Debug, Clone, PartialEq)]
struct NonSuccess {
    message: String,
    ty: String,
}

#[derive(Debug, Clone, PartialEq)]
struct Case {
    name: String,
    classname: String,
    failure: Option<NonSuccess>,
    error: Option<NonSuccess>,
    props: BTreeMap<String, String>,
    system_out: String,
}

#[derive(Debug)]
struct Suite {
    name: String,
    tests: usize,
    failures: usize,
    errors: usize,
    props: BTreeMap<String, String>,
    cases: Vec<Case>,
}

fn count_attr(n: roxmltree::Node<'_, '_>, a: &str) -> usize {
    n.attribute(a)
        .unwrap_or_else(|| panic!("<{}> has {a}", n.tag_name().name()))
        .parse()
        .unwrap_or_else(|e| panic!("<{}> {a}: {e}", n.tag_name().name()))
}

fn props(n: roxmltree::Node<'_, '_>) -> BTreeMap<String, String> {
    n.children()
        .filter(|c| c.has_tag_name("properties"))
        .flat_map(|p| p.children().filter(|c| c.has_tag_name("property")))
        .map(|p| {
            (
                p.attribute("name").unwrap().to_string(),
                p.attribute("value").unwrap().to_string(),
            )
        })
        .collect()
}

fn non_success(n: roxmltree::Node<'_, '_>, tag: &str) -> Option<NonSuccess> {
    n.children()
        .find(|c| c.has_tag_name(tag))
        .map(|f| NonSuccess {
            message: f.attribute("message").unwrap_or("").to_string(),
            ty: f.attribute("type").unwrap_or("").to_string(),
        })
}

/// The one testsuite of the JUnit file at `path`, checked for consistency: the root's and the suite's
/// counts agree with each other and with the testcases they hold.
fn read_junit(path: &Path) -> Suite {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{}: not XML: {e}", path.display()));
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "testsuites", "{text}");
    let suites: Vec<_> = root
        .children()
        .filter(|c| c.has_tag_name("testsuite"))
        .collect();
    assert_eq!(suites.len(), 1, "one testsuite: {text}");
    let suite = suites[0];
    let cases: Vec<Case> = suite
        .children()
        .filter(|c| c.has_tag_name("testcase"))
        .map(|c| Case {
            name: c.attribute("name").unwrap().to_string(),
            classname: c.attribute("classname").unwrap_or("").to_string(),
            failure: non_success(c, "failure"),
            error: non_success(c, "error"),
            props: props(c),
            system_out: c
                .children()
                .find(|x| x.has_tag_name("system-out"))
                .and_then(|x| x.text())
                .unwrap_or("")
                .to_string(),
        })
        .collect();
    let out = Suite {
        name: suite.attribute("name").unwrap().to_string(),
        tests: count_attr(suite, "tests"),
        failures: count_attr(suite, "failures"),
        errors: count_attr(suite, "errors"),
        props: props(suite),
        cases,
    };
    for a in ["tests", "failures", "errors"] {
        assert_eq!(count_attr(root, a), count_attr(suite, a), "{a}: {text}");
    }
    assert_eq!(out.tests, out.cases.len(), "{text}");
    assert_eq!(
        out.failures,
        out.cases.iter().filter(|c| c.failure.is_some()).count()
    );
    assert_eq!(
        out.errors,
        out.cases.iter().filter(|c| c.error.is_some()).count()
    );
    out
}

/// A check's testcase name as report.json gives it: `name: at`, or `name`.
fn check_name(c: &Value) -> String {
    match c["at"].as_str() {
        Some(at) => format!("{}: {at}", c["name"].as_str().unwrap()),
        None => c["name"].as_str().unwrap().to_string(),
    }
}

/// A short step scenario in `dir` with `expect` as its `[expect]` table.
fn scenario(dir: &Path, name: &str, expect: &str) -> String {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!(
            "name = \"{name}\"\nduration_s = 0.3\n\n[flight]\naltitude_m = 5000.0\nairspeed_kmh = 500.0\n\n\
             [setpoint]\ninitial_deg = 4.0\nsegments = [{{ kind = \"step\", t_s = 0.05, target_deg = 8.0 }}]\n\n\
             [expect]\n{expect}"
        ),
    )
    .unwrap();
    path.display().to_string()
}

/// The run's JUnit file against its report: one testcase per check, in order, failed exactly when the
/// check failed, with the report's failure line as its message; plus the `run` error for failures of the
/// run itself. Returns the suite.
fn assert_matches_report(junit: &Path, rep: &Value, mode: &str, run_dir: &Path) -> Suite {
    let suite = read_junit(junit);
    let scenario = rep["scenario"].as_str().unwrap();
    assert_eq!(suite.name, format!("{scenario} ({mode})"));
    assert_eq!(
        suite.props["trace_blake3"],
        rep["trace_blake3"].as_str().unwrap()
    );
    assert_eq!(suite.props["result"], rep["result"].as_str().unwrap());
    assert_eq!(suite.props["mode"], mode);
    assert_eq!(
        Path::new(&suite.props["run_dir"]).canonicalize().unwrap(),
        run_dir.canonicalize().unwrap()
    );
    let checks = rep["checks"].as_array().unwrap();
    let failures: Vec<&str> = rep["failures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for (c, case) in checks.iter().zip(&suite.cases) {
        assert_eq!(case.name, check_name(c));
        assert_eq!(case.classname, scenario);
        assert_eq!(case.props["bound"], c["condition"].as_str().unwrap());
        match c["result"].as_str().unwrap() {
            "pass" => assert_eq!(case.failure, None, "{}", case.name),
            _ => {
                let f = case.failure.as_ref().expect("a failed check is a failure");
                assert!(
                    failures.contains(&f.message.as_str()),
                    "{f:?} in {failures:?}"
                );
                assert_eq!(f.ty, c["name"].as_str().unwrap());
            }
        }
    }
    let failed_checks = checks.iter().filter(|c| c["result"] == "fail").count();
    let own = failures.len() - failed_checks;
    assert_eq!(suite.failures, failed_checks);
    assert_eq!(suite.errors, usize::from(own > 0));
    assert_eq!(
        suite.tests,
        checks.len() + usize::from(own > 0) + usize::from(checks.is_empty() && own == 0)
    );
    suite
}

#[test]
fn a_passing_sim_has_one_passing_testcase_per_check() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-junit-pass").unwrap();
    let run = tmp.path().join("run");
    let file = tmp.path().join("junit.xml");
    let r = eha(&["sim", "paper-case", "--out", s(&run), "--junit", s(&file)]);
    assert_eq!(r.status.code(), Some(0), "{}\n{}", r.stdout, r.stderr);
    let rep = tests::report(&run);
    assert_eq!(rep["result"], "pass");
    let suite = assert_matches_report(&file, &rep, "in-process", &run);
    let checks = rep["checks"].as_array().unwrap();
    assert!(checks.len() > 3, "{checks:?}");
    assert_eq!(suite.tests, checks.len());
    assert_eq!((suite.failures, suite.errors), (0, 0));
    assert_eq!(suite.props["interlock"], "not tripped");
    // Nothing but the file is written beside it, and the run directory does not name it.
    let names: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    assert!(!rep["files"].to_string().contains("junit"));
    // The file may also go in the run's own --out directory, which the run creates.
    let run2 = tmp.path().join("run2");
    let inside = run2.join("junit.xml");
    let r = eha(&[
        "sim",
        "paper-case",
        "--out",
        s(&run2),
        "--junit",
        s(&inside),
    ]);
    assert_eq!(r.status.code(), Some(0), "{}\n{}", r.stdout, r.stderr);
    assert_eq!(read_junit(&inside).tests, checks.len());
}

#[test]
fn a_failed_check_is_a_failure_with_measured_and_bound_in_process_and_in_lockstep() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-junit-fail").unwrap();
    // A settling bound no step meets: the settling check fails, the others pass.
    let file = scenario(
        tmp.path(),
        "tight",
        "steady_state_error_max_deg = 0.05\nsettling_time_max_s = 0.01\n",
    );
    let sim_dir = tmp.path().join("sim");
    let sim_xml = tmp.path().join("sim.xml");
    let r = eha(&["sim", &file, "--out", s(&sim_dir), "--junit", s(&sim_xml)]);
    assert_eq!(
        r.status.code(),
        Some(1),
        "exit as without --junit: {}",
        r.stdout
    );
    let rs = tests::report(&sim_dir);
    let sim = assert_matches_report(&sim_xml, &rs, "in-process", &sim_dir);
    assert_eq!((sim.failures, sim.errors), (1, 0));
    let failed = sim.cases.iter().find(|c| c.failure.is_some()).unwrap();
    assert_eq!(
        failed.name,
        "settling_time: set point 1 (step to 8 deg at 0.05 s)"
    );
    let msg = &failed.failure.as_ref().unwrap().message;
    let measured = rs["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["result"] == "fail")
        .unwrap()["measured"]
        .as_f64()
        .unwrap();
    assert!(
        msg.starts_with("set point 1 (step to 8 deg at 0.05 s): settling time ")
            && msg.contains(&format!("{measured:.4} s"))
            && msg.ends_with(", expected <= 0.01 s"),
        "measured {measured} and the bound: {msg}"
    );
    assert_eq!(failed.props["bound"], "<= 0.01 s");

    // Lockstep: two processes, the same physics bit for bit, so the same testcases and messages.
    let ls_dir = tmp.path().join("lockstep");
    let ls_xml = tmp.path().join("lockstep.xml");
    let r = eha(&[
        "run",
        &file,
        "--mode",
        "lockstep",
        "--out",
        s(&ls_dir),
        "--junit",
        s(&ls_xml),
    ]);
    assert_eq!(r.status.code(), Some(1), "{}\n{}", r.stdout, r.stderr);
    let rl = tests::report(&ls_dir);
    let ls = assert_matches_report(&ls_xml, &rl, "lockstep", &ls_dir);
    assert_eq!(ls.props["trace_blake3"], sim.props["trace_blake3"]);
    let strip = |cases: &[Case]| -> Vec<(String, Option<NonSuccess>)> {
        cases
            .iter()
            .map(|c| (c.name.clone(), c.failure.clone()))
            .collect()
    };
    assert_eq!(strip(&ls.cases), strip(&sim.cases));
}

#[test]
fn a_real_time_run_writes_the_same_structure() {
    // Real time shares the code of lockstep's file; its result depends on the machine, so only the file's
    // agreement with the report is checked.
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-junit-rt").unwrap();
    let file = scenario(tmp.path(), "rt", "steady_state_error_max_deg = 0.5\n");
    let dir = tmp.path().join("run");
    let xml = tmp.path().join("rt.xml");
    let r = eha(&["run", &file, "--out", s(&dir), "--junit", s(&xml)]);
    assert!(
        matches!(r.status.code(), Some(0 | 1)),
        "{}\n{}",
        r.stdout,
        r.stderr
    );
    let rep = tests::report(&dir);
    assert_matches_report(&xml, &rep, "realtime", &dir);
}

#[test]
fn the_catalogue_has_one_testcase_per_entry_and_fails_its_not_met_rows() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-junit-cat").unwrap();
    let dir = tmp.path().join("cat");
    let xml = tmp.path().join("catalogue.xml");
    let r = eha(&[
        "campaign",
        "run",
        "catalogue",
        "--jobs",
        "2",
        "--out",
        s(&dir),
        "--junit",
        s(&xml),
    ]);
    assert_eq!(r.status.code(), Some(0), "{}\n{}", r.stdout, r.stderr);
    let suite = read_junit(&xml);
    let results = json(&dir.join("results.json"));
    let rows = results["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 42);
    assert_eq!(suite.tests, 42);
    assert_eq!(suite.name, "catalogue");
    assert_eq!(suite.props["campaign"], "catalogue");
    assert_eq!(
        suite.props["campaign_sha256"],
        results["campaign"]["campaign_sha256"].as_str().unwrap()
    );
    let not_met = rows
        .iter()
        .filter(|r| r["expectation"] == "not_met")
        .count();
    let errors = rows.iter().filter(|r| r["outcome"] == "error").count();
    assert_eq!(suite.failures, not_met);
    assert_eq!(suite.errors, errors);
    assert_entries(&suite, rows, 0.5);
}

/// Every testcase is its row: name, classname, outcome and latency properties, failure exactly when the
/// expectation is not met (its message the outcome, the expected outcomes and measured against bound).
fn assert_entries(suite: &Suite, rows: &[Value], tolerated: f64) {
    assert_eq!(suite.cases.len(), rows.len());
    for (case, row) in suite.cases.iter().zip(rows) {
        let fault = row["fault"].as_str().unwrap();
        let mut name = format!("{} {fault}", row["entry_id"]);
        if let Some(m) = row["magnitude"].as_f64() {
            name.push_str(&format!(" {m}"));
        }
        if let Some(t) = row["t_inject_s"].as_f64() {
            name.push_str(&format!(" at {t} s"));
        }
        assert_eq!(case.name, name);
        assert_eq!(case.classname, fault);
        let outcome = row["outcome"].as_str().unwrap();
        assert_eq!(case.props["outcome"], outcome);
        assert_eq!(
            case.props["expectation"],
            row["expectation"].as_str().unwrap()
        );
        let ticks = row["detection_latency_ticks"]
            .as_u64()
            .map_or(String::new(), |t| t.to_string());
        assert_eq!(
            case.props
                .get("detection_latency_ticks")
                .cloned()
                .unwrap_or_default(),
            ticks,
            "{}",
            case.name
        );
        assert!(case.system_out.starts_with(&format!("outcome {outcome} ")));
        if let Some(t) = row["detection_latency_ticks"].as_u64() {
            assert!(
                case.system_out.contains(&format!("latency {t} ticks (")),
                "{}",
                case.system_out
            );
        }
        match (row["expectation"].as_str().unwrap(), outcome) {
            (_, "error") => {
                let e = case.error.as_ref().expect("an error entry is an error");
                assert_eq!(e.message, row["error"].as_str().unwrap());
            }
            ("not_met", _) => {
                let f = case.failure.as_ref().expect("not_met is a failure");
                let expected = row["expected_outcomes"].as_str().unwrap();
                assert!(
                    f.message
                        .starts_with(&format!("outcome {outcome}, expected {expected}: ")),
                    "{f:?}"
                );
                assert_eq!(f.ty, outcome);
                if outcome == "missed" {
                    let e = row["max_error_after_fault_deg"].as_f64().unwrap();
                    assert!(
                        f.message.ends_with(&format!(
                            "max error after fault {e:.3} deg > bound {tolerated} deg"
                        )),
                        "{f:?}"
                    );
                }
            }
            _ => assert!(case.failure.is_none() && case.error.is_none(), "{case:?}"),
        }
    }
}

#[test]
fn a_campaign_that_misses_says_measured_against_bound_and_its_merge_agrees() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-junit-miss").unwrap();
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../supervisor/campaigns/base-short.toml"),
    )
    .unwrap();
    std::fs::write(tmp.path().join("base.toml"), base).unwrap();
    // A bound no gust is within (missed), a noise expected to be detected, a kill that is.
    let campaign = tmp.path().join("miss.toml");
    std::fs::write(
        &campaign,
        "name = \"miss\"\nbase = \"base.toml\"\ntolerated_error_max_deg = 0.001\n\n\
         [[faults]]\nkind = \"gust\"\nmagnitudes = [2000.0]\ntimes_s = [0.1]\n\n\
         [[faults]]\nkind = \"position_sensor_noise\"\nmagnitudes = [0.0005]\ntimes_s = [0.1]\nexpect = [\"detected\"]\n\n\
         [[faults]]\nkind = \"controller_kill\"\nmagnitudes = [1.0]\ntimes_s = [0.1]\nexpect = [\"detected\"]\n",
    )
    .unwrap();
    let dir = tmp.path().join("all");
    let xml = tmp.path().join("all.xml");
    let r = eha(&[
        "campaign",
        "run",
        s(&campaign),
        "--jobs",
        "1",
        "--out",
        s(&dir),
        "--junit",
        s(&xml),
    ]);
    assert_eq!(
        r.status.code(),
        Some(0),
        "no --fail-on: exit 0: {}\n{}",
        r.stdout,
        r.stderr
    );
    let all = read_junit(&xml);
    let rows = json(&dir.join("results.json"))["rows"]
        .as_array()
        .unwrap()
        .clone();
    assert_eq!(all.tests, 3);
    assert!(all.failures >= 1, "{:?}", all.cases);
    assert_entries(&all, &rows, 0.001);
    let gust = &all.cases[0];
    assert_eq!(gust.props["outcome"], "missed", "{gust:?}");
    let m = &gust.failure.as_ref().unwrap().message;
    assert!(
        m.starts_with(
            "outcome missed, expected detected|tolerated: no trip, max error after fault "
        ),
        "{m}"
    );

    // Two shards, merged with --junit: the same testcases (times aside), suite named for the campaign.
    let mut shard_dirs = Vec::new();
    for i in 1..=2 {
        let d = tmp.path().join(format!("shard{i}"));
        let sx = tmp.path().join(format!("shard{i}.xml"));
        let r = eha(&[
            "campaign",
            "run",
            s(&campaign),
            "--shard",
            &format!("{i}/2"),
            "--out",
            s(&d),
            "--junit",
            s(&sx),
        ]);
        assert_eq!(r.status.code(), Some(0), "{}", r.stderr);
        assert_eq!(read_junit(&sx).name, format!("miss (shard {i}/2)"));
        shard_dirs.push(d);
    }
    let merged_dir = tmp.path().join("merged");
    let merged_xml = tmp.path().join("merged.xml");
    let r = eha(&[
        "campaign",
        "merge",
        s(&shard_dirs[0]),
        s(&shard_dirs[1]),
        "--out",
        s(&merged_dir),
        "--junit",
        s(&merged_xml),
    ]);
    assert_eq!(r.status.code(), Some(0), "{}", r.stderr);
    let merged = read_junit(&merged_xml);
    assert_eq!(merged.name, "miss");
    assert_eq!(merged.cases, all.cases);
    assert_eq!(
        (merged.tests, merged.failures, merged.errors),
        (all.tests, all.failures, all.errors)
    );
}

#[test]
fn an_existing_file_or_a_missing_directory_is_refused_before_anything_runs() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-junit-refuse").unwrap();
    let existing = tmp.path().join("old.xml");
    std::fs::write(&existing, b"keep me").unwrap();
    let missing = tmp.path().join("no-such-dir").join("j.xml");
    let file = scenario(tmp.path(), "r", "steady_state_error_max_deg = 0.5\n");
    let out = tmp.path().join("out");
    for (path, says) in [(&existing, "already exists"), (&missing, "does not exist")] {
        for args in [
            vec!["sim", file.as_str()],
            vec!["run", file.as_str(), "--mode", "lockstep"],
            vec!["campaign", "run", "catalogue"],
        ] {
            let mut argv = args.clone();
            argv.extend(["--out", s(&out), "--junit", s(path)]);
            let r = eha(&argv);
            assert_eq!(r.status.code(), Some(2), "{argv:?}: {}", r.stderr);
            let lines = refusal_lines(&r.stderr);
            assert_eq!(lines.len(), 1, "{argv:?}: {}", r.stderr);
            assert!(
                lines[0].contains("--junit")
                    && lines[0].contains(s(path))
                    && lines[0].contains(says),
                "{}",
                lines[0]
            );
            assert!(!out.exists(), "{argv:?}: nothing ran");
        }
    }
    let r = eha(&[
        "campaign",
        "merge",
        s(tmp.path()),
        "--out",
        s(&out),
        "--junit",
        s(&existing),
    ]);
    assert_eq!(r.status.code(), Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("--junit"), "{}", r.stderr);
    assert_eq!(std::fs::read(&existing).unwrap(), b"keep me");
    assert!(!missing.parent().unwrap().exists());
}
