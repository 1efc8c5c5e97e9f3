//! The supervisor's control word `eha::InterlockV1` (supervisor -> all, on every event and at 1 kHz), with
//! the codes of its `reason`, `layer` and `command`.

use iceoryx2::prelude::ZeroCopySend;

payload! {
    /// `eha/<run>/interlock`, supervisor -> both processes and any monitor (single publisher), on every event
    /// and otherwise at 1 kHz: the supervisor's control word. It carries the supervisor's heartbeat (the
    /// processes watch it: a supervisor that stops is a reason to go safe), the common start anchor, the stop
    /// request, and the latched interlock with its cause (docs/DESIGN.md section 4). Every publication is the
    /// complete state, so only the newest sample matters.
    #[derive(Default)]
    type_name = "eha::InterlockV1";
    pub struct InterlockV1 {
        /// Incremented at every publication.
        pub supervisor_heartbeat: u64,
        /// When the supervisor wrote this sample, CLOCK_MONOTONIC ns (a process compares it with its own
        /// clock to see the supervisor's liveness without counting samples).
        pub publish_ns: u64,
        /// The common anchor (release of tick 0), CLOCK_MONOTONIC ns; 0 until both processes reported ready.
        pub anchor_ns: u64,
        /// Fault tick of the latched trip (for the plant watchdog: the first late tick); 0 when not latched.
        pub fault_tick: u64,
        /// Trip tick: the tick at which the safe state was commanded; 0 when not latched.
        pub trip_tick: u64,
        /// Incremented by every reset of the interlock; a process that latched under an older value clears its
        /// latch when it sees a newer one.
        pub reset_seq: u64,
        /// 1 = the interlock is latched: both processes go to / stay in the safe state. Any other value:
        /// not latched (the processes keep their own latches: a process never leaves safe on its own).
        pub latched: u32,
        /// Why it latched: [`InterlockReason`] as u32; 0 when not latched.
        pub reason: u32,
        /// The first layer that detected it: [`InterlockLayer`] as u32; 0 when not latched.
        pub layer: u32,
        /// What the supervisor asks: [`SupervisorCommand`] as u32 (0 wait, 1 run from `anchor_ns`, 2 stop).
        pub command: u32,
    }
}

impl InterlockV1 {
    /// True only for the exact value 1 (see the field).
    pub fn is_latched(&self) -> bool {
        self.latched == 1
    }
}

code_enum! {
    /// [`InterlockV1::reason`]: why the interlock latched (docs/DESIGN.md section 4).
    pub enum InterlockReason {
        /// The plant's watchdog: N consecutive late commands.
        PlantWatchdog = 1 => "plant-watchdog",
        /// The controller's monitors latched a fault (sensor stale, out of range, overcurrent, overspeed...).
        ControllerFault = 2 => "controller-fault",
        /// A process's heartbeat missed its deadline.
        HeartbeatMissed = 3 => "heartbeat-missed",
        /// A child process exited (SIGCHLD).
        ChildExited = 4 => "child-exited",
        /// iceoryx2 reports a process's node dead.
        NodeDead = 5 => "node-dead",
        /// The overrun policy was violated (consecutive misses, misses per window).
        OverrunPolicy = 6 => "overrun-policy",
        /// A process reported a fault in its status.
        ProcessFault = 7 => "process-fault",
        /// A scenario event commanded the safe state.
        Scenario = 8 => "scenario",
        /// The user asked for it (Ctrl-C, a message on the interlock channel).
        User = 9 => "user",
        /// A real-time process saw the supervisor's heartbeat stop (or got its death signal).
        SupervisorLost = 10 => "supervisor-lost",
        /// The plant's integrated state turned non-finite (the numerics diverged): the physics stopped.
        PlantDiverged = 11 => "plant-diverged",
    }
}

code_enum! {
    /// [`InterlockV1::layer`]: the first layer that detected the fault.
    pub enum InterlockLayer {
        Plant = 1 => "plant",
        Controller = 2 => "controller",
        Supervisor = 3 => "supervisor",
    }
}

code_enum! {
    /// [`InterlockV1::command`]: what the supervisor asks of the processes.
    pub enum SupervisorCommand {
        /// Wait: stay ready, do not start.
        Wait = 0 => "wait",
        /// Run, tick 0 released at `anchor_ns`.
        Run = 1 => "run",
        /// Stop: finish the current tick, go safe, drain and exit.
        Stop = 2 => "stop",
    }
}

const _: () = assert!(core::mem::size_of::<InterlockV1>() == 64);
const _: () = assert!(core::mem::align_of::<InterlockV1>() == 8);
