//! `eha campaign`: the built-in catalogue campaign with `--jobs 2` writes its results and summary; the same
//! seed gives the same rows; shards merge into the unsharded result; the kill campaign (its logical twin,
//! in process) records every trip with its latency; bad campaign files exit 2 with one line.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use tests::{release_bin, run_with_timeout, Finished, TempDir};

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

fn json(path: PathBuf) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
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
    assert_eq!(rows.len(), 38, "one entry per fault kind of the catalogue");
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
        if outcome == "detected" {
            assert!(r["layer"].is_string() && r["trip_tick"].is_u64(), "{r}");
        }
        assert!(r["max_chamber_pressure_bar"].as_f64().unwrap() > 0.0);
        assert!(r["final_surface_angle_deg"].as_f64().is_some());
    }
    // A killed controller is detected (by whichever layer sees it first).
    let kill = rows
        .iter()
        .find(|r| r["fault"] == "controller_kill")
        .unwrap();
    assert_eq!(kill["outcome"], "detected", "{kill}");
    let summary = std::fs::read_to_string(a.join("summary.md")).unwrap();
    for needle in [
        "Outcome matrix",
        "Detection latency per fault kind",
        "Every trip",
        "controller_kill",
    ] {
        assert!(summary.contains(needle), "summary has {needle}");
    }

    // Same seed, same rows.
    let b = tmp.path().join("b");
    let out = eha(&["run", "catalogue", "--jobs", "1"], &b);
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    assert_eq!(rows_without_wall(&a), rows_without_wall(&b));

    // Shards 1/2 and 2/2, merged == unsharded.
    let s1 = tmp.path().join("s1");
    let s2 = tmp.path().join("s2");
    for (dir, shard) in [(&s1, "1/2"), (&s2, "2/2")] {
        let out = eha(&["run", "catalogue", "--jobs", "2", "--shard", shard], dir);
        assert_eq!(out.status.code(), Some(0), "{shard}: {}", out.stderr);
        let info = json(dir.join("shard.json"));
        assert_eq!(info["entries_total"], 38);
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
    assert_eq!(
        std::fs::read_to_string(m.join("summary.md")).unwrap(),
        summary,
        "the same summary"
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
    assert!(out.stderr.contains("disjoint"), "{}", out.stderr);
    let out = run_with_timeout(
        Command::new(release_bin("eha"))
            .args(["campaign", "merge"])
            .arg(&s1)
            .arg("--out")
            .arg(&again),
        TIMEOUT,
    );
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert!(out.stderr.contains("missing"), "{}", out.stderr);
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
    let mut times: Vec<f64> = Vec::new();
    for r in rows {
        assert_eq!(r["fault"], "controller_kill");
        assert_eq!(r["outcome"], "detected", "every kill detected: {r}");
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
