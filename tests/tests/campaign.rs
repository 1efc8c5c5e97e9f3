//! `eha campaign`: the built-in catalogue campaign with `--jobs 2` writes its results and summary (one
//! verdict per entry: outcome and expectation; latencies in ticks and ms; the coverage); the same seed
//! gives the same rows (results.csv and results.json, at --jobs 1 and 2) and each run reports its throughput;
//! shards merge into the unsharded result (a shard given twice or missing is named); `--resume` continues a
//! shard killed part-way into the uninterrupted shard's rows; `--fail-on missed|unexpected` exits 1 exactly
//! when an entry is missed / not as expected; the catalogue meets every declared expectation and misses no
//! detectable fault (coverage per kind and magnitude in results.json and summary.md); the kill campaign (its logical twin, in process) records every
//! trip with its latency; bad campaign files (an undetectable overrun storm included) and flags exit 2 with
//! one line.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use tests::{release_bin, run_with_timeout, ChildGuard, Finished, TempDir};

const TIMEOUT: Duration = Duration::from_secs(300);

fn eha(args: &[&str], out: &Path) -> Finished {
    run_with_timeout(
        Command::new(release_bin("eha"))
            .arg("campaign")
            .args(args)
            .arg("--out")
            .arg(out),
        TIMEOUT,
    )
}

/// The rows of results.csv without the wall-clock column (the last), header included.
fn rows_without_wall(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(
        header.ends_with(",wall_s"),
        "wall_s is the last column: {header}"
    );
    std::iter::once(header)
        .chain(lines)
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

/// The rows of results.json without their wall-clock field.
fn json_rows_without_wall(dir: &Path) -> Vec<serde_json::Value> {
    let mut v = json(dir.join("results.json"));
    let rows = v["rows"].as_array_mut().unwrap();
    for r in rows.iter_mut() {
        assert!(r.as_object_mut().unwrap().remove("wall_s").is_some(), "{r}");
    }
    rows.clone()
}

fn json(path: PathBuf) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Issue 16's verdict on the catalogue, in process: every entry meets its declared expectation, no
/// detectable fault goes undetected, and the coverage per kind and magnitude is in results.json and
/// summary.md.
#[test]
fn catalogue_meets_every_declared_expectation() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-campaign-verdict").unwrap();
    let a = tmp.path().join("a");
    let out = eha(
        &[
            "run",
            "catalogue",
            "--jobs",
            "2",
            "--fail-on",
            "unexpected,undetected",
            "--json",
        ],
        &a,
    );
    let results = json(a.join("results.json"));
    let rows = results["rows"].as_array().unwrap();
    let not_met: Vec<String> = rows
        .iter()
        .filter(|r| r["expectation"] != "met")
        .map(|r| {
            format!(
                "{} {}: {} (expects {}; detectable {}, surface error monitors off {})",
                r["fault"],
                r["magnitude"],
                r["outcome"],
                r["expected_outcomes"],
                r["detectable"],
                r["surface_error_monitors_off_deg"]
            )
        })
        .collect();
    assert!(
        not_met.is_empty(),
        "not as declared:\n{}",
        not_met.join("\n")
    );
    assert_eq!(out.status.code(), Some(0), "{}\n{}", out.stdout, out.stderr);
    for r in rows {
        // Every fault entry has a detectability verdict; a detectable one is detected.
        let d = r["detectable"]
            .as_bool()
            .unwrap_or_else(|| panic!("a verdict: {r}"));
        if d {
            assert_eq!(r["outcome"], "detected", "{r}");
        }
        if let Some(e) = r["surface_error_monitors_off_deg"].as_f64() {
            assert_eq!(
                d,
                e > 0.5,
                "detectable is the surface error above the 0.5 deg bound: {r}"
            );
        }
    }
    let sum = &results["summary"];
    assert_eq!(sum["entries"], rows.len() as u64);
    assert_eq!(sum["coverage"]["missed_detectable"], 0, "{sum}");
    assert!(sum["coverage"]["detectable"].as_u64().unwrap() > 0, "{sum}");
    assert_eq!(sum["coverage_pct"], 100.0, "{sum}");
    // One matrix cell per (kind, magnitude) of the catalogue, each with its coverage.
    let cells = sum["matrix"].as_array().unwrap();
    let mut pairs: Vec<(String, String)> = rows
        .iter()
        .map(|r| (r["fault"].to_string(), r["magnitude"].to_string()))
        .collect();
    pairs.sort();
    pairs.dedup();
    assert_eq!(cells.len(), pairs.len(), "{sum}");
    for c in cells {
        let n = c["entries"].as_u64().unwrap();
        let met = c["expectation"]["met"].as_u64().unwrap();
        assert_eq!(met, n, "every entry of the cell as declared: {c}");
        let cov = &c["coverage"];
        if cov["detectable"].as_u64().unwrap() > 0 {
            assert_eq!(c["coverage_pct"], 100.0, "{c}");
        }
    }
    let stdout: serde_json::Value = serde_json::from_str(out.stdout.trim()).unwrap();
    assert_eq!(stdout["coverage"]["missed_detectable"], 0, "{stdout}");
    let md = std::fs::read_to_string(a.join("summary.md")).unwrap();
    assert!(
        md.contains("| detectable | coverage | met | not met |"),
        "{md}"
    );
    assert!(md.contains("Detectable but not detected: **0**."), "{md}");
}

