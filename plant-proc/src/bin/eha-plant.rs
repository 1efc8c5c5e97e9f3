//! `eha-plant`: the plant / load emulator process. Started by `eha run`, which writes its run configuration.
//!
//! Reads top to bottom: arguments, the plant, real-time setup, channels, start, loop, drain and exit. Each
//! tick k: publish y_k at the release, look up u_{k-1}, apply it (or hold the newest older and count a late
//! command), integrate [t_k, t_{k+1}), write the record. Real time paces it with the executor (re-anchor on
//! a host stall by default); lockstep waits for each command with a bounded timeout.

use latency::LatencyHist;
use plant_proc::side::{command_from_payload, sensors_payload, PlantSide, PLANT_COLUMNS};
use rt_core::contract::channels::{Channel, RunId};
use rt_core::contract::params::EhaParams;
use rt_core::contract::payloads::{
    CommandsV1, InterlockV1, ProcessRole, ProcessState, SensorsV1, StatusV2, SupervisorCommand,
};
use rt_core::contract::run_config::{RunConfig, RunMode};
use rt_core::contract::scenario::Scenario;
use rt_core::exec::clock::{Clock, MonotonicClock};
use rt_core::exec::executor::{ExecConfig, Executor};
use rt_core::ipc::{Publisher, Role, RunNode, Subscriber, TickSubscriber, WaitPolicy};
use rt_core::process::{self, SupervisorWatch};
use rt_core::shm_ring::RingWriter;

/// Histograms resolve up to 10 s; longer values are clamped and counted.
const HIST_HIGHEST_NS: u64 = 10_000_000_000;
/// Status every 10th tick: 1 kHz at 10 kHz.
const STATUS_EVERY_TICKS: u64 = 10;
/// Lockstep: spin this long for the peer's command before sleeping (normal priority, own CPU).
const LOCKSTEP_SPIN_NS: u64 = 50_000;
const LOCKSTEP_SLEEP_STEP_NS: u64 = 10_000;
/// Commands the lockstep plant keeps by tick (the twin of a delayed command: at most 100 ticks, plus one).
const SENT_RING: usize = 128;
/// Row: the tick, then the plant's trace columns.
const ROW_LEN: usize = 1 + PLANT_COLUMNS.len();

/// Counts every allocation, per thread: the loop's count goes out in its status (`loop_allocs`).
#[global_allocator]
static ALLOC: latency::alloc::CountingAlloc = latency::alloc::CountingAlloc;

fn main() {
    let code = match run() {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("eha-plant: error: {e}");
            3
        }
    };
    std::process::exit(code);
}

fn run() -> Result<(), String> {
    let parent_alive = process::install_stop_signals();
    let cfg = process::load_config("eha-plant")?;
    if !parent_alive {
        return Err("the supervisor is already gone".into());
    }
    let mut side = build_plant(&cfg)?;

    process::setup_thread(cfg.mode, &cfg.plant, "eha-plant");

    let run_id = RunId::new(&cfg.run_id).map_err(|e| e.to_string())?;
    let node = RunNode::open(&run_id, Role::Plant).map_err(|e| e.to_string())?;
    let mut ports = Ports {
        sensors: node
            .publisher::<SensorsV1>(Channel::Sensors)
            .map_err(|e| e.to_string())?,
        commands: node
            .tick_subscriber::<CommandsV1>(Channel::Commands)
            .map_err(|e| e.to_string())?,
        status: node
            .publisher::<StatusV2>(Channel::StatusPlant)
            .map_err(|e| e.to_string())?,
        interlock: node
            .subscriber::<InterlockV1>(Channel::Interlock)
            .map_err(|e| e.to_string())?,
        ring: RingWriter::open(std::path::Path::new(&cfg.plant_ring), ROW_LEN)
            .map_err(|e| e.to_string())?,
        status_msg: StatusV2 {
            process_id: std::process::id(),
            role: ProcessRole::Plant.as_u32(),
            ..StatusV2::default()
        },
        safe: false,
        word: None,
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
        RunMode::Lockstep => run_lockstep(&cfg, &mut side, &mut ports),
    };
    let final_state = if outcome.is_ok() {
        ProcessState::Exited
    } else {
        ProcessState::Fault
    };
    let last = ports.status_msg.tick;
    ports.publish_status(final_state, last)?;
    ports.ring.close();
    outcome
}

