//! `eha top` against a running `eha run`: the text frame of `--once`, then the live view in a detached tmux
//! session of fixed size: it renders the expected labels, updates (two captures show an advancing tick),
//! and `q` exits 0. Needs tmux (`.ci/run` installs it); without it the test fails, naming it.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use tests::{release_bin, run_with_timeout, unique_run_id, ChildGuard, TempDir};

/// 15 s of a slow chirp: long enough for both views to attach, short for a real-time run.
const SCENARIO: &str = r#"
name = "top-view"
description = "eha top test: a slow chirp, 15 s"
duration_s = 15.0

[flight]
altitude_m = 5000.0
airspeed_kmh = 500.0

[setpoint]
initial_deg = 8.75
segments = [
  { kind = "chirp", t_s = 0.5, duration_s = 14.0, centre_deg = 8.75, amplitude_deg = 1.0, f0_hz = 0.5, f1_hz = 2.0 },
]
"#;

/// Labels every frame has, whichever telemetry version the supervisor relays.
const LABELS: &[&str] = &[
    "eha top",
    "per loop timing",
    "per loop counters",
    "interlock",
    "set point",
    "elevator angle",
    "motor speed",
    "p1",
    "p2",
    "isq",
    "q quit",
];

/// A tmux server of our own (its own socket), killed when dropped.
struct Tmux {
    socket: String,
}

impl Tmux {
    fn cmd(&self) -> Command {
        let mut c = Command::new("tmux");
        c.args(["-L", &self.socket]);
        c.stdin(Stdio::null());
        c
    }

    fn capture(&self, session: &str) -> String {
        let out = self
            .cmd()
            .args(["capture-pane", "-p", "-t", session])
            .output()
            .expect("tmux capture-pane");
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.cmd().arg("kill-server").stderr(Stdio::null()).status();
    }
}

fn tmux_installed() -> bool {
    Command::new("tmux")
        .arg("-V")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// The tick in a frame's header (`tick N` or `tick N / M`).
fn header_tick(frame: &str) -> Option<u64> {
    let line = frame.lines().find(|l| l.contains("eha top"))?;
    let rest = &line[line.find("tick ")? + 5..];
    rest.split_whitespace().next()?.parse().ok()
}

fn wait_for(what: &str, timeout: Duration, mut ready: impl FnMut() -> Option<String>) -> String {
    let t0 = Instant::now();
    loop {
        if let Some(v) = ready() {
            return v;
        }
        assert!(t0.elapsed() < timeout, "{what} within {timeout:?}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

#[test]
fn top_attaches_renders_updates_and_quits_with_q() {
    let eha = release_bin("eha");
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-top").unwrap();
    let scenario = base.path().join("top-view.toml");
    std::fs::write(&scenario, SCENARIO).unwrap();
    let dir = base.path().join("run");
    let mut run = ChildGuard::spawn(
        Command::new(&eha)
            .arg("run")
            .arg(&scenario)
            .arg("--out")
            .arg(&dir)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    )
    .unwrap();
    wait_for("the run's pids.json", Duration::from_secs(60), || {
        dir.join("pids.json").is_file().then(String::new)
    });

    // The scripting path: one text frame after 20 samples, no terminal.
    let once = run_with_timeout(
        Command::new(&eha)
            .arg("top")
            .arg(&dir)
            .args(["--once", "20"]),
        Duration::from_secs(40),
    );
    assert_eq!(once.status.code(), Some(0), "{}", once.stderr);
    for label in LABELS {
        assert!(
            once.stdout.contains(label),
            "--once lacks `{label}`:\n{}",
            once.stdout
        );
    }
    assert!(header_tick(&once.stdout).is_some(), "{}", once.stdout);

    assert!(
        tmux_installed(),
        "tmux is not installed: the live-view part of this test drives `eha top` in a tmux session \
         (.ci/run installs it: apt-get install tmux)"
    );
    let tmux = Tmux {
        socket: format!("eha-top-{}", unique_run_id()),
    };
    let session = "top";
    let code_file = base.path().join("top.exit");
    let shell = format!(
        "{} top {}; echo $? > {}",
        quote(&eha),
        quote(&dir),
        quote(&code_file)
    );
    let started = tmux
        .cmd()
        .args(["new-session", "-d", "-s", session, "-x", "160", "-y", "50"])
        .arg(&shell)
        .status()
        .unwrap();
    assert!(started.success(), "tmux new-session");

    let first = wait_for("a first frame with a tick", Duration::from_secs(30), || {
        let f = tmux.capture(session);
        (LABELS.iter().all(|l| f.contains(l)) && header_tick(&f).is_some()).then_some(f)
    });
    let t1 = header_tick(&first).unwrap();
    let second = wait_for("a later frame", Duration::from_secs(10), || {
        let f = tmux.capture(session);
        header_tick(&f).is_some_and(|t| t > t1).then_some(f)
    });
    assert_ne!(first, second, "the view updates");
    for label in LABELS {
        assert!(
            second.contains(label),
            "live view lacks `{label}`:\n{second}"
        );
    }
    if second.contains("eha::TelemetryV2") {
        // The relay's loop figures (TelemetryV2).
        for label in [
            "wake-up latency",
            "execution time",
            "late commands",
            "misses",
            "state",
        ] {
            assert!(
                second.contains(label),
                "live view lacks `{label}`:\n{second}"
            );
        }
    }
    assert!(!second.contains("RUN ENDED"), "{second}");

    let sent = tmux
        .cmd()
        .args(["send-keys", "-t", session, "q"])
        .status()
        .unwrap();
    assert!(sent.success());
    let code = wait_for("eha top's exit after q", Duration::from_secs(10), || {
        std::fs::read_to_string(&code_file)
            .ok()
            .filter(|c| c.ends_with('\n'))
    });
    assert_eq!(code.trim(), "0", "eha top exits 0 on q");

    // Detaching did not disturb the run: it is still going, then stops cleanly on SIGINT.
    assert!(
        run.wait_timeout(Duration::from_millis(0))
            .unwrap()
            .is_none(),
        "the run goes on after top detached"
    );
    // SAFETY: SIGINT to our own child, by pid.
    unsafe {
        libc::kill(run.pid() as libc::pid_t, libc::SIGINT);
    }
    let status = run.wait_timeout(Duration::from_secs(60)).unwrap();
    assert!(status.is_some(), "the run stops after SIGINT");
}

#[test]
fn top_with_a_directory_that_is_no_run_exits_2() {
    let base = TempDir::new_in(&std::env::temp_dir(), "eha-top-bad").unwrap();
    let f = run_with_timeout(
        Command::new(release_bin("eha"))
            .arg("top")
            .arg(base.path())
            .args(["--once", "1"]),
        Duration::from_secs(30),
    );
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("pids.json"), "{}", f.stderr);
    let f = run_with_timeout(
        Command::new(release_bin("eha")).args(["top", "--run-id", "bad/id", "--once", "1"]),
        Duration::from_secs(30),
    );
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("--run-id"), "{}", f.stderr);
}
