//! The telemetry `eha::TelemetryV2` the supervisor relays (supervisor -> any subscriber, 1 kHz): the signals of
//! the records it drains, its interlock word, and one [`LoopFigures`] per real-time loop.

use iceoryx2::prelude::ZeroCopySend;

use super::{ProcessRole, Ticked};

/// Most signals one telemetry sample carries.
pub const TELEMETRY_MAX_SIGNALS: usize = 64;

/// The fields of [`LoopFigures`], listed once with their docs: calls `$callback! { ARGS { fields } }`. The
/// struct is defined from this list, and so are the dotted entries (`plant.heartbeat`, ...) of the field table
/// of every payload that nests it.
macro_rules! loop_figures_fields {
    ($callback:ident ! ( $($args:tt)* )) => {
        $callback! { $($args)* {
            /// Process id (from its status); 0 before its first status.
            process_id: u32,
            /// [`ProcessState`](super::ProcessState) as u32 of its newest status; 0 before the first.
            state: u32,
            /// Heartbeat of its newest status.
            heartbeat: u64,
            /// Newest tick it reported running.
            status_tick: u64,
            /// Distinct status samples the relay received (the heartbeat changed) since it started.
            status_samples: u64,
            /// Ticks whose execution ran past the next release (total since the process started).
            overruns: u64,
            /// Deadline misses in a row up to the newest tick.
            miss_run: u64,
            /// Plant: ticks whose due command was late (an older one was held). Controller: 0.
            late_commands: u64,
            /// Controller: samples not answered. Plant: 0.
            skips: u64,
            /// Wake-ups a period or more late (host stalls).
            stalls: u64,
            /// Sum of the stalls' lengths, ns.
            stall_ns_total: u64,
            /// Records its ring could not take (0 in a nominal run).
            records_dropped: u64,
            /// Heap allocations by its loop thread since the loop started.
            loop_allocs: u64,
            /// Wake-up latency (release to wake) of the tick its newest status reports, ns.
            wake_ns_last: u64,
            /// Longest wake-up latency of any tick so far, ns, as the process reports it.
            wake_ns_max: u64,
            /// Status samples in the last second (the window of the `wake_1s_*` figures).
            wake_1s_samples: u64,
            /// Median of `wake_ns_last` over the status samples of the last second, ns (0 without samples).
            wake_1s_p50_ns: u64,
            /// 99th percentile of the same, ns.
            wake_1s_p99_ns: u64,
            /// 99.9th percentile of the same, ns.
            wake_1s_p999_ns: u64,
            /// Largest of the same, ns.
            wake_1s_max_ns: u64,
            /// Median of `wake_ns_last` over every status sample since the relay started, ns (3 significant
            /// digits).
            wake_all_p50_ns: u64,
            /// 99th percentile of the same, ns.
            wake_all_p99_ns: u64,
            /// 99.9th percentile of the same, ns.
            wake_all_p999_ns: u64,
            /// Execution time of the tick its newest status reports, ns (0: not reported).
            exec_ns_last: u64,
            /// Longest execution time of any tick so far, ns, as the process reports it (0: not reported).
            exec_ns_max: u64,
            /// Status samples with a nonzero `exec_ns_last` in the last second.
            exec_1s_samples: u64,
            /// Median of those samples' `exec_ns_last`, ns (0 without samples).
            exec_1s_p50_ns: u64,
            /// 99th percentile of the same, ns.
            exec_1s_p99_ns: u64,
            /// 99.9th percentile of the same, ns.
            exec_1s_p999_ns: u64,
            /// Largest of the same, ns.
            exec_1s_max_ns: u64,
            /// Median of the nonzero `exec_ns_last` of every status sample since the relay started, ns (3
            /// significant digits).
            exec_all_p50_ns: u64,
            /// 99th percentile of the same, ns.
            exec_all_p99_ns: u64,
            /// 99.9th percentile of the same, ns.
            exec_all_p999_ns: u64,
            /// Its latched fault code, 0 = none.
            fault_code: u32,
            /// Its own latch: [`InterlockReason`](super::InterlockReason) as u32, 0 = not latched.
            safe_reason: u32,
        } }
    };
}