#[test]
fn catalogue_with_two_jobs_is_reproducible_and_shards_merge() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-campaign").unwrap();
    let a = tmp.path().join("a");
    let out = eha(&["run", "catalogue", "--jobs", "2"], &a);
    assert_eq!(out.status.code(), Some(0), "{}\n{}", out.stdout, out.stderr);
    for f in [
        "summary.md",
        "results.csv",
        "results.json",
        "shard.json",
        "campaign.toml",
        "plots/outcomes.svg",
        "plots/latency.svg",
    ] {
        assert!(a.join(f).is_file(), "{f} written");
    }
    let results = json(a.join("results.json"));
    let rows = results["rows"].as_array().unwrap();
    let kinds: Vec<&str> = rows.iter().map(|r| r["fault"].as_str().unwrap()).collect();
    assert_eq!(
        rows.len(),
        42,
        "one entry per fault kind of the catalogue, three magnitudes of the phase-to-phase short"
    );
    for k in [
        "pump_leakage_growth",
        "controller_kill",
        "gust",
        "loss_of_command",
    ] {
        assert!(kinds.contains(&k), "{k} in the campaign");
    }
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r["entry_id"].as_u64(), Some(i as u64), "sorted by entry id");
        let outcome = r["outcome"].as_str().unwrap();
        assert!(
            ["detected", "tolerated", "missed", "false_trip"].contains(&outcome),
            "entry {i}: a fault entry's outcome, not {outcome}: {r}"
        );
        // One verdict: the expectation is whether the outcome is one the entry expects.
        let expected: Vec<&str> = r["expected_outcomes"]
            .as_str()
            .unwrap()
            .split('|')
            .collect();
        let want = if expected.contains(&outcome) {
            "met"
        } else {
            "not_met"
        };
        assert_eq!(r["expectation"], want, "entry {i}: {r}");
        assert!(r.get("result").is_none(), "no second verdict column: {r}");
        if outcome == "detected" {
            assert!(r["layer"].is_string() && r["trip_tick"].is_u64(), "{r}");
            // 10 kHz: a tick is 0.1 ms.
            let ticks = r["detection_latency_ticks"].as_u64().unwrap() as f64;
            let ms = r["detection_latency_ms"].as_f64().unwrap();
            assert!((ms - ticks * 0.1).abs() < 1e-9, "{r}");
        }
        assert!(r["max_chamber_pressure_bar"].as_f64().unwrap() > 0.0);
        assert!(r["final_surface_angle_deg"].as_f64().is_some());
    }
    let of = |kind: &str| rows.iter().find(|r| r["fault"] == kind).unwrap();
    // The overrun storm is injected after the overrun grace: the supervisor's overrun policy sees it.
    let storm = of("overrun_storm");
    assert_eq!(storm["outcome"], "detected", "{storm}");
    assert_eq!(storm["layer"], "supervisor", "{storm}");
    assert_eq!(storm["expectation"], "met", "{storm}");
    // Each kind declares one outcome: a process fault must be detected; a phase open is tolerated by
    // design.
    assert_eq!(of("controller_kill")["expected_outcomes"], "detected");
    assert_eq!(of("motor_phase_open")["expected_outcomes"], "tolerated");
    let count = |k: &str, v: &str| rows.iter().filter(|r| r[k] == v).count();
    let (missed, not_met) = (count("outcome", "missed"), count("expectation", "not_met"));
    let csv_header = std::fs::read_to_string(a.join("results.csv")).unwrap();
    let csv_header = csv_header.lines().next().unwrap();
    assert!(
        csv_header.contains(",outcome,expectation,expected_outcomes,")
            && csv_header.contains(",detection_latency_ticks,detection_latency_ms,")
            && !csv_header.contains(",result,"),
        "{csv_header}"
    );
    // A killed controller is detected (by whichever layer sees it first).
    let kill = rows
        .iter()
        .find(|r| r["fault"] == "controller_kill")
        .unwrap();
    assert_eq!(kill["outcome"], "detected", "{kill}");
    let summary = std::fs::read_to_string(a.join("summary.md")).unwrap();
    let detectable = rows.iter().filter(|r| r["detectable"] == true).count();
    let detected = rows
        .iter()
        .filter(|r| r["detectable"] == true && r["outcome"] == "detected")
        .count();
    let coverage =
        format!("**Coverage: {detected} of {detectable} detectable fault entries detected (");
    for needle in [
        coverage.as_str(),
        "## Expectations",
        "## Not as expected",
        "Outcome matrix",
        "Detection latency per fault kind",
        "Every trip",
        "controller_kill",
    ] {
        assert!(summary.contains(needle), "summary has {needle}");
    }
    let svg = std::fs::read_to_string(a.join("plots/latency.svg")).unwrap();
    assert!(
        svg.contains("log scale"),
        "the latency plot is on a log axis"
    );

    // Same seed, same rows; `--fail-on missed` exits 1 exactly when an entry is missed, naming it.
    let b = tmp.path().join("b");
    let out = eha(
        &["run", "catalogue", "--jobs", "1", "--fail-on", "missed"],
        &b,
    );
    assert_eq!(
        out.status.code(),
        Some(if missed > 0 { 1 } else { 0 }),
        "{missed} missed: {}\n{}",
        out.stdout,
        out.stderr
    );
    assert_eq!(
        missed > 0,
        out.stdout.contains("--fail-on missed:"),
        "{}",
        out.stdout
    );
    assert_eq!(rows_without_wall(&a), rows_without_wall(&b));
    assert_eq!(
        json_rows_without_wall(&a),
        json_rows_without_wall(&b),
        "results.json: the same rows at --jobs 2 and --jobs 1"
    );
    // The throughput of each run: its jobs, where its entries recorded, entries per second, peak memory.
    for (dir, jobs) in [(&a, 2), (&b, 1)] {
        let t = &json(dir.join("results.json"))["throughput"];
        assert_eq!(t["jobs"], jobs, "{t}");
        assert_eq!(t["entries"], 42, "{t}");
        assert!(["threaded", "inline"].contains(&t["recorder"].as_str().unwrap()));
        assert!(t["entries_per_s"].as_f64().unwrap() > 0.0, "{t}");
        assert!(t["peak_rss_bytes"].as_u64().unwrap() > 0, "{t}");
        assert!(t["peak_rss_per_job_bytes"].is_u64(), "{t}");
        let summary = std::fs::read_to_string(dir.join("summary.md")).unwrap();
        assert!(
            summary.contains("| throughput | ") && summary.contains("| peak memory | "),
            "{summary}"
        );
    }

    // Shards 1/2 and 2/2, merged == unsharded.
    let s1 = tmp.path().join("s1");
    let s2 = tmp.path().join("s2");
    for (dir, shard) in [(&s1, "1/2"), (&s2, "2/2")] {
        let out = eha(&["run", "catalogue", "--jobs", "2", "--shard", shard], dir);
        assert_eq!(out.status.code(), Some(0), "{shard}: {}", out.stderr);
        let info = json(dir.join("shard.json"));
        assert_eq!(info["entries_total"], 42);
        assert_eq!(info["shard"][1], 2);
    }
    let m = tmp.path().join("merged");
    let out = run_with_timeout(
        Command::new(release_bin("eha"))
            .args(["campaign", "merge"])
            .arg(&s2)
            .arg(&s1)
            .arg("--out")
            .arg(&m),
        TIMEOUT,
    );
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    assert_eq!(
        rows_without_wall(&m),
        rows_without_wall(&a),
        "merged == unsharded"
    );
    let strip = |v: serde_json::Value| {
        let mut rows = v["rows"].as_array().unwrap().clone();
        for r in &mut rows {
            r.as_object_mut().unwrap().remove("wall_s");
        }
        (v["campaign"]["campaign_sha256"].clone(), rows)
    };
    assert_eq!(strip(json(m.join("results.json"))), strip(results));
    assert!(
        json(m.join("results.json"))["throughput"].is_null(),
        "a merge has no throughput of its own"
    );
    // The same summary, but for the unsharded run's throughput (a merge ran no entry).
    let timed = |l: &&str| l.starts_with("| throughput | ") || l.starts_with("| peak memory | ");
    let untimed: Vec<&str> = summary.lines().filter(|l| !timed(l)).collect();
    assert_eq!(
        std::fs::read_to_string(m.join("summary.md"))
            .unwrap()
            .lines()
            .collect::<Vec<_>>(),
        untimed,
        "the same summary"
    );
    // `--fail-on` on the merge too: a comma list, exit 1 when either condition is hit.
    let m2 = tmp.path().join("merged-fail-on");
    let out = run_with_timeout(
        Command::new(release_bin("eha"))
            .args(["campaign", "merge"])
            .arg(&s1)
            .arg(&s2)
            .args(["--fail-on", "missed,unexpected", "--out"])
            .arg(&m2),
        TIMEOUT,
    );
    assert_eq!(
        out.status.code(),
        Some(if missed + not_met > 0 { 1 } else { 0 }),
        "{}",
        out.stderr
    );

    // A shard merged with itself, or alone, is refused.
    let again = tmp.path().join("again");
    let out = run_with_timeout(
        Command::new(release_bin("eha"))
            .args(["campaign", "merge"])
            .arg(&s1)
            .arg(&s1)
            .arg("--out")
            .arg(&again),
        TIMEOUT,
    );
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert!(
        out.stderr.contains("are both shard 1/2"),
        "the shard given twice is named: {}",
        out.stderr
    );
    let out = run_with_timeout(
        Command::new(release_bin("eha"))
            .args(["campaign", "merge"])
            .arg(&s1)
            .arg("--out")
            .arg(&again),
        TIMEOUT,
    );
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert!(
        out.stderr.contains("missing shard 2/2"),
        "the shard not given is named: {}",
        out.stderr
    );
    assert!(!again.exists(), "a refused merge writes nothing");

    resume_continues_an_interrupted_shard(tmp.path(), &s2);
}

