//! A publisher that never blocks: safe overflow on the service and `DiscardData` as back-pressure strategy,
//! so a full or dead subscriber can never hold up a real-time loop.
//!
//! [`Publisher::send`] copies the payload into a loaned shared-memory chunk and delivers it: no syscall, no
//! allocation by this layer. iceoryx2 0.10 itself makes one heap allocation per loan (the reference-counted
//! state of the loaned chunk); `tests/ipc_no_alloc.rs` counts both separately.

use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{ipc, BackpressureStrategy, PortFactory as _, PortName};

use super::error::IpcError;
use super::node::Role;
use super::service::Service;
use super::wait::poll_until;
use crate::contract::channels::Channel;
use crate::contract::payloads::Payload;

/// The sending end of one channel.
pub struct Publisher<T: Payload> {
    port: IoxPublisher<ipc::Service, T, ()>,
    service: Service<T>,
    channel: Channel,
    sent: u64,
}

impl<T: Payload> std::fmt::Debug for Publisher<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Publisher")
            .field("channel", &self.channel)
            .field("sent", &self.sent)
            .finish()
    }
}

impl<T: Payload> Publisher<T> {
    pub(crate) fn create(
        service: Service<T>,
        channel: Channel,
        role: Role,
    ) -> Result<Publisher<T>, IpcError> {
        let spec = channel.spec();
        let port_name = PortName::new(role.as_str()).map_err(|e| IpcError::Name {
            what: "port",
            name: role.as_str().to_string(),
            reason: format!("{e:?}"),
        })?;
        let port = service
            .publisher_builder()
            // Loan, write, send: one chunk at a time.
            .max_loaned_samples(spec.publisher_max_loaned)
            // Safe overflow already replaces the oldest sample of a full queue; should a service ever be
            // opened without it, drop the sample for that subscriber rather than wait for it.
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .name(&port_name)
            .create()
            .map_err(|reason| IpcError::PublisherCreate {
                service: channel.to_string(),
                reason,
            })?;
        Ok(Publisher {
            port,
            service,
            channel,
            sent: 0,
        })
    }

    /// Publishes a copy of `value`; returns how many subscribers received it (0 is not an error: nobody
    /// listens yet). Never blocks, never allocates in this layer, makes no syscall.
    #[inline]
    pub fn send(&mut self, value: &T) -> Result<usize, IpcError> {
        let channel = self.channel;
        let sample = self
            .port
            .loan_uninit()
            .map_err(|reason| IpcError::Loan { channel, reason })?;
        let delivered = sample
            .write_payload(*value)
            .send()
            .map_err(|reason| IpcError::Send { channel, reason })?;
        self.sent += 1;
        Ok(delivered)
    }

    /// Samples sent so far.
    pub fn sent(&self) -> u64 {
        self.sent
    }

    pub fn channel(&self) -> Channel {
        self.channel
    }

    /// Subscribers currently connected to the service (all nodes).
    pub fn subscriber_count(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Makes the connections to newly arrived subscribers now (and delivers them the history), so that the
    /// first `send` of the loop does not do that work.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.port
            .update_connections()
            .map_err(|reason| IpcError::Connect {
                channel: self.channel,
                reason,
            })
    }

    /// Waits (polling every 100 us, at most `timeout_ns`) until at least `n` subscribers are connected, then
    /// updates the connections. For the start-up handshake, never inside a real-time loop.
    pub fn wait_for_subscribers(&self, n: usize, timeout_ns: u64) -> Result<usize, IpcError> {
        let (found, waited_ns) = poll_until(timeout_ns, || {
            let c = self.subscriber_count();
            (c >= n, c)
        });
        if found < n {
            return Err(IpcError::PeersMissing {
                channel: self.channel,
                what: "subscribers",
                wanted: n,
                found,
                waited_ms: waited_ns / 1_000_000,
            });
        }
        self.update_connections()?;
        Ok(found)
    }
}
