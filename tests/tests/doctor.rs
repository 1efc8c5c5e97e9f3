//! `eha doctor` end to end: its JSON as the test's own user, its truthfulness as an unprivileged user, and
//! its one-line errors for bad arguments. Needs the release `eha` (`cargo build --release -p supervisor`).

use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use serde_json::Value;
use tests::{is_root, release_bin, run_with_timeout, TempDir};

/// Far above a 200 ms measurement plus the checks; only a hung doctor reaches it.
const TIMEOUT: Duration = Duration::from_secs(120);
const VERDICTS: [&str; 3] = ["ok", "degraded", "unavailable"];
const ITEMS: [&str; 15] = [
    "kernel",
    "preemption",
    "sched_rt_runtime",
    "sched_fifo",
    "mlockall",
    "cpu_affinity",
    "cpus",
    "isolated_cpus",
    "clocksource",
    "timer_slack",
    "kernel_hz",
    "rt_group_sched",
    "placement",
    "cpu_dma_latency",
    "wakeup_latency",
];

/// Runs the doctor with `--json --duration 200ms` through `cmd` and returns its parsed output.
fn doctor_json(mut cmd: Command) -> Value {
    cmd.args(["doctor", "--json", "--duration", "200ms"]);
    let mut f = run_with_timeout(&mut cmd, TIMEOUT);
    // A freshly copied binary can be refused with ETXTBSY while another test thread's fork still holds
    // the copy's write descriptor (a known race of copying then executing in a multi-threaded test):
    // retry, bounded.
    for _ in 0..50 {
        if !f.stderr.contains("Text file busy") {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
        f = run_with_timeout(&mut cmd, TIMEOUT);
    }
    assert_eq!(
        f.status.code(),
        Some(0),
        "doctor exited {:?}\nstderr:\n{}",
        f.status,
        f.stderr
    );
    serde_json::from_str(&f.stdout).unwrap_or_else(|e| {
        panic!(
            "doctor's stdout is not one JSON object ({e}):\n{}",
            f.stdout
        )
    })
}

fn item<'a>(report: &'a Value, name: &str) -> &'a Value {
    report["items"]
        .as_array()
        .and_then(|items| items.iter().find(|i| i["name"] == name))
        .unwrap_or_else(|| panic!("no item {name} in {report}"))
}

/// Checks the shape every doctor report has, whoever runs it.
fn check_report_shape(report: &Value) {
    let items = report["items"].as_array().expect("items array");
    let names: Vec<&str> = items.iter().filter_map(|i| i["name"].as_str()).collect();
    assert_eq!(names, ITEMS);
    let mut counts = [0u64; 3];
    for i in items {
        let v = i["verdict"]
            .as_str()
            .unwrap_or_else(|| panic!("no verdict: {i}"));
        let k = VERDICTS
            .iter()
            .position(|x| *x == v)
            .unwrap_or_else(|| panic!("verdict {v} is not one of {VERDICTS:?}"));
        counts[k] += 1;
        assert!(i["value"].is_string(), "{i}");
    }
    let summary = &report["summary"];
    assert_eq!(
        [
            &summary["ok"],
            &summary["degraded"],
            &summary["unavailable"]
        ]
        .map(|v| v.as_u64()),
        counts.map(Some)
    );
    let machine = &report["machine"];
    for key in [
        "kernel",
        "preemption",
        "cpus_online",
        "cpus_isolated",
        "clocksource",
        "rt_runtime_us",
        "hostname",
    ] {
        assert!(
            machine.get(key).is_some(),
            "machine.{key} missing: {machine}"
        );
    }
    let release = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap();
    assert_eq!(machine["kernel"], release.trim());
    check_recommendations(report);
    // 200 ms of 100 us periods.
    assert_eq!(report["latency"]["cycles"], 2000);
    assert_eq!(report["latency"]["period_ns"], 100_000);
    // Every measured wake-up is in the histogram (missed periods are counted beside them).
    assert_eq!(report["latency"]["summary"]["count"], 2000);
    assert!(report["latency"]["summary"]["missed"].is_u64());
}

/// The recommended interlock thresholds follow from the measured latency in the same report, by the
/// formulas the doctor states (no figure asserted, only the arithmetic).
fn check_recommendations(report: &Value) {
    let recs = report["recommendations"]
        .as_array()
        .expect("recommendations");
    let summary = &report["latency"]["summary"];
    if summary["count"].as_u64().unwrap_or(0) == 0 {
        assert!(recs.is_empty());
        return;
    }
    let max = summary["max_ns"].as_u64().unwrap();
    let period = report["latency"]["period_ns"].as_u64().unwrap();
    let get = |name: &str| {
        recs.iter()
            .find(|r| r["name"] == name)
            .unwrap_or_else(|| panic!("no recommendation {name}: {recs:?}"))
    };
    let ticks = (max.div_ceil(period) * 2).clamp(2, 10_000);
    let heartbeat = ((5.0 * max as f64 / 1e6).ceil() as u64).clamp(10, 60_000);
    for (name, value, default) in [
        ("watchdog_ticks", ticks, 10),
        ("stale_sample_ticks", ticks, 10),
        ("heartbeat_deadline_ms", heartbeat, 100),
        (
            "supervisor_deadline_ms",
            (heartbeat * 5).div_ceil(2).min(60_000),
            250,
        ),
    ] {
        let r = get(name);
        assert_eq!(r["value_num"], value, "{r}");
        assert_eq!(r["value"], value.to_string(), "{r}");
        assert_eq!(r["default"], default, "{r}");
        assert!(r["formula"].as_str().is_some_and(|f| !f.is_empty()), "{r}");
        assert!(
            r["measured"]
                .as_str()
                .unwrap()
                .contains("max wake-up latency"),
            "{r}"
        );
        assert!(
            r["reason"].as_str().unwrap().contains("under-samples"),
            "{r}"
        );
    }
}

