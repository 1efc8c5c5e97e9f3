//! The command line from the outside: clap's own messages for command-line mistakes (what is missing, the
//! did-you-mean tip, the usage line), durations without their unit, numeric flags held to their stated
//! ranges, `--json` results and errors, completions, the manual page and the version.

use std::process::Command;
use std::time::Duration;

use tests::{release_bin, run_with_timeout, Finished};

fn eha(args: &[&str]) -> Finished {
    run_with_timeout(
        Command::new(release_bin("eha")).args(args),
        Duration::from_secs(60),
    )
}

#[test]
fn clap_errors_name_what_is_missing_offer_a_tip_and_the_usage() {
    let out = eha(&["check"]);
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert!(
        out.stderr.contains("<SCENARIO>"),
        "names it: {}",
        out.stderr
    );
    assert!(out.stderr.contains("Usage: eha check"), "{}", out.stderr);

    let out = eha(&["sim", "--decimat", "3"]);
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert!(out.stderr.contains("'--decimate'"), "tip: {}", out.stderr);

    let out = eha(&["simm"]);
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert!(out.stderr.contains("'sim'"), "tip: {}", out.stderr);
    assert!(!out.stderr.contains("panicked"));
}

#[test]
fn numeric_flags_are_held_to_their_stated_ranges() {
    for args in [
        &["sim", "--decimate", "0"][..],
        &["sim", "--decimate", "1000001"],
        &["run", "--decimate", "2000000"],
        &["run", "--priority", "99"],
        &["soak", "--priority", "0"],
        &["top", "--once", "0"],
    ] {
        let out = eha(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", out.stderr);
        let first = out.stderr.lines().next().unwrap_or("");
        assert!(first.contains(args[1]), "{args:?}: names the flag: {first}");
        assert!(first.contains("is not in"), "{args:?}: the range: {first}");
    }
    // The stated maximum itself is accepted by the parser (validation of the scenario comes after).
    let out = eha(&["sim", "no-such-scenario", "--decimate", "1000000"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stderr.contains("no-such-scenario"), "{}", out.stderr);
}

#[test]
fn a_duration_without_its_unit_says_so() {
    let out = eha(&["soak", "--duration", "10"]);
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert_eq!(out.stderr.lines().count(), 1, "{}", out.stderr);
    assert!(
        out.stderr.contains("--duration 10") && out.stderr.contains("no unit: write 10s"),
        "{}",
        out.stderr
    );
}

#[test]
fn json_errors_are_one_json_object_on_stderr() {
    for args in [
        &["check", "--json", "/nonexistent/s.toml"][..],
        &["sim", "--json", "--decimate", "0"],
        &["params", "--json", "--bogus"],
    ] {
        let out = eha(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", out.stderr);
        let v: serde_json::Value = serde_json::from_str(out.stderr.trim())
            .unwrap_or_else(|e| panic!("{args:?}: not one JSON object ({e}): {}", out.stderr));
        assert_eq!(v["exit_code"], 2, "{args:?}");
        assert!(v["error"].as_str().is_some_and(|m| !m.is_empty()));
        assert!(out.stdout.is_empty(), "{args:?}: {}", out.stdout);
    }
}

#[test]
fn results_are_json_under_json() {
    let out = eha(&["params", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    let v: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    assert_eq!(v["hydraulic"]["bulk_modulus_pa"], 700.0e6);
    let out = eha(&["check", "paper-case", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    let v: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    assert_eq!(
        (v["ok"].as_bool(), v["name"].as_str()),
        (Some(true), Some("paper-case"))
    );
    let out = eha(&["scenarios", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    let paper = v
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["name"] == "paper-case")
        .unwrap();
    assert!(
        paper["expectation"]
            .as_str()
            .is_some_and(|e| e.contains("steady-state error")),
        "the declared expectation is listed: {paper}"
    );
}

#[test]
fn completions_man_page_and_version() {
    for (shell, needle) in [
        ("bash", "_eha"),
        ("zsh", "#compdef eha"),
        ("fish", "complete -c eha"),
    ] {
        let out = eha(&["completions", shell]);
        assert_eq!(out.status.code(), Some(0), "{shell}: {}", out.stderr);
        assert!(out.stdout.contains(needle), "{shell}");
        assert!(out.stdout.contains("soak"), "{shell}: knows the commands");
    }
    let out = eha(&["completions", "tcsh"]);
    assert_eq!(out.status.code(), Some(2));
    let out = eha(&["man"]);
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    assert!(out.stdout.contains(".TH eha 1"), "{}", &out.stdout[..200]);
    let out = eha(&["--version"]);
    assert_eq!(out.status.code(), Some(0));
    assert!(
        out.stdout.starts_with("eha ") && out.stdout.contains("(git "),
        "{}",
        out.stdout
    );
}
