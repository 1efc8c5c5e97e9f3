//! `eha-control`: the controller process. Started by `eha run`, which writes its run configuration.
//!
//! Reads top to bottom: arguments, the controller (trimmed at the plant's trim, handed over bit for bit),
//! real-time setup, channels, start, loop, drain and exit. Each tick k it answers y_k with u_k. In real time
//! it releases at the plant's release of the newest sample + T + phase (so it follows the plant's
//! re-anchors); a sample not there yet is waited for in short sleeps for at most one period, then the tick
//! is skipped; after a stall of its own it skips to the newest sample. Lockstep waits for each sample with a
//! bounded timeout.
//!
//! Faults of the scenario's plan (`ProcessFaultPlan`) that the controller's end of a channel suffers are
//! executed here on their ticks. Real time: an overrun sleeps past the plant's release of the next tick
//! before publishing (a real deadline miss, never a busy loop), a dropped command is computed and recorded
//! but not sent, a delayed one waits in a preallocated queue. Lockstep: the ticks the controller does not
//! answer ([`LogicalTick`]) are not waited for; every command computed is published (the plant applies
//! the arrival twin itself).
//!
//! The interlock (real time only; lockstep has no wall-clock deadlines): every 10 ticks the supervisor's
//! word is read; a newly latched interlock puts the controller in standby, a reset (`reset_seq` moved)
//! resets it; a supervisor heartbeat that has not moved for `supervisor_deadline_ms` (measured from the
//! end of the controller's own last late wake-up, so a stall that froze everyone does not count), or the
//! death signal (SIGTERM with a new parent), makes it publish the safe command and the Safe status with
//! reason `supervisor-lost`, and exit with code 0.

use control_proc::side::{
    commands_payload, sensor_input_from_payload, ControlSide, LogicalTick, CONTROL_COLUMNS,
};
use control_proc::signals::CommandOutput;
use control_proc::{FaultCode, OperatingPoint};
use latency::LatencyHist;
use rt_core::contract::channels::{Channel, RunId};
use rt_core::contract::params::EhaParams;
use rt_core::contract::payloads::{
    command_flags, CommandsV1, InterlockReason, InterlockV1, ProcessRole, ProcessState, SensorsV1,
    StatusV2, SupervisorCommand,
};
use rt_core::contract::run_config::{RunConfig, RunMode};
use rt_core::contract::scenario::Scenario;
use rt_core::exec::clock::{Clock, MonotonicClock};
use rt_core::exec::executor::{ExecConfig, Executor};
use rt_core::exec::schedule::StallPolicy;
use rt_core::ipc::{Publisher, Role, RunNode, Subscriber, TickSubscriber, WaitPolicy};
use rt_core::process::{self, SupervisorWatch};
use rt_core::shm_ring::RingWriter;

const STATUS_EVERY_TICKS: u64 = 10;
/// Histograms resolve up to 10 s; longer values are clamped and counted.
const HIST_HIGHEST_NS: u64 = 10_000_000_000;
const LOCKSTEP_SPIN_NS: u64 = 50_000;
const LOCKSTEP_SLEEP_STEP_NS: u64 = 10_000;
/// Real time: a late sample is polled in sleeps of this length (never a spin at SCHED_FIFO).
const LATE_SAMPLE_SLEEP_NS: u64 = 10_000;
/// Real time: after the first period, a sample still missing is polled in steps of this fraction of T.
const MISSING_SAMPLE_STEP_DIV: u64 = 4;
/// Real time: a wait of one period that took more than this many periods was the controller's own stall.
const OWN_STALL_PERIODS: u64 = 2;
/// Real time: an injected overrun publishes this fraction of T after the next release (plant's or own).
const OVERRUN_PAST_DIV: u64 = 4;
/// Commands held back by a `sample_delay` (at most 100 ticks of delay, one command a tick).
const DELAY_QUEUE: usize = 128;
const ROW_LEN: usize = 1 + CONTROL_COLUMNS.len();

