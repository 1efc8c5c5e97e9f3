//! `eha check` on a corpus of invalid scenarios: each one exits 2 with one line naming the file, the field
//! by its path and the valid range or form, and `eha sim` refuses it with the very same line (one
//! validation path). None panics. The built-in scenarios all pass.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use tests::{release_bin, run_with_timeout, Finished, TempDir};

fn corpus(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("corpus/invalid")
        .join(name)
}

fn eha(args: &[&std::ffi::OsStr]) -> Finished {
    run_with_timeout(
        Command::new(release_bin("eha")).args(args),
        Duration::from_secs(60),
    )
}

/// `eha check FILE` and `eha sim FILE --out DIR`: the same exit code and the same error line.
fn check_and_sim(path: &Path, out: &Path) -> (Finished, Finished) {
    let check = eha(&["check".as_ref(), path.as_os_str()]);
    let sim = eha(&[
        "sim".as_ref(),
        path.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    (check, sim)
}

#[test]
fn every_invalid_scenario_exits_2_naming_the_field_and_sim_agrees() {
    // (file, the field path the message must name in backticks, or a phrase where there is no field)
    let cases = [
        ("unknown-field.toml", "`frobnicate`"),
        ("wrong-type.toml", "`duration_s`"),
        ("duration-string.toml", "`duration_s`"),
        ("duration-huge.toml", "`duration_s`: 1e300"),
        ("nan.toml", "`flight.altitude_m`"),
        ("altitude-out-of-range.toml", "`flight.altitude_m`"),
        ("altitude-with-profile.toml", "`flight.altitude_m`"),
        ("negative-duration.toml", "`duration_s`"),
        ("name-invalid.toml", "`name`"),
        ("seed-negative.toml", "`seed`"),
        ("unknown-fault.toml", "`faults[0].kind`"),
        ("fault-after-the-end.toml", "`faults[0].t_s`"),
        ("magnitude-leakage-negative.toml", "`faults[0].magnitude`"),
        ("magnitude-bus-sag-above-one.toml", "`faults[0].magnitude`"),
        (
            "magnitude-sensor-gain-negative.toml",
            "`faults[0].magnitude`",
        ),
        ("magnitude-wrong-type.toml", "`faults[0].magnitude`"),
        (
            "magnitude-overrun-storm-fraction.toml",
            "`faults[0].magnitude`",
        ),
        (
            "setpoint-beyond-travel.toml",
            "`setpoint.segments[0].target_deg`",
        ),
        (
            "sine-leaves-travel.toml",
            "`setpoint.segments[0].amplitude_deg`",
        ),
        ("unknown-segment-kind.toml", "`setpoint.segments[0].kind`"),
        ("zero-bore.toml", "jack.bore_m"),
        (
            "param-wrong-type.toml",
            "`params.plant.hydraulic.bulk_modulus_pa`",
        ),
        (
            "param-out-of-range.toml",
            "`params.controller.pmsm.pole_pairs`",
        ),
        ("unknown-policy.toml", "`timing.plant_stall_policy`"),
        (
            "period-no-unit.toml",
            "`timing.period`: '100' has no unit: write 100us",
        ),
        ("period-not-a-duration.toml", "`timing.period`"),
        ("period-too-short.toml", "`timing.period`"),
        ("period-too-long.toml", "`timing.period`"),
        ("period-negative.toml", "`timing.period`"),
        ("divider-zero.toml", "`timing.outer_loop_divider`"),
        ("divider-too-large.toml", "`timing.outer_loop_divider`"),
        ("divider-negative.toml", "`timing.outer_loop_divider`"),
        ("controller-phase-removed.toml", "`timing.controller_phase`"),
        ("unknown-timing-key.toml", "`timing.perod`"),
        ("pm-qos-wrong-type.toml", "`realtime.pm_qos`"),
        ("interlock-wrong-type.toml", "`interlock.watchdog_ticks`"),
        ("interlock-out-of-range.toml", "`interlock.watchdog_ticks`"),
        ("expect-negative-bound.toml", "`expect.settling_time_max_s`"),
        ("trip-layer-unknown.toml", "`expect.trip_layer`"),
        ("empty.toml", "empty"),
        ("binary-garbage.toml", "UTF-8"),
    ];
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-corpus").unwrap();
    let mut seen = 0;
    for (file, needle) in cases {
        let path = corpus(file);
        assert!(path.is_file(), "{file} in the corpus");
        let (check, sim) = check_and_sim(&path, &tmp.path().join(file));
        assert_eq!(check.status.code(), Some(2), "{file}: {}", check.stderr);
        let lines: Vec<&str> = check.stderr.lines().collect();
        assert_eq!(lines.len(), 1, "{file}: one line: {:?}", check.stderr);
        let line = lines[0];
        assert!(line.contains(file), "{file}: names the file: {line}");
        assert!(line.contains(needle), "{file}: names {needle}: {line}");
        // A removed key is refused with its reason, not a range.
        if needle.starts_with('`') && file != "controller-phase-removed.toml" {
            assert!(
                line.contains("(valid: "),
                "{file}: says what is valid: {line}"
            );
        }
        assert!(!check.stderr.contains("panicked"), "{file}");
        assert!(
            !line.contains("Some(") && !line.contains("f64") && !line.contains("u32"),
            "{file}: no Rust in the message: {line}"
        );
        assert_eq!(
            (sim.status.code(), sim.stderr.as_str()),
            (check.status.code(), check.stderr.as_str()),
            "{file}: eha sim refuses it as eha check does"
        );
        assert!(
            !tmp.path().join(file).exists(),
            "{file}: a refused scenario leaves no run directory"
        );
        seen += 1;
    }
    // Every file of the corpus is in the table.
    let on_disk = std::fs::read_dir(corpus("")).unwrap().count();
    assert_eq!(seen, on_disk);
}

#[test]
fn a_valid_scenario_passes_check_and_runs_in_sim() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-valid").unwrap();
    let path = tmp.path().join("short.toml");
    std::fs::write(
        &path,
        "name = \"short\"\nduration_s = 0.05\n[timing]\nperiod = \"200us\"\nouter_loop_divider = 5\n\
         [[faults]]\nt_s = 0.02\nkind = \"dc_bus_sag\"\nmagnitude = 0.5\n",
    )
    .unwrap();
    let (check, sim) = check_and_sim(&path, &tmp.path().join("out"));
    assert_eq!(check.status.code(), Some(0), "{}", check.stderr);
    assert!(check.stdout.contains("ok"), "{}", check.stdout);
    assert_ne!(sim.status.code(), Some(2), "sim accepts it: {}", sim.stderr);
    assert!(tmp.path().join("out/report.json").is_file());
}

#[test]
fn check_validates_campaign_files() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-camp").unwrap();
    let good = eha(&["check".as_ref(), "catalogue".as_ref(), "--json".as_ref()]);
    assert_eq!(good.status.code(), Some(0), "{}", good.stderr);
    let v: serde_json::Value = serde_json::from_str(&good.stdout).unwrap();
    assert_eq!(v["kind"], "campaign");
    assert!(v["entries"].as_u64().unwrap() > 1);
    let bad = tmp.path().join("bad-campaign.toml");
    std::fs::write(
        &bad,
        "name = \"c\"\nbase = \"paper-case\"\n[[faults]]\nkind = \"gremlins\"\n",
    )
    .unwrap();
    let out = eha(&["check".as_ref(), bad.as_os_str()]);
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert_eq!(out.stderr.lines().count(), 1, "{}", out.stderr);
    assert!(out.stderr.contains("bad-campaign.toml"), "{}", out.stderr);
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
