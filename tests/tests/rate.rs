//! `--rate` on the release binaries: lockstep at 20 kHz reproduces the in-process run at 20 kHz bit for bit
//! (with the outer loops at 1 kHz and the period recorded in report.json), and a bad rate is one line naming
//! the flag, the value and the valid range, exit 2, on every command that takes it.

use std::process::Command;
use std::time::Duration;

use tests::{refusal_lines, release_bin, run_with_report, run_with_timeout, TempDir};

#[test]
fn lockstep_at_20_khz_has_the_in_process_hash() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-rate").unwrap();
    let (s, sim) = run_with_report(
        &["sim", "paper-case", "--rate", "20kHz", "--json"],
        &base.path().join("sim"),
    );
    let (l, ls) = run_with_report(
        &[
            "run",
            "paper-case",
            "--mode",
            "lockstep",
            "--rate",
            "50us",
            "--json",
        ],
        &base.path().join("ls"),
    );
    assert_eq!(
        (s.status.code(), l.status.code()),
        (Some(0), Some(0)),
        "{} {}",
        s.stderr,
        l.stderr
    );
    for r in [&sim, &ls] {
        assert_eq!(r["timing"]["period_ns"], 50_000);
        assert_eq!(r["timing"]["outer_loop_divider"], 20);
        assert_eq!(r["ticks"], 60_000);
    }
    assert_eq!(sim["timing"]["period_from"], "cli");
    assert_eq!(sim["trace_blake3"], ls["trace_blake3"]);
}

#[test]
fn a_bad_rate_is_one_line_naming_the_flag_and_the_range() {
    for cmd in [
        &["sim", "paper-case"][..],
        &["run", "paper-case", "--mode", "lockstep"],
        &["soak", "--duration", "2s", "--interval", "1s"],
        &["campaign", "run", "kill", "--dry-run"],
    ] {
        for bad in ["200kHz", "fast", "33kHz"] {
            let out = run_with_timeout(
                Command::new(release_bin("eha"))
                    .args(cmd)
                    .args(["--rate", bad]),
                Duration::from_secs(60),
            );
            assert_eq!(out.status.code(), Some(2), "{cmd:?} {bad}: {}", out.stderr);
            let lines = refusal_lines(&out.stderr);
            assert_eq!(lines.len(), 1, "{cmd:?} {bad}: {}", out.stderr);
            assert!(
                lines[0].contains("--rate") && lines[0].contains(bad) && lines[0].contains("valid"),
                "{cmd:?} {bad}: {}",
                lines[0]
            );
        }
    }
}
