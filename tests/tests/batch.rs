//! Campaigns on batch schedulers, end to end, with the release `eha`: `tests/batch/slurm.sh` starts a
//! one-node Slurm cluster of its own (private munged, slurmctld, slurmd) and `tests/batch/parallel.sh` uses
//! GNU parallel; each runs the catalogue and a 200-entry Monte Carlo unsharded and in four shards (a job
//! array of `supervisor/campaigns/campaign.sbatch`; `supervisor/campaigns/campaign-parallel.sh`), merges
//! them and compares results.csv with the unsharded run's. Here the merged results.json must equal the
//! unsharded one too (campaign hash; every row's entry, outcome, latency, trace hash; wall-clock aside),
//! every process a script started must be gone when it ends, also when it is stopped part-way (SIGTERM while
//! its job array runs: its jobs cancelled, their slurmstepd gone, every daemon stopped), and the recipes in
//! `supervisor/campaigns/README.md` must be the files the scripts submit.
//!
//! Both scripts need what `.ci/run` installs (slurmctld, slurmd, slurm-client, munge, parallel), and
//! Slurm's needs root: without them they fail, naming what is missing.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use tests::{release_bin, wait_gone, ChildGuard, TempDir};

/// The scripts' own steps are bounded (sbatch --wait under 900 s); this is the backstop.
const TIMEOUT: Duration = Duration::from_secs(1500);

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// What a script printed, and its exit code.
struct Ran {
    code: Option<i32>,
    log: String,
}

/// Starts `tests/batch/<script> WORK` in a process group of its own, output to WORK.log.
fn spawn_script(script: &str, work: &Path) -> ChildGuard {
    let log = std::fs::File::create(work.with_extension("log")).unwrap();
    ChildGuard::spawn(
        Command::new("bash")
            .arg(workspace().join("tests/batch").join(script))
            .arg(work)
            .env("EHA_BIN", release_bin("eha"))
            .stdin(Stdio::null())
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .process_group(0),
    )
    .unwrap_or_else(|e| panic!("cannot start {script}: {e}"))
}

/// Waits up to `timeout` for the script of `g`; past it the script gets SIGTERM (its trap stops what it
/// started), 60 s later its group SIGKILL, and the test fails.
fn wait_script(mut g: ChildGuard, script: &str, work: &Path, timeout: Duration) -> Ran {
    let log_path = work.with_extension("log");
    let pid = g.pid() as libc::pid_t;
    let status = match g.wait_timeout(timeout).unwrap() {
        Some(s) => s,
        None => {
            // SAFETY: `pid` is our unreaped child.
            unsafe { libc::kill(pid, libc::SIGTERM) };
            let _ = g.wait_timeout(Duration::from_secs(60));
            // SAFETY: the group our child leads; anything left in it is ours.
            unsafe { libc::kill(-pid, libc::SIGKILL) };
            let log = std::fs::read_to_string(&log_path).unwrap_or_default();
            panic!("{script} still running after {timeout:?}: ended\n{log}");
        }
    };
    Ran {
        code: status.code(),
        log: std::fs::read_to_string(&log_path).unwrap_or_default(),
    }
}

/// Runs `tests/batch/<script> WORK` to its end, bounded by [`TIMEOUT`].
fn run_script(script: &str, work: &Path) -> Ran {
    wait_script(spawn_script(script, work), script, work, TIMEOUT)
}

/// Every process listed in WORK/pids ("PID NAME" lines) ends, bounded.
fn nothing_left(work: &Path) -> usize {
    let text = std::fs::read_to_string(work.join("pids")).unwrap_or_default();
    let mut n = 0;
    for line in text.lines() {
        let (pid, name) = line.split_once(' ').unwrap();
        wait_gone(pid.parse().unwrap(), name, Duration::from_secs(15));
        n += 1;
    }
    n
}

/// results.json's campaign hash and rows without their wall-clock field.
fn rows(dir: &Path) -> (serde_json::Value, Vec<serde_json::Value>) {
    let p = dir.join("results.json");
    let v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    )
    .unwrap();
    let mut rows = v["rows"].as_array().unwrap().clone();
    for r in &mut rows {
        assert!(r.as_object_mut().unwrap().remove("wall_s").is_some(), "{r}");
    }
    (v["campaign"]["campaign_sha256"].clone(), rows)
}

/// Each campaign's merged result equals its unsharded one, with the entries it should have.
fn merged_equal_unsharded(work: &Path, prefix: &str, log: &str) {
    for (campaign, entries) in [("catalogue", 42), ("mc200", 200)] {
        let whole = rows(&work.join(format!("whole-{campaign}")));
        let merged = rows(&work.join(format!("{prefix}-{campaign}/merged")));
        assert_eq!(whole.1.len(), entries, "{campaign}: entries\n{log}");
        assert!(whole.0.is_string(), "{campaign}: a campaign hash");
        assert_eq!(merged, whole, "{campaign}: merged == unsharded\n{log}");
        for i in 1..=4 {
            let shard = work.join(format!("{prefix}-{campaign}/{i}"));
            let info: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(shard.join("shard.json")).unwrap())
                    .unwrap();
            assert_eq!(info["shard"], serde_json::json!([i, 4]), "{campaign} {i}");
            assert!(
                !shard.join("rows.partial.csv").exists(),
                "a finished shard keeps no journal"
            );
        }
        let hashes = whole
            .1
            .iter()
            .filter(|r| r["trace_blake3"].as_str().is_some_and(|h| h.len() == 64))
            .count();
        assert_eq!(
            hashes, entries,
            "{campaign}: every entry has its trace hash"
        );
    }
}

