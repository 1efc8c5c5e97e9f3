//! The determinism contract and the housekeeping of `eha run`, on the release binaries. Real-time runs
//! assert only what holds whatever the host does (every tick accounted for, the supervisor's counts equal
//! the processes', replay identical); tracking accuracy is asserted in lockstep.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use serde_json::Value;
use tests::{release_bin, report, run_with_timeout, spawn_run, wait_gone, ChildGuard, TempDir};

fn eha() -> Command {
    Command::new(release_bin("eha"))
}

fn run_json(args: &[&str], out: &Path) -> (Option<i32>, Value) {
    let args: Vec<&str> = args.iter().copied().chain(["--json"]).collect();
    let (r, rep) = tests::run_with_report(&args, out);
    (r.status.code(), rep)
}

#[test]
fn lockstep_hash_equals_in_process_hash() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-lockstep").unwrap();
    for scenario in ["paper-case", "fault-pump-leakage"] {
        let (c1, sim) = run_json(
            &["sim", scenario],
            &base.path().join(format!("{scenario}-sim")),
        );
        let (c2, ls) = run_json(
            &["run", scenario, "--mode", "lockstep"],
            &base.path().join(format!("{scenario}-ls")),
        );
        assert_eq!((c1, c2), (Some(0), Some(0)), "{scenario}: both pass");
        assert_eq!(sim["mode"], "in-process");
        assert_eq!(ls["mode"], "lockstep");
        assert_eq!(
            sim["trace_blake3"], ls["trace_blake3"],
            "{scenario}: contract 1"
        );
        assert_eq!(ls["counters"]["late_commands"], 0);
        assert_eq!(ls["counters"]["controller_skips"], 0);
        assert_eq!(ls["counters"]["dropped_records"], 0);
        // Tracking accuracy, asserted in lockstep.
        for sp in ls["setpoints"].as_array().unwrap() {
            assert!(
                sp["steady_state_error_deg"].as_f64().unwrap().abs() <= 0.02,
                "{sp}"
            );
        }
    }
}

#[test]
fn realtime_run_accounts_for_every_tick_and_replays_identically() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-rt").unwrap();
    let rt_dir = base.path().join("rt");
    let (code, rt) = run_json(&["run", "paper-case"], &rt_dir);
    assert_eq!(rt["mode"], "realtime");
    let ticks = rt["ticks"].as_u64().unwrap();
    assert_eq!(ticks, 30_000);
    let c = &rt["counters"];
    let p = &rt["timing"]["processes"];
    // Every tick accounted for, at both ends.
    assert_eq!(
        rt["timing"]["merge"]["rows"].as_u64(),
        Some(ticks),
        "every tick recorded"
    );
    assert_eq!(rt["timing"]["merge"]["misordered"].as_u64(), Some(0));
    assert_eq!(p["plant"]["records_written"].as_u64(), Some(ticks));
    let skips = c["controller_skips"].as_u64().unwrap();
    assert_eq!(
        p["control"]["records_written"].as_u64(),
        Some(ticks - skips),
        "answered + skipped = ticks"
    );
    // The supervisor's counts (from the records) equal the processes' own.
    assert_eq!(c["late_commands"], p["plant"]["late_commands"]);
    assert_eq!(c["controller_skips"], p["control"]["skips"]);
    assert_eq!(c["dropped_records"].as_u64(), Some(0));
    assert_eq!(p["plant"]["exit"], "eha-plant exited 0");
    assert_eq!(p["control"]["exit"], "eha-control exited 0");
    // Nothing of the run is left in iceoryx2: its services (the event services too) and its nodes.
    let run =
        rt_core::contract::channels::RunId::new(rt["timing"]["run_id"].as_str().unwrap()).unwrap();
    assert_eq!(
        rt_core::ipc::list_run_services(&run).unwrap(),
        Vec::<String>::new(),
        "services of run {run} left"
    );
    assert!(
        rt_core::ipc::list_run_nodes(&run).unwrap().is_empty(),
        "nodes of run {run} left"
    );
    // Replay reproduces it, misses or not (contract 3).
    let r = run_with_timeout(eha().arg("replay").arg(&rt_dir), Duration::from_secs(120));
    assert_eq!(r.status.code(), Some(0), "{} {}", r.stdout, r.stderr);
    assert_eq!(
        r.stdout.trim(),
        format!("identical {}", rt["trace_blake3"].as_str().unwrap())
    );
    // A run with no miss at all has the lockstep hash (contract 2); asserted only on such runs.
    let clean = c["late_commands"] == 0
        && c["controller_skips"] == 0
        && rt["interlock"]["tripped"] == false;
    if clean {
        let (_, ls) = run_json(
            &["run", "paper-case", "--mode", "lockstep"],
            &base.path().join("ls"),
        );
        assert_eq!(rt["trace_blake3"], ls["trace_blake3"]);
    } else {
        eprintln!(
            "real-time run had {} late commands and {} skips: contract 2 not checkable on this run",
            c["late_commands"], c["controller_skips"]
        );
    }
    let _ = code;
}

