//! `eha bench` from the outside: bad arguments are refused in one line with exit code 2 before anything
//! runs, and short runs (one part, and the whole suite) write files that parse back (percentile files,
//! interval logs, cyclictest-format histograms; with HistogramLogProcessor too when Debian's
//! libhdrhistogram-java is installed), with ratios computed from the same run's numbers.
//! Nothing here asserts a latency figure (those are measured and reported, never asserted).

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use tests::{release_bin, run_with_timeout, TempDir};

fn eha() -> Command {
    Command::new(release_bin("eha"))
}

/// Runs `eha bench ARGS --json --out DIR` and returns the one JSON object it prints; a non-zero exit fails
/// the test with the command's stderr.
fn bench_json(args: &[&str], dir: &Path, timeout: Duration) -> serde_json::Value {
    let out = run_with_timeout(
        eha()
            .arg("bench")
            .args(args)
            .args(["--json", "--out"])
            .arg(dir),
        timeout,
    );
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    serde_json::from_str(&out.stdout).expect("--json prints one object")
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
        (&["--rate", "10"], "--rate"),
        (&["--rate", "3kHz"], "--rate"),
        (&["--rate", "1GHz"], "--rate"),
        (&["--rate", "10kHz", "--period", "100us"], "--rate"),
        (&["--load", "heavy"], "--load"),
        (&["--loop", "--load", "x"], "--load"),
        (&["--e2e", "--duration", "1ms"], "--duration"),
    ];
    for (args, flag) in cases {
        let out = run_with_timeout(eha().arg("bench").args(*args), Duration::from_secs(30));
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", out.stderr);
        let lines = tests::refusal_lines(&out.stderr);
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
fn stress_ng_load_is_refused_where_stress_ng_is_not_on_path() {
    // A PATH without stress-ng, whether or not this machine has it: the refusal is what is tested.
    let empty = TempDir::new_in(&std::env::temp_dir(), "eha-no-stress-ng").unwrap();
    let out = run_with_timeout(
        eha()
            .env("PATH", empty.path())
            .args(["bench", "--load", "stress-ng", "--duration", "1s"]),
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert_eq!(out.stderr.lines().count(), 1, "{}", out.stderr);
    assert!(out.stderr.contains("--load stress-ng"), "{}", out.stderr);
}

#[test]
fn stress_ng_load_runs_under_the_loop_part_and_is_described() {
    assert!(
        on_path("stress-ng"),
        "stress-ng is not installed: this test runs `eha bench --load stress-ng` (.ci/run installs it: \
         apt-get install stress-ng)"
    );
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-bench-stress").unwrap();
    let dir = base.path().join("out");
    let r = bench_json(
        &[
            "--loop",
            "--load",
            "stress-ng",
            "--duration",
            "300ms",
            "--slice",
            "100ms",
        ],
        &dir,
        Duration::from_secs(120),
    );
    assert_eq!(r["load"]["kind"], "stress-ng", "{}", r["load"]);
    let what = r["load"]["what"].as_str().unwrap_or("");
    assert!(what.starts_with("stress-ng --cpu "), "{}", r["load"]);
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

/// `num / den` of two summaries' fields equals the report's ratio, at every percentile the report has.
fn check_ratios(ratio: &serde_json::Value, num: &serde_json::Value, den: &serde_json::Value) {
    for (key, field) in [
        ("max", "max_ns"),
        ("p9999", "p9999_ns"),
        ("p999", "p999_ns"),
        ("p99", "p99_ns"),
        ("p90", "p90_ns"),
        ("p50", "p50_ns"),
    ] {
        let n = num[field].as_u64().unwrap() as f64;
        let d = den[field].as_u64().unwrap() as f64;
        if d > 0.0 {
            let r = ratio[key]
                .as_f64()
                .unwrap_or_else(|| panic!("{key} in {ratio}"));
            assert!((r - n / d).abs() < 1e-12, "{key}: {r} vs {n}/{d}");
        } else {
            assert!(ratio[key].is_null(), "{key}: no baseline, no ratio");
        }
    }
}

/// The files of one part parse back: each named percentile file's total is `counts[name]`, the interval
/// log's intervals tagged `name` add up to it, the cyclictest-format columns total `columns`, and both plots
/// are SVG.
fn check_part_files(dir: &Path, counts: &[(&str, u64)], columns: &[u64]) {
    for (name, count) in counts {
        let text = std::fs::read_to_string(dir.join(format!("{name}.percentiles.txt")))
            .unwrap_or_else(|e| panic!("{name}.percentiles.txt in {}: {e}", dir.display()));
        let d = latency::export::percentiles::parse_percentile_distribution(&text).unwrap();
        assert_eq!(d.footer.total_count, *count, "{name}");
        if *count > 0 {
            assert_eq!(d.rows.last().unwrap().total_count, *count, "{name}");
        }
    }
    let log = std::fs::read(dir.join("latency.hlog")).unwrap();
    let intervals = latency::export::interval_log::read_interval_log(&log).unwrap();
    for (name, count) in counts {
        let tagged: Vec<_> = intervals
            .iter()
            .filter(|iv| iv.tag.as_deref() == Some(*name))
            .collect();
        if tagged.is_empty() {
            continue; // not every percentile file has an interval (the ipc forward figure)
        }
        let n: u64 = tagged.iter().map(|iv| iv.histogram.len()).sum();
        assert_eq!(n, *count, "{name}: intervals add up to the figure's count");
    }
    let hist = std::fs::read_to_string(dir.join("histogram.txt")).unwrap();
    let parsed = latency::export::cyclictest::parse_cyclictest_hist(&hist).unwrap();
    // cyclictest's Total counts the bins; samples beyond the last bin are the overflows.
    let samples: Vec<u64> = parsed
        .total
        .iter()
        .zip(&parsed.overflows)
        .map(|(t, o)| t + o)
        .collect();
    assert_eq!(samples, columns, "{}", dir.display());
    for svg in ["percentiles.svg", "histogram.svg"] {
        let text = std::fs::read_to_string(dir.join(svg)).unwrap();
        assert!(text.contains("<svg"), "{svg}");
    }
}

/// Debian's HdrHistogram jar, when installed with a java to run it.
fn hdrhistogram_jar() -> Option<std::path::PathBuf> {
    let jar = Path::new("/usr/share/java/hdrhistogram.jar");
    let java = Command::new("java").arg("-version").output().ok()?;
    (jar.is_file() && java.status.success()).then(|| jar.to_path_buf())
}

/// HistogramLogProcessor reads our interval log: its percentile output for `tag` has the expected count.
fn check_with_histogram_log_processor(jar: &Path, hlog: &Path, tag: &str, count: u64) {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-hlp").unwrap();
    let outp = base.path().join("out");
    let f = run_with_timeout(
        Command::new("java")
            .arg("-cp")
            .arg(jar)
            .arg("org.HdrHistogram.HistogramLogProcessor")
            .arg("-i")
            .arg(hlog)
            .args(["-tag", tag, "-outputValueUnitRatio", "1000", "-o"])
            .arg(&outp),
        Duration::from_secs(60),
    );
    assert_eq!(f.status.code(), Some(0), "{}", f.stderr);
    let hgrm = std::fs::read_to_string(base.path().join("out.hgrm")).unwrap();
    // It heads its distribution with `#[...]` lines (interval covered, start time).
    let hgrm: String = hgrm
        .lines()
        .skip_while(|l| l.starts_with("#["))
        .map(|l| format!("{l}\n"))
        .collect();
    let d = latency::export::percentiles::parse_percentile_distribution(&hgrm)
        .unwrap_or_else(|e| panic!("HistogramLogProcessor's .hgrm: {e}\n{hgrm}"));
    assert_eq!(d.footer.total_count, count, "{tag}");
}

fn count(summary: &serde_json::Value) -> u64 {
    summary["count"].as_u64().unwrap()
}

#[test]
fn loop_part_writes_files_and_ratios_from_its_own_numbers() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-bench-run").unwrap();
    let dir = base.path().join("out");
    let report = bench_json(
        &["--loop", "--duration", "600ms", "--slice", "100ms"],
        &dir,
        Duration::from_secs(60),
    );
    assert_eq!(report["config"]["parts"], serde_json::json!(["loop"]));
    assert!(report["machine"]["kernel"].is_string());
    let part = &report["parts"]["loop"];
    let arms = part["arms"].as_array().unwrap();
    assert_eq!(arms.len(), 2);
    assert_eq!(arms[0]["name"], "bare");
    assert_eq!(arms[1]["name"], "executor");
    // 600 ms in 100 ms slices over two loops: 3 slices of 1000 wake-ups each, every one recorded; with
    // cyclictest installed it is a third loop of the rotation, and the rotation runs 5 times at least.
    let slices: u64 = if part["cyclictest"] == "not installed" {
        3
    } else {
        5
    };
    let wakes = slices * 1000;
    for a in arms {
        assert_eq!(a["slices"], slices);
        assert_eq!(a["wakes_expected"], wakes);
        assert_eq!(a["wake_latency"]["count"], wakes, "{a}");
        let s = &a["wake_latency"];
        let (min, p50, p99, max) = (
            s["min_ns"].as_u64().unwrap(),
            s["p50_ns"].as_u64().unwrap(),
            s["p99_ns"].as_u64().unwrap(),
            s["max_ns"].as_u64().unwrap(),
        );
        assert!(min <= p50 && p50 <= p99 && p99 <= max);
    }
    check_ratios(
        &part["ratio_executor_vs_bare"],
        &arms[1]["wake_latency"],
        &arms[0]["wake_latency"],
    );
    // The goals judge the same ratios.
    let goals = report["goals"].as_array().unwrap();
    assert_eq!(goals.len(), 2);
    assert_eq!(goals[0]["value"], part["ratio_executor_vs_bare"]["p99"]);
    assert_eq!(goals[1]["value"], part["ratio_executor_vs_bare"]["p999"]);
    for g in goals {
        let met = g["value"].as_f64().is_some_and(|v| v <= 1.1);
        assert_eq!(g["met"], met, "{g}");
    }
    assert!(dir.join("bench.json").is_file());
    assert!(dir.join("summary.txt").is_file());
    check_part_files(
        &dir.join("loop"),
        &[("bare", wakes), ("executor", wakes)],
        &[wakes, wakes],
    );
}

#[test]
#[ignore = "needs HistogramLogProcessor (libhdrhistogram-java and a java runtime), which .ci/run does not \
            install; run with --ignored where they are"]
fn interval_logs_read_in_histogram_log_processor() {
    let jar = hdrhistogram_jar().expect(
        "HistogramLogProcessor is not installed: apt-get install libhdrhistogram-java default-jre-headless",
    );
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-bench-hlog").unwrap();
    let dir = base.path().join("out");
    let report = bench_json(
        &["--loop", "--e2e", "--duration", "300ms", "--slice", "100ms"],
        &dir,
        Duration::from_secs(60),
    );
    for arm in report["parts"]["loop"]["arms"].as_array().unwrap() {
        let tag = arm["name"].as_str().unwrap();
        let wakes = count(&arm["wake_latency"]);
        check_with_histogram_log_processor(&jar, &dir.join("loop/latency.hlog"), tag, wakes);
    }
    let round_trip = &report["parts"]["e2e"]["figures"][0];
    assert_eq!(round_trip["name"], "plant.round_trip");
    check_with_histogram_log_processor(
        &jar,
        &dir.join("e2e/latency.hlog"),
        "plant.round_trip",
        count(&round_trip["summary"]),
    );
}

/// `name` on PATH, as `eha bench` looks for cyclictest and stress-ng.
fn on_path(name: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(name).is_file()))
}

