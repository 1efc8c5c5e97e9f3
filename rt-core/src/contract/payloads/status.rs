//! The status `eha::StatusV3` each real-time process publishes (1 kHz and at every change of state), with the
//! codes of its `role` and `state`.

use iceoryx2::prelude::ZeroCopySend;

use super::Ticked;

payload! {
    /// `eha/<run>/status/plant` and `eha/<run>/status/control`, each real-time process -> supervisor, 1 kHz
    /// (every 10th tick) and at every change of state: the heartbeat and counters the supervisor watches.
    /// Counters are totals since the process started (never reset), so a lost sample loses nothing.
    #[derive(Default)]
    type_name = "eha::StatusV3";
    pub struct StatusV3 {
        /// Process id of the publisher (getpid), so the supervisor can match it to the child it spawned.
        pub process_id: u32,
        /// Who publishes: [`ProcessRole`] as u32 (1 = plant, 2 = controller).
        pub role: u32,
        /// Incremented at every publication; a heartbeat that stops advancing is a hung or dead process.
        pub heartbeat: u64,
        /// The newest logical tick the process has run (0 before the first).
        pub tick: u64,
        /// Ticks whose execution ran past the next release.
        pub overruns: u64,
        /// Plant: ticks at which the due command u_{k-1} was missing and an older one was held. Controller: 0.
        pub late_commands: u64,
        /// Controller: samples skipped (not answered). Plant: 0.
        pub skips: u64,
        /// Wake-ups a period or more late (host stalls), each handled by the stall policy.
        pub stalls: u64,
        /// Sum of the stalls' lengths, ns.
        pub stall_ns_total: u64,
        /// Execution time of the newest tick, ns.
        pub exec_ns_last: u64,
        /// Longest execution time of a tick so far, ns.
        pub exec_ns_max: u64,
        /// Longest wake-up latency (release -> wake) so far, ns.
        pub wake_latency_ns_max: u64,
        /// Records written into the process's shared-memory record ring.
        pub records_written: u64,
        /// Records the ring could not take (must be 0 in a nominal run).
        pub records_dropped: u64,
        /// When the process wrote this status, CLOCK_MONOTONIC ns.
        pub publish_ns: u64,
        /// [`ProcessState`] as u32; 0 (unknown) is never published.
        pub state: u32,
        /// The process's latched fault code, 0 = none (controller: control-proc's `FaultCode`; plant: 1 + the
        /// index of the first non-finite state variable once its state diverged, see plant-proc's `Divergence`).
        pub fault_code: u32,
        /// Deadline misses (overruns) in a row up to the newest tick (0 when the newest tick made its
        /// deadline): the supervisor's consecutive-miss limit reads it.
        pub miss_run: u64,
        /// The process's own interlock latch: fault tick of the latched trip (0 when not latched).
        pub fault_tick: u64,
        /// The process's own interlock latch: trip tick (0 when not latched).
        pub trip_tick: u64,
        /// Heap allocations made by the loop thread since the loop started (0 in a nominal run).
        pub loop_allocs: u64,
        /// Wake-up latency of the newest tick (release -> wake), ns: the lateness a trip records.
        pub wake_latency_ns_last: u64,
        /// The process's own latch: [`InterlockReason`](super::InterlockReason) as u32, 0 = not latched.
        pub safe_reason: u32,
        /// The newest interlock `reset_seq` the process applied (low 32 bits).
        pub reset_seq_seen: u32,
        /// Plant: periods it missed because the controller computed past the plant's release (above the
        /// plant on its CPU, an overrunning controller freezes it): wakes a period or more late and ticks
        /// that ended after the next release only because of it. The controller's overruns as the plant saw
        /// them, counted here and not among the plant's `stalls` or `overruns`. Controller: 0.
        pub peer_misses: u64,
        /// Controller: its newest wake-up lateness, from the sample's publication to its compute start, ns
        /// (the plant: 0; its own lateness is `wake_latency_ns_last`).
        pub follow_latency_ns_last: u64,
    }
}

code_enum! {
    /// [`StatusV3::role`].
    pub enum ProcessRole {
        /// `eha-plant`, the plant / load emulator.
        Plant = 1 => "plant",
        /// `eha-control`, the controller.
        Control = 2 => "control",
    }
}

code_enum! {
    /// [`StatusV3::state`]: the life of a real-time process.
    pub enum ProcessState {
        /// Setting up: real-time setup, opening channels.
        Starting = 1 => "starting",
        /// Set up and connected; waiting for the anchor.
        Ready = 2 => "ready",
        /// Running the loop.
        Running = 3 => "running",
        /// Running in the safe state (latched until a reset).
        Safe = 4 => "safe",
        /// Stopped by a fault of its own (the fault code says which).
        Fault = 5 => "fault",
        /// Finished and about to exit (the last status it publishes).
        Exited = 6 => "exited",
    }
}

impl Ticked for StatusV3 {
    fn tick(&self) -> u64 {
        self.tick
    }
}

const _: () = assert!(core::mem::size_of::<StatusV3>() == 184);
const _: () = assert!(core::mem::align_of::<StatusV3>() == 8);
