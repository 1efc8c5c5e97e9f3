//! The supervisor's telemetry relay (docs/DESIGN.md section 3): what monitors (`eha top`, `iox2`, user programs)
//! attach to instead of the real-time processes' own publishers. It gathers what the supervisor's loop
//! receives — merged trace rows, each process's status, the interlock word it publishes — into one
//! [`TelemetryV2`] sample, published at 1 kHz.
//!
//! Per loop it computes percentiles of the two per-tick timing figures a status carries (the wake-up
//! latency and the execution time of the tick it reports) over the status samples of the last second and
//! since the relay started. A process publishes one status per 10 base ticks, so these are percentiles of
//! sampled ticks; the processes' own maxima (over every tick) are relayed beside them.
//!
//! Every per-tick call ([`Relay::on_row`], [`Relay::on_status`], [`Relay::on_interlock`],
//! [`Relay::publish`]) works in memory allocated by [`Relay::new`]: no allocation, no I/O. Percentiles are
//! recomputed every [`RECOMPUTE_NS`] (a monitor refreshes at about 10 Hz), not at every publication.

use latency::hist::LatencyHist;
use rt_core::contract::payloads::{
    InterlockV1, LoopFigures, ProcessRole, StatusV3, TelemetryV2, TELEMETRY_MAX_SIGNALS,
};
use rt_core::exec::clock::{Clock, MonotonicClock};
use rt_core::ipc::{IpcError, Publisher};

/// The window of the `*_1s_*` figures.
pub const WINDOW_NS: u64 = 1_000_000_000;
/// Percentiles are recomputed at most this often.
pub const RECOMPUTE_NS: u64 = 100_000_000;
/// Status samples one window holds: 1 s at 1 kHz, with room for a process publishing faster (its extra
/// samples overwrite the oldest, which only shortens the window).
const WINDOW_CAPACITY: usize = 2048;
/// Highest value the since-start histograms track: 10 s (higher values are clamped there and counted).
const HIST_HIGHEST_NS: u64 = 10_000_000_000;

/// Samples `(time, value)` of the last [`WINDOW_NS`], in a fixed ring, with a scratch array for the
/// percentiles.
struct Window {
    ring: Box<[(u64, u64)]>,
    /// Index of the oldest sample.
    head: usize,
    len: usize,
    scratch: Box<[u64]>,
}

/// Nearest-rank percentiles of a window: (samples, p50, p99, p99.9, max).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Percentiles {
    n: u64,
    p50: u64,
    p99: u64,
    p999: u64,
    max: u64,
}

impl Window {
    fn new() -> Window {
        Window {
            ring: vec![(0, 0); WINDOW_CAPACITY].into_boxed_slice(),
            head: 0,
            len: 0,
            scratch: vec![0; WINDOW_CAPACITY].into_boxed_slice(),
        }
    }

    fn push(&mut self, t_ns: u64, v: u64) {
        let cap = self.ring.len();
        if self.len == cap {
            self.ring[self.head] = (t_ns, v);
            self.head = (self.head + 1) % cap;
        } else {
            self.ring[(self.head + self.len) % cap] = (t_ns, v);
            self.len += 1;
        }
    }

    /// Drops the samples older than `now_ns - WINDOW_NS`.
    fn expire(&mut self, now_ns: u64) {
        let oldest_kept = now_ns.saturating_sub(WINDOW_NS);
        while self.len > 0 && self.ring[self.head].0 < oldest_kept {
            self.head = (self.head + 1) % self.ring.len();
            self.len -= 1;
        }
    }

    fn percentiles(&mut self) -> Percentiles {
        let n = self.len;
        if n == 0 {
            return Percentiles::default();
        }
        let cap = self.ring.len();
        for i in 0..n {
            self.scratch[i] = self.ring[(self.head + i) % cap].1;
        }
        let s = &mut self.scratch[..n];
        // Nearest rank: the smallest value with at least q n samples at or below it.
        let rank = |q_per_mille: usize| (n * q_per_mille).div_ceil(1000).clamp(1, n) - 1;
        let mut at = |i: usize| *s.select_nth_unstable(i).1;
        Percentiles {
            n: n as u64,
            p50: at(rank(500)),
            p99: at(rank(990)),
            p999: at(rank(999)),
            max: at(n - 1),
        }
    }
}

/// What the relay keeps of one loop.
struct LoopState {
    fig: LoopFigures,
    heartbeat: Option<u64>,
    wake_1s: Window,
    exec_1s: Window,
    wake_all: LatencyHist,
    exec_all: LatencyHist,
}

