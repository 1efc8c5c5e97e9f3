//! `eha-plant`: the plant / load emulator process. Started by `eha run`, which writes its run configuration.
//!
//! Reads top to bottom: arguments, the plant, real-time setup, channels, start, loop, drain and exit. Each
//! tick k: publish y_k at the release, look up u_{k-1}, apply it (or hold the newest older and count a late
//! command), integrate [t_k, t_{k+1}), write the record. After publishing y_k it notifies `sample-ready`,
//! which releases the controller (above it on its CPU in real time: it preempts the plant there and then).
//! Real time paces it with the executor, the leader's loop (re-anchor on a host stall by default); a wake a
//! period or more late while the controller was still computing past the release, and a tick that ends
//! after the next release only because of the time the controller held the CPU inside it, are the
//! controller's (`peer_misses`), not host stalls nor the plant's overruns. Lockstep waits for each command, a spin of up to
//! `rt_core::ipc::LOCKSTEP_SPIN_NS` then a block on `command-ready`, with a bounded timeout.

use latency::LatencyHist;
use plant_proc::side::{command_from_payload, sensors_payload, PlantSide, PLANT_COLUMNS};
use rt_core::contract::channels::{Channel, EventChannel, RunId};
use rt_core::contract::params::EhaParams;
use rt_core::contract::payloads::{
    CommandsV2, ProcessRole, ProcessState, SensorsV1, SupervisorCommand,
};
use rt_core::contract::run_config::{RunConfig, RunMode};
use rt_core::contract::scenario::Scenario;
use rt_core::exec::clock::{Clock, MonotonicClock};
use rt_core::exec::executor::{ExecConfig, Executor, Tick, TickKind};
use rt_core::exec::schedule::stall_caused_by_peer;
use rt_core::ipc::{
    EventListener, EventNotifier, IpcError, Publisher, Role, RunNode, TickSubscriber, TickWait,
};
use rt_core::process::{self, StatusOut, SupervisorWatch, WatchDecision};
use rt_core::shm_ring::RingWriter;

/// Histograms resolve up to 10 s; longer values are clamped and counted.
const HIST_HIGHEST_NS: u64 = 10_000_000_000;
/// Status every 10th tick: 1 kHz at 10 kHz.
const STATUS_EVERY_TICKS: u64 = 10;
/// Commands the lockstep plant keeps by tick (the twin of a delayed command: at most 100 ticks, plus one).
const SENT_RING: usize = 128;
/// Row: the tick, then the plant's trace columns.
const ROW_LEN: usize = 1 + PLANT_COLUMNS.len();

/// Counts every allocation, per thread: the loop's count goes out in its status (`loop_allocs`).
#[global_allocator]
static ALLOC: latency::alloc::CountingAlloc = latency::alloc::CountingAlloc;

fn main() {
    process::exit("eha-plant", run())
}

fn run() -> Result<(), String> {
    let parent_alive = process::install_stop_signals();
    let cfg = process::load_config("eha-plant").map_err(|e| e.to_string())?;
    if !parent_alive {
        return Err("the supervisor is already gone".into());
    }
    let mut side = build_plant(&cfg)?;

    process::setup_thread(cfg.mode, &cfg.plant, "eha-plant");

    let e = |e: IpcError| e.to_string();
    let run_id = RunId::new(&cfg.run_id).map_err(|e| e.to_string())?;
    let node = RunNode::open(&run_id, Role::Plant).map_err(e)?;
    let mut ports = Ports {
        sensors: node.publisher(Channel::Sensors).map_err(e)?,
        // Releases the controller after every sample.
        sample_ready: node.notifier(EventChannel::SampleReady).map_err(e)?,
        commands: node.tick_subscriber(Channel::Commands).map_err(e)?,
        // Lockstep only: the wait for u_{k-1}.
        command_ready: match cfg.mode {
            RunMode::Lockstep => Some(node.listener(EventChannel::CommandReady).map_err(e)?),
            RunMode::Realtime => None,
        },
        status: StatusOut::new(
            node.publisher(Channel::StatusPlant).map_err(e)?,
            node.subscriber(Channel::Interlock).map_err(e)?,
            RingWriter::open(std::path::Path::new(&cfg.plant_ring), ROW_LEN)
                .map_err(|e| e.to_string())?,
            ProcessRole::Plant,
        ),
        safe: false,
        controller_held_ns: 0,
    };

    ports.connect(cfg.start_timeout_ns).map_err(e)?;
    ports.status.publish(ProcessState::Ready, 0).map_err(e)?;
    let anchor = ports
        .status
        .wait_for_start(cfg.start_timeout_ns)
        .map_err(|e| e.to_string())?;
    let outcome = match cfg.mode {
        RunMode::Realtime => run_realtime(&cfg, &mut side, &mut ports, anchor),
        RunMode::Lockstep => run_lockstep(&cfg, &mut side, &mut ports),
    };
    let final_state = if outcome.is_ok() {
        ProcessState::Exited
    } else {
        ProcessState::Fault
    };
    let last = ports.status.msg.tick;
    ports.status.publish(final_state, last).map_err(e)?;
    let Ports { status, .. } = ports;
    status.ring.close();
    outcome
}

