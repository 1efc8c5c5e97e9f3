//! Progress on stderr, on the release `eha`: `eha campaign run catalogue --jobs 2 --json` keeps stdout one
//! JSON object and writes JSON progress lines to stderr whose counts rise to 42/42; without `--json` the
//! lines are text (`eha campaign: N/M entries (P %), F failures, ...`), one per 10 % and a last at M/M;
//! `--quiet` leaves stderr empty; on a terminal (`script`) a bar is drawn instead; a sim stays silent
//! unless it lasts over 2 s of wall time (then its lines end at 100 %). Elapsed times and ETAs are read,
//! never asserted.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use serde_json::Value;
use tests::{release_bin, run_with_timeout, Finished, TempDir};

const TIMEOUT: Duration = Duration::from_secs(300);

fn campaign(args: &[&str], out: &Path) -> Finished {
    run_with_timeout(
        Command::new(release_bin("eha"))
            .args(["campaign", "run"])
            .args(args)
            .arg("--out")
            .arg(out),
        TIMEOUT,
    )
}

/// A campaign of 5 short entries (a nominal one and four gusts).
fn small_campaign(dir: &Path) -> String {
    let path = dir.join("small.toml");
    std::fs::write(
        &path,
        "name = \"small\"\nbase = \"paper-case\"\n[[faults]]\nkind = \"gust\"\nmagnitudes = [5.0, 10.0]\ntimes_s = [0.5, 1.0]\n",
    )
    .unwrap();
    path.to_str().unwrap().to_string()
}

/// The (done, total) of each text progress line of `eha campaign`.
fn text_counts(stderr: &str) -> Vec<(u64, u64)> {
    stderr
        .lines()
        .map(|l| {
            let rest = l
                .strip_prefix("eha campaign: ")
                .unwrap_or_else(|| panic!("not a progress line: {l:?}"));
            let count = rest.split(' ').next().unwrap();
            let (d, t) = count.split_once('/').unwrap();
            assert!(
                rest.contains(" entries (")
                    && rest.contains(" failures, ")
                    && rest.contains(" eta "),
                "{l}"
            );
            (d.parse().unwrap(), t.parse().unwrap())
        })
        .collect()
}

fn assert_rising_to(counts: &[(u64, u64)], total: u64, stderr: &str) {
    assert!(counts.len() >= 2, "a line per 10 %: {stderr}");
    assert!(counts.iter().all(|&(_, t)| t == total), "{stderr}");
    assert!(
        counts.windows(2).all(|w| w[0].0 <= w[1].0),
        "counts rise: {stderr}"
    );
    assert_eq!(
        counts.last().map(|c| c.0),
        Some(total),
        "ends at {total}/{total}: {stderr}"
    );
}

#[test]
fn campaign_progress_is_on_stderr_and_json_stdout_is_unchanged() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-progress").unwrap();
    let out = campaign(
        &["catalogue", "--jobs", "2", "--json"],
        &tmp.path().join("json"),
    );
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    let account: Value = serde_json::from_str(&out.stdout)
        .unwrap_or_else(|e| panic!("stdout is one JSON object ({e}): {}", out.stdout));
    assert!(account.is_object(), "{account}");
    // Under --json every stderr line is a JSON object: the progress lines.
    let mut counts = Vec::new();
    let mut failures = Vec::new();
    for l in out.stderr.lines() {
        let v: Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l:?}"));
        let p = &v["progress"];
        assert_eq!(p["command"], "campaign", "{l}");
        assert_eq!(p["unit"], "entries", "{l}");
        assert!(p["elapsed_s"].is_f64(), "{l}");
        counts.push((p["done"].as_u64().unwrap(), p["total"].as_u64().unwrap()));
        failures.push(p["failures"].as_u64().unwrap());
    }
    assert_rising_to(&counts, 42, &out.stderr);
    assert!(failures.windows(2).all(|w| w[0] <= w[1]), "{}", out.stderr);
    // The last line's failures are the entries not as expected or in error.
    let rows: Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("json/results.json")).unwrap(),
    )
    .unwrap();
    let failed = rows["rows"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["expectation"] == "not_met" || r["outcome"] == "error")
        .count() as u64;
    assert_eq!(failures.last().copied(), Some(failed), "{}", out.stderr);

    // --quiet: nothing on stderr, the same stdout.
    let quiet = campaign(
        &["catalogue", "--jobs", "2", "--json", "--quiet"],
        &tmp.path().join("quiet"),
    );
    assert_eq!(quiet.status.code(), Some(0), "{}", quiet.stderr);
    assert_eq!(quiet.stderr, "", "--quiet: no progress");
    let q: Value = serde_json::from_str(&quiet.stdout).expect("stdout is one JSON object");
    assert_eq!(q["entries"], account["entries"]);
}

