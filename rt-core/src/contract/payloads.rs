//! The payloads of the channels of DESIGN.md section 3: fixed-size `#[repr(C)]` types, defined once here,
//! each with a versioned iceoryx2 type name (`eha::SensorsV1`, ...). `rt-core/PAYLOADS.md` gives every
//! field's offset, type, unit and meaning for programs written outside this workspace; a unit test checks that
//! document against the layout the compiler produced.
//!
//! Layout rules, so that an outside reader can rely on them:
//! - only `u64`, `f64` and `u32` fields (and arrays of them), little-endian (x86-64), natural alignment,
//!   8-byte aligned structs whose size is a multiple of 8;
//! - no implicit padding: where a `u32` would leave a hole, an explicit `reserved` field fills it and is
//!   written 0. Compile-time asserts below fix every size; [`Payload::FIELDS`] lists every field with its
//!   offset from `core::mem::offset_of!`, and a test checks that the fields tile the struct exactly;
//! - flags and booleans are `u32`, never Rust `bool` or `enum` (a foreign writer could put any bit pattern in
//!   shared memory, which is undefined behaviour for those types). Booleans are "1 = true"; readers treat
//!   any other value as the fail-safe meaning documented on the field;
//! - times are CLOCK_MONOTONIC nanoseconds of the machine (the only clock read for timing, DESIGN.md
//!   section 1); ticks are the logical tick numbers of the 10 kHz base rate;
//! - a change of layout or meaning is a new type (`SensorsV2`) with a new type name: iceoryx2 refuses to
//!   connect ports whose type name, size or alignment differ, so an old reader fails loudly, never silently.

use core::mem::{offset_of, size_of};
use iceoryx2::prelude::ZeroCopySend;

/// One field of a payload: what `rt-core/PAYLOADS.md` documents, as the compiler laid it out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldInfo {
    pub name: &'static str,
    /// Byte offset from the start of the payload.
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
    /// The Rust type as written in the struct (`u64`, `f64`, `u32`, `[f64; 64]`).
    pub ty: &'static str,
}

/// A channel payload: plain data that iceoryx2 may place in shared memory.
pub trait Payload:
    ZeroCopySend + Copy + core::fmt::Debug + Default + Send + Sync + 'static
{
    /// The versioned iceoryx2 type name (the `#[type_name]` of the type).
    const TYPE_NAME: &'static str;
    /// Every field in declaration (and offset) order.
    const FIELDS: &'static [FieldInfo];
}

/// A payload that carries a logical tick, so a subscriber can look up the sample of a given tick.
pub trait Ticked {
    fn tick(&self) -> u64;
}

