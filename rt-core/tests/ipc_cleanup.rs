//! A SIGKILLed process leaves its iceoryx2 resources behind; they are removed by `cleanup_stale` (what
//! every start and `eha clean` call) and, independently, by the creation of any new node (iceoryx2's
//! `cleanup_dead_nodes_on_creation`). The killed process is this test binary itself, re-run as a child that
//! executes only the ignored test `child_holds_a_run_open`.
//!
//! Other processes on the machine (other tests) may create nodes at the same time and so clean the dead
//! node first; the assertions hold either way: alive before the kill, never alive after it, and nothing of
//! the run left after the cleanup.

mod ipc_common;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use ipc_common::run_id;
use rt_core::contract::channels::{Channel, RunId};
use rt_core::contract::payloads::SensorsV1;
use rt_core::ipc::{cleanup_stale, list_run_nodes, list_run_services, Liveness, Role, RunNode};

const CHILD_ENV: &str = "EHA_IPC_TEST_CHILD_RUN";

/// The child's part: opens a node and a publisher in the given run, says "ready", then waits (at most 60 s)
/// to be killed. Ignored in a normal test run; without the variable it does nothing.
#[test]
#[ignore = "the child process of the cleanup tests"]
fn child_holds_a_run_open() {
    let Ok(id) = std::env::var(CHILD_ENV) else {
        return;
    };
    let run = RunId::new(&id).expect("run id from the parent");
    let node = RunNode::open(&run, Role::Plant).expect("child node");
    let mut p = node
        .publisher::<SensorsV1>(Channel::Sensors)
        .expect("child publisher");
    p.send(&SensorsV1::default()).expect("child send");
    println!("ready");
    std::thread::sleep(Duration::from_secs(60));
}

/// Kills the child at the end of the test whatever happens.
struct ChildGuard(Child);
impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts the child on `run` and waits (at most 30 s) until it holds the run open.
fn start_child(run: &RunId) -> ChildGuard {
    let exe = std::env::current_exe().expect("test binary path");
    let mut child = Command::new(exe)
        .args([
            "--ignored",
            "--exact",
            "child_holds_a_run_open",
            "--nocapture",
        ])
        .env(CHILD_ENV, run.as_str())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn the child");
    let stdout = child.stdout.take().expect("child stdout");
    let guard = ChildGuard(child);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            match line {
                Ok(l) if l.trim() == "ready" => {
                    let _ = tx.send(());
                    return;
                }
                Ok(_) => continue,
                Err(_) => return,
            }
        }
    });
    rx.recv_timeout(Duration::from_secs(30))
        .expect("the child said ready within 30 s");
    guard
}

/// Starts a child, checks it is alive in the run, SIGKILLs it and checks it is no longer alive.
fn kill_a_child_holding(run: &RunId) {
    let mut child = start_child(run);
    let pid = child.0.id() as i32;
    let nodes = list_run_nodes(run).unwrap();
    assert_eq!(nodes.len(), 1, "{nodes:?}");
    assert_eq!(
        (nodes[0].pid, nodes[0].liveness),
        (Some(pid), Liveness::Alive)
    );
    assert_eq!(
        list_run_services(run).unwrap(),
        vec![run.service_name(Channel::Sensors)]
    );
    // SAFETY: kill(2) on the pid of our own child, which has not been reaped yet.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    child.0.wait().expect("reap the child");
    let after = list_run_nodes(run).unwrap();
    assert!(
        after.iter().all(|n| n.liveness != Liveness::Alive),
        "a SIGKILLed node is listed alive: {after:?}"
    );
}

/// Both paths in one test, one after the other: run in parallel, the second path's node creation could
/// find the first path's dead node being cleaned by `cleanup_stale` and skip it (iceoryx2 does not wait).
#[test]
fn a_killed_processs_resources_are_cleaned() {
    // By cleanup_stale, which waits for a concurrent cleaner.
    let run = run_id("cleanup");
    kill_a_child_holding(&run);
    let report = cleanup_stale().unwrap();
    assert_eq!(
        report.dead,
        report.removed + report.removed_by_other,
        "{report:?}"
    );
    assert_eq!(list_run_services(&run).unwrap(), Vec::<String>::new());
    assert_eq!(list_run_nodes(&run).unwrap(), vec![]);

    // By the creation of the next node, with nothing else.
    let run = run_id("cleanup-next");
    kill_a_child_holding(&run);
    let other = run_id("cleanup-next-start");
    let _node = RunNode::open(&other, Role::Supervisor).unwrap();
    assert_eq!(list_run_services(&run).unwrap(), Vec::<String>::new());
    assert_eq!(list_run_nodes(&run).unwrap(), vec![]);
}