#[test]
fn text_lines_without_json_and_a_bar_on_a_terminal() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-progress-text").unwrap();
    let file = small_campaign(tmp.path());
    let out = campaign(&[&file, "--jobs", "1"], &tmp.path().join("text"));
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    let counts = text_counts(&out.stderr);
    let total = counts.first().map_or(0, |c| c.1);
    assert!(total >= 2, "{}", out.stderr);
    assert_rising_to(&counts, total, &out.stderr);
    assert!(
        !out.stdout.contains("eha campaign: "),
        "progress stays off stdout"
    );

    // On a terminal: the bar (drawn and cleared on the pty, which `script` copies to its stdout).
    let eha = release_bin("eha");
    let cmd = format!(
        "{} campaign run {file} --jobs 1 --out {}",
        eha.display(),
        tmp.path().join("tty").display()
    );
    let tty = run_with_timeout(
        Command::new("script").args(["-qec", &cmd, "/dev/null"]),
        TIMEOUT,
    );
    assert_eq!(tty.status.code(), Some(0), "{}\n{}", tty.stdout, tty.stderr);
    assert!(
        tty.stdout.contains("eha campaign [") && tty.stdout.contains(" entries ("),
        "a bar on the terminal: {:?}",
        tty.stdout
    );
    assert!(
        !tty.stdout.contains("eha campaign: "),
        "no text lines on a terminal: {:?}",
        tty.stdout
    );
}

#[test]
fn a_sim_shows_progress_only_past_2_s() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-progress-sim").unwrap();
    let sim = |args: &[&str], out: &str| {
        let f = run_with_timeout(
            Command::new(release_bin("eha"))
                .arg("sim")
                .args(args)
                .arg("--out")
                .arg(tmp.path().join(out)),
            TIMEOUT,
        );
        assert_eq!(f.status.code(), Some(0), "{}", f.stderr);
        let report: Value = serde_json::from_str(
            &std::fs::read_to_string(tmp.path().join(out).join("report.json")).unwrap(),
        )
        .unwrap();
        (f, report["wall_s"].as_f64().unwrap())
    };
    // paper-case (3 s) runs in well under 2 s: silent, and stdout is the one JSON report.
    let (short, wall) = sim(&["paper-case", "--json"], "short");
    serde_json::from_str::<Value>(&short.stdout).expect("one JSON object");
    if wall < 1.9 {
        assert_eq!(short.stderr, "", "a short sim shows no progress");
    }
    // The same scenario over 60 s runs for seconds: lines once 2 s have passed, the last at 100 %
    // (asserted only when it did last that long: wall times are the machine's).
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../supervisor/scenarios/paper-case.toml"),
    )
    .unwrap()
    .replace("duration_s = 3.0", "duration_s = 60.0")
    .replace("name = \"paper-case\"", "name = \"long\"");
    let file = tmp.path().join("long.toml");
    std::fs::write(&file, text).unwrap();
    let (long, wall) = sim(&[file.to_str().unwrap()], "long");
    let lines: Vec<&str> = long.stderr.lines().collect();
    assert!(
        lines.iter().all(|l| l.starts_with("eha sim: ")),
        "{}",
        long.stderr
    );
    if wall > 2.5 {
        assert!(
            lines
                .last()
                .is_some_and(|l| l
                    .starts_with("eha sim: 600000/600000 ticks (100 %), 60.0/60.0 s simulated, ")),
            "{}",
            long.stderr
        );
    }
    let (quiet, _) = sim(&[file.to_str().unwrap(), "--quiet"], "quiet");
    assert_eq!(quiet.stderr, "", "--quiet: no progress");
}
