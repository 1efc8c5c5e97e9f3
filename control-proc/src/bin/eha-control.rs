//! `eha-control`: the controller process. Started by `eha run`, which writes its run configuration.
//!
//! Reads top to bottom: arguments, the controller (trimmed at the plant's trim, handed over bit for bit),
//! real-time setup, channels, start, loop, exit. The controller is released by the plant's sample (docs/DESIGN.md
//! section 2): the plant publishes y_k and notifies `sample-ready`; the controller, blocked on it (`ppoll`
//! with a CLOCK_MONOTONIC deadline), wakes, takes the newest sample, computes u_k and publishes it. In real
//! time it runs above the plant on the plant's CPU, so it preempts the plant at the notification. The cycle
//! (skips after its own stall, the silent plant, overruns past a period from the sample) is rt-core's
//! [`Follower`], tested on a logical clock; this file only connects it to the channels and the controller.
//!
//! Faults of the scenario's plan (`ProcessFaultPlan`) that the controller's end of a channel suffers are
//! executed here on their ticks. Real time: an `overrun_storm` tick is bounded busy work until a quarter
//! period past the plant's next release (the plant, below on the same CPU, is frozen meanwhile: the plant sees
//! the controller's overrun, never a host stall); a dropped command is computed and recorded but not sent; a
//! delayed one waits in a preallocated queue. Lockstep: the ticks the controller does not answer
//! ([`LogicalTick`]) are not waited for; every command computed is published and `command-ready` notified.
//!
//! The supervisor (real time only; lockstep has no wall-clock deadlines) is looked at every millisecond of
//! the controller's own time, and one [`WatchDecision`] is handled in one `match`.

use control_proc::side::{
    commands_payload, sensor_input_from_payload, ControlSide, LogicalTick, CONTROL_COLUMNS,
};
use control_proc::signals::CommandOutput;
use control_proc::{FaultCode, OperatingPoint};
use rt_core::contract::channels::{Channel, EventChannel, RunId};
use rt_core::contract::params::EhaParams;
use rt_core::contract::payloads::{
    command_flags, CommandsV2, InterlockReason, ProcessRole, ProcessState, SensorsV1,
    SupervisorCommand,
};
use rt_core::contract::run_config::{RunConfig, RunMode};
use rt_core::contract::scenario::Scenario;
use rt_core::exec::clock::{Clock, MonotonicClock};
use rt_core::exec::follower::{
    Arrival, Follower, FollowerConfig, Release, SampleSource, Step, Wake,
};
use rt_core::ipc::{
    EventListener, EventNotifier, IpcError, Publisher, Role, RunNode, TickSubscriber, TickWait,
    Woken,
};
use rt_core::process::{self, StatusOut, SupervisorWatch, WatchDecision};
use rt_core::shm_ring::RingWriter;

/// Status every 10th answered tick: 1 kHz at 10 kHz.
const STATUS_EVERY_TICKS: u64 = 10;
/// The supervisor is looked at every this many periods of the controller's own time.
const LOOK_EVERY_TICKS: u64 = 10;
/// Histograms resolve up to 10 s; longer values are clamped and counted.
const HIST_HIGHEST_NS: u64 = 10_000_000_000;
/// Real time: an injected overrun computes until this fraction of T past its budget (a period from the
/// sample's publication, which is past the plant's next release).
const OVERRUN_PAST_DIV: u64 = 4;
/// Commands held back by a `sample_delay` (at most 100 ticks of delay, one command a tick).
const DELAY_QUEUE: usize = 128;
const ROW_LEN: usize = 1 + CONTROL_COLUMNS.len();

/// Counts every allocation, per thread: the loop's count goes out in its status (`loop_allocs`).
#[global_allocator]
static ALLOC: latency::alloc::CountingAlloc = latency::alloc::CountingAlloc;

fn main() {
    process::exit("eha-control", run())
}

