//! The errors of the channel layer: one typed enum, each variant naming the channel (or node) it concerns.
//! The iceoryx2 error values are kept as they are (all `Copy`), so building an error never allocates on the
//! send and receive paths; only set-up errors carry a `String` (a service or node name).

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::ServiceListError;

use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::service::builder::event::EventOpenOrCreateError;

use crate::contract::channels::{Channel, EventChannel, RunIdError};

/// Why a channel operation failed.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    #[error(transparent)]
    RunId(#[from] RunIdError),
    #[error("`{name}` is not a valid iceoryx2 {what} name: {reason}")]
    Name {
        what: &'static str,
        name: String,
        reason: String,
    },
    #[error("cannot create the iceoryx2 node `{name}`: {reason:?}")]
    NodeCreate {
        name: String,
        reason: NodeCreationFailure,
    },
    #[error("channel {channel} carries {expected}, not {requested}")]
    PayloadMismatch {
        channel: Channel,
        expected: &'static str,
        requested: &'static str,
    },
    #[error("cannot open or create the service `{service}`: {reason:?}")]
    ServiceOpen {
        service: String,
        reason: PublishSubscribeOpenOrCreateError,
    },
    #[error("cannot create a publisher on `{service}`: {reason:?}")]
    PublisherCreate {
        service: String,
        reason: PublisherCreateError,
    },
    #[error("cannot create a subscriber on `{service}`: {reason:?}")]
    SubscriberCreate {
        service: String,
        reason: SubscriberCreateError,
    },
    #[error("{channel}: cannot loan a sample: {reason:?}")]
    Loan { channel: Channel, reason: LoanError },
    #[error("{channel}: cannot send: {reason:?}")]
    Send { channel: Channel, reason: SendError },
    #[error("{channel}: cannot receive: {reason:?}")]
    Receive {
        channel: Channel,
        reason: ReceiveError,
    },
    #[error("{channel}: cannot update the connections: {reason:?}")]
    Connect {
        channel: Channel,
        reason: ConnectionFailure,
    },
    #[error("{channel}: {wanted} {what} expected, {found} connected after {waited_ms} ms")]
    PeersMissing {
        channel: Channel,
        what: &'static str,
        wanted: usize,
        found: usize,
        waited_ms: u64,
    },
    #[error("cannot list the iceoryx2 nodes: {0:?}")]
    NodeList(NodeListFailure),
    #[error("cannot list the iceoryx2 services: {0:?}")]
    ServiceList(ServiceListError),
    #[error("cannot open or create the event service `{service}`: {reason:?}")]
    EventOpen {
        service: String,
        reason: EventOpenOrCreateError,
    },
    #[error("cannot create a notifier on `{service}`: {reason:?}")]
    NotifierCreate {
        service: String,
        reason: NotifierCreateError,
    },
    #[error("cannot create a listener on `{service}`: {reason:?}")]
    ListenerCreate {
        service: String,
        reason: ListenerCreateError,
    },
    #[error("event {event}: cannot notify: {reason:?}")]
    Notify {
        event: EventChannel,
        reason: NotifierNotifyError,
    },
    #[error("event {event}: cannot drain the listener: {reason:?}")]
    ListenerWait {
        event: EventChannel,
        reason: ListenerWaitError,
    },
    #[error("event {event}: ppoll failed (errno {errno})")]
    Poll { event: EventChannel, errno: i32 },
    #[error("event {event}: cannot update the connections: {reason:?}")]
    EventConnect {
        event: EventChannel,
        reason: ConnectionFailure,
    },
    #[error("event {event}: {wanted} listener expected, {found} connected after {waited_ms} ms")]
    EventPeersMissing {
        event: EventChannel,
        wanted: usize,
        found: usize,
        waited_ms: u64,
    },
}