#[test]
fn replay_of_a_tampered_schedule_names_the_first_difference() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-tamper").unwrap();
    let dir = base.path().join("ls");
    let (code, _) = run_json(&["run", "paper-case", "--mode", "lockstep"], &dir);
    assert_eq!(code, Some(0));
    let mut s: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("schedule.json")).unwrap()).unwrap();
    s["controller_skipped"] = serde_json::json!([2500]);
    std::fs::write(dir.join("schedule.json"), s.to_string()).unwrap();
    let r = run_with_timeout(eha().arg("replay").arg(&dir), Duration::from_secs(120));
    assert_eq!(r.status.code(), Some(1), "{}", r.stdout);
    assert!(r.stdout.contains("first at tick 2500"), "{}", r.stdout);
}

#[test]
fn bad_setups_exit_2_before_anything_starts() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-bad").unwrap();
    let empty = base.path().join("empty-bin");
    std::fs::create_dir_all(&empty).unwrap();
    let r = run_with_timeout(
        eha()
            .args(["run", "--mode", "lockstep", "--bin-dir"])
            .arg(&empty)
            .arg("--out")
            .arg(base.path().join("x")),
        Duration::from_secs(30),
    );
    assert_eq!(r.status.code(), Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("eha-plant"), "{}", r.stderr);
    assert!(!base.path().join("x").exists(), "nothing written");
    let exists = base.path().join("exists");
    std::fs::create_dir_all(&exists).unwrap();
    let r = run_with_timeout(
        eha()
            .args(["run", "--mode", "lockstep", "--out"])
            .arg(&exists),
        Duration::from_secs(30),
    );
    assert_eq!(r.status.code(), Some(2), "{}", r.stderr);
    let r = run_with_timeout(
        eha().args(["run", "--mode", "warp"]),
        Duration::from_secs(30),
    );
    assert_eq!(r.status.code(), Some(2));
    assert_eq!(tests::refusal_lines(&r.stderr).len(), 1, "{}", r.stderr);
}

#[test]
fn two_concurrent_runs_keep_their_own_data() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-two").unwrap();
    let a = base.path().join("a");
    let b = base.path().join("b");
    let mut ga = ChildGuard::spawn(
        eha()
            .args(["run", "paper-case", "--mode", "lockstep", "--json", "--out"])
            .arg(&a)
            .stdout(std::process::Stdio::null()),
    )
    .unwrap();
    let mut gb = ChildGuard::spawn(
        eha()
            .args([
                "run",
                "corner-0km-800kmh",
                "--mode",
                "lockstep",
                "--json",
                "--out",
            ])
            .arg(&b)
            .stdout(std::process::Stdio::null()),
    )
    .unwrap();
    let sa = ga
        .wait_timeout(Duration::from_secs(300))
        .unwrap()
        .expect("run a ends");
    let sb = gb
        .wait_timeout(Duration::from_secs(300))
        .unwrap()
        .expect("run b ends");
    assert!(sa.success() && sb.success());
    let (ra, rb) = (report(&a), report(&b));
    assert_eq!(ra["scenario"], "paper-case");
    assert_eq!(rb["scenario"], "corner-0km-800kmh");
    assert_ne!(ra["timing"]["run_id"], rb["timing"]["run_id"]);
    // Each has its own data: its hash is its in-process hash.
    for (dir, sc) in [(&a, "paper-case"), (&b, "corner-0km-800kmh")] {
        let (_, sim) = run_json(&["sim", sc], &dir.with_extension("sim"));
        assert_eq!(report(dir)["trace_blake3"], sim["trace_blake3"], "{sc}");
    }
}

#[test]
fn sigint_stops_both_processes_and_leaves_no_rings() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-sigint").unwrap();
    let dir = base.path().join("run");
    // Wait (bounded) until the children are up.
    let (mut g, pids) = spawn_run("chirp", &dir);
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: SIGINT to our own child, by pid.
    unsafe {
        libc::kill(g.pid() as libc::pid_t, libc::SIGINT);
    }
    let status = g
        .wait_timeout(Duration::from_secs(60))
        .unwrap()
        .expect("the supervisor ends after SIGINT");
    assert_eq!(
        status.code(),
        Some(1),
        "ran but did not complete its expectations"
    );
    let run_id = pids["run_id"].as_str().unwrap();
    for who in ["plant", "control"] {
        wait_gone(pids[who].as_i64().unwrap(), who, Duration::from_secs(10));
        let ring = Path::new("/dev/shm").join(format!("eha-{run_id}-{who}.ring"));
        assert!(!ring.exists(), "{} removed", ring.display());
    }
    let r = report(&dir);
    assert!(r["failures"]
        .as_array()
        .unwrap()
        .iter()
        .any(|f| f.as_str().unwrap().contains("interrupted")));
}