/// Counts every allocation, per thread: the loop's count goes out in its status (`loop_allocs`).
#[global_allocator]
static ALLOC: latency::alloc::CountingAlloc = latency::alloc::CountingAlloc;

fn main() {
    let code = match run() {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("eha-control: error: {e}");
            3
        }
    };
    std::process::exit(code);
}

fn run() -> Result<(), String> {
    let parent_alive = process::install_stop_signals();
    let cfg = process::load_config("eha-control")?;
    if !parent_alive {
        return Err("the supervisor is already gone".into());
    }
    let mut side = build_controller(&cfg)?;

    process::setup_thread(cfg.mode, &cfg.control, "eha-control");

    let run_id = RunId::new(&cfg.run_id).map_err(|e| e.to_string())?;
    let node = RunNode::open(&run_id, Role::Control).map_err(|e| e.to_string())?;
    let mut ports = Ports {
        sensors: node
            .tick_subscriber::<SensorsV1>(Channel::Sensors)
            .map_err(|e| e.to_string())?,
        commands: node
            .publisher::<CommandsV1>(Channel::Commands)
            .map_err(|e| e.to_string())?,
        status: node
            .publisher::<StatusV2>(Channel::StatusControl)
            .map_err(|e| e.to_string())?,
        interlock: node
            .subscriber::<InterlockV1>(Channel::Interlock)
            .map_err(|e| e.to_string())?,
        ring: RingWriter::open(std::path::Path::new(&cfg.control_ring), ROW_LEN)
            .map_err(|e| e.to_string())?,
        status_msg: StatusV2 {
            process_id: std::process::id(),
            role: ProcessRole::Control.as_u32(),
            ..StatusV2::default()
        },
        withhold: {
            let mut w = cfg.withhold_command_ticks.clone();
            w.sort_unstable();
            w
        },
        word: None,
        delayed: Box::new([None; DELAY_QUEUE]),
        silent_reported: false,
        allocs0: 0,
        ipc_allocs: 0,
        ipc_sends: 0,
        loop_ended: false,
    };

    connect_peers(&ports, cfg.start_timeout_ns)?;
    ports.publish_status(ProcessState::Ready, 0)?;
    let anchor = process::wait_for_start(&mut ports.interlock, cfg.start_timeout_ns)?;
    let outcome = match cfg.mode {
        RunMode::Realtime => run_realtime(&cfg, &mut side, &mut ports, anchor),
        RunMode::Lockstep => run_lockstep(&cfg, &mut side, &mut ports).map(|()| End::Finished),
    };
    let last = ports.status_msg.tick;
    match outcome {
        // The Safe status (reason supervisor-lost) was the last word; nobody is left to read another.
        Ok(End::SupervisorLost) => {}
        Ok(End::Finished) => ports.publish_status(ProcessState::Exited, last)?,
        Err(_) => ports.publish_status(ProcessState::Fault, last)?,
    }
    ports.ring.close();
    outcome.map(|_| ())
}

/// How a run ended without an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum End {
    Finished,
    /// The supervisor was lost: the safe command and the Safe status were published.
    SupervisorLost,
}

struct Ports {
    sensors: TickSubscriber<SensorsV1>,
    commands: Publisher<CommandsV1>,
    status: Publisher<StatusV2>,
    interlock: Subscriber<InterlockV1>,
    ring: RingWriter,
    status_msg: StatusV2,
    /// Ticks whose command is computed but not sent (injected misses), sorted.
    withhold: Vec<u64>,
    /// The newest word of the supervisor.
    word: Option<InterlockV1>,
    /// Commands held back by a `sample_delay`: (tick of the controller's processing at which each is
    /// sent, the command). Preallocated; the loop never allocates.
    delayed: Box<[Option<(u64, CommandsV1)>; DELAY_QUEUE]>,
    /// The plant's silence was reported as a stale sample (held in the status; cleared by a reset).
    silent_reported: bool,
    /// The loop thread's allocation count when the loop started.
    allocs0: u64,
    /// Allocations made inside iceoryx2 sends (counted apart from project code), and the sends.
    ipc_allocs: u64,
    ipc_sends: u64,
    /// The loop has ended: `loop_allocs` keeps its count at the loop's end (the exit path allocates).
    loop_ended: bool,
}

