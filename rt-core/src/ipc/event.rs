//! The event services (`sample-ready`, `command-ready`, docs/DESIGN.md sections 2 and 3): a [`EventNotifier`]
//! that releases the peer after a publication, and an [`EventListener`] that blocks until a notification,
//! a deadline or a signal.
//!
//! How the listener blocks: `ppoll` on the listener's file descriptor with a deadline computed from
//! CLOCK_MONOTONIC, then a drain with `try_wait`. iceoryx2's own `timed_wait` sets SO_RCVTIMEO, which the
//! kernel rounds up to jiffies (4 ms at HZ=250): a sub-period timeout would become milliseconds. `ppoll`'s
//! timeout is an hrtimer, as exact as the timer slack lets it be.
//!
//! A notification is a hint, never a count: notifications coalesce while one is pending and a wake may find
//! nothing new, so whoever waits looks at the data channel after every wake ([`Woken`] says only why the wait
//! ended). A dead notifier tells the listener nothing: the deadline is the only detection.
//!
//! Connections are made before the loop: the notifier's [`EventNotifier::connect`] waits (bounded) for the
//! one listener and connects to it, so `notify` in the loop finds its connection made and does no
//! connection work (iceoryx2 connects to new listeners inside `notify`, which allocates and opens a socket).

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{ipc, FileDescriptorBased, PortFactory as _, ServiceName};
use iceoryx2::service::port_factory::event::PortFactory;

use super::error::IpcError;
use super::wait::poll_until;
use crate::contract::channels::{EventChannel, RunId, EVENTS};

/// An opened event service.
pub type EventService = PortFactory<ipc::Service>;

/// Opens (or creates) event service `event` of `run` with the settings of [`EVENTS`].
pub fn open_event_service(
    node: &Node<ipc::Service>,
    run: &RunId,
    event: EventChannel,
) -> Result<EventService, IpcError> {
    let name = run.event_name(event);
    let service_name = ServiceName::new(&name).map_err(|e| IpcError::Name {
        what: "service",
        name: name.clone(),
        reason: format!("{e:?}"),
    })?;
    node.service_builder(&service_name)
        .event()
        // One notifier, one listener: `notify` sends exactly one datagram per tick.
        .max_notifiers(EVENTS.max_notifiers)
        .max_listeners(EVENTS.max_listeners)
        .max_nodes(EVENTS.max_nodes)
        // Event id 0 only: the notification carries no data.
        .event_id_max_value(EVENTS.event_id_max)
        // No notifier-created/dropped/dead events: they would wake the waiter with nothing to do, and the
        // waiter detects a silent peer by its deadline anyway.
        .disable_notifier_created_event()
        .disable_notifier_dropped_event()
        .disable_notifier_dead_event()
        .open_or_create()
        .map_err(|reason| IpcError::EventOpen {
            service: name,
            reason,
        })
}

/// The notifying end of an event service.
pub struct EventNotifier {
    notifier: Notifier<ipc::Service>,
    service: EventService,
    event: EventChannel,
    notified: u64,
}

impl std::fmt::Debug for EventNotifier {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EventNotifier")
            .field("event", &self.event)
            .field("notified", &self.notified)
            .finish()
    }
}

impl EventNotifier {
    pub(crate) fn create(
        service: EventService,
        event: EventChannel,
        run: &RunId,
    ) -> Result<EventNotifier, IpcError> {
        let notifier =
            service
                .notifier_builder()
                .create()
                .map_err(|reason| IpcError::NotifierCreate {
                    service: run.event_name(event),
                    reason,
                })?;
        Ok(EventNotifier {
            notifier,
            service,
            event,
            notified: 0,
        })
    }