impl LoopState {
    fn new() -> LoopState {
        LoopState {
            fig: LoopFigures::default(),
            heartbeat: None,
            wake_1s: Window::new(),
            exec_1s: Window::new(),
            wake_all: LatencyHist::new(HIST_HIGHEST_NS),
            exec_all: LatencyHist::new(HIST_HIGHEST_NS),
        }
    }

    fn on_status(&mut self, s: &StatusV3) {
        let f = &mut self.fig;
        f.process_id = s.process_id;
        f.state = s.state;
        f.heartbeat = s.heartbeat;
        f.status_tick = s.tick;
        f.overruns = s.overruns;
        f.miss_run = s.miss_run;
        f.late_commands = s.late_commands;
        f.skips = s.skips;
        f.stalls = s.stalls;
        f.stall_ns_total = s.stall_ns_total;
        f.records_dropped = s.records_dropped;
        f.loop_allocs = s.loop_allocs;
        f.wake_ns_last = s.wake_latency_ns_last;
        f.wake_ns_max = s.wake_latency_ns_max;
        f.exec_ns_last = s.exec_ns_last;
        f.exec_ns_max = s.exec_ns_max;
        f.fault_code = s.fault_code;
        f.safe_reason = s.safe_reason;
        // A status the relay saw already (the supervisor reads the newest each period) is not a new sample;
        // nor is one from before the loop runs (its timing fields are still 0).
        if self.heartbeat == Some(s.heartbeat) {
            return;
        }
        self.heartbeat = Some(s.heartbeat);
        f.status_samples += 1;
        if s.tick == 0 && s.wake_latency_ns_last == 0 {
            return;
        }
        self.wake_1s.push(s.publish_ns, s.wake_latency_ns_last);
        self.wake_all.record(s.wake_latency_ns_last);
        // 0 means "not reported" (a process that does not measure it), not a 0 ns tick.
        if s.exec_ns_last > 0 {
            self.exec_1s.push(s.publish_ns, s.exec_ns_last);
            self.exec_all.record(s.exec_ns_last);
        }
    }

    fn recompute(&mut self, now_ns: u64) {
        self.wake_1s.expire(now_ns);
        self.exec_1s.expire(now_ns);
        let w = self.wake_1s.percentiles();
        let e = self.exec_1s.percentiles();
        let wa = self.wake_all.summary();
        let ea = self.exec_all.summary();
        let f = &mut self.fig;
        (
            f.wake_1s_samples,
            f.wake_1s_p50_ns,
            f.wake_1s_p99_ns,
            f.wake_1s_p999_ns,
            f.wake_1s_max_ns,
        ) = (w.n, w.p50, w.p99, w.p999, w.max);
        (
            f.exec_1s_samples,
            f.exec_1s_p50_ns,
            f.exec_1s_p99_ns,
            f.exec_1s_p999_ns,
            f.exec_1s_max_ns,
        ) = (e.n, e.p50, e.p99, e.p999, e.max);
        (f.wake_all_p50_ns, f.wake_all_p99_ns, f.wake_all_p999_ns) =
            (wa.p50_ns, wa.p99_ns, wa.p999_ns);
        (f.exec_all_p50_ns, f.exec_all_p99_ns, f.exec_all_p999_ns) =
            (ea.p50_ns, ea.p99_ns, ea.p999_ns);
    }
}

/// The relay: fed by the supervisor's loop, published at 1 kHz on `telemetry`.
pub struct Relay {
    msg: TelemetryV2,
    plant: LoopState,
    control: LoopState,
    /// When the percentiles were last recomputed (None: never).
    computed_ns: Option<u64>,
}

impl std::fmt::Debug for Relay {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Relay")
            .field("tick", &self.msg.tick)
            .finish()
    }
}

impl Relay {
    /// A relay for a run of `ticks_total` ticks of `period_ns`, whose rows follow the names table
    /// `names_version` (`telemetry_names.json`). Allocates everything it will use.
    pub fn new(names_version: u32, period_ns: u64, ticks_total: u64) -> Relay {
        Relay {
            msg: TelemetryV2 {
                names_version,
                period_ns,
                ticks_total,
                ..TelemetryV2::default()
            },
            plant: LoopState::new(),
            control: LoopState::new(),
            computed_ns: None,
        }
    }