impl Ports {
    fn publish_status(&mut self, state: ProcessState, tick: u64) -> Result<(), String> {
        let s = &mut self.status_msg;
        s.heartbeat += 1;
        s.tick = tick;
        s.state = state.as_u32();
        s.records_written = self.ring.written();
        s.records_dropped = self.ring.dropped();
        s.publish_ns = MonotonicClock.now_ns();
        if !self.loop_ended {
            s.loop_allocs = latency::alloc::thread_allocs()
                .saturating_sub(self.allocs0)
                .saturating_sub(self.ipc_allocs);
        }
        let (r, n) = latency::alloc::count_thread_allocs(|| self.status.send(s));
        self.ipc_allocs += n;
        self.ipc_sends += 1;
        r.map(|_| ()).map_err(|e| e.to_string())
    }

    fn refresh_word(&mut self) -> Option<&InterlockV1> {
        if let Ok(Some(w)) = self.interlock.latest() {
            self.word = Some(w);
        }
        self.word.as_ref()
    }

    fn supervisor_says_stop(&mut self) -> bool {
        matches!(self.refresh_word(), Some(m) if m.command == SupervisorCommand::Stop.as_u32())
    }

    fn send(&mut self, msg: &CommandsV1) -> Result<(), String> {
        let (r, n) = latency::alloc::count_thread_allocs(|| self.commands.send(msg));
        self.ipc_allocs += n;
        self.ipc_sends += 1;
        r.map(|_| ()).map_err(|e| e.to_string())
    }