/// The channels, the record ring and the status being published.
struct Ports {
    sensors: Publisher<SensorsV1>,
    commands: TickSubscriber<CommandsV1>,
    status: Publisher<StatusV2>,
    interlock: Subscriber<InterlockV1>,
    ring: RingWriter,
    status_msg: StatusV2,
    /// The plant is in the safe state (the newest tick).
    safe: bool,
    /// The newest supervisor word received.
    word: Option<InterlockV1>,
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
        s.state = if state == ProcessState::Running && self.safe {
            ProcessState::Safe.as_u32()
        } else {
            state.as_u32()
        };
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

    /// Receives the supervisor's newest word (kept: the channel is a state channel).
    fn refresh_word(&mut self) -> Option<&InterlockV1> {
        if let Ok(Some(w)) = self.interlock.latest() {
            self.word = Some(w);
        }
        self.word.as_ref()
    }
    /// The supervisor's newest command word (Stop ends the run early).
    fn supervisor_says_stop(&mut self) -> bool {
        matches!(self.refresh_word(), Some(m) if m.command == SupervisorCommand::Stop.as_u32())
    }
}

/// Connects to every peer before Ready, so no connection (and no mapping of a peer's segment) happens in
/// the loop.
fn connect_peers(ports: &Ports, timeout_ns: u64) -> Result<(), String> {
    ports
        .sensors
        .wait_for_subscribers(1, timeout_ns)
        .map_err(|e| e.to_string())?;
    ports
        .status
        .wait_for_subscribers(1, timeout_ns)
        .map_err(|e| e.to_string())?;
    ports
        .commands
        .subscriber()
        .wait_for_publisher(timeout_ns)
        .map_err(|e| e.to_string())?;
    ports
        .interlock
        .wait_for_publisher(timeout_ns)
        .map_err(|e| e.to_string())
}

fn build_plant(cfg: &RunConfig) -> Result<PlantSide, String> {
    let params = EhaParams::from_toml(&process::read_file(&cfg.plant_params_file)?)
        .map_err(|e| format!("{}: {e}", cfg.plant_params_file))?;
    let scenario = Scenario::from_resolved_toml(&process::read_file(&cfg.scenario_file)?)
        .map_err(|e| format!("{}: {e}", cfg.scenario_file))?;
    let side = PlantSide::new(&params, &scenario, cfg.period_ns).map_err(|e| e.to_string())?;
    // Real time: the real faults and the real supervisor act; lockstep applies their logical twins.
    Ok(match cfg.mode {
        RunMode::Realtime => side.without_twins(),
        RunMode::Lockstep => side,
    })
}

/// Waits (bounded) for the supervisor's Run with the common anchor.
/// One tick of the plant, the same in both modes: y_k out, the newest command in, integrate, record.
#[inline]
fn plant_tick(
    side: &mut PlantSide,
    ports: &mut Ports,
    k: u64,
    cmd: Option<&CommandsV1>,
    row: &mut [f64; ROW_LEN],
) -> Result<(), String> {
    let cmd = cmd.map(command_from_payload);
    row[0] = k as f64;
    side.step(k, cmd.as_ref(), &mut row[1..]);
    ports.ring.push(row);
    let s = &mut ports.status_msg;
    let (reason, fault, trip) = side.own_trip().map_or((0, 0, 0), |t| {
        (t.reason.as_u32(), t.fault_tick, t.trip_tick)
    });
    s.safe_reason = reason;
    s.fault_tick = fault;
    s.trip_tick = trip;
    ports.safe = side.is_safe(k);
    Ok(())
}

fn publish_sample(
    side: &PlantSide,
    ports: &mut Ports,
    k: u64,
    release_ns: u64,
) -> Result<(), String> {
    // A `sample_loss` on the sensors channel: the plant drops y_k (in every mode).
    if side.plan().sample_lost(k) {
        return Ok(());
    }
    let y = sensors_payload(&side.sample(), k, release_ns, MonotonicClock.now_ns(), side);
    let (r, n) = latency::alloc::count_thread_allocs(|| ports.sensors.send(&y));
    ports.ipc_allocs += n;
    ports.ipc_sends += 1;
    r.map(|_| ()).map_err(|e| e.to_string())
}

