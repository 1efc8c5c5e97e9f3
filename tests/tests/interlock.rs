//! The interlock in real time and in process, on the release binaries. Real-time runs assert what holds
//! whatever the host does: the plant's watchdog trips exactly N ticks after the first missing command, the
//! supervisor latches too (its latency is reported, never asserted), every trip is in the report, replay is
//! identical, nothing is left running.

use std::process::Command;
use std::time::Duration;

use serde_json::Value;
use tests::{release_bin, run_with_timeout, spawn_run, wait_gone, TempDir};

fn eha() -> Command {
    Command::new(release_bin("eha"))
}

use tests::report;

const KILL: &str = r#"
name = "rt-kill"
duration_s = 0.6
[flight]
altitude_m = 5000.0
airspeed_kmh = 500.0
[setpoint]
initial_deg = 8.0
segments = [{ kind = "step", t_s = 0.05, target_deg = 13.5 }]
[[faults]]
t_s = 0.25
kind = "controller_kill"
[expect]
interlock = "EXPECT"
"#;

fn column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = head.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| {
            l.split(',')
                .nth(i)
                .unwrap()
                .parse::<f64>()
                .unwrap_or(f64::NAN)
        })
        .collect()
}

/// SIGKILL of the controller mid-manoeuvre, 20 times: the plant's own watchdog commands the safe state at
/// trip_tick = fault_tick + N - 1 where fault_tick = m + 2 (u_m the last command it received), every time.
#[test]
fn controller_sigkill_trips_the_plant_watchdog_exactly_n_ticks_after_the_first_missing_command() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-kill").unwrap();
    let file = base.path().join("kill.toml");
    std::fs::write(&file, KILL.replace("EXPECT", "trip")).unwrap();
    let n = 10u64;
    let mut latencies = Vec::new();
    for trial in 0..20 {
        let dir = base.path().join(format!("run{trial}"));
        let r = run_with_timeout(
            eha()
                .arg("run")
                .arg(&file)
                .args(["--decimate", "1", "--json", "--out"])
                .arg(&dir),
            Duration::from_secs(120),
        );
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
        let rep = report(&dir);
        let events = rep["interlock"]["events"].as_array().unwrap().clone();
        let wd: Vec<&Value> = events
            .iter()
            .filter(|e| e["reason"] == "plant-watchdog")
            .collect();
        assert!(
            !wd.is_empty(),
            "trial {trial}: no watchdog trip: {events:?}"
        );
        // The kill's watchdog trip is the last one: after the kill the controller never answers again, so
        // there is exactly one more silence (host stalls before it may have caused others, attributed).
        let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
        let ticks = column(&trace, "tick");
        let applied = column(&trace, "command_tick_applied");
        let e = wd.last().unwrap();
        let (fault, trip) = (
            e["fault_tick"].as_u64().unwrap(),
            e["trip_tick"].as_u64().unwrap(),
        );
        assert_eq!(trip, fault + n - 1, "trial {trial}");
        let row = ticks.iter().position(|&t| t as u64 == trip).unwrap();
        let m = applied[row] as u64;
        assert_eq!(fault, m + 2, "trial {trial}: u_{m} was the last command");
        // The records are complete: the plant ran on, in the safe state, to the end.
        assert_eq!(rep["counters"]["dropped_records"], 0);
        assert_eq!(ticks.len() as u64, rep["ticks"].as_u64().unwrap());
        let safe = column(&trace, "safe_state");
        assert!(
            safe[row..].iter().all(|&v| v == 1.0),
            "trial {trial}: latched to the end"
        );
        // The supervisor latched too; its latency is a timing figure, reported.
        let sup = events
            .iter()
            .find(|e| e["layer"] == "supervisor" && e["reason"] == "child-exited")
            .unwrap_or_else(|| panic!("trial {trial}: the supervisor latched: {events:?}"));
        assert_eq!(sup["process"], "control");
        latencies.push(sup["supervisor_latency_ns"].as_u64());
        // Declared trip: exit 0 unless something else failed (then the cause is named).
        if r.status.code() != Some(0) {
            assert_eq!(r.status.code(), Some(1));
            assert!(!rep["failures"].as_array().unwrap().is_empty());
        }
        // Replay reproduces the run, trips and all.
        let rp = run_with_timeout(eha().arg("replay").arg(&dir), Duration::from_secs(120));
        assert!(
            rp.stdout.starts_with("identical"),
            "trial {trial}: {}",
            rp.stdout
        );
    }
    eprintln!("supervisor latch latencies after the kill (ns): {latencies:?}");
}

#[test]
fn an_undeclared_trip_exits_1_with_its_cause() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-kill-undeclared").unwrap();
    let file = base.path().join("kill.toml");
    std::fs::write(&file, KILL.replace("EXPECT", "none")).unwrap();
    let dir = base.path().join("run");
    let r = run_with_timeout(
        eha()
            .arg("run")
            .arg(&file)
            .args(["--json", "--out"])
            .arg(&dir),
        Duration::from_secs(120),
    );
    assert_eq!(r.status.code(), Some(1), "{}", r.stderr);
    let rep = report(&dir);
    assert_eq!(rep["result"], "fail");
    assert!(rep["failures"]
        .as_array()
        .unwrap()
        .iter()
        .any(|f| f.as_str().unwrap().contains("interlock tripped")));
}