/// `--resume`: an existing shard directory is refused without it and accepted with it; a finished shard is
/// left as it is; a run killed part-way continues and ends with the rows of the uninterrupted run.
fn resume_continues_an_interrupted_shard(tmp: &Path, finished: &Path) {
    let before = std::fs::read(finished.join("results.csv")).unwrap();
    let out = eha(&["run", "catalogue", "--shard", "2/2"], finished);
    assert_eq!(
        out.status.code(),
        Some(2),
        "without --resume: {}",
        out.stderr
    );
    let out = eha(
        &["run", "catalogue", "--shard", "2/2", "--resume"],
        finished,
    );
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    assert!(out.stdout.contains("nothing to run"), "{}", out.stdout);
    assert_eq!(
        std::fs::read(finished.join("results.csv")).unwrap(),
        before,
        "nothing rewritten"
    );
    // Another shard's directory is refused, naming both shards.
    let out = eha(
        &["run", "catalogue", "--shard", "1/2", "--resume"],
        finished,
    );
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert!(
        out.stderr.contains("holds shard 2/2") && out.stderr.contains("not shard 1/2"),
        "{}",
        out.stderr
    );

    // Shard 2/2 again, killed once its journal holds a few rows, then resumed.
    const SHARD_2: &[&str] = &["run", "catalogue", "--shard", "2/2", "--jobs", "1"];
    let d = tmp.join("resumed");
    let mut g = ChildGuard::spawn(
        Command::new(release_bin("eha"))
            .arg("campaign")
            .args(SHARD_2)
            .arg("--out")
            .arg(&d)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    )
    .unwrap();
    let journal = d.join("rows.partial.csv");
    let t0 = std::time::Instant::now();
    let mut killed = false;
    while t0.elapsed() < TIMEOUT {
        let lines = std::fs::read_to_string(&journal).map_or(0, |t| t.lines().count());
        if lines >= 4 {
            g.kill();
            killed = true;
            break;
        }
        if g.wait_timeout(Duration::from_millis(5)).unwrap().is_some() {
            break;
        }
    }
    if killed {
        let partial = std::fs::read_to_string(&journal).unwrap();
        assert!(!d.join("results.csv").exists(), "killed before its results");
        let out = eha(&[SHARD_2, &["--resume"]].concat(), &d);
        assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
        assert!(out.stdout.contains("resuming: "), "{}", out.stdout);
        let kept = partial.lines().count() - 1;
        assert!(
            out.stdout
                .contains(&format!("resuming: {kept} of 21 entries had finished")),
            "{kept} rows journaled: {}",
            out.stdout
        );
    } else {
        // The run ended before it could be killed (a fast hour): nothing to interrupt.
        println!("the shard ended before the kill; resume checked on a finished shard only");
    }
    assert!(
        !journal.exists(),
        "the journal is removed once results.csv is written"
    );
    assert_eq!(
        rows_without_wall(&d),
        rows_without_wall(finished),
        "a resumed shard's rows are the uninterrupted shard's"
    );
}