fn run() -> Result<(), String> {
    let parent_alive = process::install_stop_signals();
    let cfg = process::load_config("eha-control").map_err(|e| e.to_string())?;
    if !parent_alive {
        return Err("the supervisor is already gone".into());
    }
    let mut side = build_controller(&cfg)?;

    process::setup_thread(cfg.mode, &cfg.control, "eha-control");

    let e = |e: IpcError| e.to_string();
    let run_id = RunId::new(&cfg.run_id).map_err(|e| e.to_string())?;
    let node = RunNode::open(&run_id, Role::Control).map_err(e)?;
    let mut ports = Ports {
        feed: Feed {
            sensors: node.tick_subscriber(Channel::Sensors).map_err(e)?,
            // Released by the plant's sample: one listener, event id 0.
            ready: node.listener(EventChannel::SampleReady).map_err(e)?,
        },
        commands: node.publisher(Channel::Commands).map_err(e)?,
        // Lockstep only: the plant waits for the command on it.
        command_ready: match cfg.mode {
            RunMode::Lockstep => Some(node.notifier(EventChannel::CommandReady).map_err(e)?),
            RunMode::Realtime => None,
        },
        status: StatusOut::new(
            node.publisher(Channel::StatusControl).map_err(e)?,
            node.subscriber(Channel::Interlock).map_err(e)?,
            RingWriter::open(std::path::Path::new(&cfg.control_ring), ROW_LEN)
                .map_err(|e| e.to_string())?,
            ProcessRole::Control,
        ),
        withhold: {
            let mut w = cfg.withhold_command_ticks.clone();
            w.sort_unstable();
            w
        },
        delayed: Box::new([None; DELAY_QUEUE]),
    };

    ports.connect(cfg.start_timeout_ns).map_err(e)?;
    ports.status.publish(ProcessState::Ready, 0).map_err(e)?;
    let anchor = ports
        .status
        .wait_for_start(cfg.start_timeout_ns)
        .map_err(|e| e.to_string())?;
    let outcome = match cfg.mode {
        RunMode::Realtime => run_realtime(&cfg, &mut side, &mut ports, anchor),
        RunMode::Lockstep => run_lockstep(&cfg, &mut side, &mut ports).map(|()| End::Finished),
    };
    let last = ports.status.msg.tick;
    match outcome {
        // The Safe status (reason supervisor-lost) was the last word; nobody is left to read another.
        Ok(End::SupervisorLost) => {}
        Ok(End::Finished) => ports
            .status
            .publish(ProcessState::Exited, last)
            .map_err(e)?,
        Err(_) => ports.status.publish(ProcessState::Fault, last).map_err(e)?,
    }
    let Ports { status, .. } = ports;
    status.ring.close();
    outcome.map(|_| ())
}

/// How a run ended without an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum End {
    Finished,
    /// The supervisor was lost: the safe command and the Safe status were published.
    SupervisorLost,
}

/// The sensor queue and the notification that releases the controller: the follower's input.
struct Feed {
    sensors: TickSubscriber<SensorsV1>,
    ready: EventListener,
}

impl SampleSource for Feed {
    type Sample = SensorsV1;
    type Error = IpcError;
    fn arrival(y: &SensorsV1) -> Arrival {
        Arrival {
            tick: y.tick,
            release_ns: y.release_ns,
            publish_ns: y.publish_ns,
        }
    }
    fn take_newest(&mut self) -> Result<Option<SensorsV1>, IpcError> {
        self.sensors.take_newest()
    }
    fn wait_until(&mut self, deadline_ns: u64) -> Result<Wake, IpcError> {
        Ok(match self.ready.wait_until(deadline_ns)? {
            Woken::Notified => Wake::Notified,
            Woken::TimedOut => Wake::TimedOut,
            Woken::Interrupted => Wake::Interrupted,
        })
    }
}

struct Ports {
    feed: Feed,
    commands: Publisher<CommandsV2>,
    command_ready: Option<EventNotifier>,
    status: StatusOut,
    /// Ticks whose command is computed but not sent (injected misses), sorted.
    withhold: Vec<u64>,
    /// Commands held back by a `sample_delay`: (tick of the controller's processing at which each is
    /// sent, the command). Preallocated; the loop never allocates.
    delayed: Box<[Option<(u64, CommandsV2)>; DELAY_QUEUE]>,
}