/// The supervisor kills itself at 0.4 s: both real-time processes go safe and exit; the one who started it
/// checks that nothing is left running.
#[test]
fn supervisor_sigkill_makes_both_processes_go_safe_and_exit() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-supkill").unwrap();
    let dir = base.path().join("run");
    let (mut g, pids) = spawn_run("fault-supervisor-kill", &dir);
    let status = g
        .wait_timeout(Duration::from_secs(60))
        .unwrap()
        .expect("the supervisor died");
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(status.signal(), Some(libc::SIGKILL));
    for who in ["plant", "control"] {
        wait_gone(pids[who].as_i64().unwrap(), who, Duration::from_secs(15));
    }
    let plant_log = std::fs::read_to_string(dir.join("plant.log")).unwrap_or_default();
    assert!(plant_log.contains("supervisor was lost"), "{plant_log}");
    // The next command cleans what the killed run left (rings, iceoryx2 resources).
    let r = run_with_timeout(eha().arg("clean"), Duration::from_secs(60));
    assert_eq!(r.status.code(), Some(0), "{}", r.stderr);
}

/// SIGKILL of the plant: the supervisor sees the child exit and the controller's stale-sample monitor trips.
#[test]
fn plant_sigkill_is_detected_by_the_supervisor_and_the_controller() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-plantkill").unwrap();
    let dir = base.path().join("run");
    let (mut g, pids) = spawn_run("fault-plant-kill", &dir);
    g.wait_timeout(Duration::from_secs(60))
        .unwrap()
        .expect("the run ended");
    let rep = report(&dir);
    let events = rep["interlock"]["events"].as_array().unwrap();
    assert!(
        events.iter().any(|e| e["layer"] == "supervisor"
            && e["reason"] == "child-exited"
            && e["process"] == "plant"),
        "{events:?}"
    );
    assert!(
        events
            .iter()
            .any(|e| e["layer"] == "controller" && e["reason"] == "stale_sample"),
        "{events:?}"
    );
    for who in ["plant", "control"] {
        wait_gone(pids[who].as_i64().unwrap(), who, Duration::from_secs(15));
    }
}

/// Every built-in fault scenario meets its declared expectation in process.
#[test]
fn every_builtin_fault_scenario_meets_its_expectation_in_process() {
    let out = run_with_timeout(eha().arg("scenarios"), Duration::from_secs(60));
    let names: Vec<String> = out
        .stdout
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .filter(|n| n.starts_with("fault-"))
        .map(str::to_string)
        .collect();
    assert!(names.len() >= 38, "{names:?}");
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-faults").unwrap();
    let failed: Vec<String> = std::thread::scope(|s| {
        let chunks: Vec<Vec<String>> = names
            .chunks(names.len().div_ceil(2))
            .map(|c| c.to_vec())
            .collect();
        let handles: Vec<_> = chunks
            .into_iter()
            .map(|chunk| {
                let base = base.path().to_path_buf();
                s.spawn(move || {
                    let mut bad = Vec::new();
                    for n in chunk {
                        let dir = base.join(&n);
                        let r = run_with_timeout(
                            eha().args(["sim", &n, "--json", "--out"]).arg(&dir),
                            Duration::from_secs(120),
                        );
                        if r.status.code() != Some(0) {
                            bad.push(format!("{n}: exit {:?} {}", r.status.code(), r.stdout));
                        }
                    }
                    bad
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    assert!(failed.is_empty(), "{failed:#?}");
}

/// A fault at tick k takes effect at exactly tick k in process and in lockstep: their hashes are equal for
/// process faults too.
#[test]
fn process_fault_twins_are_the_same_in_process_and_in_lockstep() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-twins").unwrap();
    for n in [
        "fault-controller-kill",
        "fault-sample-delay",
        "fault-overrun-storm",
        "fault-plant-hang",
        "fault-supervisor-hang",
    ] {
        let a = base.path().join(format!("{n}-sim"));
        let b = base.path().join(format!("{n}-lockstep"));
        let r = run_with_timeout(
            eha().args(["sim", n, "--json", "--out"]).arg(&a),
            Duration::from_secs(120),
        );
        assert_eq!(r.status.code(), Some(0), "{n}: {}", r.stdout);
        let r = run_with_timeout(
            eha()
                .args(["run", n, "--mode", "lockstep", "--json", "--out"])
                .arg(&b),
            Duration::from_secs(300),
        );
        assert!(b.join("report.json").is_file(), "{n}: {}", r.stderr);
        assert_eq!(
            report(&a)["trace_blake3"],
            report(&b)["trace_blake3"],
            "{n}: in-process and lockstep"
        );
        assert_eq!(r.status.code(), Some(0), "{n}: {}", r.stdout);
    }
}