    /// A merged trace row (`t_s`, `tick`, then the signals in trace column order): the newest signals.
    /// Signals past [`TELEMETRY_MAX_SIGNALS`] are not relayed.
    pub fn on_row(&mut self, row: &[f64]) {
        if let Some(&tick) = row.get(1) {
            self.msg.tick = tick as u64;
        }
        let n = row.len().min(TELEMETRY_MAX_SIGNALS);
        self.msg.values[..n].copy_from_slice(&row[..n]);
        self.msg.values[n..].fill(0.0);
        self.msg.count = n as u32;
    }

    /// A status of `role`'s process (the newest, or every one drained: a status seen twice counts once).
    pub fn on_status(&mut self, role: ProcessRole, s: &StatusV3) {
        match role {
            ProcessRole::Plant => self.plant.on_status(s),
            ProcessRole::Control => self.control.on_status(s),
        }
    }

    /// The interlock word the supervisor publishes.
    pub fn on_interlock(&mut self, w: &InterlockV1) {
        let m = &mut self.msg;
        m.interlock_latched = w.latched;
        m.interlock_reason = w.reason;
        m.interlock_layer = w.layer;
        m.interlock_command = w.command;
        m.interlock_fault_tick = w.fault_tick;
        m.interlock_trip_tick = w.trip_tick;
        m.interlock_reset_seq = w.reset_seq;
    }