impl Ports {
    /// Connects to every peer before Ready, so no connection (and no mapping of a peer's segment) happens
    /// in the loop.
    fn connect(&self, timeout_ns: u64) -> Result<(), IpcError> {
        self.commands.wait_for_subscribers(1, timeout_ns)?;
        self.feed
            .sensors
            .subscriber()
            .wait_for_publisher(timeout_ns)?;
        if let Some(n) = &self.command_ready {
            n.connect(timeout_ns)?;
        }
        self.status.connect(timeout_ns)
    }

    fn send(&mut self, msg: &CommandsV2) -> Result<(), String> {
        let commands = &mut self.commands;
        self.status
            .counted(|| commands.send(msg))
            .map(|_| ())
            .map_err(|e| e.to_string())?;
        if let Some(n) = &mut self.command_ready {
            n.notify().map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    /// Holds `msg` back until the controller processes tick `due`; a full queue sends its earliest first.
    fn delay(&mut self, due: u64, msg: CommandsV2) -> Result<(), String> {
        if !self.delayed.iter().any(Option::is_none) {
            let earliest = self
                .delayed
                .iter()
                .enumerate()
                .filter_map(|(i, e)| e.map(|(d, _)| (d, i)))
                .min();
            if let Some((_, i)) = earliest {
                if let Some((_, m)) = self.delayed[i].take() {
                    self.send(&m)?;
                }
            }
        }
        if let Some(slot) = self.delayed.iter_mut().find(|e| e.is_none()) {
            *slot = Some((due, msg));
        }
        Ok(())
    }

    /// Sends the held-back commands whose time has come (due at or before tick `k`), in tick order.
    fn send_due(&mut self, k: u64) -> Result<(), String> {
        loop {
            let next = self
                .delayed
                .iter()
                .enumerate()
                .filter_map(|(i, e)| e.filter(|(d, _)| *d <= k).map(|(_, m)| (m.tick, i)))
                .min();
            let Some((_, i)) = next else {
                return Ok(());
            };
            if let Some((_, mut m)) = self.delayed[i].take() {
                m.publish_ns = MonotonicClock.now_ns();
                self.send(&m)?;
            }
        }
    }

    /// The controller's own latch into the status (a reported silent plant or a lost supervisor stay).
    fn note_latch(&mut self, side: &ControlSide, silence_reported: bool) {
        let s = &mut self.status.msg;
        match side.trip() {
            Some((code, fault_tick, trip_tick)) => {
                s.fault_code = u32::from(code.code());
                s.fault_tick = fault_tick;
                s.trip_tick = trip_tick;
                s.safe_reason = InterlockReason::ControllerFault.as_u32();
            }
            None if s.safe_reason != InterlockReason::SupervisorLost.as_u32()
                && !silence_reported =>
            {
                s.fault_code = 0;
                s.fault_tick = 0;
                s.trip_tick = 0;
                s.safe_reason = 0;
            }
            None => {}
        }
    }

    /// The plant has been silent for the stale-sample limit of the controller's own time: reported at once
    /// (status: stale sample, latched in the status until a reset), so the supervisor latches. The
    /// controller's own state is left as the records will show it (no command is sent for ticks it did not
    /// answer), so replay stays exact.
    fn report_silent_plant(&mut self, fault_tick: u64, trip_tick: u64) -> Result<(), String> {
        let s = &mut self.status.msg;
        if s.safe_reason != 0 {
            return Ok(());
        }
        s.fault_code = u32::from(FaultCode::StaleSample.code());
        s.fault_tick = fault_tick;
        s.trip_tick = trip_tick;
        s.safe_reason = InterlockReason::ControllerFault.as_u32();
        self.status
            .publish(ProcessState::Safe, trip_tick)
            .map_err(|e| e.to_string())
    }

    /// The state to report: Safe while the controller's own latch holds.
    fn state(side: &ControlSide) -> ProcessState {
        if side.trip().is_some() {
            ProcessState::Safe
        } else {
            ProcessState::Running
        }
    }

    fn supervisor_says_stop(&mut self) -> bool {
        matches!(self.status.word(), Some(w) if w.command == SupervisorCommand::Stop.as_u32())
    }
}

fn build_controller(cfg: &RunConfig) -> Result<ControlSide, String> {
    let params = EhaParams::from_toml(
        &process::read_file(&cfg.controller_params_file).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("{}: {e}", cfg.controller_params_file))?;
    let scenario = Scenario::from_resolved_toml(
        &process::read_file(&cfg.scenario_file).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("{}: {e}", cfg.scenario_file))?;
    let t = cfg
        .trim
        .values()
        .ok_or_else(|| "run configuration: malformed trim".to_string())?;
    let op = OperatingPoint {
        x_jack_m: t[0],
        elevator_angle_rad: t[1],
        isq_a: t[2],
        omega_motor_rad_s: t[3],
        p1_pa: t[4],
        p2_pa: t[5],
    };
    ControlSide::new(
        &params,
        &scenario,
        cfg.period_ns,
        cfg.outer_loop_divider,
        &op,
    )
    .map_err(|e| e.to_string())
}

/// The command flags of u.
fn flags_of(side: &ControlSide, u: &CommandOutput, skipped_before: bool) -> u32 {
    let mut f = 0;
    if skipped_before {
        f |= command_flags::SKIPPED_BEFORE;
    }
    if u.fault != FaultCode::None || !u.drive_enable {
        f |= command_flags::SAFE_STATE;
    }
    if side.interlock_latched() {
        f |= command_flags::INTERLOCK_LATCHED;
    }
    f
}

/// Computes u_k from y_k and writes the record; returns the command as it travels (not sent yet).
#[inline]
fn compute(
    side: &mut ControlSide,
    ports: &mut Ports,
    y: &SensorsV1,
    skipped_before: bool,
    start_ns: u64,
    row: &mut [f64; ROW_LEN],
) -> CommandsV2 {
    let k = y.tick;
    let input = sensor_input_from_payload(y, side.atmospheric_pa());
    let u = side.step(k, &input);
    let flags = flags_of(side, &u, skipped_before);
    row[0] = k as f64;
    side.record(k, &input, &u, &mut row[1..]);
    ports.status.ring.push(row);
    let mut msg = commands_payload(&u, MonotonicClock.now_ns(), flags);
    msg.compute_start_ns = start_ns;
    msg
}

/// Sends u_k unless withheld (an injected miss of the run configuration).
#[inline]
fn publish(ports: &mut Ports, msg: &CommandsV2) -> Result<(), String> {
    if ports.withhold.binary_search(&msg.tick).is_err() {
        ports.send(msg)?;
    }
    Ok(())
}

/// The safe command tagged `k` (drive off, mode valve to damping).
fn send_safe(side: &ControlSide, ports: &mut Ports, k: u64) -> Result<(), String> {
    let u = side.safe_command(k);
    let mut flags = command_flags::SAFE_STATE;
    if side.interlock_latched() {
        flags |= command_flags::INTERLOCK_LATCHED;
    }
    let now = MonotonicClock.now_ns();
    let mut msg = commands_payload(&u, now, flags);
    msg.compute_start_ns = now;
    ports.send(&msg)
}

/// What a look at the supervisor asks, done at tick `k` (the next tick to compute): Some to end the loop.
fn act_on(
    d: WatchDecision,
    side: &mut ControlSide,
    ports: &mut Ports,
    follower: &mut Follower<MonotonicClock>,
    watch: &SupervisorWatch,
    k: u64,
) -> Result<Option<End>, String> {
    let reset = |side: &mut ControlSide, ports: &mut Ports, f: &mut Follower<MonotonicClock>| {
        side.reset(k);
        side.set_interlock(k, false);
        f.clear_silence();
        ports.status.msg.reset_seq_seen = watch.reset_seq() as u32;
    };
    match d {
        WatchDecision::CarryOn => {}
        WatchDecision::Latch => side.set_interlock(k, true),
        WatchDecision::Reset => reset(side, ports, follower),
        WatchDecision::ResetThenLatch => {
            reset(side, ports, follower);
            side.set_interlock(k, true);
        }
        WatchDecision::Stop => {
            send_safe(side, ports, k)?;
            return Err(format!("stopped at tick {k}"));
        }
        WatchDecision::SupervisorLost => {
            send_safe(side, ports, k)?;
            ports.status.msg.safe_reason = InterlockReason::SupervisorLost.as_u32();
            ports
                .status
                .publish(ProcessState::Safe, k)
                .map_err(|e| e.to_string())?;
            eprintln!(
                "eha-control: the supervisor was lost: safe command published at tick {k}, exiting"
            );
            return Ok(Some(End::SupervisorLost));
        }
    }
    Ok(None)
}

fn run_lockstep(cfg: &RunConfig, side: &mut ControlSide, ports: &mut Ports) -> Result<(), String> {
    let mut row = [0.0; ROW_LEN];
    for k in 0..cfg.ticks {
        if process::stop_requested()
            || (k % STATUS_EVERY_TICKS == 0 && ports.supervisor_says_stop())
        {
            return Err(format!("stopped at tick {k}"));
        }
        match side.logical_tick(k) {
            // Killed or hung (the twin): nothing runs, nothing is counted or recorded.
            LogicalTick::Frozen => {}
            // y_k never comes: not waited for; the tick counts towards the stale-sample trip.
            LogicalTick::Skip => {
                side.skip(k);
            }
            LogicalTick::Answer => {
                let y = wait_sample(cfg, ports, k)?;
                let msg = compute(side, ports, &y, false, MonotonicClock.now_ns(), &mut row);
                publish(ports, &msg)?;
            }
        }
        if k % STATUS_EVERY_TICKS == 0 {
            ports.note_latch(side, false);
            ports
                .status
                .publish(Ports::state(side), k)
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

/// Lockstep: y_k, waited for by a spin then on `sample-ready`, for at most the lockstep timeout.
fn wait_sample(cfg: &RunConfig, ports: &mut Ports, k: u64) -> Result<SensorsV1, String> {
    let feed = &mut ports.feed;
    loop {
        match feed
            .sensors
            .wait_tick_notified(
                k,
                &mut feed.ready,
                rt_core::ipc::LOCKSTEP_SPIN_NS,
                cfg.lockstep_timeout_ns,
            )
            .map_err(|e| e.to_string())?
        {
            TickWait::Found(y) => return Ok(y),
            TickWait::Interrupted if !process::stop_requested() => {}
            TickWait::Interrupted => return Err(format!("stopped at tick {k}")),
            TickWait::TimedOut => {
                return Err(format!(
                    "lockstep: sample y_{k} did not arrive within {} ms",
                    cfg.lockstep_timeout_ns / 1_000_000
                ))
            }
        }
    }
}

fn run_realtime(
    cfg: &RunConfig,
    side: &mut ControlSide,
    ports: &mut Ports,
    _anchor: u64,
) -> Result<End, String> {
    let period = cfg.period_ns;
    let mut follower = Follower::new(
        MonotonicClock,
        FollowerConfig {
            period_ns: period,
            stale_ticks: side.policy().stale_sample_ticks_at(period),
            look_every_ns: LOOK_EVERY_TICKS * period,
            end_tick: cfg.ticks,
            // A plant silent this long is gone; the supervisor will have latched long before.
            give_up_ns: cfg.realtime_sample_wait_ns,
        },
        HIST_HIGHEST_NS,
    );
    let deadline_ns = u64::from(side.policy().supervisor_deadline_ms) * 1_000_000;
    let mut watch =
        SupervisorWatch::new(deadline_ns, MonotonicClock.now_ns(), process::parent_pid());
    let mut row = [0.0; ROW_LEN];
    let mut next_status = 0u64;
    let mut end = End::Finished;
    let start_wall = std::time::SystemTime::now();
    let start_mono = MonotonicClock.now_ns();
    ports.status.start_loop();
    loop {
        let step = follower.next(&mut ports.feed).map_err(|e| e.to_string())?;
        match step {
            Step::Answer(r) => {
                answer(side, ports, &r, period, &mut row)?;
                follower.finish();
                let k = r.arrival.tick;
                if k >= next_status {
                    // At 1 kHz on the ticks answered (the index jumps over skipped ones).
                    next_status = k + STATUS_EVERY_TICKS;
                    publish_counters(ports, side, &follower, k, r.lateness_ns())?;
                }
            }
            Step::Look | Step::Interrupted => {
                let d = watch.look(
                    ports.status.word(),
                    MonotonicClock.now_ns(),
                    follower.own_late_until_ns(),
                );
                let k = follower.next_tick();
                if let Some(e) = act_on(d, side, ports, &mut follower, &watch, k)? {
                    end = e;
                    break;
                }
            }
            Step::Silent {
                fault_tick,
                trip_tick,
            } => ports.report_silent_plant(fault_tick, trip_tick)?,
            Step::End => break,
            Step::GaveUp => {
                return Err(format!(
                    "no sample from the plant for {} ms",
                    cfg.realtime_sample_wait_ns / 1_000_000
                ))
            }
        }
    }
    let c = *follower.counters();
    let s = &mut ports.status.msg;
    // Every tick of the run is answered or skipped.
    s.skips = cfg.ticks.saturating_sub(c.answered);
    s.overruns = c.overruns;
    s.miss_run = c.miss_run;
    s.stalls = c.own_stalls;
    s.wake_latency_ns_max = follower.wake_hist().summary().max_ns;
    s.exec_ns_max = follower.exec_hist().summary().max_ns;
    let length =
        std::time::Duration::from_nanos(MonotonicClock.now_ns().saturating_sub(start_mono));
    ports
        .status
        .write_alloc_counts(&cfg.run_dir, "control")
        .map_err(|e| e.to_string())?;
    process::write_loop_histograms(
        &cfg.run_dir,
        "control",
        start_wall,
        length,
        &[
            ("wake", follower.wake_hist()),
            ("exec", follower.exec_hist()),
            ("sample_age", follower.age_hist()),
        ],
    )
    .map_err(|e| e.to_string())?;
    Ok(end)
}

/// Answers one sample: the skipped ticks before it, the held-back commands due, u_k computed and published
/// as the scenario's channel faults say.
fn answer(
    side: &mut ControlSide,
    ports: &mut Ports,
    r: &Release<SensorsV1>,
    period_ns: u64,
    row: &mut [f64; ROW_LEN],
) -> Result<(), String> {
    let y = &r.sample;
    let k = y.tick;
    for j in r.skipped_from..k {
        side.skip(j);
    }
    ports.send_due(k)?;
    let mut msg = compute(side, ports, y, r.skipped() > 0, r.start_ns, row);
    let plan = side.plan();
    if plan.command_dropped(k) {
        // Computed and recorded, never sent.
        return Ok(());
    }
    let delay = plan.command_delay(k);
    if delay > 0 {
        return ports.delay(k + delay, msg);
    }
    if plan.overrun_at(k) {
        // A real overrun: bounded busy work past the plant's next release. The plant, below on this CPU, is
        // frozen meanwhile and sees the controller computing when it should have woken.
        let until = y.publish_ns.max(y.release_ns) + period_ns + period_ns / OVERRUN_PAST_DIV;
        while MonotonicClock.now_ns() < until {
            std::hint::spin_loop();
        }
        msg.publish_ns = MonotonicClock.now_ns();
    }
    publish(ports, &msg)
}

/// The status at 1 kHz: the follower's counters and the controller's latch.
fn publish_counters(
    ports: &mut Ports,
    side: &ControlSide,
    follower: &Follower<MonotonicClock>,
    k: u64,
    lateness_ns: u64,
) -> Result<(), String> {
    let c = follower.counters();
    let s = &mut ports.status.msg;
    s.skips = c.skips;
    s.overruns = c.overruns;
    s.miss_run = c.miss_run;
    s.stalls = c.own_stalls;
    s.wake_latency_ns_max = s.wake_latency_ns_max.max(lateness_ns);
    s.wake_latency_ns_last = lateness_ns;
    s.follow_latency_ns_last = lateness_ns;
    ports.note_latch(side, follower.silence_reported());
    ports
        .status
        .publish(Ports::state(side), k)
        .map_err(|e| e.to_string())
}