    /// Holds `msg` back until the controller processes tick `due`; a full queue sends its earliest first.
    fn delay(&mut self, due: u64, msg: CommandsV1) -> Result<(), String> {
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

    /// The controller's own latch into the status.
    fn note_latch(&mut self, side: &ControlSide) {
        let s = &mut self.status_msg;
        match side.trip() {
            Some((code, fault_tick, trip_tick)) => {
                s.fault_code = u32::from(code.code());
                s.fault_tick = fault_tick;
                s.trip_tick = trip_tick;
                s.safe_reason = InterlockReason::ControllerFault.as_u32();
            }
            None if s.safe_reason != InterlockReason::SupervisorLost.as_u32()
                && !self.silent_reported =>
            {
                s.fault_code = 0;
                s.fault_tick = 0;
                s.trip_tick = 0;
                s.safe_reason = 0;
            }
            None => {}
        }
    }

    /// The plant has been silent for the stale-sample threshold of the controller's own time: reported at
    /// once (status: stale sample, latched in the status until a reset), so the supervisor latches. The
    /// controller's own state is left as the records will show it (no command is sent for ticks it did not
    /// answer), so replay stays exact.
    fn report_silent_plant(&mut self, fault_tick: u64, trip_tick: u64) -> Result<(), String> {
        let s = &mut self.status_msg;
        s.fault_code = u32::from(FaultCode::StaleSample.code());
        s.fault_tick = fault_tick;
        s.trip_tick = trip_tick;
        s.safe_reason = InterlockReason::ControllerFault.as_u32();
        self.silent_reported = true;
        self.publish_status(ProcessState::Safe, trip_tick)
    }

    /// The state to report: Safe while the controller's own latch holds.
    fn state(&self, side: &ControlSide) -> ProcessState {
        if side.trip().is_some() {
            ProcessState::Safe
        } else {
            ProcessState::Running
        }
    }
}

/// Connects to every peer before Ready, so no connection (and no mapping of a peer's segment) happens in
/// the loop.
fn connect_peers(ports: &Ports, timeout_ns: u64) -> Result<(), String> {
    ports
        .commands
        .wait_for_subscribers(1, timeout_ns)
        .map_err(|e| e.to_string())?;
    ports
        .status
        .wait_for_subscribers(1, timeout_ns)
        .map_err(|e| e.to_string())?;
    ports
        .sensors
        .subscriber()
        .wait_for_publisher(timeout_ns)
        .map_err(|e| e.to_string())?;
    ports
        .interlock
        .wait_for_publisher(timeout_ns)
        .map_err(|e| e.to_string())
}

fn build_controller(cfg: &RunConfig) -> Result<ControlSide, String> {
    let params = EhaParams::from_toml(&process::read_file(&cfg.controller_params_file)?)
        .map_err(|e| format!("{}: {e}", cfg.controller_params_file))?;
    let scenario = Scenario::from_resolved_toml(&process::read_file(&cfg.scenario_file)?)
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
    row: &mut [f64; ROW_LEN],
) -> CommandsV1 {
    let k = y.tick;
    let input = sensor_input_from_payload(y, side.atmospheric_pa());
    let u = side.step(k, &input);
    let flags = flags_of(side, &u, skipped_before);
    row[0] = k as f64;
    side.record(k, &input, &u, &mut row[1..]);
    ports.ring.push(row);
    commands_payload(&u, MonotonicClock.now_ns(), flags)
}

/// Sends u_k unless withheld (an injected miss of the run configuration).
#[inline]
fn publish(ports: &mut Ports, msg: &CommandsV1) -> Result<(), String> {
    if ports.withhold.binary_search(&msg.tick).is_err() {
        ports.send(msg)?;
    }
    Ok(())
}

/// Counts ticks `*next..until` as skipped, in order.
#[inline]
fn skips_upto(side: &mut ControlSide, next: &mut u64, until: u64) {
    while *next < until {
        side.skip(*next);
        *next += 1;
    }
}

/// The safe command tagged `k` (drive off, mode valve to damping).
fn send_safe(side: &ControlSide, ports: &mut Ports, k: u64) -> Result<(), String> {
    let u = side.safe_command(k);
    let mut flags = command_flags::SAFE_STATE;
    if side.interlock_latched() {
        flags |= command_flags::INTERLOCK_LATCHED;
    }
    ports.send(&commands_payload(&u, MonotonicClock.now_ns(), flags))
}

/// The supervisor is lost at tick `k`: the safe command, then the Safe status with its reason.
fn supervisor_lost(side: &ControlSide, ports: &mut Ports, k: u64) -> Result<End, String> {
    send_safe(side, ports, k)?;
    ports.status_msg.safe_reason = InterlockReason::SupervisorLost.as_u32();
    ports.publish_status(ProcessState::Safe, k)?;
    eprintln!("eha-control: the supervisor was lost: safe command published at tick {k}, exiting");
    Ok(End::SupervisorLost)
}

/// What a look at the supervisor decided.
enum Look {
    Carry,
    Stop,
    Lost,
}

/// What a look at the supervisor asks for at tick `k`: carry on (None), the end of the loop with the
/// supervisor lost (Some), or a stop (the safe command sent, then the error that ends the run).
fn act_on(
    look: Look,
    side: &ControlSide,
    ports: &mut Ports,
    k: u64,
) -> Result<Option<End>, String> {
    match look {
        Look::Carry => Ok(None),
        Look::Stop => {
            send_safe(side, ports, k)?;
            Err(format!("stopped at tick {k}"))
        }
        Look::Lost => supervisor_lost(side, ports, k).map(Some),
    }
}

/// Real time: the supervisor's word at tick `k` (stop, latch, reset, heartbeat deadline), and the death
/// signal.
fn look_at_supervisor(
    side: &mut ControlSide,
    ports: &mut Ports,
    watch: &mut SupervisorWatch,
    parent: u32,
    k: u64,
    own_late_until_ns: u64,
) -> Look {
    if process::stop_requested() {
        // The death signal comes with a new parent; any other SIGTERM/SIGINT is a stop.
        return if process::parent_died() || process::parent_pid() != parent {
            Look::Lost
        } else {
            Look::Stop
        };
    }
    let w = ports.refresh_word().copied();
    let ev = watch.observe(w.as_ref(), MonotonicClock.now_ns(), own_late_until_ns);
    if ev.stop {
        return Look::Stop;
    }
    if ev.reset {
        side.reset(k);
        side.set_interlock(k, false);
        ports.silent_reported = false;
        ports.status_msg.reset_seq_seen = watch.reset_seq() as u32;
    }
    if ev.latched {
        side.set_interlock(k, true);
    }
    if ev.lost {
        Look::Lost
    } else {
        Look::Carry
    }
}

fn run_lockstep(cfg: &RunConfig, side: &mut ControlSide, ports: &mut Ports) -> Result<(), String> {
    let policy = WaitPolicy::spin_then_sleep(
        LOCKSTEP_SPIN_NS,
        LOCKSTEP_SLEEP_STEP_NS,
        cfg.lockstep_timeout_ns,
    );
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
                let (lookup, _) = ports
                    .sensors
                    .wait_tick(k, &policy)
                    .map_err(|e| e.to_string())?;
                let y = lookup.found.ok_or_else(|| {
                    format!(
                        "lockstep: sample y_{k} did not arrive within {} ms",
                        cfg.lockstep_timeout_ns / 1_000_000
                    )
                })?;
                let msg = compute(side, ports, &y, false, &mut row);
                publish(ports, &msg)?;
            }
        }
        if k % STATUS_EVERY_TICKS == 0 {
            ports.note_latch(side);
            ports.publish_status(ports.state(side), k)?;
        }
    }
    Ok(())
}