    /// The sample as of `now_ns` (CLOCK_MONOTONIC): recomputes the percentiles when [`RECOMPUTE_NS`] has
    /// passed since the last time, and stamps `publish_ns`.
    pub fn sample(&mut self, now_ns: u64) -> &TelemetryV2 {
        if self
            .computed_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= RECOMPUTE_NS)
        {
            self.plant.recompute(now_ns);
            self.control.recompute(now_ns);
            self.computed_ns = Some(now_ns);
        }
        self.msg.plant = self.plant.fig;
        self.msg.control = self.control.fig;
        self.msg.publish_ns = now_ns;
        &self.msg
    }

    /// Publishes the sample as of now; returns how many subscribers received it.
    pub fn publish(&mut self, out: &mut Publisher<TelemetryV2>) -> Result<usize, IpcError> {
        let now = MonotonicClock.now_ns();
        let msg = *self.sample(now);
        out.send(&msg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rt_core::contract::payloads::{InterlockLayer, InterlockReason, ProcessState};

    fn status(heartbeat: u64, tick: u64, publish_ns: u64, wake: u64, exec: u64) -> StatusV3 {
        StatusV3 {
            heartbeat,
            tick,
            publish_ns,
            wake_latency_ns_last: wake,
            exec_ns_last: exec,
            state: ProcessState::Running.as_u32(),
            ..StatusV3::default()
        }
    }

    #[test]
    fn rows_become_the_signals_and_the_tick() {
        let mut r = Relay::new(1, 100_000, 30_000);
        r.on_row(&[0.5, 5000.0, 1.0, 2.0]);
        let m = *r.sample(1);
        assert_eq!((m.tick, m.count, m.names_version), (5000, 4, 1));
        assert_eq!(m.signals(), &[0.5, 5000.0, 1.0, 2.0]);
        assert_eq!((m.period_ns, m.ticks_total), (100_000, 30_000));
        r.on_row(&[0.6, 6000.0]);
        let m = *r.sample(2);
        assert_eq!(m.signals(), &[0.6, 6000.0]);
        assert_eq!(m.values[2], 0.0, "stale values past the count are cleared");
        let long: Vec<f64> = (0..100).map(f64::from).collect();
        r.on_row(&long);
        assert_eq!(r.sample(3).count as usize, TELEMETRY_MAX_SIGNALS);
    }

    #[test]
    fn counters_and_percentiles_per_loop_over_the_window_and_since_start() {
        let mut r = Relay::new(1, 100_000, 0);
        let ms = 1_000_000;
        // Plant: 1000 statuses over 1 s, wake-up latency 1..=1000 ns, exec 2 ns each.
        for i in 1..=1000u64 {
            r.on_status(ProcessRole::Plant, &status(i, i * 10, i * ms, i, 2));
        }
        // The same status again (read twice by the supervisor) counts once.
        r.on_status(
            ProcessRole::Plant,
            &status(1000, 10_000, 1000 * ms, 1000, 2),
        );
        r.on_status(
            ProcessRole::Control,
            &StatusV3 {
                skips: 3,
                overruns: 2,
                ..status(1, 10, 1000 * ms, 7, 0)
            },
        );
        let m = *r.sample(1000 * ms);
        let p = m.loop_figures(ProcessRole::Plant);
        assert_eq!(p.status_samples, 1000);
        assert_eq!(p.wake_1s_samples, 1000);
        assert_eq!(
            (
                p.wake_1s_p50_ns,
                p.wake_1s_p99_ns,
                p.wake_1s_p999_ns,
                p.wake_1s_max_ns
            ),
            (500, 990, 999, 1000)
        );
        assert_eq!(
            (p.wake_all_p50_ns, p.wake_all_p99_ns, p.wake_all_p999_ns),
            (500, 990, 999)
        );
        assert_eq!((p.exec_1s_samples, p.exec_1s_p50_ns), (1000, 2));
        assert_eq!(p.state, ProcessState::Running.as_u32());
        let c = m.loop_figures(ProcessRole::Control);
        assert_eq!((c.skips, c.overruns, c.wake_ns_last), (3, 2, 7));
        assert_eq!(c.exec_1s_samples, 0, "exec 0 = not reported, not a sample");
        assert_eq!(c.exec_1s_p50_ns, 0);

        // Half a second later the window holds the newest half; since start keeps everything.
        let m = *r.sample(1500 * ms);
        let p = m.loop_figures(ProcessRole::Plant);
        assert_eq!(p.wake_1s_samples, 501, "samples at 500..=1000 ms");
        assert_eq!((p.wake_1s_p50_ns, p.wake_1s_max_ns), (750, 1000));
        assert_eq!(p.wake_all_p50_ns, 500);
        // Two seconds without statuses: an empty window reads 0, not stale figures.
        let p = r.sample(3000 * ms).loop_figures(ProcessRole::Plant);
        assert_eq!((p.wake_1s_samples, p.wake_1s_max_ns), (0, 0));
        assert_eq!(p.status_samples, 1000);
    }

    #[test]
    fn percentiles_are_recomputed_at_most_every_100_ms() {
        let mut r = Relay::new(1, 100_000, 0);
        let ms = 1_000_000;
        r.on_status(ProcessRole::Plant, &status(1, 10, ms, 50, 0));
        assert_eq!(r.sample(ms).plant.wake_1s_max_ns, 50);
        r.on_status(ProcessRole::Plant, &status(2, 20, 2 * ms, 90, 0));
        let m = *r.sample(2 * ms);
        assert_eq!(m.plant.wake_1s_max_ns, 50, "not yet recomputed");
        assert_eq!(m.plant.wake_ns_last, 90, "counters are current");
        assert_eq!(r.sample(ms + RECOMPUTE_NS).plant.wake_1s_max_ns, 90);
    }

    #[test]
    fn a_status_from_before_the_loop_is_no_timing_sample() {
        let mut r = Relay::new(1, 100_000, 0);
        r.on_status(ProcessRole::Plant, &status(1, 0, 1, 0, 0));
        let p = r.sample(2).loop_figures(ProcessRole::Plant);
        assert_eq!((p.status_samples, p.wake_1s_samples), (1, 0));
    }

    #[test]
    fn the_window_ring_overwrites_its_oldest_when_full() {
        let mut w = Window::new();
        for i in 0..(WINDOW_CAPACITY as u64 + 10) {
            w.push(1000 + i, i);
        }
        let p = w.percentiles();
        assert_eq!(p.n, WINDOW_CAPACITY as u64);
        assert_eq!(p.max, WINDOW_CAPACITY as u64 + 9);
        w.expire(WINDOW_NS + 1000 + 20);
        assert_eq!(w.percentiles().n, WINDOW_CAPACITY as u64 + 10 - 20);
    }

    #[test]
    fn the_interlock_word_is_relayed() {
        let mut r = Relay::new(1, 100_000, 0);
        assert!(!r.sample(1).is_latched());
        r.on_interlock(&InterlockV1 {
            latched: 1,
            reason: InterlockReason::PlantWatchdog.as_u32(),
            layer: InterlockLayer::Plant.as_u32(),
            fault_tick: 100,
            trip_tick: 109,
            reset_seq: 2,
            command: 1,
            ..InterlockV1::default()
        });
        let m = *r.sample(2);
        assert!(m.is_latched());
        assert_eq!(
            (
                m.interlock_reason,
                m.interlock_layer,
                m.interlock_fault_tick,
                m.interlock_trip_tick,
                m.interlock_reset_seq,
                m.interlock_command
            ),
            (1, 1, 100, 109, 2, 1)
        );
    }
}
