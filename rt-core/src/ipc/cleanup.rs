//! Housekeeping: removing what killed processes left behind, and listing a run's services and the nodes.
//!
//! iceoryx2 0.10 finds a dead node only when someone lists the nodes (`Node::list`, which checks each node's
//! monitor lock: about 1200 allocations and 0.1-0.2 ms with one node on the 2-core development VM, more with more nodes). So
//! these calls belong to the supervisor and to `eha clean`, never to a real-time loop. A stopped (SIGSTOP)
//! or hung process stays "alive" here: only heartbeat deadlines catch it.
//!
//! Removing a dead node's resources also removes the services only it held. The global management segment
//! (`/dev/shm/iox2_*_node.*.global_mgmt`, 16 bytes, one per iceoryx2 installation) is persistent by design
//! and is not a leftover.

use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeCleanupFailure, NodeState, NodeView};
use iceoryx2::prelude::{ipc, CallbackProgression};
use iceoryx2::service::Service as _;

use super::error::IpcError;
use super::node::quiet_iceoryx2_logs;
use crate::contract::channels::{RunId, SERVICE_ROOT};

/// What [`cleanup_stale`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead nodes found.
    pub dead: usize,
    /// Dead nodes whose resources this call removed.
    pub removed: usize,
    /// Dead nodes that another process (or thread) was cleaning at the same time; this call waited until
    /// it had finished.
    pub removed_by_other: usize,
    /// Nodes still alive.
    pub alive: usize,
    /// Nodes this process may not inspect (another user's) or in an inconsistent state; left alone.
    pub unreadable: usize,
    /// Dead nodes whose resources could not be removed (e.g. left by another iceoryx2 version, or another
    /// user's); left alone, never in the way of a run since every run has its own services.
    pub failed: usize,
    /// Why the first of them failed.
    pub first_failure: Option<NodeCleanupFailure>,
}

/// Longest wait for another process that is cleaning the same dead node.
pub const CLEANUP_WAIT: Duration = Duration::from_secs(2);

/// Removes the resources (shared memory, files, services) of every dead iceoryx2 node on this machine.
/// Safe at any time: live nodes are never touched. When another process is cleaning the same node, waits
/// (at most [`CLEANUP_WAIT`]) until it is done, so that on return every node found dead is gone. A node
/// that cannot be cleaned is counted in the report, not an error: only a failure to list the nodes is.
/// Called at every start and by `eha clean`.
pub fn cleanup_stale() -> Result<CleanupReport, IpcError> {
    quiet_iceoryx2_logs();
    let mut report = CleanupReport::default();
    let fail = |report: &mut CleanupReport, reason: NodeCleanupFailure| {
        report.failed += 1;
        report.first_failure.get_or_insert(reason);
    };
    Node::<ipc::Service>::list(Config::global_config(), |state| {
        match state {
            NodeState::Alive(_) => report.alive += 1,
            NodeState::Dead(view) => {
                report.dead += 1;
                match view.clone().try_remove_stale_resources() {
                    Ok(()) => report.removed += 1,
                    Err(NodeCleanupFailure::ResourcesAlreadyCleanedUp) => {
                        report.removed_by_other += 1
                    }
                    Err(NodeCleanupFailure::AnotherInstanceIsCleaningUpTheNode) => {
                        match view.blocking_remove_stale_resources(CLEANUP_WAIT) {
                            Ok(()) => report.removed_by_other += 1,
                            Err(reason) => fail(&mut report, reason),
                        }
                    }
                    Err(reason) => fail(&mut report, reason),
                }
            }
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => report.unreadable += 1,
        }
        CallbackProgression::Continue
    })
    .map_err(IpcError::NodeList)?;
    Ok(report)
}

/// Liveness of a node as iceoryx2 sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveness {
    Alive,
    Dead,
    /// Not readable by this user, or inconsistent.
    Unknown,
}

/// One iceoryx2 node of this machine.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// The node's name (`eha/<run>/<role>` for ours); empty when unknown.
    pub name: String,
    /// Process id of its owner, when readable.
    pub pid: Option<i32>,
    pub liveness: Liveness,
}

/// Every iceoryx2 node of this machine with its liveness. Costly (see the module doc): supervisor only.
pub fn list_nodes() -> Result<Vec<NodeInfo>, IpcError> {
    quiet_iceoryx2_logs();
    let mut nodes = Vec::new();
    Node::<ipc::Service>::list(Config::global_config(), |state| {
        let (details, liveness) = match &state {
            NodeState::Alive(v) => (v.details().clone(), Liveness::Alive),
            NodeState::Dead(v) => (v.details().clone(), Liveness::Dead),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => (None, Liveness::Unknown),
        };
        nodes.push(NodeInfo {
            name: details
                .as_ref()
                .map(|d| d.name().as_str().to_string())
                .unwrap_or_default(),
            pid: details.as_ref().map(|d| d.process_id().value()),
            liveness,
        });
        CallbackProgression::Continue
    })
    .map_err(IpcError::NodeList)?;
    Ok(nodes)
}

/// The nodes of one run (named `eha/<run>/...`).
pub fn list_run_nodes(run: &RunId) -> Result<Vec<NodeInfo>, IpcError> {
    let prefix = run.service_prefix();
    Ok(list_nodes()?
        .into_iter()
        .filter(|n| n.name.starts_with(&prefix))
        .collect())
}

/// The names of the services of one run that exist now, sorted.
pub fn list_run_services(run: &RunId) -> Result<Vec<String>, IpcError> {
    list_services_with_prefix(&run.service_prefix())
}

/// The names of every service of this project (`eha/...`) that exists now, sorted.
pub fn list_eha_services() -> Result<Vec<String>, IpcError> {
    list_services_with_prefix(&format!("{SERVICE_ROOT}/"))
}

fn list_services_with_prefix(prefix: &str) -> Result<Vec<String>, IpcError> {
    quiet_iceoryx2_logs();
    let mut names = Vec::new();
    ipc::Service::list(Config::global_config(), |details| {
        let name = details.static_details.name().as_str();
        if name.starts_with(prefix) {
            names.push(name.to_string());
        }
        CallbackProgression::Continue
    })
    .map_err(IpcError::ServiceList)?;
    names.sort();
    Ok(names)
}
