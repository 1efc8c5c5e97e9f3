//! A subscriber with a small queue (the channel's `subscriber_buffer`) that copies each sample out and
//! releases it at once, so it never holds shared-memory chunks between calls. [`Subscriber::latest`] keeps
//! the newest sample it ever received; [`super::TickSubscriber`] adds the lookup by tick.
//!
//! Receiving makes no syscall and allocates nothing (checked by `tests/ipc_no_alloc.rs`).

use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{ipc, PortFactory as _, PortName};

use super::error::IpcError;
use super::node::Role;
use super::service::Service;
use super::wait::poll_until;
use crate::contract::channels::Channel;
use crate::contract::payloads::Payload;

/// At most this many samples are taken per [`Subscriber::drain`] call, so that a flooding publisher cannot
/// keep a loop busy (the queues hold at most 16 anyway).
pub const MAX_DRAIN_PER_CALL: usize = 64;

/// The receiving end of one channel.
pub struct Subscriber<T: Payload> {
    port: IoxSubscriber<ipc::Service, T, ()>,
    service: Service<T>,
    channel: Channel,
    newest: Option<T>,
    received: u64,
}

impl<T: Payload> std::fmt::Debug for Subscriber<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Subscriber")
            .field("channel", &self.channel)
            .field("received", &self.received)
            .finish()
    }
}

impl<T: Payload> Subscriber<T> {
    pub(crate) fn create(
        service: Service<T>,
        channel: Channel,
        role: Role,
    ) -> Result<Subscriber<T>, IpcError> {
        let spec = channel.spec();
        let port_name = PortName::new(role.as_str()).map_err(|e| IpcError::Name {
            what: "port",
            name: role.as_str().to_string(),
            reason: format!("{e:?}"),
        })?;
        let port = service
            .subscriber_builder()
            // Small on purpose: only the newest samples matter (see `contract::channels`).
            .buffer_size(spec.subscriber_buffer)
            .name(&port_name)
            .create()
            .map_err(|reason| IpcError::SubscriberCreate {
                service: channel.to_string(),
                reason,
            })?;
        Ok(Subscriber {
            port,
            service,
            channel,
            newest: None,
            received: 0,
        })
    }

    /// The oldest sample in the queue, copied out, or `None` when the queue is empty.
    #[inline]
    pub fn receive(&mut self) -> Result<Option<T>, IpcError> {
        let channel = self.channel;
        match self
            .port
            .receive()
            .map_err(|reason| IpcError::Receive { channel, reason })?
        {
            Some(sample) => {
                let value = *sample.payload();
                drop(sample); // the chunk goes back to the publisher at once
                self.received += 1;
                self.newest = Some(value);
                Ok(Some(value))
            }
            None => Ok(None),
        }
    }

    /// Takes every queued sample (at most [`MAX_DRAIN_PER_CALL`]), oldest first, and hands each to `f`.
    /// Returns how many it took.
    #[inline]
    pub fn drain(&mut self, mut f: impl FnMut(&T)) -> Result<usize, IpcError> {
        let mut n = 0;
        while n < MAX_DRAIN_PER_CALL {
            match self.receive()? {
                Some(v) => {
                    f(&v);
                    n += 1;
                }
                None => break,
            }
        }
        Ok(n)
    }

    /// Drains the queue and returns the newest sample received so far (this call or an earlier one): what a
    /// reader of a state channel (status, interlock) wants. `None` until a first sample arrived.
    #[inline]
    pub fn latest(&mut self) -> Result<Option<T>, IpcError> {
        self.drain(|_| {})?;
        Ok(self.newest)
    }

    /// The newest sample received so far, without receiving.
    pub fn newest(&self) -> Option<&T> {
        self.newest.as_ref()
    }

    /// Samples received so far.
    pub fn received(&self) -> u64 {
        self.received
    }

    pub fn channel(&self) -> Channel {
        self.channel
    }

    /// Publishers currently connected to the service.
    pub fn publisher_count(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }

    /// Connects to newly arrived publishers now (maps their data segments), so that the first receive of
    /// the loop does not do that work.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.port
            .update_connections()
            .map_err(|reason| IpcError::Connect {
                channel: self.channel,
                reason,
            })
    }

    /// Waits (polling every 100 us, at most `timeout_ns`) until the channel's publisher exists, then
    /// connects to it. For the start-up handshake.
    pub fn wait_for_publisher(&self, timeout_ns: u64) -> Result<(), IpcError> {
        let (found, waited_ns) = poll_until(timeout_ns, || {
            let c = self.publisher_count();
            (c >= 1, c)
        });
        if found == 0 {
            return Err(IpcError::PeersMissing {
                channel: self.channel,
                what: "publisher",
                wanted: 1,
                found,
                waited_ms: waited_ns / 1_000_000,
            });
        }
        self.update_connections()
    }
}
