//! Golden traces: every built-in scenario, run in process, gives the trace hash recorded in
//! `tests/golden/in-process.txt`, and every built-in scenario has a line there. A commit that changes the
//! numerics on purpose updates the file and says why.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use tests::{release_bin, run_with_timeout, TempDir};

fn golden() -> BTreeMap<String, String> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("golden/in-process.txt");
    let text = std::fs::read_to_string(&path).expect("tests/golden/in-process.txt");
    text.lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| {
            let mut w = l.split_whitespace();
            let name = w.next().unwrap_or_default().to_string();
            let hash = w.next().unwrap_or_default().to_string();
            assert_eq!(hash.len(), 64, "golden line `{l}`");
            (name, hash)
        })
        .collect()
}

fn builtin_names() -> Vec<String> {
    let out = run_with_timeout(
        Command::new(release_bin("eha")).args(["scenarios", "--json"]),
        Duration::from_secs(60),
    );
    assert!(out.status.success(), "eha scenarios --json: {}", out.stderr);
    let v: serde_json::Value = serde_json::from_str(&out.stdout).expect("scenarios JSON");
    let list = v
        .as_array()
        .or_else(|| v["scenarios"].as_array())
        .expect("a list of scenarios");
    list.iter()
        .map(|s| s["name"].as_str().expect("a name").to_string())
        .collect()
}

#[test]
fn every_builtin_scenario_has_its_golden_in_process_hash() {
    let golden = golden();
    let names = builtin_names();
    let missing: Vec<&String> = names.iter().filter(|n| !golden.contains_key(*n)).collect();
    assert!(
        missing.is_empty(),
        "built-in scenarios without a golden hash: {missing:?}"
    );
    let stale: Vec<&String> = golden.keys().filter(|n| !names.contains(n)).collect();
    assert!(
        stale.is_empty(),
        "golden hashes of scenarios that no longer exist: {stale:?}"
    );
    let tmp = TempDir::new_in(&std::env::temp_dir(), "golden").expect("temp dir");
    let mut changed = Vec::new();
    for name in &names {
        let dir = tmp.path().join(name);
        let out = run_with_timeout(
            Command::new(release_bin("eha"))
                .args(["sim", name, "--out"])
                .arg(&dir),
            Duration::from_secs(120),
        );
        assert!(
            matches!(out.status.code(), Some(0) | Some(1)),
            "eha sim {name}: exit {:?}: {}",
            out.status.code(),
            out.stderr
        );
        let report: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join("report.json")).expect("report.json"),
        )
        .expect("report JSON");
        let hash = report["trace_blake3"].as_str().unwrap_or_default();
        if hash != golden[name] {
            changed.push(format!("{name}: {hash} (golden {})", golden[name]));
        }
    }
    assert!(
        changed.is_empty(),
        "in-process traces changed:\n{}",
        changed.join("\n")
    );
}
