//! The channels of docs/DESIGN.md section 3 over iceoryx2 0.10: a thin layer that applies the contract
//! ([`crate::contract::channels`], [`crate::contract::payloads`]) the same way on every side.
//!
//! - [`node`]: [`RunNode`], the node of one process in one run (`eha/<run>/<role>`), signal handling off;
//!   it opens the ports below.
//! - [`publisher`]: [`Publisher`], never blocks (safe overflow), no allocation or syscall of ours on send.
//! - [`subscriber`]: [`Subscriber`], small queue, copies samples out; [`Subscriber::latest`].
//! - [`tick`]: [`TickSubscriber`], the lookup of the sample of a given tick ([`TickSubscriber::take_tick`]).
//! - [`event`]: the event services (`sample-ready`, `command-ready`): [`EventNotifier`] and [`EventListener`],
//!   which blocks in `ppoll` with a CLOCK_MONOTONIC deadline.
//! - [`wait`]: bounded spin-then-sleep waiting ([`WaitPolicy`]).
//! - [`service`]: opening a service with its channel's settings; [`RunServices`] holds a run's six services.
//! - [`cleanup`]: [`cleanup_stale`] (resources of dead nodes), [`list_run_services`], [`list_nodes`].
//! - [`error`]: the error type, [`IpcError`].
//!
//! A process opens one node and its ports at start, then only sends and receives in its loop:
//! ```no_run
//! # use rt_core::contract::{channels::{Channel, RunId}, payloads::{CommandsV2, SensorsV1}};
//! # use rt_core::ipc::{RunNode, Role};
//! # fn main() -> Result<(), rt_core::ipc::IpcError> {
//! let run = RunId::new("r42")?;
//! let node = RunNode::open(&run, Role::Plant)?;
//! let mut sensors = node.publisher::<SensorsV1>(Channel::Sensors)?;
//! let mut commands = node.tick_subscriber::<CommandsV2>(Channel::Commands)?;
//! sensors.send(&SensorsV1 { tick: 0, ..Default::default() })?;
//! let lookup = commands.take_tick(0)?; // u_0, if the controller answered already
//! # let _ = lookup; Ok(()) }
//! ```

pub mod cleanup;
pub mod error;
pub mod event;
pub mod node;
pub mod publisher;
pub mod service;
pub mod subscriber;
pub mod tick;
pub mod wait;

pub use cleanup::{
    cleanup_stale, list_eha_services, list_nodes, list_run_nodes, list_run_services, CleanupReport,
    Liveness, NodeInfo,
};
pub use error::IpcError;
pub use event::{open_event_service, EventListener, EventNotifier, Woken};
pub use node::{Role, RunNode};
pub use publisher::Publisher;
pub use service::{open_service, RunServices};
pub use subscriber::Subscriber;
pub use tick::{TickLookup, TickSubscriber, TickWait, LOCKSTEP_SPIN_NS, STASH_CAPACITY};
pub use wait::WaitPolicy;