fn run_realtime(
    cfg: &RunConfig,
    side: &mut ControlSide,
    ports: &mut Ports,
    anchor: u64,
) -> Result<End, String> {
    let period = cfg.period_ns;
    let exec_cfg = ExecConfig::new(period)
        .with_phase_ns(cfg.controller_phase_ns)
        .with_policy(StallPolicy::SkipToLatest);
    let mut exec = Executor::new(MonotonicClock, exec_cfg).map_err(|e| e.to_string())?;
    exec.start(anchor, 0, Some(cfg.ticks));
    // A late sample: short sleeps for at most one period (DESIGN.md section 2), then the tick is skipped.
    let late_wait = WaitPolicy::sleeping(LATE_SAMPLE_SLEEP_NS, period);
    // Then the next samples are waited for a period at a time (each period without one is a skip), for as
    // long as the plant may stall (its own re-anchor covers it).
    let missing_wait = WaitPolicy::sleeping(period / MISSING_SAMPLE_STEP_DIV, period);
    let mut row = [0.0; ROW_LEN];
    let mut wake_max = 0u64;
    let mut answered = 0u64;
    let mut miss_run = 0u64;
    // Preallocated: recording allocates nothing.
    let mut age = LatencyHist::new(HIST_HIGHEST_NS);
    let start_wall = std::time::SystemTime::now();
    let start_mono = MonotonicClock.now_ns();
    let parent = process::parent_pid();
    let deadline_ns = u64::from(side.policy().supervisor_deadline_ms) * 1_000_000;
    let mut watch = SupervisorWatch::new(deadline_ns, start_mono);
    // End of the controller's own newest late wake-up (a stall that froze everyone).
    let mut late_until = 0u64;
    let mut next_look = 0u64;
    let mut next_status = 0u64;
    let mut end = End::Finished;
    // The first tick neither answered nor counted as skipped.
    let mut next_unanswered = 0u64;
    ports.allocs0 = latency::alloc::thread_allocs();
    ports.ipc_allocs = 0;
    ports.ipc_sends = 0;
    'ticks: while let Some(tick) = exec.next_tick() {
        let k = tick.index;
        wake_max = wake_max.max(tick.wake_latency_ns);
        if tick.wake_latency_ns >= period {
            late_until = MonotonicClock.now_ns();
        }
        // Commands held back whose time has come go first.
        ports.send_due(k)?;
        if k >= next_look || process::stop_requested() {
            next_look = k + STATUS_EVERY_TICKS;
            let look = look_at_supervisor(side, ports, &mut watch, parent, k, late_until);
            if let Some(e) = act_on(look, side, ports, k)? {
                end = e;
                break 'ticks;
            }
        }
        let mut skipped_before = tick.skipped_before > 0;
        let mut sample = newest_from(ports, k, None)?;
        // y_k late: wait for it at most one period (DESIGN.md section 2); then k is skipped and the next
        // sample, y_{k+1} or newer, is waited for a period at a time. The plant's ticks do not advance with
        // the wall clock (a stalled plant re-anchors and resumes with the next tick), so no tick is given
        // up here: skips are the ticks the answer jumps over (counted below, as the records show them).
        // A plant silent for `stale_sample_ticks` periods of the controller's own time (its own stalls
        // discounted) is reported as a stale sample at once: status, so the supervisor latches.
        let mut want = k;
        let mut silent_periods = 0u32;
        let mut waited_ns = 0u64;
        while sample.is_none() {
            let policy = if want == k { &late_wait } else { &missing_wait };
            let t0 = MonotonicClock.now_ns();
            sample = newest_from(ports, want, Some(policy))?;
            let t1 = MonotonicClock.now_ns();
            if sample.is_some() {
                break;
            }
            skipped_before = true;
            want = k + 1;
            if t1.saturating_sub(t0) > OWN_STALL_PERIODS * period {
                // The controller itself was stalled in that wait: that time is not the plant's silence.
                late_until = t1;
            } else {
                silent_periods += 1;
            }
            waited_ns += t1.saturating_sub(t0);
            if silent_periods == side.policy().stale_sample_ticks
                && ports.status_msg.safe_reason == 0
            {
                ports.report_silent_plant(next_unanswered, k + u64::from(silent_periods))?;
            }
            if k + 1 >= cfg.ticks || waited_ns >= cfg.lockstep_timeout_ns {
                break;
            }
            if silent_periods.is_multiple_of(STATUS_EVERY_TICKS as u32) {
                let look = look_at_supervisor(side, ports, &mut watch, parent, k, late_until);
                if let Some(e) = act_on(look, side, ports, k)? {
                    end = e;
                    break 'ticks;
                }
            }
        }
        if let Some(y) = sample {
            if y.tick > k {
                skipped_before = true;
            }
            skips_upto(side, &mut next_unanswered, y.tick);
            next_unanswered = y.tick + 1;
            exec.skip_to(y.tick + 1);
            // How old the sample is when used.
            age.record(MonotonicClock.now_ns().saturating_sub(y.publish_ns));
            let mut msg = compute(side, ports, &y, skipped_before, &mut row);
            answered += 1;
            // Follow the plant: tick y.tick + 1 releases at y's release + T + phase.
            if y.release_ns > 0 {
                exec.set_anchor(y.release_ns.saturating_sub(y.tick * period));
            }
            let jy = y.tick;
            let plan = side.plan();
            if plan.command_dropped(jy) {
                // Computed and recorded, never sent.
            } else if plan.command_delay(jy) > 0 {
                ports.delay(jy + plan.command_delay(jy), msg)?;
            } else {
                if plan.overrun_at(jy) {
                    // A real deadline miss: sleep past both the plant's release of tick j+1 and the
                    // controller's own next release, then publish.
                    let plant_next = y.release_ns.saturating_add(period);
                    let own_next = exec.timeline().release_ns(tick.index + 1);
                    let until = plant_next.max(own_next) + period / OVERRUN_PAST_DIV;
                    MonotonicClock.sleep_until_ns(until);
                    msg.publish_ns = MonotonicClock.now_ns();
                }
                publish(ports, &msg)?;
            }
        }
        if k >= next_status {
            // At 1 kHz on the ticks run (the index jumps over skipped ones).
            next_status = k + STATUS_EVERY_TICKS;
            let c = exec.counters();
            let s = &mut ports.status_msg;
            // Every tick before the next one is answered or skipped.
            s.skips = exec.next_index().saturating_sub(answered);
            s.overruns = c.overruns;
            s.stalls = c.stalls;
            s.stall_ns_total = c.stall_ns_total;
            s.wake_latency_ns_max = wake_max;
            s.wake_latency_ns_last = tick.wake_latency_ns;
            s.miss_run = miss_run;
            ports.note_latch(side);
            ports.publish_status(ports.state(side), k)?;
        }
        let overruns = exec.counters().overruns;
        exec.finish(&tick);
        miss_run = if exec.counters().overruns > overruns {
            miss_run + 1
        } else {
            0
        };
    }
    let c = *exec.counters();
    let s = &mut ports.status_msg;
    s.skips = cfg.ticks.saturating_sub(answered);
    s.overruns = c.overruns;
    s.stalls = c.stalls;
    s.stall_ns_total = c.stall_ns_total;
    s.miss_run = miss_run;
    s.wake_latency_ns_max = exec.wake_hist().summary().max_ns;
    s.exec_ns_max = exec.exec_hist().summary().max_ns;
    let length =
        std::time::Duration::from_nanos(MonotonicClock.now_ns().saturating_sub(start_mono));
    write_alloc_counts(&cfg.run_dir, "control", ports)?;
    rt_core::process::write_loop_histograms(
        &cfg.run_dir,
        "control",
        start_wall,
        length,
        &[
            ("wake", exec.wake_hist()),
            ("exec", exec.exec_hist()),
            ("sample_age", &age),
        ],
    )?;
    Ok(end)
}

