//! The iceoryx2 node of one process (or thread) in one run, and the ports it opens.
//!
//! A node is opened with [`SignalHandlingMode::Disabled`]: with iceoryx2's default mode, the first
//! `Node::wait` (or WaitSet wait) installs handlers that swallow SIGINT and SIGTERM for the rest of the process
//! (measured on 0.10.0), so Ctrl-C and the supervisor's SIGTERM would no longer stop a process. The processes
//! handle their signals themselves and drop their node on the way out, which removes their resources.

use iceoryx2::node::{Node, NodeBuilder};
use iceoryx2::prelude::{ipc, LogLevel, NodeName, SignalHandlingMode};

use super::error::IpcError;
use super::event::{open_event_service, EventListener, EventNotifier};
use super::publisher::Publisher;
use super::service::open_service;
use super::subscriber::Subscriber;
use super::tick::TickSubscriber;
use crate::contract::channels::{Channel, EventChannel, RunId};
use crate::contract::payloads::{Payload, Ticked};

/// Sets iceoryx2's log level to `Error` unless the `IOX2_LOG_LEVEL` variable says otherwise. At iceoryx2's
/// default level every process would print a warning that no iceoryx2 config file was found, which is our
/// normal case (the default configuration, so that the `iox2` CLI sees every run).
pub fn quiet_iceoryx2_logs() {
    iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error);
}

/// Who opens the node; part of the node's name (`eha/<run>/<role>`), which `iox2 node list` shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    Plant,
    Control,
    Supervisor,
    /// A monitor (`eha top`, a user program).
    Monitor,
    /// A tool or a test (`eha bench --ipc`, the integration tests).
    Tool,
}

impl Role {
    pub const fn as_str(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Control => "control",
            Role::Supervisor => "supervisor",
            Role::Monitor => "monitor",
            Role::Tool => "tool",
        }
    }
}

/// The node of one process in one run. Not `Send`: iceoryx2's `ipc::Service` ports are single-threaded, so
/// each thread that talks on the channels opens its own node.
pub struct RunNode {
    node: Node<ipc::Service>,
    run: RunId,
    role: Role,
}

impl std::fmt::Debug for RunNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunNode")
            .field("run", &self.run)
            .field("role", &self.role)
            .finish()
    }
}

impl RunNode {
    /// Opens the node `eha/<run>/<role>` with iceoryx2's default configuration (so the `iox2` CLI sees it)
    /// and signal handling disabled. Creating a node also removes the resources of dead nodes (iceoryx2's
    /// `cleanup_dead_nodes_on_creation`, on by default): a killed run's leftovers never stand in the way.
    ///
    /// Sets iceoryx2's log level with [`quiet_iceoryx2_logs`].
    pub fn open(run: &RunId, role: Role) -> Result<RunNode, IpcError> {
        quiet_iceoryx2_logs();
        let name = format!("{}{}", run.service_prefix(), role.as_str());
        let node_name = NodeName::new(&name).map_err(|e| IpcError::Name {
            what: "node",
            name: name.clone(),
            reason: format!("{e:?}"),
        })?;
        let node = NodeBuilder::new()
            .name(&node_name)
            // Signals are the process's own business (see the module doc).
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|reason| IpcError::NodeCreate { name, reason })?;
        Ok(RunNode {
            node,
            run: run.clone(),
            role,
        })
    }

    pub fn run(&self) -> &RunId {
        &self.run
    }

    pub fn role(&self) -> Role {
        self.role
    }

    /// The iceoryx2 node, for what this layer does not wrap.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// A publisher on `channel`, which must carry `T`. Never blocks on send (safe overflow).
    pub fn publisher<T: Payload>(&self, channel: Channel) -> Result<Publisher<T>, IpcError> {
        let service = open_service::<T>(&self.node, &self.run, channel)?;
        Publisher::create(service, channel, self.role)
    }

    /// A subscriber on `channel`, which must carry `T`, with the channel's buffer size.
    pub fn subscriber<T: Payload>(&self, channel: Channel) -> Result<Subscriber<T>, IpcError> {
        let service = open_service::<T>(&self.node, &self.run, channel)?;
        Subscriber::create(service, channel, self.role)
    }

    /// A subscriber that looks up samples by tick ([`TickSubscriber::take_tick`]).
    pub fn tick_subscriber<T: Payload + Ticked>(
        &self,
        channel: Channel,
    ) -> Result<TickSubscriber<T>, IpcError> {
        Ok(TickSubscriber::new(self.subscriber(channel)?))
    }

    /// The notifier of event service `event` (connect it with [`EventNotifier::connect`] before the loop).
    pub fn notifier(&self, event: EventChannel) -> Result<EventNotifier, IpcError> {
        let service = open_event_service(&self.node, &self.run, event)?;
        EventNotifier::create(service, event, &self.run)
    }

    /// The listener of event service `event`.
    pub fn listener(&self, event: EventChannel) -> Result<EventListener, IpcError> {
        let service = open_event_service(&self.node, &self.run, event)?;
        EventListener::create(&service, event, &self.run)
    }
}