#[test]
fn loop_part_runs_cyclictest_alternately_and_reports_its_slices_and_ratios() {
    assert!(
        on_path("cyclictest"),
        "cyclictest is not installed: this test runs it beside the loops (.ci/run installs it: apt-get \
         install rt-tests)"
    );
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-bench-ct").unwrap();
    let dir = base.path().join("out");
    let out = run_with_timeout(
        eha()
            .args([
                "bench",
                "--loop",
                "--duration",
                "300ms",
                "--slice",
                "100ms",
                "--out",
            ])
            .arg(&dir),
        Duration::from_secs(120),
    );
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    assert!(out.stdout.contains("beside cyclictest"), "{}", out.stdout);
    let text = std::fs::read_to_string(dir.join("bench.json")).unwrap();
    let report: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(
        report["pm_qos"]["requested_us"] == 0,
        "{}",
        report["pm_qos"]
    );
    let part = &report["parts"]["loop"];
    let ct = &part["cyclictest"];
    assert!(ct.is_object(), "{ct}");
    let args: Vec<&str> = ct["arguments"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|a| a.as_str())
        .collect();
    // The loops' CPU, priority and interval, as many wake-ups per slice as theirs (100 ms at 100 us).
    let cfg = &part["config"];
    for want in [
        format!("-p{}", cfg["priority"]),
        format!("-a{}", cfg["cpu"]),
        "-i100".to_string(),
        "-l1000".to_string(),
        "-t1".to_string(),
        "-m".to_string(),
    ] {
        assert!(args.contains(&want.as_str()), "{want} in {args:?}");
    }
    assert!(
        !args.contains(&"--laptop"),
        "PM QoS on: cyclictest holds it too"
    );
    // At least 5 rotations, one cyclictest slice in each, of the same wake-ups as the others'.
    let rounds = ct["rounds"].as_array().unwrap();
    assert_eq!(ct["slices"], 5);
    assert_eq!(rounds.len(), 5);
    for a in part["arms"].as_array().unwrap() {
        assert_eq!(a["slices"], 5, "{a}");
    }
    let samples = ct["samples"].as_u64().unwrap();
    assert!(
        samples >= 5 * 1000,
        "cyclictest -l counts wake-ups: {samples}"
    );
    for (i, r) in rounds.iter().enumerate() {
        assert_eq!(r["round"], i as u64 + 1);
        for who in ["bare", "executor", "cyclictest"] {
            let f = &r[who];
            assert!(f["samples"].as_u64().unwrap() >= 1000, "{who}: {f}");
            for k in ["p50_us", "p99_us", "p999_us", "max_us"] {
                // A number, or "> max" for a percentile among cyclictest's overflows.
                assert!(
                    f[k].is_u64() || f[k].as_str().is_some_and(|t| t.starts_with("> ")),
                    "{who} {k}: {f}"
                );
            }
        }
        for ratio in ["executor_vs_cyclictest", "executor_vs_bare"] {
            for k in ["p50", "p99", "p999", "max"] {
                assert!(
                    r[ratio][k].is_f64() || r[ratio][k].is_null(),
                    "{ratio} {k}: {r}"
                );
            }
        }
    }
    for spread in ["spread_executor_vs_cyclictest", "spread_executor_vs_bare"] {
        for k in ["p50", "p99", "p999", "max"] {
            let s = &ct[spread][k];
            let n = s["n"].as_u64().unwrap();
            assert!(n <= 5, "{spread} {k}: {s}");
            if n > 0 {
                let (lo, mid, hi) = (
                    s["min"].as_f64().unwrap(),
                    s["median"].as_f64().unwrap(),
                    s["max"].as_f64().unwrap(),
                );
                assert!(lo <= mid && mid <= hi, "{spread} {k}: {s}");
            }
        }
    }
    assert!(ct["overall"]["executor_vs_cyclictest"].is_object());
    assert!(
        ct["missed_periods"].is_null(),
        "cyclictest does not count them"
    );
    let summary = std::fs::read_to_string(dir.join("summary.txt")).unwrap();
    assert!(summary.contains("executor/cyclictest"), "{summary}");
}

