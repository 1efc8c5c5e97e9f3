//! `eha soak` on the release binaries: a 20 s soak with 5 s intervals. Asserted: what holds whatever the
//! host does (every tick accounted for at both ends, the supervisor's counts equal the processes', no
//! dropped record, memory flat after warm-up, no project allocation in the loops, the interval log reads
//! back in the standard format, progress lines on stderr). Latency figures are reported, never asserted.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use serde_json::Value;
use tests::{release_bin, run_with_timeout, TempDir};

const TICKS: u64 = 200_000; // 20 s at 10 kHz.

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn soak_20s_accounts_for_every_tick_and_stays_flat() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-soak").unwrap();
    let out = base.path().join("soak");
    // run_with_timeout kills the supervisor by pid when it overruns; its children die with it
    // (their death signal), and the test's TempDir goes.
    let r = run_with_timeout(
        Command::new(release_bin("eha"))
            .args([
                "soak",
                "--duration",
                "20s",
                "--interval",
                "5s",
                "--rearm",
                "--out",
            ])
            .arg(&out),
        Duration::from_secs(120),
    );
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    // 0 = met its expectations, 1 = ran but did not (a trip on a loaded host): both ran to the end.
    assert!(
        matches!(r.status.code(), Some(0) | Some(1)),
        "{:?}: {} {}",
        r.status,
        r.stdout,
        r.stderr
    );
    let report: Value = serde_json::from_str(&read(&out, "report.json")).expect("report.json");
    let t = &report["timing"];
    let plant = &t["processes"]["plant"];
    let control = &t["processes"]["control"];
    // Every tick at both ends: the plant recorded each, the controller answered or skipped each.
    assert_eq!(u(&report["ticks"]), TICKS);
    assert_eq!(u(&t["merge"]["rows"]), TICKS);
    assert_eq!(u(&t["merge"]["misordered"]), 0);
    assert_eq!(u(&plant["records_written"]), TICKS);
    assert_eq!(u(&control["records_written"]) + u(&control["skips"]), TICKS);
    // The supervisor's counts (from the records) equal the processes' own.
    let c = &report["counters"];
    assert_eq!(c["late_commands"], plant["late_commands"]);
    assert_eq!(c["controller_skips"], control["skips"]);
    assert_eq!(u(&c["dropped_records"]), 0);
    assert_eq!(
        u(&plant["records_dropped"]) + u(&control["records_dropped"]),
        0
    );
    let soak = &report["soak"];
    assert_eq!(u(&soak["dropped_records"]), 0);
    assert_eq!(u(&soak["supervisor_rows_merged"]), TICKS);
    for who in ["plant", "control"] {
        let p = &soak["processes"][who];
        // The intervals' tick deltas add up to the ticks run (the status tick is the newest tick run).
        assert!(
            u(&p["ticks"]) + 20 >= TICKS && u(&p["ticks"]) <= TICKS,
            "{who}: {p}"
        );
        let growth = u(&p["rss_growth_kib_after_warmup"]);
        assert!(growth < 1024, "{who}: RSS grew {growth} KiB after warm-up");
        // No allocation by project code in the loop (iceoryx2's own per-send ones are counted apart).
        let a = &p["allocations"];
        assert_eq!(a["counting_active"], true, "{who}: {a}");
        assert_eq!(u(&a["loop_allocs"]), 0, "{who}: {a}");
        assert_eq!(u(&p["steady_state"]["loop_allocs"]), 0, "{who}");
        assert!(u(&p["steady_state"]["intervals"]) >= 2, "{who}: {p}");
    }
    // soak.csv: a header, then one row per process and interval.
    let csv = read(&out, "soak.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows.len() >= 8, "{csv}");
    assert!(rows.iter().all(|r| r.len() == header.len()), "{csv}");
    let intervals = soak["intervals"].as_array().expect("intervals");
    assert_eq!(intervals.len(), rows.len());
    // The interval log reads back with the standard reader, one entry per process and interval, and its
    // missed counts are the intervals' misses.
    let log = std::fs::read(out.join("soak.hlog")).expect("soak.hlog");
    let logged =
        latency::export::interval_log::read_interval_log(&log).expect("interval log parses");
    assert_eq!(logged.len(), rows.len());
    for (l, i) in logged.iter().zip(intervals) {
        assert_eq!(l.tag.as_deref(), i["process"].as_str());
        assert_eq!(l.missed, u(&i["misses"]));
        assert_eq!(l.histogram.len(), u(&i["samples"]));
    }
    for f in [
        "soak_latency.svg",
        "soak_misses.svg",
        "soak_rss.svg",
        "trace.csv",
        "schedule.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert!(
        !out.join("records.bin").exists(),
        "full-rate records only with --keep-records"
    );
    // Progress on stderr (stderr is a pipe): a line per 10 % of the 20 s, run time rising.
    let progress: Vec<f64> = r
        .stderr
        .lines()
        .filter_map(|l| l.strip_prefix("eha soak: "))
        .map(|l| {
            assert!(
                l.contains(" intervals, ") && l.contains(" misses, ") && l.contains(" trips, "),
                "{l}"
            );
            let (run, _) = l
                .split_once("/20.0 s run (")
                .unwrap_or_else(|| panic!("{l}"));
            run.parse().unwrap_or_else(|e| panic!("{e}: {l}"))
        })
        .collect();
    assert!(progress.len() >= 5, "progress lines: {}", r.stderr);
    assert!(progress.windows(2).all(|w| w[0] <= w[1]), "{}", r.stderr);
}
