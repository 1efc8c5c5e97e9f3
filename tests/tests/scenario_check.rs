//! `eha check` on a corpus of invalid scenarios: each one exits 2 with one line naming the file and the field,
//! and none panics. The built-in scenarios all pass.

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use tests::{release_bin, run_with_timeout};

fn corpus(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("corpus/invalid")
        .join(name)
}

#[test]
fn every_invalid_scenario_exits_2_naming_the_field() {
    let cases = [
        ("unknown-field.toml", "frobnicate"),
        ("wrong-type.toml", "line 2"),
        ("nan.toml", "flight.altitude_m"),
        ("altitude-out-of-range.toml", "flight.altitude_m"),
        ("negative-duration.toml", "duration_s"),
        ("unknown-fault.toml", "faults[0].kind"),
        (
            "setpoint-beyond-travel.toml",
            "setpoint.segments[0].target_deg",
        ),
        ("empty.toml", "empty"),
        ("binary-garbage.toml", "UTF-8"),
        ("unknown-segment-kind.toml", "wiggle"),
        ("zero-bore.toml", "jack.bore_m"),
        ("unknown-policy.toml", "timing.plant_stall_policy"),
    ];
    let mut seen = 0;
    for (file, needle) in cases {
        let path = corpus(file);
        assert!(path.is_file(), "{file} in the corpus");
        let out = run_with_timeout(
            Command::new(release_bin("eha")).arg("check").arg(&path),
            Duration::from_secs(30),
        );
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
        assert!(!out.stderr.contains("panicked"), "{file}");
        seen += 1;
    }
    // Every file of the corpus is in the table.
    let on_disk = std::fs::read_dir(corpus("")).unwrap().count();
    assert_eq!(seen, on_disk);
}

#[test]
fn builtin_scenarios_check_ok() {
    let out = run_with_timeout(
        Command::new(release_bin("eha")).args(["scenarios", "--json"]),
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    let list: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    let names: Vec<&str> = list
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["name"].as_str().unwrap())
        .collect();
    for needed in [
        "paper-case",
        "corner-0km-800kmh",
        "corner-11km-200kmh",
        "rate-limit",
        "chirp",
    ] {
        assert!(names.contains(&needed), "{needed} built in");
    }
    for n in names {
        let out = run_with_timeout(
            Command::new(release_bin("eha")).args(["check", n]),
            Duration::from_secs(30),
        );
        assert_eq!(out.status.code(), Some(0), "{n}: {}", out.stderr);
    }
}

#[test]
fn missing_scenario_file_is_invalid_input() {
    let out = run_with_timeout(
        Command::new(release_bin("eha")).args(["check", "/nonexistent/dir/s.toml"]),
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stderr.contains("/nonexistent/dir/s.toml"));
}
