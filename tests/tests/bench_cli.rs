//! `eha bench --loop` from the outside: bad arguments are refused in one line with exit code 2 before
//! anything runs, and a short run writes files that parse back, with ratios computed from its own numbers.
//! Nothing here asserts a latency figure (those are measured and reported, never asserted).

use std::process::Command;
use std::time::Duration;

use tests::{release_bin, run_with_timeout, TempDir};

fn eha() -> Command {
    Command::new(release_bin("eha"))
}

#[test]
fn bad_arguments_exit_2_with_one_line_naming_the_flag() {
    let cases: &[(&[&str], &str)] = &[
        (&["--period", "0us"], "--period"),
        (&["--period", "0"], "--period"),
        (&["--cpu", "4096"], "--cpu"),
        (&["--cpu", "x"], "--cpu"),
        (&["--priority", "150"], "--priority"),
        (&["--priority", "0"], "--priority"),
        (&["--duration", "10 parsecs"], "--duration"),
        (&["--duration", "ten"], "--duration"),
        (&["--duration", "-5s"], "--duration"),
        (&["--spin", "90us"], "--spin"),
    ];
    for (args, flag) in cases {
        let out = run_with_timeout(
            eha().arg("bench").arg("--loop").args(*args),
            Duration::from_secs(30),
        );
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", out.stderr);
        let lines: Vec<&str> = out.stderr.lines().collect();
        assert_eq!(lines.len(), 1, "{args:?}: one line, got {:?}", out.stderr);
        assert!(
            lines[0].contains(flag),
            "{args:?}: names {flag}: {}",
            lines[0]
        );
        assert!(!out.stderr.contains("panicked"), "{args:?}");
    }
}

#[test]
fn existing_output_directory_is_refused_untouched() {
    let dir = TempDir::new_in(&std::env::temp_dir(), "eha-bench-exists").unwrap();
    std::fs::write(dir.path().join("keep.txt"), "mine").unwrap();
    let out = run_with_timeout(
        eha()
            .args(["bench", "--loop", "--duration", "200ms", "--out"])
            .arg(dir.path()),
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert_eq!(
        std::fs::read_to_string(dir.path().join("keep.txt")).unwrap(),
        "mine"
    );
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn short_run_writes_files_and_ratios_from_its_own_numbers() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-bench-run").unwrap();
    let dir = base.path().join("out");
    let out = run_with_timeout(
        eha()
            .args([
                "bench",
                "--loop",
                "--duration",
                "600ms",
                "--slice",
                "100ms",
                "--json",
                "--out",
            ])
            .arg(&dir),
        Duration::from_secs(60),
    );
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    let report: serde_json::Value =
        serde_json::from_str(&out.stdout).expect("--json prints one object");
    let arms = report["arms"].as_array().unwrap();
    assert_eq!(arms.len(), 2);
    assert_eq!(arms[0]["name"], "bare");
    assert_eq!(arms[1]["name"], "executor");
    for a in arms {
        // 600 ms in 100 ms slices over two loops: 3 slices of 1000 wake-ups each, every one recorded.
        assert_eq!(a["slices"], 3);
        assert_eq!(a["wakes_expected"], 3000);
        assert_eq!(a["wake_latency"]["count"], 3000, "{a}");
        let s = &a["wake_latency"];
        let (min, p50, p99, max) = (
            s["min_ns"].as_u64().unwrap(),
            s["p50_ns"].as_u64().unwrap(),
            s["p99_ns"].as_u64().unwrap(),
            s["max_ns"].as_u64().unwrap(),
        );
        assert!(min <= p50 && p50 <= p99 && p99 <= max);
    }
    let ratio = &report["ratio_executor_vs_bare"];
    for (key, field) in [("p50", "p50_ns"), ("p99", "p99_ns"), ("p999", "p999_ns")] {
        let num = arms[1]["wake_latency"][field].as_u64().unwrap() as f64;
        let den = arms[0]["wake_latency"][field].as_u64().unwrap() as f64;
        if den > 0.0 {
            let r = ratio[key].as_f64().unwrap();
            assert!((r - num / den).abs() < 1e-12, "{key}: {r} vs {num}/{den}");
        }
    }
    for f in [
        "bare.percentiles.txt",
        "executor.percentiles.txt",
        "latency.hlog",
        "histogram.txt",
        "bench.json",
    ] {
        assert!(dir.join(f).is_file(), "{f} written");
    }
    // The percentile files and the interval log parse back and agree with the report.
    for name in ["bare", "executor"] {
        let text = std::fs::read_to_string(dir.join(format!("{name}.percentiles.txt"))).unwrap();
        let rows = latency::export::percentiles::parse_percentiles(&text).unwrap();
        assert_eq!(rows.last().unwrap().total_count, 3000, "{name}");
    }
    let log = std::fs::read(dir.join("latency.hlog")).unwrap();
    let intervals = latency::export::interval_log::read_interval_log(&log).unwrap();
    assert_eq!(intervals.len(), 6);
    for name in ["bare", "executor"] {
        let n: u64 = intervals
            .iter()
            .filter(|iv| iv.tag.as_deref() == Some(name))
            .map(|iv| iv.histogram.len())
            .sum();
        assert_eq!(n, 3000, "{name} intervals add up to the loop's count");
    }
    let hist = std::fs::read_to_string(dir.join("histogram.txt")).unwrap();
    let parsed = latency::export::cyclictest::parse_cyclictest_hist(&hist).unwrap();
    assert_eq!(parsed.bins.len(), 2);
    assert_eq!(parsed.total, vec![3000, 3000]);
}

#[test]
fn ipc_bench_ratio_comes_from_its_own_numbers() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-bench-ipc").unwrap();
    let dir = base.path().join("out");
    let out = run_with_timeout(
        eha()
            .args([
                "bench",
                "--ipc",
                "--duration",
                "1s",
                "--slice",
                "100ms",
                "--json",
                "--out",
            ])
            .arg(&dir),
        Duration::from_secs(120),
    );
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    let r: serde_json::Value = serde_json::from_str(&out.stdout).expect("--json prints one object");
    let arms = r["arms"].as_array().unwrap();
    assert_eq!(arms[0]["name"], "project");
    assert_eq!(arms[1]["name"], "raw");
    for (key, field) in [("p50", "p50_ns"), ("p99", "p99_ns"), ("p999", "p999_ns")] {
        let num = arms[0]["one_way"][field].as_u64().unwrap() as f64;
        let den = arms[1]["one_way"][field].as_u64().unwrap() as f64;
        if den > 0.0 {
            let ratio = r["ratio_project_vs_raw"][key].as_f64().unwrap();
            assert!((ratio - num / den).abs() < 1e-12, "{key}");
        }
    }
    for a in arms {
        assert!(a["one_way"]["count"].as_u64().unwrap() > 1000, "{a}");
    }
    assert!(dir.join("latency.hlog").is_file());
}