#[test]
fn kill_campaign_records_every_trip_with_its_latency() {
    // The built-in kill campaign is meant for real time; its logical twin (same 100 entries, same seeded
    // times) runs in process in about a second.
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-campaign-kill").unwrap();
    let dir = tmp.path().join("kill");
    let out = eha(
        &["run", "kill", "--mode", "in-process", "--jobs", "2"],
        &dir,
    );
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    let results = json(dir.join("results.json"));
    let rows = results["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 100);
    let out = eha(
        &[
            "run",
            "kill",
            "--mode",
            "in-process",
            "--jobs",
            "2",
            "--fail-on",
            "missed",
            "--fail-on",
            "unexpected",
        ],
        &tmp.path().join("kill-fail-on"),
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "every kill as expected: {}",
        out.stdout
    );
    let mut times: Vec<f64> = Vec::new();
    for r in rows {
        assert_eq!(r["fault"], "controller_kill");
        assert_eq!(r["outcome"], "detected", "every kill detected: {r}");
        assert_eq!(r["expectation"], "met", "{r}");
        assert!(
            r["detection_latency_ticks"].is_u64(),
            "latency recorded: {r}"
        );
        let t = r["t_inject_s"].as_f64().unwrap();
        assert!((0.05..=0.3).contains(&t), "{t}");
        times.push(t);
    }
    times.sort_by(f64::total_cmp);
    times.dedup();
    assert!(
        times.len() > 90,
        "seeded random times, not one time: {}",
        times.len()
    );
    // Every trip is in the summary's table, with its latency.
    let summary = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    let trip_rows = summary
        .lines()
        .filter(|l| l.contains("| controller_kill |") && l.contains("| detected |"))
        .count();
    assert_eq!(trip_rows, 100, "every trip listed");
}

#[test]
fn bad_campaigns_exit_2_with_one_line() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-campaign-bad").unwrap();
    let base = "name = \"bad\"\nbase = \"paper-case\"\n";
    let cases = [
        (
            "unknown-field.toml",
            format!("{base}frobnicate = 1\n"),
            "frobnicate",
        ),
        (
            "unknown-kind.toml",
            format!("{base}[[faults]]\nkind = \"gremlins\"\ntimes_s = [0.5]\n"),
            "faults[0].kind",
        ),
        (
            "bad-magnitude.toml",
            format!(
                "{base}[[faults]]\nkind = \"dc_bus_sag\"\nmagnitudes = [1.5]\ntimes_s = [0.5]\n"
            ),
            "faults[0].magnitudes[0]",
        ),
        (
            "late-time.toml",
            format!("{base}[[faults]]\nkind = \"gust\"\nmagnitudes = [10.0]\ntimes_s = [30.0]\n"),
            "faults[0].times_s[0]",
        ),
        (
            "sweep-out-of-range.toml",
            format!("{base}[[sweep]]\npath = \"flight.altitude_m\"\nvalues = [5000.0, 20000.0]\n"),
            "flight.altitude_m",
        ),
        (
            "bad-base.toml",
            "name = \"bad\"\nbase = \"missing-base.toml\"\n".to_string(),
            "base",
        ),
        (
            "storm-in-grace.toml",
            format!(
                "{base}[[faults]]\nkind = \"overrun_storm\"\nmagnitudes = [2.0]\ntimes_s = [0.1]\nduration_s = 0.05\n"
            ),
            "interlock.overrun_grace_ms = 500",
        ),
        (
            "bad-expect.toml",
            format!("{base}[[faults]]\nkind = \"gust\"\ntimes_s = [0.5]\nexpect = [\"fine\"]\n"),
            "faults[0].expect[0]",
        ),
    ];
    for (file, text, needle) in cases {
        let path = tmp.path().join(file);
        std::fs::write(&path, text).unwrap();
        let out_dir = tmp.path().join(format!("{file}.out"));
        let out = eha(&["run", path.to_str().unwrap()], &out_dir);
        assert_eq!(out.status.code(), Some(2), "{file}: {}", out.stderr);
        let lines: Vec<&str> = out.stderr.lines().collect();
        assert_eq!(lines.len(), 1, "{file}: one line: {:?}", out.stderr);
        assert!(
            lines[0].contains(file),
            "{file}: names the file: {}",
            lines[0]
        );
        assert!(
            lines[0].contains(needle),
            "{file}: names {needle}: {}",
            lines[0]
        );
        assert!(
            !out_dir.exists(),
            "{file}: nothing written before validation"
        );
    }
    // Bad flags.
    for args in [
        vec!["run", "catalogue", "--shard", "3/2"],
        vec!["run", "catalogue", "--jobs", "0"],
        vec!["run", "catalogue", "--mode", "warp"],
        vec!["run", "catalogue", "--fail-on", "missed,errors"],
    ] {
        let out_dir = tmp.path().join("flags.out");
        let out = eha(&args, &out_dir);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", out.stderr);
        assert_eq!(
            tests::refusal_lines(&out.stderr).len(),
            1,
            "{args:?}: {}",
            out.stderr
        );
    }
}

#[test]
fn hang_campaign_detects_every_hang_as_declared_in_process() {
    // The built-in hang campaign is meant for real time; its logical twins run in process.
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-campaign-hang").unwrap();
    let dir = tmp.path().join("hang");
    let out = eha(
        &[
            "run",
            "hang",
            "--mode",
            "in-process",
            "--jobs",
            "2",
            "--fail-on",
            "missed",
            "--fail-on",
            "unexpected",
        ],
        &dir,
    );
    assert_eq!(out.status.code(), Some(0), "{}{}", out.stdout, out.stderr);
    let results = json(dir.join("results.json"));
    let rows = results["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 16);
    for r in rows {
        assert_eq!(r["outcome"], "detected", "every hang detected: {r}");
        assert_eq!(r["expectation"], "met", "{r}");
        let layer = if r["fault"] == "plant_hang" {
            "controller"
        } else {
            "plant"
        };
        assert_eq!(r["layer"], layer, "{r}");
    }
}