#[test]
fn a_hung_controller_trips_the_watchdog_and_the_heartbeat_deadline() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-hung").unwrap();
    let dir = base.path().join("run");
    // Wait (bounded) until the children are up.
    let (mut g, pids) = spawn_run("chirp", &dir);
    std::thread::sleep(Duration::from_millis(300));
    let control = pids["control"].as_i64().unwrap();
    // SAFETY: SIGSTOP to the run's controller, by pid (the supervisor will SIGKILL it).
    unsafe {
        libc::kill(control as libc::pid_t, libc::SIGSTOP);
    }
    let status = g
        .wait_timeout(Duration::from_secs(60))
        .unwrap()
        .expect("the supervisor ends the run");
    assert_eq!(status.code(), Some(1));
    let r = report(&dir);
    let failures: Vec<&str> = r["failures"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|f| f.as_str())
        .collect();
    // Not declared by the scenario: the interlock's trips fail the run, with their cause.
    assert!(
        failures.iter().any(|f| f.contains("interlock tripped")),
        "{failures:?}"
    );
    let events = r["interlock"]["events"].as_array().unwrap();
    let has = |layer: &str, reason: &str| {
        events
            .iter()
            .any(|e| e["layer"] == layer && e["reason"] == reason)
    };
    assert!(has("supervisor", "heartbeat-missed"), "{events:?}");
    assert!(has("plant", "plant-watchdog"), "{events:?}");
    for who in ["plant", "control"] {
        wait_gone(pids[who].as_i64().unwrap(), who, Duration::from_secs(10));
    }
}

#[test]
fn injected_misses_are_counted_where_injected_and_replay_identically() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-withhold").unwrap();
    let dir = base.path().join("run");
    let (_, r) = run_json(
        &[
            "run",
            "paper-case",
            "--decimate",
            "1",
            "--withhold-commands",
            "5000,20000",
        ],
        &dir,
    );
    assert!(r["counters"]["late_commands"].as_u64().unwrap() >= 2);
    let text = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (tick, late, applied) = (
        col("tick"),
        col("late_command"),
        col("command_tick_applied"),
    );
    let mut seen = 0;
    for l in lines {
        let v: Vec<&str> = l.split(',').collect();
        let k: u64 = v[tick].parse().unwrap();
        if k == 5001 || k == 20001 {
            assert_eq!(v[late].parse::<f64>().unwrap(), 1.0, "tick {k} late");
            assert!(
                v[applied].parse::<f64>().unwrap() < (k - 1) as f64,
                "tick {k} held an older command"
            );
            seen += 1;
        }
    }
    assert_eq!(seen, 2);
    let rep = run_with_timeout(eha().arg("replay").arg(&dir), Duration::from_secs(120));
    assert_eq!(rep.status.code(), Some(0), "{}", rep.stdout);
    assert!(rep.stdout.starts_with("identical"));
}

#[test]
fn a_killed_supervisors_leftovers_are_cleaned_next_time() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-killed").unwrap();
    let dir = base.path().join("run");
    // Wait (bounded) until the children are up.
    let (mut g, pids) = spawn_run("chirp", &dir);
    std::thread::sleep(Duration::from_millis(300));
    g.kill();
    // Both real-time processes get their death signal, go safe and exit.
    for who in ["plant", "control"] {
        wait_gone(pids[who].as_i64().unwrap(), who, Duration::from_secs(10));
    }
    let run_id = pids["run_id"].as_str().unwrap();
    let rings: Vec<_> = ["plant", "control"]
        .iter()
        .map(|w| Path::new("/dev/shm").join(format!("eha-{run_id}-{w}.ring")))
        .collect();
    // Its rings are stale now: `eha clean` (or the start of any other run, which may race us here) removes
    // them.
    let c = run_with_timeout(eha().args(["clean", "--json"]), Duration::from_secs(60));
    assert_eq!(c.status.code(), Some(0), "{}", c.stderr);
    for r in &rings {
        assert!(!r.exists(), "{} cleaned", r.display());
    }
    let v: Value = serde_json::from_str(&c.stdout).unwrap();
    let left: Vec<&str> = v["services_remaining"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|s| s.as_str())
        .collect();
    assert!(
        !left.iter().any(|s| s.contains(run_id)),
        "no service of the killed run remains: {left:?}"
    );
}