/// The sample of tick `k`, or the newest newer one (the controller fell behind: it answers the newest);
/// with `wait`, waits for either as the policy says. Older samples are consumed and not answered.
fn newest_from(
    ports: &mut Ports,
    k: u64,
    wait: Option<&WaitPolicy>,
) -> Result<Option<SensorsV1>, String> {
    let lookup = match wait {
        None => ports.sensors.take_tick(k).map_err(|e| e.to_string())?,
        Some(policy) => {
            let mut newer = false;
            let (got, _) =
                rt_core::ipc::wait::wait_with(policy, || match ports.sensors.take_tick(k) {
                    Ok(l) if l.found.is_some() => Some(Ok(l)),
                    Ok(l) if l.newer_seen() => {
                        newer = true;
                        Some(Ok(l))
                    }
                    Ok(_) => None,
                    Err(e) => Some(Err(e.to_string())),
                });
            let _ = newer;
            match got {
                Some(r) => r?,
                None => return Ok(None),
            }
        }
    };
    if let Some(y) = lookup.found {
        return Ok(Some(y));
    }
    if lookup.newer_seen() {
        return ports.sensors.take_newest().map_err(|e| e.to_string());
    }
    Ok(None)
}

/// Writes `<who>.allocs.json` in the run directory: the loop thread's allocations by project code and, apart,
/// those made inside iceoryx2's send (its per-loan allocation, if any), DESIGN.md section 8.
fn write_alloc_counts(run_dir: &str, who: &str, ports: &mut Ports) -> Result<(), String> {
    let loop_allocs = latency::alloc::thread_allocs()
        .saturating_sub(ports.allocs0)
        .saturating_sub(ports.ipc_allocs);
    ports.status_msg.loop_allocs = loop_allocs;
    ports.loop_ended = true;
    let text = format!(
        "{{\"counting_active\":{},\"loop_allocs\":{},\"ipc_send_allocs\":{},\"ipc_sends\":{}}}\n",
        latency::alloc::counting_active(),
        loop_allocs,
        ports.ipc_allocs,
        ports.ipc_sends
    );
    let p = std::path::Path::new(run_dir).join(format!("{who}.allocs.json"));
    std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))
}