/// Whether this process may use SCHED_FIFO, tried independently of the doctor (priority 1, in a thread
/// that ends at once).
fn fifo_permitted_here() -> bool {
    std::thread::spawn(|| {
        // SAFETY: plain data and valid pointers; the calling thread.
        unsafe {
            let param = libc::sched_param { sched_priority: 1 };
            if libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) != 0 {
                return false;
            }
            let mut policy = 0;
            let mut back = libc::sched_param { sched_priority: 0 };
            libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut back);
            policy == libc::SCHED_FIFO && back.sched_priority == 1
        }
    })
    .join()
    .unwrap()
}

#[test]
fn doctor_json_has_a_verdict_for_every_item() {
    let report = doctor_json(Command::new(release_bin("eha")));
    check_report_shape(&report);
    let fifo = item(&report, "sched_fifo");
    let expected = if fifo_permitted_here() {
        "ok"
    } else {
        "unavailable"
    };
    assert_eq!(fifo["verdict"], expected, "{fifo}");
    // The measured loop says which policy it ran at; it claims SCHED_FIFO only where FIFO is permitted.
    let policy = report["latency"]["policy"].as_str().unwrap();
    assert_eq!(
        policy.starts_with("SCHED_FIFO"),
        expected == "ok",
        "{policy}"
    );
}

/// `name` if /etc/passwd (or /etc/group) has it, else the numeric fallback.
fn id_or(file: &str, name: &str, fallback: &str) -> String {
    let text = std::fs::read_to_string(file).unwrap_or_default();
    if text.lines().any(|l| l.split(':').next() == Some(name)) {
        name.to_string()
    } else {
        fallback.to_string()
    }
}

/// Every ancestor of `dir` lets others through (o+x), so that `nobody` can reach a file in it.
fn others_can_reach(dir: &Path) -> bool {
    dir.ancestors()
        .all(|d| std::fs::metadata(d).is_ok_and(|m| m.permissions().mode() & 0o001 != 0))
}

#[test]
fn doctor_as_nobody_reports_sched_fifo_unavailable_and_exits_0() {
    assert!(
        is_root(),
        "running the doctor as nobody (setpriv) needs root, and this test runs as uid {}: run the tests \
         as root, as .ci/run does",
        // SAFETY: geteuid has no preconditions.
        unsafe { libc::geteuid() }
    );
    assert!(
        Path::new("/usr/bin/setpriv").exists() || Path::new("/bin/setpriv").exists(),
        "setpriv is not installed (util-linux, essential on Debian): this test runs the doctor as nobody \
         through it"
    );
    // A copy of eha where nobody may read and execute it: the build tree may be closed to other users.
    let tmp = std::env::temp_dir();
    let base = if others_can_reach(&tmp) {
        tmp
    } else {
        "/tmp".into()
    };
    let dir = TempDir::new_in(&base, "eha-doctor-nobody").unwrap();
    std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
    let bin = dir.path().join("eha");
    std::fs::copy(release_bin("eha"), &bin).unwrap();
    std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();

    let user = id_or("/etc/passwd", "nobody", "65534");
    let group = id_or("/etc/group", "nogroup", "65534");
    let mut cmd = Command::new("setpriv");
    cmd.arg(format!("--reuid={user}"))
        .arg(format!("--regid={group}"))
        .arg("--clear-groups")
        .arg("--")
        .arg(&bin)
        .current_dir(dir.path());
    // RLIMIT_RTPRIO 0 for the child, whatever the test's own limit: then without CAP_SYS_NICE (dropped by
    // the change of uid) SCHED_FIFO cannot be permitted, and the doctor must say so.
    // SAFETY: setrlimit is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let zero = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            if libc::setrlimit(libc::RLIMIT_RTPRIO, &zero) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let report = doctor_json(cmd);
    check_report_shape(&report);
    let fifo = item(&report, "sched_fifo");
    assert_eq!(fifo["verdict"], "unavailable", "{fifo}");
    let note = fifo["note"].as_str().unwrap_or("");
    assert!(
        note.contains("uid ") && !note.contains("uid 0,"),
        "the note says which user was refused: {fifo}"
    );
    let policy = report["latency"]["policy"].as_str().unwrap();
    assert!(!policy.starts_with("SCHED_FIFO"), "{policy}");
    let dma = item(&report, "cpu_dma_latency");
    let world_writable = std::fs::metadata("/dev/cpu_dma_latency")
        .is_ok_and(|m| m.permissions().mode() & 0o002 != 0);
    if !world_writable {
        assert_ne!(
            dma["verdict"], "ok",
            "nobody cannot write /dev/cpu_dma_latency: {dma}"
        );
    }
}

#[test]
fn bad_arguments_give_one_line_and_exit_2() {
    for args in [
        ["--period", "0s"],
        ["--period", "10 parsecs"],
        ["--duration", "abc"],
        ["--duration", "10us"],
    ] {
        let f = run_with_timeout(
            Command::new(release_bin("eha")).arg("doctor").args(args),
            TIMEOUT,
        );
        assert_eq!(f.status.code(), Some(2), "{args:?}: {}", f.stderr);
        assert_eq!(
            tests::refusal_lines(&f.stderr).len(),
            1,
            "{args:?}: {}",
            f.stderr
        );
        assert!(f.stderr.contains(args[0]), "{args:?}: {}", f.stderr);
        assert!(f.stdout.is_empty(), "{args:?}: {}", f.stdout);
    }
}