/// The channels, the status, the record ring.
struct Ports {
    sensors: Publisher<SensorsV1>,
    sample_ready: EventNotifier,
    commands: TickSubscriber<CommandsV2>,
    command_ready: Option<EventListener>,
    status: StatusOut,
    /// The plant is in the safe state (the newest tick).
    safe: bool,
    /// How long the newest notification took: the controller, above the plant on its CPU, runs its whole
    /// cycle inside it (ns).
    controller_held_ns: u64,
}

impl Ports {
    /// Connects to every peer before Ready, so no connection (and no mapping of a peer's segment) happens
    /// in the loop.
    fn connect(&self, timeout_ns: u64) -> Result<(), IpcError> {
        self.sensors.wait_for_subscribers(1, timeout_ns)?;
        self.sample_ready.connect(timeout_ns)?;
        self.commands.subscriber().wait_for_publisher(timeout_ns)?;
        self.status.connect(timeout_ns)
    }

    /// Publishes the status; Running is reported as Safe while the plant is in its safe state.
    fn publish_status(&mut self, state: ProcessState, tick: u64) -> Result<(), String> {
        let state = if state == ProcessState::Running && self.safe {
            ProcessState::Safe
        } else {
            state
        };
        self.status.publish(state, tick).map_err(|e| e.to_string())
    }

    fn supervisor_says_stop(&mut self) -> bool {
        matches!(self.status.word(), Some(w) if w.command == SupervisorCommand::Stop.as_u32())
    }
}

fn build_plant(cfg: &RunConfig) -> Result<PlantSide, String> {
    let params = EhaParams::from_toml(
        &process::read_file(&cfg.plant_params_file).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("{}: {e}", cfg.plant_params_file))?;
    let scenario = Scenario::from_resolved_toml(
        &process::read_file(&cfg.scenario_file).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("{}: {e}", cfg.scenario_file))?;
    let side = PlantSide::new(&params, &scenario, cfg.period_ns).map_err(|e| e.to_string())?;
    // Real time: the real faults and the real supervisor act; lockstep applies their logical twins.
    Ok(match cfg.mode {
        RunMode::Realtime => side.without_twins(),
        RunMode::Lockstep => side,
    })
}

/// One tick of the plant, the same in both modes: y_k out, the newest command in, integrate, record.
#[inline]
fn plant_tick(
    side: &mut PlantSide,
    ports: &mut Ports,
    k: u64,
    cmd: Option<&CommandsV2>,
    row: &mut [f64; ROW_LEN],
) {
    let cmd = cmd.map(command_from_payload);
    row[0] = k as f64;
    side.step(k, cmd.as_ref(), &mut row[1..]);
    ports.status.ring.push(row);
    let s = &mut ports.status.msg;
    let (reason, fault, trip) = side.own_trip().map_or((0, 0, 0), |t| {
        (t.reason.as_u32(), t.fault_tick, t.trip_tick)
    });
    s.safe_reason = reason;
    // The plant's own fault code: the diverged signal (1 + its index in state order), 0 while finite.
    s.fault_code = side.divergence().map_or(0, |d| d.code());
    s.fault_tick = fault;
    s.trip_tick = trip;
    ports.safe = side.is_safe(k);
}

/// y_k out, then the controller released (`sample-ready`), unless the scenario drops y_k.
/// A late wake of at least this long is the plant's own stall to its supervisor watch: the supervisor's
/// own stall rule (a look 5 ms late, `supervisor/src/running/guard.rs`), from the other side.
const OWN_STALL_EXCUSE_NS: u64 = 5_000_000;

fn publish_sample(
    side: &PlantSide,
    ports: &mut Ports,
    k: u64,
    release_ns: u64,
) -> Result<(), String> {
    ports.controller_held_ns = 0;
    // A `sample_loss` on the sensors channel: the plant drops y_k (in every mode); a hung plant's twin
    // (lockstep) publishes nothing either.
    if side.plan().sample_lost(k) || side.hung(k) {
        return Ok(());
    }
    let y = sensors_payload(&side.sample(), k, release_ns, MonotonicClock.now_ns(), side);
    let sensors = &mut ports.sensors;
    ports
        .status
        .counted(|| sensors.send(&y))
        .map_err(|e| e.to_string())?;
    let ready = &mut ports.sample_ready;
    let t0 = MonotonicClock.now_ns();
    let r = ports.status.counted(|| ready.notify());
    ports.controller_held_ns = MonotonicClock.now_ns().saturating_sub(t0);
    r.map_err(|e| e.to_string())
}