loop_figures_fields!(nested_struct!(
    /// One real-time loop's counters and timing figures as the supervisor's relay received them in the
    /// process's statuses, with the wake-up latency and execution time percentiles the relay computes from
    /// those status samples; nested in [`TelemetryV2`] once per loop (`plant`, `control`). A process publishes
    /// one status per 10 base ticks, so the percentiles are of *sampled* ticks (the tick each status reports),
    /// not of every tick; the `*_max` figures are the process's own, over every tick.
    LoopFigures
));

payload! {
    /// `eha/<run>/telemetry`, supervisor -> any subscriber (`eha top`, `iox2`, user programs), 1 kHz: true
    /// plant state and controller internals from the records the supervisor drains (`values[i]` for
    /// `i < count` is signal i of the names table identified by `names_version`, which the supervisor writes
    /// into the run directory; entries at and past `count` are 0), plus what a monitor needs to show the run's
    /// health without touching the real-time processes' own publishers: the supervisor's interlock word and
    /// each loop's [`LoopFigures`].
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
        /// [`InterlockReason`](super::InterlockReason) as u32; 0 when not latched.
        pub interlock_reason: u32,
        /// [`InterlockLayer`](super::InterlockLayer) as u32; 0 when not latched.
        pub interlock_layer: u32,
        /// [`SupervisorCommand`](super::SupervisorCommand) as u32 (0 wait, 1 run, 2 stop).
        pub interlock_command: u32,
        /// Fault tick of the latched trip; 0 when not latched.
        pub interlock_fault_tick: u64,
        /// Trip tick of the latched trip; 0 when not latched.
        pub interlock_trip_tick: u64,
        /// Resets of the interlock so far.
        pub interlock_reset_seq: u64,
        /// The plant's loop.
        pub plant: LoopFigures as loop_figures_fields,
        /// The controller's loop.
        pub control: LoopFigures as loop_figures_fields,
        /// Signal values in SI units as the names table says.
        pub values: [f64; 64],
    }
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
            plant: LoopFigures::default(),
            control: LoopFigures::default(),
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
    pub fn loop_figures(&self, role: ProcessRole) -> &LoopFigures {
        match role {
            ProcessRole::Plant => &self.plant,
            ProcessRole::Control => &self.control,
        }
    }
}

impl Ticked for TelemetryV2 {
    fn tick(&self) -> u64 {
        self.tick
    }
}

const _: () = assert!(core::mem::size_of::<LoopFigures>() == 264);
const _: () = assert!(core::mem::align_of::<LoopFigures>() == 8);
const _: () =
    assert!(core::mem::size_of::<TelemetryV2>() == 80 + 2 * 264 + 8 * TELEMETRY_MAX_SIGNALS);
const _: () = assert!(core::mem::align_of::<TelemetryV2>() == 8);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn telemetry_signals_clamp_the_count() {
        let mut t = TelemetryV2::default();
        assert!(t.signals().is_empty() && !t.is_latched());
        t.count = 3;
        t.values[2] = 7.5;
        assert_eq!(t.signals(), &[0.0, 0.0, 7.5]);
        t.count = 1000; // a foreign writer's bad count
        assert_eq!(t.signals().len(), TELEMETRY_MAX_SIGNALS);
    }

    #[test]
    fn loop_figures_are_looked_up_per_role() {
        let mut t = TelemetryV2::default();
        t.plant.exec_1s_p999_ns = 1234;
        t.control.skips = 5;
        assert_eq!(t.loop_figures(ProcessRole::Plant).exec_1s_p999_ns, 1234);
        assert_eq!(t.loop_figures(ProcessRole::Control).skips, 5);
        assert_eq!(t.loop_figures(ProcessRole::Plant).skips, 0);
    }
}