#[test]
fn short_suite_writes_every_part_and_ratios_from_its_own_numbers() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-bench-suite").unwrap();
    let dir = base.path().join("out");
    let r = bench_json(
        &["--duration", "1s", "--slice", "100ms", "--rate", "20kHz"],
        &dir,
        Duration::from_secs(240),
    );
    assert_eq!(
        r["config"]["parts"],
        serde_json::json!(["loop", "ipc", "e2e"])
    );
    assert_eq!(r["config"]["period_ns"], 50_000);
    assert_eq!(r["load"]["kind"], "none");
    // The JSON written and the JSON printed are the same report.
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("bench.json")).unwrap()).unwrap();
    assert_eq!(written, r);

    // loop: 1 s in 100 ms slices over two loops at 50 us: 5 slices of 2000 wake-ups each.
    let lp = &r["parts"]["loop"];
    let arms = lp["arms"].as_array().unwrap();
    for a in arms {
        assert_eq!(count(&a["wake_latency"]), 10_000, "{a}");
    }
    check_ratios(
        &lp["ratio_executor_vs_bare"],
        &arms[1]["wake_latency"],
        &arms[0]["wake_latency"],
    );
    check_part_files(
        &dir.join("loop"),
        &[("bare", 10_000), ("executor", 10_000)],
        &[10_000, 10_000],
    );

    // ipc: project over raw, one-way and round trip, from the same run.
    let ipc = &r["parts"]["ipc"];
    let arms = ipc["arms"].as_array().unwrap();
    assert_eq!(arms[0]["name"], "project");
    assert_eq!(arms[1]["name"], "raw");
    check_ratios(
        &ipc["ratio_project_vs_raw"],
        &arms[0]["one_way"],
        &arms[1]["one_way"],
    );
    check_ratios(
        &ipc["ratio_round_trip_project_vs_raw"],
        &arms[0]["round_trip"],
        &arms[1]["round_trip"],
    );
    let (p, w) = (count(&arms[0]["one_way"]), count(&arms[1]["one_way"]));
    assert!(p > 1000 && w > 1000);
    assert_eq!(count(&arms[0]["round_trip"]), p);
    check_part_files(
        &dir.join("ipc"),
        &[
            ("project", p),
            ("raw", w),
            ("project-round-trip", p),
            ("raw-round-trip", w),
        ],
        &[p, w, p, w],
    );

    // e2e: the figures read back from the two-process run equal the run's own histograms.
    let e2e = &r["parts"]["e2e"];
    let figures = e2e["figures"].as_array().unwrap();
    let names: Vec<&str> = figures
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "plant.round_trip",
            "plant.command_age",
            "plant.wake",
            "plant.exec",
            "control.wake",
            "control.exec",
            "control.sample_age"
        ]
    );
    let run_dir = Path::new(e2e["run_dir"].as_str().unwrap());
    let own: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run_dir.join("plant.histograms.json")).unwrap(),
    )
    .unwrap();
    for (fig, key) in [
        (0, "round_trip"),
        (1, "command_age"),
        (2, "wake"),
        (3, "exec"),
    ] {
        let s = &figures[fig]["summary"];
        for field in ["count", "min_ns", "p50_ns", "p99_ns", "p999_ns", "max_ns"] {
            assert_eq!(s[field], own[key][field], "{key}.{field}");
        }
    }
    // A late command is a missed period of the sensor -> applied figure.
    assert_eq!(
        figures[0]["summary"]["missed"],
        e2e["counters"]["late_commands"]
    );
    // 1 s at 20 kHz.
    assert_eq!(e2e["ticks"], 20_000);
    let counts: Vec<(&str, u64)> = figures
        .iter()
        .map(|f| (f["name"].as_str().unwrap(), count(&f["summary"])))
        .collect();
    let columns: Vec<u64> = counts
        .iter()
        .filter(|(n, _)| !n.ends_with(".exec"))
        .map(|c| c.1)
        .collect();
    check_part_files(&dir.join("e2e"), &counts, &columns);
    let summary = std::fs::read_to_string(dir.join("summary.txt")).unwrap();
    assert!(summary.contains("machine: "), "{summary}");
}