fn run_lockstep(cfg: &RunConfig, side: &mut PlantSide, ports: &mut Ports) -> Result<(), String> {
    let mut row = [0.0; ROW_LEN];
    // Commands received, by tick: the twin of a delayed command applies it ticks after it came.
    let mut received: [Option<CommandsV2>; SENT_RING] = [None; SENT_RING];
    for k in 0..cfg.ticks {
        if process::stop_requested()
            || (k % STATUS_EVERY_TICKS == 0 && ports.supervisor_says_stop())
        {
            return Err(format!("stopped at tick {k}"));
        }
        publish_sample(side, ports, k, 0)?;
        // The controller answers y_{k-1} unless its twin says it does not: wait for that answer, then apply
        // the newest command whose twin arrival has come (u_{k-1} in a nominal run).
        if k > 0 && side.plan().controller_answers(k - 1) && !side.plan().sample_lost(k - 1) {
            let c = wait_command(cfg, ports, k - 1)?;
            received[c.tick as usize % SENT_RING] = Some(c);
        }
        let cmd = side
            .plan()
            .newest_arrived(k)
            .and_then(|j| received[j as usize % SENT_RING].filter(|c| c.tick == j));
        plant_tick(side, ports, k, cmd.as_ref(), &mut row);
        ports.status.msg.late_commands = side.late_commands();
        if k % STATUS_EVERY_TICKS == 0 {
            ports.publish_status(ProcessState::Running, k)?;
        }
    }
    Ok(())
}

/// Lockstep: u_j, waited for by a spin then on `command-ready`, for at most the lockstep timeout.
fn wait_command(cfg: &RunConfig, ports: &mut Ports, j: u64) -> Result<CommandsV2, String> {
    let Some(ready) = ports.command_ready.as_mut() else {
        return Err("lockstep without its command-ready listener".into());
    };
    loop {
        match ports
            .commands
            .wait_tick_notified(
                j,
                ready,
                rt_core::ipc::LOCKSTEP_SPIN_NS,
                cfg.lockstep_timeout_ns,
            )
            .map_err(|e| e.to_string())?
        {
            TickWait::Found(c) => return Ok(c),
            TickWait::Interrupted if !process::stop_requested() => {}
            TickWait::Interrupted => return Err(format!("stopped at tick {}", j + 1)),
            TickWait::TimedOut => {
                return Err(format!(
                    "lockstep: command u_{j} did not arrive within {} ms",
                    cfg.lockstep_timeout_ns / 1_000_000
                ))
            }
        }
    }
}