#[test]
fn a_slurm_job_array_of_shards_merges_into_the_unsharded_run() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-slurm").unwrap();
    let work = tmp.path().join("work");
    let ran = run_script("slurm.sh", &work);
    let started = nothing_left(&work);
    assert_eq!(ran.code, Some(0), "slurm.sh failed:\n{}", ran.log);
    assert_eq!(started, 3, "munged, slurmctld, slurmd:\n{}", ran.log);
    assert!(
        ran.log.contains("slurm: node ") && ran.log.contains("idle"),
        "{}",
        ran.log
    );
    merged_equal_unsharded(&work, "slurm", &ran.log);
    // Each task logged its own shard (one log per array task).
    let logs: Vec<_> = std::fs::read_dir(work.join("logs"))
        .unwrap()
        .filter_map(|e| e.ok())
        .collect();
    assert_eq!(logs.len(), 8, "4 tasks x 2 campaigns:\n{}", ran.log);
    println!("{}", ran.log);
}

#[test]
fn a_slurm_run_stopped_part_way_leaves_nothing_behind() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-slurm-stop").unwrap();
    let work = tmp.path().join("work");
    let g = spawn_script("slurm.sh", &work);
    // Stopped while its first job array runs: the tasks started, the script waits in sbatch --wait.
    let t0 = std::time::Instant::now();
    let log = work.with_extension("log");
    let submitted = loop {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        if text.contains("timing: catalogue unsharded") || text.contains("slurm.sh: ") {
            break text.contains("timing: catalogue unsharded");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no progress:\n{text}"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(
        submitted,
        "slurm.sh failed early:\n{}",
        std::fs::read_to_string(&log).unwrap()
    );
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: the script is our unreaped child.
    unsafe { libc::kill(g.pid() as libc::pid_t, libc::SIGTERM) };
    let ran = wait_script(g, "slurm.sh", &work, Duration::from_secs(120));
    assert_eq!(
        ran.code,
        Some(130),
        "ended by the signal, through its trap:\n{}",
        ran.log
    );
    assert_eq!(
        nothing_left(&work),
        3,
        "munged, slurmctld, slurmd:\n{}",
        ran.log
    );
    // No step of its cluster is left either (a zombie not yet reaped by init counts as gone).
    let conf = format!("SLURM_CONF={}", work.join("slurm/slurm.conf").display());
    let stepds: Vec<String> = std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .bytes()
                .all(|b| b.is_ascii_digit())
        })
        .filter(|e| {
            std::fs::read_to_string(e.path().join("comm")).is_ok_and(|c| c.trim() == "slurmstepd")
                && std::fs::read(e.path().join("environ"))
                    .is_ok_and(|env| env.split(|b| *b == 0).any(|v| v == conf.as_bytes()))
        })
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        stepds.is_empty(),
        "slurmstepd left: {stepds:?}\n{}",
        ran.log
    );
}

#[test]
fn gnu_parallel_shards_merge_into_the_unsharded_run() {
    let tmp = TempDir::new_in(&std::env::temp_dir(), "eha-parallel").unwrap();
    let work = tmp.path().join("work");
    let ran = run_script("parallel.sh", &work);
    assert_eq!(ran.code, Some(0), "parallel.sh failed:\n{}", ran.log);
    merged_equal_unsharded(&work, "parallel", &ran.log);
    println!("{}", ran.log);
}

/// The fenced block of `supervisor/campaigns/README.md` that follows the line `marker`.
fn block_after(readme: &str, marker: &str) -> String {
    let at = readme
        .find(marker)
        .unwrap_or_else(|| panic!("campaigns README has no line {marker:?}"));
    let rest = &readme[at..];
    let open = rest.find("```bash\n").expect("a ```bash block follows") + "```bash\n".len();
    let close = rest[open..].find("```").expect("the block ends") + open;
    rest[open..close].to_string()
}

#[test]
fn the_recipes_in_the_campaigns_readme_are_the_files_the_tests_submit() {
    let dir = workspace().join("supervisor/campaigns");
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    for (marker, file) in [
        ("`campaign.sbatch`:", "campaign.sbatch"),
        ("`campaign-parallel.sh`:", "campaign-parallel.sh"),
    ] {
        let text = std::fs::read_to_string(dir.join(file)).unwrap();
        assert_eq!(
            block_after(&readme, marker),
            text,
            "supervisor/campaigns/README.md's block after {marker} is {file}, verbatim"
        );
    }
}
