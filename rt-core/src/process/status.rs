//! What both real-time processes keep beside their loop, once: the status they publish at 1 kHz, the
//! shared-memory record ring the supervisor drains, the supervisor's newest word, and the allocation counts
//! of the loop thread (docs/DESIGN.md section 8: project code allocates nothing in the loop; iceoryx2's own
//! allocations inside a send are counted apart).

use std::path::Path;

use serde::Serialize;

use crate::contract::payloads::{InterlockV1, ProcessRole, ProcessState, StatusV3};
use crate::ipc::{IpcError, Publisher, Subscriber};
use crate::shm_ring::RingWriter;

use super::ProcessError;

/// The status, the record ring, the supervisor's word and the allocation counts of one process.
pub struct StatusOut {
    publisher: Publisher<StatusV3>,
    interlock: Subscriber<InterlockV1>,
    /// The status being published; the loop fills its counters.
    pub msg: StatusV3,
    pub ring: RingWriter,
    word: Option<InterlockV1>,
    allocs0: u64,
    sends: SendCounts,
    loop_allocs: Option<u64>,
}

/// Allocations made inside iceoryx2's send calls, and the sends (counted apart from project code's).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SendCounts {
    pub allocs: u64,
    pub sends: u64,
}

impl SendCounts {
    /// Runs one send, counting its allocations.
    #[inline]
    pub fn count<R>(&mut self, send: impl FnOnce() -> R) -> R {
        let (r, n) = latency::alloc::count_thread_allocs(send);
        self.allocs += n;
        self.sends += 1;
        r
    }
}

/// `<who>.allocs.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct AllocCounts {
    /// Whether the counting allocator is installed (otherwise every count is 0).
    pub counting_active: bool,
    /// Allocations by the loop thread from the loop's start to its end, iceoryx2's sends excluded.
    pub loop_allocs: u64,
    /// Allocations made inside iceoryx2's send calls.
    pub ipc_send_allocs: u64,
    pub ipc_sends: u64,
}

impl StatusOut {
    pub fn new(
        publisher: Publisher<StatusV3>,
        interlock: Subscriber<InterlockV1>,
        ring: RingWriter,
        role: ProcessRole,
    ) -> StatusOut {
        StatusOut {
            publisher,
            interlock,
            msg: StatusV3 {
                process_id: std::process::id(),
                role: role.as_u32(),
                ..StatusV3::default()
            },
            ring,
            word: None,
            allocs0: 0,
            sends: SendCounts::default(),
            loop_allocs: None,
        }
    }

    /// Waits (bounded) for the supervisor on both ends before Ready, so no connection is made in the loop.
    pub fn connect(&self, timeout_ns: u64) -> Result<(), IpcError> {
        self.publisher.wait_for_subscribers(1, timeout_ns)?;
        self.interlock.wait_for_publisher(timeout_ns)
    }

    /// The supervisor's start: waits (bounded) for the common anchor.
    pub fn wait_for_start(&mut self, timeout_ns: u64) -> Result<u64, ProcessError> {
        super::wait_for_start(&mut self.interlock, timeout_ns)
    }

    /// The loop starts: allocation counts from here.
    pub fn start_loop(&mut self) {
        self.allocs0 = latency::alloc::thread_allocs();
        self.sends = SendCounts::default();
        self.loop_allocs = None;
    }

    /// The loop ended: the count is kept as it is now (what follows, the exit path, allocates).
    pub fn end_loop(&mut self) -> AllocCounts {
        let n = self.loop_allocs_now();
        self.loop_allocs = Some(n);
        self.msg.loop_allocs = n;
        AllocCounts {
            counting_active: latency::alloc::counting_active(),
            loop_allocs: n,
            ipc_send_allocs: self.sends.allocs,
            ipc_sends: self.sends.sends,
        }
    }

    /// Runs an iceoryx2 send of the process's other ports, counting its allocations apart.
    #[inline]
    pub fn counted<R>(&mut self, send: impl FnOnce() -> R) -> R {
        self.sends.count(send)
    }

    /// Publishes the status in `state` at `tick`, with the ring's counts and the loop's allocations.
    pub fn publish(&mut self, state: ProcessState, tick: u64) -> Result<(), IpcError> {
        let loop_allocs = match self.loop_allocs {
            Some(n) => n,
            None => self.loop_allocs_now(),
        };
        let s = &mut self.msg;
        s.loop_allocs = loop_allocs;
        s.heartbeat += 1;
        s.tick = tick;
        s.state = state.as_u32();
        s.records_written = self.ring.written();
        s.records_dropped = self.ring.dropped();
        s.publish_ns = latency::baseline::monotonic_now_ns();
        let msg = self.msg;
        self.sends.count(|| self.publisher.send(&msg)).map(|_| ())
    }

    /// The supervisor's newest word (kept: the channel is a state channel).
    pub fn word(&mut self) -> Option<&InterlockV1> {
        if let Ok(Some(w)) = self.interlock.latest() {
            self.word = Some(w);
        }
        self.word.as_ref()
    }

    /// Writes `<dir>/<who>.allocs.json` (outside the loop).
    pub fn write_alloc_counts(&mut self, dir: &str, who: &str) -> Result<(), ProcessError> {
        let counts = self.end_loop();
        let p = Path::new(dir).join(format!("{who}.allocs.json"));
        let text = serde_json::to_string(&counts).map_err(|source| ProcessError::Json {
            path: p.clone(),
            source,
        })?;
        std::fs::write(&p, text + "\n").map_err(|e| ProcessError::file(&p, e))
    }

    fn loop_allocs_now(&self) -> u64 {
        latency::alloc::thread_allocs()
            .saturating_sub(self.allocs0)
            .saturating_sub(self.sends.allocs)
    }
}