fn run_realtime(
    cfg: &RunConfig,
    side: &mut PlantSide,
    ports: &mut Ports,
    anchor: u64,
) -> Result<(), String> {
    let policy = cfg
        .plant_stall_policy
        .parse()
        .map_err(|e: rt_core::exec::schedule::ScheduleError| e.to_string())?;
    let exec_cfg = ExecConfig::new(cfg.period_ns)
        .with_phase_ns(0)
        .with_policy(policy);
    let mut exec = Executor::new(MonotonicClock, exec_cfg).map_err(|e| e.to_string())?;
    exec.start(anchor, 0, Some(cfg.ticks));
    let mut row = [0.0; ROW_LEN];
    let mut newest: Option<CommandsV2> = None;
    // Preallocated: recording allocates nothing.
    let mut age = LatencyHist::new(HIST_HIGHEST_NS);
    let mut round_trip = LatencyHist::new(HIST_HIGHEST_NS);
    let mut prev_release = 0u64;
    let mut peer = PeerStalls::default();
    let start_wall = std::time::SystemTime::now();
    let start_mono = MonotonicClock.now_ns();
    let deadline_ns = u64::from(side.policy().supervisor_deadline_ms) * 1_000_000;
    let mut watch = SupervisorWatch::new(deadline_ns, start_mono, process::parent_pid());
    let mut late_until = 0u64;
    let mut leaving: Option<u64> = None;
    ports.status.start_loop();
    while let Some(tick) = exec.next_tick() {
        let k = tick.index;
        // A wake late enough that the host may have frozen the supervisor too is not held against it; a
        // shorter one is not (at 10 kHz on a loaded host such wakes come every few ms, and excusing each
        // would hold off the watch forever: a stopped supervisor would never be seen).
        if tick.wake_latency_ns >= OWN_STALL_EXCUSE_NS.max(cfg.period_ns) {
            late_until = MonotonicClock.now_ns();
        }
        if let Some(left) = leaving {
            // The supervisor is gone: the safe state was commanded and recorded at `left`; exit.
            ports.publish_status(ProcessState::Safe, left)?;
            return Err(format!(
                "the supervisor was lost: safe state from tick {left}, exited"
            ));
        }
        if k % STATUS_EVERY_TICKS == 0 || process::stop_requested() {
            let now = MonotonicClock.now_ns();
            match watch.look(ports.status.word(), now, late_until) {
                WatchDecision::CarryOn => {}
                WatchDecision::Latch => side.apply_supervisor_interlock(),
                WatchDecision::Reset => reset(side, ports, &watch),
                WatchDecision::ResetThenLatch => {
                    reset(side, ports, &watch);
                    side.apply_supervisor_interlock();
                }
                WatchDecision::Stop => {
                    side.command_safe();
                    return Err(format!("stopped at tick {k}"));
                }
                // Go safe at this tick, record it, then exit.
                WatchDecision::SupervisorLost => {
                    side.supervisor_lost();
                    leaving = Some(k);
                }
            }
        }
        // The release of tick k as the timeline has it now (after a re-anchor: the wake).
        let release = exec.timeline().release_ns(k);
        publish_sample(side, ports, k, release)?;
        if k > 0 {
            let lookup = ports.commands.take_tick(k - 1).map_err(|e| e.to_string())?;
            if let Some(c) = lookup.found.or(lookup.newest_older) {
                if newest.is_none_or(|n| c.tick > n.tick) {
                    newest = Some(c);
                }
            }
            if let Some(c) = lookup.found {
                // u_{k-1} applied now: how old it is, and sensor -> command -> applied.
                let now = MonotonicClock.now_ns();
                age.record(now.saturating_sub(c.publish_ns));
                round_trip.record(now.saturating_sub(prev_release));
            }
        }
        if tick.kind == TickKind::Stalled {
            peer.note(&tick, newest.as_ref());
        }
        plant_tick(side, ports, k, newest.as_ref(), &mut row);
        prev_release = release;
        if k % STATUS_EVERY_TICKS == 0 {
            publish_counters(ports, side, &exec, &peer, &tick)?;
        }
        // The controller answered y_k inside this tick (it preempts the plant at the notification): the
        // time it held the CPU is not the plant's.
        exec.finish_after_peer(&tick, ports.controller_held_ns);
    }
    fill_counters(ports, side, &exec, &peer);
    ports.status.msg.exec_ns_max = exec.exec_hist().summary().max_ns;
    let length =
        std::time::Duration::from_nanos(MonotonicClock.now_ns().saturating_sub(start_mono));
    ports
        .status
        .write_alloc_counts(&cfg.run_dir, "plant")
        .map_err(|e| e.to_string())?;
    process::write_loop_histograms(
        &cfg.run_dir,
        "plant",
        start_wall,
        length,
        &[
            ("wake", exec.wake_hist()),
            ("exec", exec.exec_hist()),
            ("command_age", &age),
            ("round_trip", &round_trip),
        ],
    )
    .map_err(|e| e.to_string())
}

/// A reset of the interlock published by the supervisor.
fn reset(side: &mut PlantSide, ports: &mut Ports, watch: &SupervisorWatch) {
    side.reset_interlock();
    ports.status.msg.reset_seq_seen = watch.reset_seq() as u32;
}

/// The plant's stalls that the controller caused: woken a period or more late while the controller was
/// still computing past the release (above the plant on its CPU, an overrunning controller freezes it).
#[derive(Debug, Default)]
struct PeerStalls {
    count: u64,
    ns_total: u64,
}

impl PeerStalls {
    fn note(&mut self, tick: &Tick, newest: Option<&CommandsV2>) {
        if let Some(c) = newest {
            if stall_caused_by_peer(
                tick.release_ns,
                tick.wake_ns,
                c.compute_start_ns,
                c.publish_ns,
            ) {
                self.count += 1;
                self.ns_total += tick.wake_latency_ns;
            }
        }
    }
}

/// The counters into the status: host stalls without those the controller caused.
fn fill_counters(
    ports: &mut Ports,
    side: &PlantSide,
    exec: &Executor<MonotonicClock>,
    peer: &PeerStalls,
) {
    let c = exec.counters();
    let s = &mut ports.status.msg;
    s.late_commands = side.late_commands();
    s.overruns = c.overruns;
    s.miss_run = exec.miss_run();
    s.stalls = c.stalls - peer.count;
    s.stall_ns_total = c.stall_ns_total - peer.ns_total;
    s.peer_misses = peer.count + c.peer_overruns;
    s.wake_latency_ns_max = c.wake_latency_ns_max;
}

/// The status at 1 kHz.
fn publish_counters(
    ports: &mut Ports,
    side: &PlantSide,
    exec: &Executor<MonotonicClock>,
    peer: &PeerStalls,
    tick: &Tick,
) -> Result<(), String> {
    fill_counters(ports, side, exec, peer);
    ports.status.msg.wake_latency_ns_last = tick.wake_latency_ns;
    ports.publish_status(ProcessState::Running, tick.index)
}