    /// Waits (bounded, polling every 100 us: start-up only) for the listener and connects to it, so that
    /// [`notify`](Self::notify) does no connection work in the loop.
    pub fn connect(&self, timeout_ns: u64) -> Result<(), IpcError> {
        let wanted = EVENTS.max_listeners;
        let (found, waited_ns) = poll_until(timeout_ns, || {
            let n = self.service.dynamic_config().number_of_listeners();
            (n >= wanted, n)
        });
        if found < wanted {
            return Err(IpcError::EventPeersMissing {
                event: self.event,
                wanted,
                found,
                waited_ms: waited_ns / 1_000_000,
            });
        }
        self.notifier
            .update_connections()
            .map_err(|reason| IpcError::EventConnect {
                event: self.event,
                reason,
            })
    }

    /// Releases the listener: one datagram (`sendto`), never blocks, takes no lock shared with the listener.
    #[inline]
    pub fn notify(&mut self) -> Result<(), IpcError> {
        self.notified += 1;
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|reason| IpcError::Notify {
                event: self.event,
                reason,
            })
    }

    /// Notifications sent so far.
    pub fn notified(&self) -> u64 {
        self.notified
    }
}

/// Why [`EventListener::wait_until`] returned. Only a hint: look at the data after every one of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Woken {
    /// At least one notification came (and was drained).
    Notified,
    /// The deadline passed with no notification.
    TimedOut,
    /// A signal interrupted the wait (EINTR): check the stop flag, then wait again.
    Interrupted,
}

/// The listening end of an event service.
pub struct EventListener {
    listener: Listener<ipc::Service>,
    event: EventChannel,
    fd: i32,
    wakes: u64,
    notifications: u64,
}

impl std::fmt::Debug for EventListener {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EventListener")
            .field("event", &self.event)
            .field("fd", &self.fd)
            .finish()
    }
}

impl EventListener {
    pub(crate) fn create(
        service: &EventService,
        event: EventChannel,
        run: &RunId,
    ) -> Result<EventListener, IpcError> {
        let listener =
            service
                .listener_builder()
                .create()
                .map_err(|reason| IpcError::ListenerCreate {
                    service: run.event_name(event),
                    reason,
                })?;
        // SAFETY: the descriptor belongs to the listener, which this struct owns for the descriptor's whole
        // use; it is only polled, never closed here.
        let fd = unsafe { listener.file_descriptor().native_handle() };
        Ok(EventListener {
            listener,
            event,
            fd,
            wakes: 0,
            notifications: 0,
        })
    }

    /// Blocks until a notification, the absolute CLOCK_MONOTONIC instant `deadline_ns`, or a signal; drains
    /// every pending notification before returning [`Woken::Notified`]. A deadline in the past polls once.
    /// Syscalls: one `ppoll`, and on a notification the drain's `recvfrom`s.
    pub fn wait_until(&mut self, deadline_ns: u64) -> Result<Woken, IpcError> {
        let now = latency::baseline::monotonic_now_ns();
        let left = deadline_ns.saturating_sub(now);
        let timeout = libc::timespec {
            tv_sec: (left / 1_000_000_000) as libc::time_t,
            tv_nsec: (left % 1_000_000_000) as libc::c_long,
        };
        let mut pfd = libc::pollfd {
            fd: self.fd,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
        let r = unsafe { libc::ppoll(&mut pfd, 1, &timeout, std::ptr::null()) };
        self.wakes += 1;
        if r < 0 {
            let errno = std::io::Error::last_os_error().raw_os_error().unwrap_or(0);
            if errno == libc::EINTR {
                return Ok(Woken::Interrupted);
            }
            return Err(IpcError::Poll {
                event: self.event,
                errno,
            });
        }
        if r == 0 {
            return Ok(Woken::TimedOut);
        }
        self.drain()?;
        Ok(Woken::Notified)
    }

    /// Consumes every pending notification without blocking; returns how many there were.
    pub fn drain(&mut self) -> Result<u64, IpcError> {
        let n = self
            .listener
            .try_wait(|_| {})
            .map_err(|reason| IpcError::ListenerWait {
                event: self.event,
                reason,
            })?;
        self.notifications += n;
        Ok(n)
    }

    /// Times [`wait_until`](Self::wait_until) returned, and notifications drained.
    pub fn counts(&self) -> (u64, u64) {
        (self.wakes, self.notifications)
    }
}