fn run_lockstep(cfg: &RunConfig, side: &mut PlantSide, ports: &mut Ports) -> Result<(), String> {
    let policy = WaitPolicy::spin_then_sleep(
        LOCKSTEP_SPIN_NS,
        LOCKSTEP_SLEEP_STEP_NS,
        cfg.lockstep_timeout_ns,
    );
    let mut row = [0.0; ROW_LEN];
    // Commands received, by tick: the twin of a delayed command applies it ticks after it came.
    let mut received: [Option<CommandsV1>; SENT_RING] = [None; SENT_RING];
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
            let (lookup, _) = ports
                .commands
                .wait_tick(k - 1, &policy)
                .map_err(|e| e.to_string())?;
            match lookup.found {
                Some(c) => received[c.tick as usize % SENT_RING] = Some(c),
                None => {
                    return Err(format!(
                        "lockstep: command u_{} did not arrive within {} ms",
                        k - 1,
                        cfg.lockstep_timeout_ns / 1_000_000
                    ))
                }
            }
        }
        let cmd = side
            .plan()
            .newest_arrived(k)
            .and_then(|j| received[j as usize % SENT_RING].filter(|c| c.tick == j));
        plant_tick(side, ports, k, cmd.as_ref(), &mut row)?;
        ports.status_msg.late_commands = side.late_commands();
        if k % STATUS_EVERY_TICKS == 0 {
            ports.publish_status(ProcessState::Running, k)?;
        }
    }
    Ok(())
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
    let mut newest: Option<CommandsV1> = None;
    let mut wake_max = 0u64;
    // Preallocated: recording allocates nothing.
    let mut age = LatencyHist::new(HIST_HIGHEST_NS);
    let mut round_trip = LatencyHist::new(HIST_HIGHEST_NS);
    let mut prev_release = 0u64;
    let start_wall = std::time::SystemTime::now();
    let start_mono = MonotonicClock.now_ns();
    let parent = process::parent_pid();
    let deadline_ns = u64::from(side.policy().supervisor_deadline_ms) * 1_000_000;
    let mut watch = SupervisorWatch::new(deadline_ns, start_mono);
    let mut late_until = 0u64;
    let mut miss_run = 0u64;
    let mut leaving: Option<u64> = None;
    ports.allocs0 = latency::alloc::thread_allocs();
    ports.ipc_allocs = 0;
    ports.ipc_sends = 0;
    while let Some(tick) = exec.next_tick() {
        wake_max = wake_max.max(tick.wake_latency_ns);
        let k = tick.index;
        if tick.wake_latency_ns >= cfg.period_ns {
            late_until = MonotonicClock.now_ns();
        }
        if let Some(left) = leaving {
            // The supervisor is gone: the safe state was commanded and recorded at `left`; exit.
            ports.publish_status(ProcessState::Safe, left)?;
            return Err(format!(
                "the supervisor was lost: safe state from tick {left}, exited"
            ));
        }
        if process::stop_requested() {
            if process::parent_died() || process::parent_pid() != parent {
                // The death signal: the supervisor died. Go safe at this tick, record it, then exit.
                side.supervisor_lost();
                leaving = Some(k);
            } else {
                side.command_safe();
                return Err(format!("stopped at tick {k}"));
            }
        } else if k % STATUS_EVERY_TICKS == 0 {
            let w = ports.refresh_word().copied();
            let ev = watch.observe(w.as_ref(), MonotonicClock.now_ns(), late_until);
            if ev.stop {
                side.command_safe();
                return Err(format!("stopped at tick {k}"));
            }
            if ev.reset {
                side.reset_interlock();
                ports.status_msg.reset_seq_seen = watch.reset_seq() as u32;
            }
            if ev.latched {
                side.apply_supervisor_interlock();
            }
            if ev.lost {
                side.supervisor_lost();
                leaving = Some(k);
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
        plant_tick(side, ports, k, newest.as_ref(), &mut row)?;
        prev_release = release;
        if k % STATUS_EVERY_TICKS == 0 {
            let c = exec.counters();
            let s = &mut ports.status_msg;
            s.late_commands = side.late_commands();
            s.overruns = c.overruns;
            s.stalls = c.stalls;
            s.stall_ns_total = c.stall_ns_total;
            s.wake_latency_ns_max = wake_max;
            s.wake_latency_ns_last = tick.wake_latency_ns;
            s.miss_run = miss_run;
            ports.publish_status(ProcessState::Running, k)?;
        }
        let overruns = exec.counters().overruns;
        exec.finish(&tick);
        if exec.counters().overruns > overruns {
            miss_run += 1;
        } else {
            miss_run = 0;
        }
    }
    let c = *exec.counters();
    let s = &mut ports.status_msg;
    s.late_commands = side.late_commands();
    s.overruns = c.overruns;
    s.stalls = c.stalls;
    s.stall_ns_total = c.stall_ns_total;
    s.wake_latency_ns_max = exec.wake_hist().summary().max_ns;
    s.exec_ns_max = exec.exec_hist().summary().max_ns;
    let length =
        std::time::Duration::from_nanos(MonotonicClock.now_ns().saturating_sub(start_mono));
    write_alloc_counts(&cfg.run_dir, "plant", ports)?;
    rt_core::process::write_loop_histograms(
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