/// Defines a payload struct (derives included) and its [`Payload`] implementation, field table and all.
macro_rules! payload {
    (
        $(#[$attr:meta])*
        type_name = $type_name:literal;
        pub struct $name:ident {
            $( $(#[$fattr:meta])* pub $field:ident : $ty:ty, )*
        }
    ) => {
        $(#[$attr])*
        #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
        #[type_name($type_name)]
        #[repr(C)]
        pub struct $name {
            $( $(#[$fattr])* pub $field: $ty, )*
        }

        impl Payload for $name {
            const TYPE_NAME: &'static str = $type_name;
            const FIELDS: &'static [FieldInfo] = &[
                $( FieldInfo {
                    name: stringify!($field),
                    offset: offset_of!($name, $field),
                    size: size_of::<$ty>(),
                    ty: stringify!($ty),
                }, )*
            ];
        }
    };
}

/// Bits of [`SensorsV1::status_flags`]. Bits 0-7 come from the plant's model and sensors (the same values as
/// `plant-proc`'s `sensors::FLAG_*`), bits 8 and up from the plant process. Unknown bits are reserved (0).
pub mod plant_flags {
    /// The inverter bridge has tripped (shoot-through protection).
    pub const BRIDGE_TRIPPED: u32 = 1 << 0;
    /// The DC bus brake chopper is conducting.
    pub const CHOPPER_ON: u32 = 1 << 1;
    /// The jack position reading is lost (`x_jack_m` is NaN).
    pub const POSITION_LOST: u32 = 1 << 2;
    /// The resolver reading is lost (`theta_resolver_rad`, and the speed derived from it, NaN).
    pub const RESOLVER_LOST: u32 = 1 << 3;
    /// The plant's command watchdog has tripped (N consecutive late commands, DESIGN.md section 4).
    pub const WATCHDOG_TRIPPED: u32 = 1 << 8;
    /// The plant is in the safe state (mode valve de-energised, inverter off), whatever the cause.
    pub const SAFE_STATE: u32 = 1 << 9;
    /// At least one plant fault of the scenario is active at this tick.
    pub const FAULT_INJECTED: u32 = 1 << 10;
    /// The plant sees the supervisor's interlock latched.
    pub const INTERLOCK_LATCHED: u32 = 1 << 11;
    /// The command due for the interval that ends at this tick was late: the plant held an older one.
    pub const COMMAND_LATE: u32 = 1 << 12;
    /// The plant woke a period or more late before this tick (a host stall; its policy was applied).
    pub const STALLED: u32 = 1 << 13;
    /// The watchdog is armed (the plant has received its first command).
    pub const WATCHDOG_ARMED: u32 = 1 << 14;
}

/// Bits of [`CommandsV2::flags`]. Unknown bits are reserved (0).
pub mod command_flags {
    /// The controller is in its safe state (drive disabled, mode valve to damping) after a fault it latched.
    pub const SAFE_STATE: u32 = 1 << 0;
    /// The controller skipped one or more samples just before this one (it answers the newest).
    pub const SKIPPED_BEFORE: u32 = 1 << 1;
    /// The controller sees the supervisor's interlock latched.
    pub const INTERLOCK_LATCHED: u32 = 1 << 2;
    /// This tick ran the 1 kHz speed and position loops (every 10th base tick).
    pub const OUTER_LOOPS_RAN: u32 = 1 << 3;
}

payload! {
    /// `eha/<run>/sensors`, plant -> controller, 10 kHz: the sensor sample y_k, the state at t_k, tagged k and
    /// published at the release of tick k (DESIGN.md section 2). Carries the scenario's set point and flight
    /// condition at t_k so that the controller needs no scenario of its own. Readings are as the plant's
    /// sensor model produces them (gain, bias, noise, quantisation, faults): a lost reading is NaN.
    #[derive(Default)]
    type_name = "eha::SensorsV1";
    pub struct SensorsV1 {
        /// Logical tick k of the sample.
        pub tick: u64,
        /// Release time of tick k as the plant scheduled it (anchor + k T, after any re-anchor), CLOCK_MONOTONIC
        /// ns. The controller derives its own release from it (`release_ns + T + phase` for tick k+1).
        pub release_ns: u64,
        /// When the plant wrote the sample, just before publishing it, CLOCK_MONOTONIC ns.
        pub publish_ns: u64,
        /// Jack position sensor, m: rod relative to body, 0 at mid-stroke, positive extending.
        pub x_jack_m: f64,
        /// Motor (and pump) shaft speed sensor, rad/s, mechanical.
        pub omega_motor_rad_s: f64,
        /// Resolver angle, rad: the MECHANICAL shaft angle, wrapped into [0, 2 pi). The controller multiplies
        /// by the machine's pole pairs for the electrical angle of its Park transform.
        pub theta_resolver_rad: f64,
        /// Phase-a current at the inverter output, A (phase c = -a - b).
        pub i_a_a: f64,
        /// Phase-b current at the inverter output, A.
        pub i_b_a: f64,
        /// DC bus voltage, V.
        pub v_bus_v: f64,
        /// Chamber 1 pressure (the chamber that extends the jack), Pa gauge.
        pub p1_pa: f64,
        /// Chamber 2 pressure, Pa gauge.
        pub p2_pa: f64,
        /// Elevator (control surface) angle sensor, rad, positive trailing edge down.
        pub elevator_angle_rad: f64,
        /// Mode valve spool position sensor: 1 = active (energised, pump to chambers), 0 = damping (the
        /// fail-safe, chambers joined through the damping orifice); in between while the spool travels.
        pub mode_valve_position: f64,
        /// Elevator angle set point of the scenario at t_k, rad (what the controller should track).
        pub elevator_ref_rad: f64,
        /// Altitude of the scenario's flight condition at t_k, m (sets the air density of the aero load).
        pub altitude_m: f64,
        /// True airspeed of the scenario's flight condition at t_k, m/s.
        pub airspeed_m_s: f64,
        /// Status bits, [`plant_flags`].
        pub status_flags: u32,
        /// Reserved, written 0 (fills the struct to a multiple of 8 bytes).
        pub reserved: u32,
    }
}

payload! {
    /// `eha/<run>/commands`, controller -> plant, 10 kHz: the command u_k answering sample y_k, which the plant
    /// applies for the whole interval [t_{k+1}, t_{k+2}) (one period of transport delay, DESIGN.md section 2).
    /// Besides the inverter's switching functions and the mode valve, it carries the controller's set points and
    /// internals so that the plant's record holds them.
    #[derive(Default)]
    type_name = "eha::CommandsV2";
    pub struct CommandsV2 {
        /// Tick k of the sensor sample this command answers.
        pub tick: u64,
        /// When the controller wrote the command, just before publishing it, CLOCK_MONOTONIC ns: the end of its
        /// compute.
        pub publish_ns: u64,
        /// When the controller started computing it (it had y_k), CLOCK_MONOTONIC ns. With `publish_ns` the
        /// plant sees whether the controller was executing when the plant should have woken: a plant stall
        /// that overlaps it is the controller's overrun, not a host stall (DESIGN.md section 2).
        pub compute_start_ns: u64,
        /// Switching function (duty cycle) of inverter leg a, in [0, 1].
        pub ka: f64,
        /// Switching function of leg b, in [0, 1].
        pub kb: f64,
        /// Switching function of leg c, in [0, 1].
        pub kc: f64,
        /// Elevator angle set point in use, rad.
        pub theta_ref_rad: f64,
        /// Jack position set point (the angle set point through the linkage kinematics), m.
        pub x_jack_ref_m: f64,
        /// The angle the position loop closes on (from the sensor it uses), rad.
        pub theta_controlled_rad: f64,
        /// Motor speed set point from the position loop, rad/s, mechanical.
        pub omega_ref_rad_s: f64,
        /// Electromagnetic torque set point from the speed loop, N m.
        pub cem_ref_nm: f64,
        /// d-axis current set point, A.
        pub isd_ref_a: f64,
        /// q-axis current set point, A.
        pub isq_ref_a: f64,
        /// Measured d-axis current (Park of the measured phase currents at the measured angle), A.
        pub isd_a: f64,
        /// Measured q-axis current, A.
        pub isq_a: f64,
        /// d-axis voltage command after decoupling and limit, V.
        pub vsd_v: f64,
        /// q-axis voltage command after decoupling and limit, V.
        pub vsq_v: f64,
        /// Mode valve command: 1 = active (energise); any other value = damping (de-energised, the fail-safe).
        pub mode_valve_cmd: u32,
        /// Inverter enable: 1 = switching; any other value = inverter off, motor free-wheeling (the fail-safe).
        pub drive_enable: u32,
        /// The controller's latched fault, 0 = none (control-proc's `FaultCode` discriminant).
        pub fault_code: u32,
        /// Status bits, [`command_flags`].
        pub flags: u32,
    }
}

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
        /// The process's own latch: [`InterlockReason`] as u32, 0 = not latched.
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

payload! {
    /// `eha/<run>/interlock`, supervisor -> both processes and any monitor (single publisher), on every event
    /// and otherwise at 1 kHz: the supervisor's control word. It carries the supervisor's heartbeat (the
    /// processes watch it: a supervisor that stops is a reason to go safe), the common start anchor, the stop
    /// request, and the latched interlock with its cause (DESIGN.md section 4). Every publication is the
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

/// Most signals one telemetry sample carries.
pub const TELEMETRY_MAX_SIGNALS: usize = 64;

payload! {
    /// `eha/<run>/telemetry`, supervisor -> any subscriber (`eha top`, `iox2`, user programs), 1 kHz: true
    /// plant state and controller internals, relayed from the records the supervisor drains. `values[i]` for
    /// `i < count` is signal i of the names table identified by `names_version`, which the supervisor writes
    /// into the run directory; entries at and past `count` are 0.
    type_name = "eha::TelemetryV1";
    pub struct TelemetryV1 {
        /// Logical tick of the newest record relayed.
        pub tick: u64,
        /// When the supervisor wrote this sample, CLOCK_MONOTONIC ns.
        pub publish_ns: u64,
        /// Version of the signal names table (which signal is at which index).
        pub names_version: u32,
        /// Number of valid entries in `values` (at most [`TELEMETRY_MAX_SIGNALS`]).
        pub count: u32,
        /// Signal values in SI units as the names table says.
        pub values: [f64; 64],
    }
}

impl Default for TelemetryV1 {
    fn default() -> Self {
        TelemetryV1 {
            tick: 0,
            publish_ns: 0,
            names_version: 0,
            count: 0,
            values: [0.0; TELEMETRY_MAX_SIGNALS],
        }
    }
}

impl TelemetryV1 {
    /// The valid signals, `values[..count]` (count clamped to the array).
    pub fn signals(&self) -> &[f64] {
        &self.values[..(self.count as usize).min(TELEMETRY_MAX_SIGNALS)]
    }
}

payload! {
    /// `eha/<run>/telemetry`, supervisor -> any subscriber (`eha top`, `iox2`, user programs), 1 kHz: the
    /// signals of [`TelemetryV1`] (true plant state and controller internals from the records the supervisor
    /// drains), plus what a monitor needs to show the run's health without touching the real-time
    /// processes' own publishers: the supervisor's interlock word and, per loop (`plant_*`, `control_*`),
    /// the counters and timing figures of the processes' statuses as the supervisor received them, with
    /// wake-up latency and execution time percentiles the supervisor computes from those status samples.
    /// A process publishes one status per 10 base ticks, so the percentiles are of *sampled* ticks (the tick
    /// each status reports), not of every tick; the `*_max` figures are the processes' own, over every tick.
    type_name = "eha::TelemetryV2";
    pub struct TelemetryV2 {
        /// Logical tick of the newest record relayed.
        pub tick: u64,
        /// When the supervisor wrote this sample, CLOCK_MONOTONIC ns.
        pub publish_ns: u64,
        /// Base period of the run, ns (simulated time of `tick` = `tick * period_ns`).
        pub period_ns: u64,
        /// Ticks the scenario runs (0 when unknown).
        pub ticks_total: u64,
        /// Version of the signal names table (which signal is at which index).
        pub names_version: u32,
        /// Number of valid entries in `values` (at most [`TELEMETRY_MAX_SIGNALS`]).
        pub count: u32,
        /// The supervisor's interlock: 1 = latched; any other value: not latched.
        pub interlock_latched: u32,
        /// [`InterlockReason`] as u32; 0 when not latched.
        pub interlock_reason: u32,
        /// [`InterlockLayer`] as u32; 0 when not latched.
        pub interlock_layer: u32,
        /// [`SupervisorCommand`] as u32 (0 wait, 1 run, 2 stop).
        pub interlock_command: u32,
        /// Fault tick of the latched trip; 0 when not latched.
        pub interlock_fault_tick: u64,
        /// Trip tick of the latched trip; 0 when not latched.
        pub interlock_trip_tick: u64,
        /// Resets of the interlock so far.
        pub interlock_reset_seq: u64,
        /// Plant: Process id (from its status); 0 before its first status.
        pub plant_process_id: u32,
        /// Plant: [`ProcessState`] as u32 of its newest status; 0 before the first.
        pub plant_state: u32,
        /// Plant: Heartbeat of its newest status.
        pub plant_heartbeat: u64,
        /// Plant: Newest tick it reported running.
        pub plant_status_tick: u64,
        /// Plant: Distinct status samples the relay received (the heartbeat changed) since it started.
        pub plant_status_samples: u64,
        /// Plant: Ticks whose execution ran past the next release (total since the process started).
        pub plant_overruns: u64,
        /// Plant: Deadline misses in a row up to the newest tick.
        pub plant_miss_run: u64,
        /// Plant: Plant: ticks whose due command was late (an older one was held). Controller: 0.
        pub plant_late_commands: u64,
        /// Plant: Controller: samples not answered. Plant: 0.
        pub plant_skips: u64,
        /// Plant: Wake-ups a period or more late (host stalls).
        pub plant_stalls: u64,
        /// Plant: Sum of the stalls' lengths, ns.
        pub plant_stall_ns_total: u64,
        /// Plant: Records its ring could not take (0 in a nominal run).
        pub plant_records_dropped: u64,
        /// Plant: Heap allocations by its loop thread since the loop started.
        pub plant_loop_allocs: u64,
        /// Plant: Wake-up latency of the tick its newest status reports, ns.
        pub plant_wake_ns_last: u64,
        /// Plant: Longest wake-up latency of any tick so far, ns, as the process reports it.
        pub plant_wake_ns_max: u64,
        /// Plant: Status samples in the last second (the window of the `wake_1s_*` figures).
        pub plant_wake_1s_samples: u64,
        /// Plant: Median of `wake_ns_last` over the status samples of the last second, ns (0 without samples).
        pub plant_wake_1s_p50_ns: u64,
        /// Plant: 99th percentile of the same, ns.
        pub plant_wake_1s_p99_ns: u64,
        /// Plant: 99.9th percentile of the same, ns.
        pub plant_wake_1s_p999_ns: u64,
        /// Plant: Largest of the same, ns.
        pub plant_wake_1s_max_ns: u64,
        /// Plant: Median of `wake_ns_last` over every status sample since the relay started, ns (3 significant digits).
        pub plant_wake_all_p50_ns: u64,
        /// Plant: 99th percentile of the same, ns.
        pub plant_wake_all_p99_ns: u64,
        /// Plant: 99.9th percentile of the same, ns.
        pub plant_wake_all_p999_ns: u64,
        /// Plant: Execution time of the tick its newest status reports, ns (0: not reported).
        pub plant_exec_ns_last: u64,
        /// Plant: Longest execution time of any tick so far, ns, as the process reports it (0: not reported).
        pub plant_exec_ns_max: u64,
        /// Plant: Status samples with a nonzero `exec_ns_last` in the last second.
        pub plant_exec_1s_samples: u64,
        /// Plant: Median of those samples' `exec_ns_last`, ns (0 without samples).
        pub plant_exec_1s_p50_ns: u64,
        /// Plant: 99th percentile of the same, ns.
        pub plant_exec_1s_p99_ns: u64,
        /// Plant: 99.9th percentile of the same, ns.
        pub plant_exec_1s_p999_ns: u64,
        /// Plant: Largest of the same, ns.
        pub plant_exec_1s_max_ns: u64,
        /// Plant: Median of the nonzero `exec_ns_last` of every status sample since the relay started, ns.
        pub plant_exec_all_p50_ns: u64,
        /// Plant: 99th percentile of the same, ns.
        pub plant_exec_all_p99_ns: u64,
        /// Plant: 99.9th percentile of the same, ns.
        pub plant_exec_all_p999_ns: u64,
        /// Plant: Its latched fault code, 0 = none.
        pub plant_fault_code: u32,
        /// Plant: Its own latch: [`InterlockReason`] as u32, 0 = not latched.
        pub plant_safe_reason: u32,
        /// Controller: Process id (from its status); 0 before its first status.
        pub control_process_id: u32,
        /// Controller: [`ProcessState`] as u32 of its newest status; 0 before the first.
        pub control_state: u32,
        /// Controller: Heartbeat of its newest status.
        pub control_heartbeat: u64,
        /// Controller: Newest tick it reported running.
        pub control_status_tick: u64,
        /// Controller: Distinct status samples the relay received (the heartbeat changed) since it started.
        pub control_status_samples: u64,
        /// Controller: Ticks whose execution ran past the next release (total since the process started).
        pub control_overruns: u64,
        /// Controller: Deadline misses in a row up to the newest tick.
        pub control_miss_run: u64,
        /// Controller: Plant: ticks whose due command was late (an older one was held). Controller: 0.
        pub control_late_commands: u64,
        /// Controller: Controller: samples not answered. Plant: 0.
        pub control_skips: u64,
        /// Controller: Wake-ups a period or more late (host stalls).
        pub control_stalls: u64,
        /// Controller: Sum of the stalls' lengths, ns.
        pub control_stall_ns_total: u64,
        /// Controller: Records its ring could not take (0 in a nominal run).
        pub control_records_dropped: u64,
        /// Controller: Heap allocations by its loop thread since the loop started.
        pub control_loop_allocs: u64,
        /// Controller: Wake-up latency of the tick its newest status reports, ns.
        pub control_wake_ns_last: u64,
        /// Controller: Longest wake-up latency of any tick so far, ns, as the process reports it.
        pub control_wake_ns_max: u64,
        /// Controller: Status samples in the last second (the window of the `wake_1s_*` figures).
        pub control_wake_1s_samples: u64,
        /// Controller: Median of `wake_ns_last` over the status samples of the last second, ns (0 without samples).
        pub control_wake_1s_p50_ns: u64,
        /// Controller: 99th percentile of the same, ns.
        pub control_wake_1s_p99_ns: u64,
        /// Controller: 99.9th percentile of the same, ns.
        pub control_wake_1s_p999_ns: u64,
        /// Controller: Largest of the same, ns.
        pub control_wake_1s_max_ns: u64,
        /// Controller: Median of `wake_ns_last` over every status sample since the relay started, ns (3 significant digits).
        pub control_wake_all_p50_ns: u64,
        /// Controller: 99th percentile of the same, ns.
        pub control_wake_all_p99_ns: u64,
        /// Controller: 99.9th percentile of the same, ns.
        pub control_wake_all_p999_ns: u64,
        /// Controller: Execution time of the tick its newest status reports, ns (0: not reported).
        pub control_exec_ns_last: u64,
        /// Controller: Longest execution time of any tick so far, ns, as the process reports it (0: not reported).
        pub control_exec_ns_max: u64,
        /// Controller: Status samples with a nonzero `exec_ns_last` in the last second.
        pub control_exec_1s_samples: u64,
        /// Controller: Median of those samples' `exec_ns_last`, ns (0 without samples).
        pub control_exec_1s_p50_ns: u64,
        /// Controller: 99th percentile of the same, ns.
        pub control_exec_1s_p99_ns: u64,
        /// Controller: 99.9th percentile of the same, ns.
        pub control_exec_1s_p999_ns: u64,
        /// Controller: Largest of the same, ns.
        pub control_exec_1s_max_ns: u64,
        /// Controller: Median of the nonzero `exec_ns_last` of every status sample since the relay started, ns.
        pub control_exec_all_p50_ns: u64,
        /// Controller: 99th percentile of the same, ns.
        pub control_exec_all_p99_ns: u64,
        /// Controller: 99.9th percentile of the same, ns.
        pub control_exec_all_p999_ns: u64,
        /// Controller: Its latched fault code, 0 = none.
        pub control_fault_code: u32,
        /// Controller: Its own latch: [`InterlockReason`] as u32, 0 = not latched.
        pub control_safe_reason: u32,
        /// Signal values in SI units as the names table says (as [`TelemetryV1::values`]).
        pub values: [f64; 64],
    }
}

/// One loop's figures in a [`TelemetryV2`] (its `plant_*` or `control_*` fields) as a plain struct; the
/// fields mean what the payload's fields of the same name (after the prefix) mean.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LoopFigures {
    pub process_id: u32,
    pub state: u32,
    pub heartbeat: u64,
    pub status_tick: u64,
    pub status_samples: u64,
    pub overruns: u64,
    pub miss_run: u64,
    pub late_commands: u64,
    pub skips: u64,
    pub stalls: u64,
    pub stall_ns_total: u64,
    pub records_dropped: u64,
    pub loop_allocs: u64,
    pub wake_ns_last: u64,
    pub wake_ns_max: u64,
    pub wake_1s_samples: u64,
    pub wake_1s_p50_ns: u64,
    pub wake_1s_p99_ns: u64,
    pub wake_1s_p999_ns: u64,
    pub wake_1s_max_ns: u64,
    pub wake_all_p50_ns: u64,
    pub wake_all_p99_ns: u64,
    pub wake_all_p999_ns: u64,
    pub exec_ns_last: u64,
    pub exec_ns_max: u64,
    pub exec_1s_samples: u64,
    pub exec_1s_p50_ns: u64,
    pub exec_1s_p99_ns: u64,
    pub exec_1s_p999_ns: u64,
    pub exec_1s_max_ns: u64,
    pub exec_all_p50_ns: u64,
    pub exec_all_p99_ns: u64,
    pub exec_all_p999_ns: u64,
    pub fault_code: u32,
    pub safe_reason: u32,
}

impl Default for TelemetryV2 {
    fn default() -> Self {
        TelemetryV2 {
            tick: 0,
            publish_ns: 0,
            period_ns: 0,
            ticks_total: 0,
            names_version: 0,
            count: 0,
            interlock_latched: 0,
            interlock_reason: 0,
            interlock_layer: 0,
            interlock_command: 0,
            interlock_fault_tick: 0,
            interlock_trip_tick: 0,
            interlock_reset_seq: 0,
            plant_process_id: 0,
            plant_state: 0,
            plant_heartbeat: 0,
            plant_status_tick: 0,
            plant_status_samples: 0,
            plant_overruns: 0,
            plant_miss_run: 0,
            plant_late_commands: 0,
            plant_skips: 0,
            plant_stalls: 0,
            plant_stall_ns_total: 0,
            plant_records_dropped: 0,
            plant_loop_allocs: 0,
            plant_wake_ns_last: 0,
            plant_wake_ns_max: 0,
            plant_wake_1s_samples: 0,
            plant_wake_1s_p50_ns: 0,
            plant_wake_1s_p99_ns: 0,
            plant_wake_1s_p999_ns: 0,
            plant_wake_1s_max_ns: 0,
            plant_wake_all_p50_ns: 0,
            plant_wake_all_p99_ns: 0,
            plant_wake_all_p999_ns: 0,
            plant_exec_ns_last: 0,
            plant_exec_ns_max: 0,
            plant_exec_1s_samples: 0,
            plant_exec_1s_p50_ns: 0,
            plant_exec_1s_p99_ns: 0,
            plant_exec_1s_p999_ns: 0,
            plant_exec_1s_max_ns: 0,
            plant_exec_all_p50_ns: 0,
            plant_exec_all_p99_ns: 0,
            plant_exec_all_p999_ns: 0,
            plant_fault_code: 0,
            plant_safe_reason: 0,
            control_process_id: 0,
            control_state: 0,
            control_heartbeat: 0,
            control_status_tick: 0,
            control_status_samples: 0,
            control_overruns: 0,
            control_miss_run: 0,
            control_late_commands: 0,
            control_skips: 0,
            control_stalls: 0,
            control_stall_ns_total: 0,
            control_records_dropped: 0,
            control_loop_allocs: 0,
            control_wake_ns_last: 0,
            control_wake_ns_max: 0,
            control_wake_1s_samples: 0,
            control_wake_1s_p50_ns: 0,
            control_wake_1s_p99_ns: 0,
            control_wake_1s_p999_ns: 0,
            control_wake_1s_max_ns: 0,
            control_wake_all_p50_ns: 0,
            control_wake_all_p99_ns: 0,
            control_wake_all_p999_ns: 0,
            control_exec_ns_last: 0,
            control_exec_ns_max: 0,
            control_exec_1s_samples: 0,
            control_exec_1s_p50_ns: 0,
            control_exec_1s_p99_ns: 0,
            control_exec_1s_p999_ns: 0,
            control_exec_1s_max_ns: 0,
            control_exec_all_p50_ns: 0,
            control_exec_all_p99_ns: 0,
            control_exec_all_p999_ns: 0,
            control_fault_code: 0,
            control_safe_reason: 0,
            values: [0.0; TELEMETRY_MAX_SIGNALS],
        }
    }
}

impl TelemetryV2 {
    /// The valid signals, `values[..count]` (count clamped to the array).
    pub fn signals(&self) -> &[f64] {
        &self.values[..(self.count as usize).min(TELEMETRY_MAX_SIGNALS)]
    }

    /// True only for the exact value 1 (see the field).
    pub fn is_latched(&self) -> bool {
        self.interlock_latched == 1
    }

    /// The figures of `role`'s loop.
    pub fn loop_figures(&self, role: ProcessRole) -> LoopFigures {
        match role {
            ProcessRole::Plant => LoopFigures {
                process_id: self.plant_process_id,
                state: self.plant_state,
                heartbeat: self.plant_heartbeat,
                status_tick: self.plant_status_tick,
                status_samples: self.plant_status_samples,
                overruns: self.plant_overruns,
                miss_run: self.plant_miss_run,
                late_commands: self.plant_late_commands,
                skips: self.plant_skips,
                stalls: self.plant_stalls,
                stall_ns_total: self.plant_stall_ns_total,
                records_dropped: self.plant_records_dropped,
                loop_allocs: self.plant_loop_allocs,
                wake_ns_last: self.plant_wake_ns_last,
                wake_ns_max: self.plant_wake_ns_max,
                wake_1s_samples: self.plant_wake_1s_samples,
                wake_1s_p50_ns: self.plant_wake_1s_p50_ns,
                wake_1s_p99_ns: self.plant_wake_1s_p99_ns,
                wake_1s_p999_ns: self.plant_wake_1s_p999_ns,
                wake_1s_max_ns: self.plant_wake_1s_max_ns,
                wake_all_p50_ns: self.plant_wake_all_p50_ns,
                wake_all_p99_ns: self.plant_wake_all_p99_ns,
                wake_all_p999_ns: self.plant_wake_all_p999_ns,
                exec_ns_last: self.plant_exec_ns_last,
                exec_ns_max: self.plant_exec_ns_max,
                exec_1s_samples: self.plant_exec_1s_samples,
                exec_1s_p50_ns: self.plant_exec_1s_p50_ns,
                exec_1s_p99_ns: self.plant_exec_1s_p99_ns,
                exec_1s_p999_ns: self.plant_exec_1s_p999_ns,
                exec_1s_max_ns: self.plant_exec_1s_max_ns,
                exec_all_p50_ns: self.plant_exec_all_p50_ns,
                exec_all_p99_ns: self.plant_exec_all_p99_ns,
                exec_all_p999_ns: self.plant_exec_all_p999_ns,
                fault_code: self.plant_fault_code,
                safe_reason: self.plant_safe_reason,
            },
            ProcessRole::Control => LoopFigures {
                process_id: self.control_process_id,
                state: self.control_state,
                heartbeat: self.control_heartbeat,
                status_tick: self.control_status_tick,
                status_samples: self.control_status_samples,
                overruns: self.control_overruns,
                miss_run: self.control_miss_run,
                late_commands: self.control_late_commands,
                skips: self.control_skips,
                stalls: self.control_stalls,
                stall_ns_total: self.control_stall_ns_total,
                records_dropped: self.control_records_dropped,
                loop_allocs: self.control_loop_allocs,
                wake_ns_last: self.control_wake_ns_last,
                wake_ns_max: self.control_wake_ns_max,
                wake_1s_samples: self.control_wake_1s_samples,
                wake_1s_p50_ns: self.control_wake_1s_p50_ns,
                wake_1s_p99_ns: self.control_wake_1s_p99_ns,
                wake_1s_p999_ns: self.control_wake_1s_p999_ns,
                wake_1s_max_ns: self.control_wake_1s_max_ns,
                wake_all_p50_ns: self.control_wake_all_p50_ns,
                wake_all_p99_ns: self.control_wake_all_p99_ns,
                wake_all_p999_ns: self.control_wake_all_p999_ns,
                exec_ns_last: self.control_exec_ns_last,
                exec_ns_max: self.control_exec_ns_max,
                exec_1s_samples: self.control_exec_1s_samples,
                exec_1s_p50_ns: self.control_exec_1s_p50_ns,
                exec_1s_p99_ns: self.control_exec_1s_p99_ns,
                exec_1s_p999_ns: self.control_exec_1s_p999_ns,
                exec_1s_max_ns: self.control_exec_1s_max_ns,
                exec_all_p50_ns: self.control_exec_all_p50_ns,
                exec_all_p99_ns: self.control_exec_all_p99_ns,
                exec_all_p999_ns: self.control_exec_all_p999_ns,
                fault_code: self.control_fault_code,
                safe_reason: self.control_safe_reason,
            },
        }
    }

    /// Writes the figures of `role`'s loop.
    pub fn set_loop(&mut self, role: ProcessRole, f: &LoopFigures) {
        match role {
            ProcessRole::Plant => {
                self.plant_process_id = f.process_id;
                self.plant_state = f.state;
                self.plant_heartbeat = f.heartbeat;
                self.plant_status_tick = f.status_tick;
                self.plant_status_samples = f.status_samples;
                self.plant_overruns = f.overruns;
                self.plant_miss_run = f.miss_run;
                self.plant_late_commands = f.late_commands;
                self.plant_skips = f.skips;
                self.plant_stalls = f.stalls;
                self.plant_stall_ns_total = f.stall_ns_total;
                self.plant_records_dropped = f.records_dropped;
                self.plant_loop_allocs = f.loop_allocs;
                self.plant_wake_ns_last = f.wake_ns_last;
                self.plant_wake_ns_max = f.wake_ns_max;
                self.plant_wake_1s_samples = f.wake_1s_samples;
                self.plant_wake_1s_p50_ns = f.wake_1s_p50_ns;
                self.plant_wake_1s_p99_ns = f.wake_1s_p99_ns;
                self.plant_wake_1s_p999_ns = f.wake_1s_p999_ns;
                self.plant_wake_1s_max_ns = f.wake_1s_max_ns;
                self.plant_wake_all_p50_ns = f.wake_all_p50_ns;
                self.plant_wake_all_p99_ns = f.wake_all_p99_ns;
                self.plant_wake_all_p999_ns = f.wake_all_p999_ns;
                self.plant_exec_ns_last = f.exec_ns_last;
                self.plant_exec_ns_max = f.exec_ns_max;
                self.plant_exec_1s_samples = f.exec_1s_samples;
                self.plant_exec_1s_p50_ns = f.exec_1s_p50_ns;
                self.plant_exec_1s_p99_ns = f.exec_1s_p99_ns;
                self.plant_exec_1s_p999_ns = f.exec_1s_p999_ns;
                self.plant_exec_1s_max_ns = f.exec_1s_max_ns;
                self.plant_exec_all_p50_ns = f.exec_all_p50_ns;
                self.plant_exec_all_p99_ns = f.exec_all_p99_ns;
                self.plant_exec_all_p999_ns = f.exec_all_p999_ns;
                self.plant_fault_code = f.fault_code;
                self.plant_safe_reason = f.safe_reason;
            }
            ProcessRole::Control => {
                self.control_process_id = f.process_id;
                self.control_state = f.state;
                self.control_heartbeat = f.heartbeat;
                self.control_status_tick = f.status_tick;
                self.control_status_samples = f.status_samples;
                self.control_overruns = f.overruns;
                self.control_miss_run = f.miss_run;
                self.control_late_commands = f.late_commands;
                self.control_skips = f.skips;
                self.control_stalls = f.stalls;
                self.control_stall_ns_total = f.stall_ns_total;
                self.control_records_dropped = f.records_dropped;
                self.control_loop_allocs = f.loop_allocs;
                self.control_wake_ns_last = f.wake_ns_last;
                self.control_wake_ns_max = f.wake_ns_max;
                self.control_wake_1s_samples = f.wake_1s_samples;
                self.control_wake_1s_p50_ns = f.wake_1s_p50_ns;
                self.control_wake_1s_p99_ns = f.wake_1s_p99_ns;
                self.control_wake_1s_p999_ns = f.wake_1s_p999_ns;
                self.control_wake_1s_max_ns = f.wake_1s_max_ns;
                self.control_wake_all_p50_ns = f.wake_all_p50_ns;
                self.control_wake_all_p99_ns = f.wake_all_p99_ns;
                self.control_wake_all_p999_ns = f.wake_all_p999_ns;
                self.control_exec_ns_last = f.exec_ns_last;
                self.control_exec_ns_max = f.exec_ns_max;
                self.control_exec_1s_samples = f.exec_1s_samples;
                self.control_exec_1s_p50_ns = f.exec_1s_p50_ns;
                self.control_exec_1s_p99_ns = f.exec_1s_p99_ns;
                self.control_exec_1s_p999_ns = f.exec_1s_p999_ns;
                self.control_exec_1s_max_ns = f.exec_1s_max_ns;
                self.control_exec_all_p50_ns = f.exec_all_p50_ns;
                self.control_exec_all_p99_ns = f.exec_all_p99_ns;
                self.control_exec_all_p999_ns = f.exec_all_p999_ns;
                self.control_fault_code = f.fault_code;
                self.control_safe_reason = f.safe_reason;
            }
        }
    }
}

impl Ticked for SensorsV1 {
    fn tick(&self) -> u64 {
        self.tick
    }
}
impl Ticked for CommandsV2 {
    fn tick(&self) -> u64 {
        self.tick
    }
}
impl Ticked for StatusV3 {
    fn tick(&self) -> u64 {
        self.tick
    }
}
impl Ticked for TelemetryV1 {
    fn tick(&self) -> u64 {
        self.tick
    }
}
impl Ticked for TelemetryV2 {
    fn tick(&self) -> u64 {
        self.tick
    }
}

impl CommandsV2 {
    /// True only for the exact value 1: any other value means damping, the fail-safe.
    pub fn mode_valve_active(&self) -> bool {
        self.mode_valve_cmd == 1
    }
    /// True only for the exact value 1: any other value means inverter off, the fail-safe.
    pub fn drive_enabled(&self) -> bool {
        self.drive_enable == 1
    }
}

impl InterlockV1 {
    /// True only for the exact value 1 (see the field).
    pub fn is_latched(&self) -> bool {
        self.latched == 1
    }
}

/// Defines a `u32`-coded enum with `as_u32`, `from_u32` (unknown values give `None`) and a name.
macro_rules! code_enum {
    (
        $(#[$attr:meta])*
        pub enum $name:ident { $( $(#[$vattr:meta])* $variant:ident = $value:literal => $text:literal, )* }
    ) => {
        $(#[$attr])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name { $( $(#[$vattr])* $variant = $value, )* }

        impl $name {
            /// Every value, in code order.
            pub const ALL: &'static [$name] = &[$( $name::$variant, )*];
            /// The code written into the payload.
            pub const fn as_u32(self) -> u32 {
                self as u32
            }
            /// The value of a code read from a payload; `None` for a code this version does not know.
            pub const fn from_u32(code: u32) -> Option<$name> {
                match code {
                    $( $value => Some($name::$variant), )*
                    _ => None,
                }
            }
            /// Lower-case name, as reports print it.
            pub const fn as_str(self) -> &'static str {
                match self {
                    $( $name::$variant => $text, )*
                }
            }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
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

code_enum! {
    /// [`InterlockV1::reason`]: why the interlock latched (DESIGN.md section 4).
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

// Sizes fixed at compile time: PAYLOADS.md and every outside reader depend on them.
const _: () = assert!(size_of::<SensorsV1>() == 136);
const _: () = assert!(size_of::<CommandsV2>() == 152);
const _: () = assert!(size_of::<StatusV3>() == 184);
const _: () = assert!(size_of::<InterlockV1>() == 64);
const _: () = assert!(size_of::<TelemetryV1>() == 24 + 8 * TELEMETRY_MAX_SIGNALS);
const _: () = assert!(core::mem::align_of::<SensorsV1>() == 8);
const _: () = assert!(core::mem::align_of::<CommandsV2>() == 8);
const _: () = assert!(core::mem::align_of::<StatusV3>() == 8);
const _: () = assert!(core::mem::align_of::<InterlockV1>() == 8);
const _: () = assert!(core::mem::align_of::<TelemetryV1>() == 8);
const _: () = assert!(size_of::<TelemetryV2>() == 80 + 2 * 264 + 8 * TELEMETRY_MAX_SIGNALS);
const _: () = assert!(core::mem::align_of::<TelemetryV2>() == 8);

#[cfg(test)]
mod tests {
    use super::*;

    fn check_tiling<T: Payload>() {
        let mut next = 0;
        for f in T::FIELDS {
            assert_eq!(
                f.offset,
                next,
                "{}: hole or overlap before {}",
                T::TYPE_NAME,
                f.name
            );
            next = f.offset + f.size;
        }
        assert_eq!(next, size_of::<T>(), "{}: padding at the end", T::TYPE_NAME);
    }

    #[test]
    fn fields_tile_each_payload_without_padding() {
        check_tiling::<SensorsV1>();
        check_tiling::<CommandsV2>();
        check_tiling::<StatusV3>();
        check_tiling::<InterlockV1>();
        check_tiling::<TelemetryV1>();
        check_tiling::<TelemetryV2>();
    }

    fn check_type_name<T: Payload>() {
        // SAFETY: `type_name` is `unsafe` only because implementors promise a layout; reading it is safe.
        let iox = unsafe { <T as ZeroCopySend>::type_name() };
        assert_eq!(iox, T::TYPE_NAME);
        let version = iox.rsplit_once('V').map(|(_, v)| v).unwrap_or("");
        assert!(
            iox.starts_with("eha::")
                && !version.is_empty()
                && version.bytes().all(|b| b.is_ascii_digit()),
            "{iox}"
        );
    }

    #[test]
    fn iceoryx2_sees_the_versioned_type_names() {
        check_type_name::<SensorsV1>();
        check_type_name::<CommandsV2>();
        check_type_name::<StatusV3>();
        check_type_name::<InterlockV1>();
        check_type_name::<TelemetryV1>();
        check_type_name::<TelemetryV2>();
    }

    /// The rows of PAYLOADS.md's table for `type_name`: (offset, field, type).
    fn documented_rows(doc: &str, type_name: &str) -> Vec<(usize, String, String)> {
        let heading = format!("`{type_name}`");
        let mut rows = Vec::new();
        let mut inside = false;
        for line in doc.lines() {
            if line.starts_with("## ") {
                inside = line.contains(&heading);
                continue;
            }
            if !inside || !line.starts_with('|') {
                continue;
            }
            let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
            if cells.len() < 5 {
                continue;
            }
            let Ok(offset) = cells[0].parse::<usize>() else {
                continue; // header and separator rows
            };
            rows.push((
                offset,
                cells[1].trim_matches('`').to_string(),
                cells[2].trim_matches('`').to_string(),
            ));
        }
        rows
    }

    fn check_doc<T: Payload>(doc: &str) {
        let rows = documented_rows(doc, T::TYPE_NAME);
        let want: Vec<(usize, String, String)> = T::FIELDS
            .iter()
            .map(|f| (f.offset, f.name.to_string(), f.ty.to_string()))
            .collect();
        assert_eq!(rows, want, "PAYLOADS.md table of {}", T::TYPE_NAME);
        let size_line = format!("`{}`: {} bytes", T::TYPE_NAME, size_of::<T>());
        assert!(doc.contains(&size_line), "PAYLOADS.md lacks `{size_line}`");
    }

    #[test]
    fn payloads_md_matches_the_compiled_layout() {
        let doc = include_str!("../../PAYLOADS.md");
        check_doc::<SensorsV1>(doc);
        check_doc::<CommandsV2>(doc);
        check_doc::<StatusV3>(doc);
        check_doc::<InterlockV1>(doc);
        check_doc::<TelemetryV1>(doc);
        check_doc::<TelemetryV2>(doc);
        for (m, bits) in [
            (
                "plant_flags",
                &[
                    ("BRIDGE_TRIPPED", plant_flags::BRIDGE_TRIPPED),
                    ("CHOPPER_ON", plant_flags::CHOPPER_ON),
                    ("POSITION_LOST", plant_flags::POSITION_LOST),
                    ("RESOLVER_LOST", plant_flags::RESOLVER_LOST),
                    ("WATCHDOG_TRIPPED", plant_flags::WATCHDOG_TRIPPED),
                    ("SAFE_STATE", plant_flags::SAFE_STATE),
                    ("FAULT_INJECTED", plant_flags::FAULT_INJECTED),
                    ("INTERLOCK_LATCHED", plant_flags::INTERLOCK_LATCHED),
                    ("COMMAND_LATE", plant_flags::COMMAND_LATE),
                    ("STALLED", plant_flags::STALLED),
                    ("WATCHDOG_ARMED", plant_flags::WATCHDOG_ARMED),
                ][..],
            ),
            (
                "command_flags",
                &[
                    ("SAFE_STATE", command_flags::SAFE_STATE),
                    ("SKIPPED_BEFORE", command_flags::SKIPPED_BEFORE),
                    ("INTERLOCK_LATCHED", command_flags::INTERLOCK_LATCHED),
                    ("OUTER_LOOPS_RAN", command_flags::OUTER_LOOPS_RAN),
                ][..],
            ),
        ] {
            for (name, bit) in bits {
                let row = format!("| {} | `{m}::{name}` |", bit.trailing_zeros());
                assert!(doc.contains(&row), "PAYLOADS.md lacks the row `{row}`");
            }
        }
        for r in InterlockReason::ALL {
            let row = format!("| {} | `{}` |", r.as_u32(), r.as_str());
            assert!(
                doc.contains(&row),
                "PAYLOADS.md lacks the reason row `{row}`"
            );
        }
        for s in ProcessState::ALL {
            let row = format!("| {} | `{}` |", s.as_u32(), s.as_str());
            assert!(
                doc.contains(&row),
                "PAYLOADS.md lacks the state row `{row}`"
            );
        }
    }

    #[test]
    fn codes_round_trip_and_unknown_codes_are_none() {
        for s in ProcessState::ALL {
            assert_eq!(ProcessState::from_u32(s.as_u32()), Some(*s));
        }
        for r in InterlockReason::ALL {
            assert_eq!(InterlockReason::from_u32(r.as_u32()), Some(*r));
        }
        for l in InterlockLayer::ALL {
            assert_eq!(InterlockLayer::from_u32(l.as_u32()), Some(*l));
        }
        for c in SupervisorCommand::ALL {
            assert_eq!(SupervisorCommand::from_u32(c.as_u32()), Some(*c));
        }
        assert_eq!(ProcessState::from_u32(0), None);
        assert_eq!(ProcessState::from_u32(7), None);
        assert_eq!(InterlockReason::from_u32(0), None);
        assert_eq!(ProcessRole::from_u32(3), None);
        assert_eq!(SupervisorCommand::from_u32(3), None);
    }

    #[test]
    fn booleans_fail_safe_on_foreign_values() {
        let mut c = CommandsV2 {
            mode_valve_cmd: 1,
            drive_enable: 1,
            ..Default::default()
        };
        assert!(c.mode_valve_active() && c.drive_enabled());
        c.mode_valve_cmd = 2;
        c.drive_enable = u32::MAX;
        assert!(!c.mode_valve_active() && !c.drive_enabled());
        let mut i = InterlockV1::default();
        assert!(!i.is_latched());
        i.latched = 1;
        assert!(i.is_latched());
    }

    #[test]
    fn telemetry_signals_clamp_the_count() {
        let mut t = TelemetryV1::default();
        assert!(t.signals().is_empty());
        t.count = 3;
        t.values[2] = 7.5;
        assert_eq!(t.signals(), &[0.0, 0.0, 7.5]);
        t.count = 1000; // a foreign writer's bad count
        assert_eq!(t.signals().len(), TELEMETRY_MAX_SIGNALS);
        let mut t = TelemetryV2::default();
        assert!(t.signals().is_empty() && !t.is_latched());
        t.count = 1000;
        assert_eq!(t.signals().len(), TELEMETRY_MAX_SIGNALS);
    }

    #[test]
    fn telemetry_v2_loop_figures_round_trip_per_role() {
        let mut t = TelemetryV2::default();
        let p = LoopFigures {
            heartbeat: 7,
            exec_1s_p999_ns: 1234,
            safe_reason: 3,
            ..LoopFigures::default()
        };
        let c = LoopFigures {
            skips: 5,
            process_id: 42,
            ..LoopFigures::default()
        };
        t.set_loop(ProcessRole::Plant, &p);
        t.set_loop(ProcessRole::Control, &c);
        assert_eq!(t.loop_figures(ProcessRole::Plant), p);
        assert_eq!(t.loop_figures(ProcessRole::Control), c);
        assert_eq!((t.plant_exec_1s_p999_ns, t.control_skips), (1234, 5));
    }
}
