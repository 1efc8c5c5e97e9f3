//! Opening a channel's service with the channel's quality of service, and [`RunServices`]: all services of
//! a run, created and held by the supervisor for the run's whole life.

use iceoryx2::node::Node;
use iceoryx2::prelude::{ipc, ServiceName};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use super::error::IpcError;
use super::event::{open_event_service, EventService};
use super::node::RunNode;
use crate::contract::channels::{Channel, EventChannel, RunId};
use crate::contract::payloads::{
    CommandsV2, InterlockV1, Payload, SensorsV1, StatusV3, TelemetryV2,
};

/// An opened publish-subscribe service carrying `T`.
pub type Service<T> = PortFactory<ipc::Service, T, ()>;

/// Opens (or creates) `channel` of `run` for payload `T` with the settings of [`Channel::spec`]. Every side
/// requests the same settings, so whoever comes first creates the service and the others open it.
pub fn open_service<T: Payload>(
    node: &Node<ipc::Service>,
    run: &RunId,
    channel: Channel,
) -> Result<Service<T>, IpcError> {
    if T::TYPE_NAME != channel.type_name() {
        return Err(IpcError::PayloadMismatch {
            channel,
            expected: channel.type_name(),
            requested: T::TYPE_NAME,
        });
    }
    let name = run.service_name(channel);
    let service_name = ServiceName::new(&name).map_err(|e| IpcError::Name {
        what: "service",
        name: name.clone(),
        reason: format!("{e:?}"),
    })?;
    let spec = channel.spec();
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        // Only the newest samples matter: a full subscriber queue drops its oldest, the publisher never
        // waits for a slow reader (docs/DESIGN.md section 3).
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(spec.subscriber_buffer)
        .history_size(spec.history)
        .subscriber_max_borrowed_samples(spec.subscriber_max_borrowed)
        // Single publisher; the subscriber count is known at start (see `contract::channels`).
        .max_publishers(spec.max_publishers)
        .max_subscribers(spec.max_subscribers)
        .max_nodes(spec.max_nodes)
        .open_or_create()
        .map_err(|reason| IpcError::ServiceOpen {
            service: name,
            reason,
        })
}

/// Every service of one run, held open. The supervisor creates them before it spawns the processes, so the
/// services exist (and `iox2 service list` shows them) for the whole run, whoever connects first; they go
/// away when the last node holding them is dropped.
pub struct RunServices {
    pub sensors: Service<SensorsV1>,
    pub commands: Service<CommandsV2>,
    pub status_plant: Service<StatusV3>,
    pub status_control: Service<StatusV3>,
    pub interlock: Service<InterlockV1>,
    pub telemetry: Service<TelemetryV2>,
    pub sample_ready: EventService,
    pub command_ready: EventService,
}

impl std::fmt::Debug for RunServices {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("RunServices { .. }")
    }
}

impl RunServices {
    /// Opens or creates the six publish-subscribe and the two event services of the node's run.
    pub fn create(node: &RunNode) -> Result<RunServices, IpcError> {
        let (n, r) = (node.node(), node.run());
        Ok(RunServices {
            sensors: open_service(n, r, Channel::Sensors)?,
            commands: open_service(n, r, Channel::Commands)?,
            status_plant: open_service(n, r, Channel::StatusPlant)?,
            status_control: open_service(n, r, Channel::StatusControl)?,
            interlock: open_service(n, r, Channel::Interlock)?,
            telemetry: open_service(n, r, Channel::Telemetry)?,
            sample_ready: open_event_service(n, r, EventChannel::SampleReady)?,
            command_ready: open_event_service(n, r, EventChannel::CommandReady)?,
        })
    }
}
