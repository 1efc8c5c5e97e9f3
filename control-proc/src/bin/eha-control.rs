//! `eha-control`: the controller process. Started by `eha run`, which writes its run configuration.
//!
//! Reads top to bottom: arguments, the controller (trimmed at the plant's trim, handed over bit for bit),
//! real-time setup, channels, start, loop, drain and exit. Each tick k it answers y_k with u_k. In real time
//! it releases at the plant's release of the newest sample + T + phase (so it follows the plant's
//! re-anchors); a sample not there yet is waited for in short sleeps for at most one period, then the tick
//! is skipped; after a stall of its own it skips to the newest sample. Lockstep waits for each sample with a
//! bounded timeout.

use control_proc::side::{
    commands_payload, sensor_input_from_payload, ControlSide, CONTROL_COLUMNS,
};
use control_proc::OperatingPoint;
use latency::LatencyHist;
use rt_core::contract::channels::{Channel, RunId};
use rt_core::contract::params::EhaParams;
use rt_core::contract::payloads::{
    command_flags, CommandsV1, InterlockV1, ProcessRole, ProcessState, SensorsV1, StatusV2,
    SupervisorCommand,
};
use rt_core::contract::run_config::{RunConfig, RunMode};
use rt_core::contract::scenario::Scenario;
use rt_core::exec::clock::{Clock, MonotonicClock};
use rt_core::exec::executor::{ExecConfig, Executor};
use rt_core::exec::schedule::StallPolicy;
use rt_core::ipc::{Publisher, Role, RunNode, Subscriber, TickSubscriber, WaitPolicy};
use rt_core::process;
use rt_core::shm_ring::RingWriter;

const STATUS_EVERY_TICKS: u64 = 10;
/// Histograms resolve up to 10 s; longer values are clamped and counted.
const HIST_HIGHEST_NS: u64 = 10_000_000_000;
const LOCKSTEP_SPIN_NS: u64 = 50_000;
const LOCKSTEP_SLEEP_STEP_NS: u64 = 10_000;
/// Real time: a late sample is polled in sleeps of this length (never a spin at SCHED_FIFO).
const LATE_SAMPLE_SLEEP_NS: u64 = 10_000;
const ROW_LEN: usize = 1 + CONTROL_COLUMNS.len();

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

struct Ports {
    sensors: TickSubscriber<SensorsV1>,
    commands: Publisher<CommandsV1>,
    status: Publisher<StatusV2>,
    interlock: Subscriber<InterlockV1>,
    ring: RingWriter,
    status_msg: StatusV2,
    /// Ticks whose command is computed but not sent (injected misses), sorted.
    withhold: Vec<u64>,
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
        self.status.send(s).map(|_| ()).map_err(|e| e.to_string())
    }

    fn supervisor_says_stop(&mut self) -> bool {
        matches!(self.interlock.latest(), Ok(Some(m)) if m.command == SupervisorCommand::Stop.as_u32())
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

/// Answers y_k: u_k published (unless withheld: an injected miss), the record written.
#[inline]
fn answer(
    side: &mut ControlSide,
    ports: &mut Ports,
    y: &SensorsV1,
    flags: u32,
    row: &mut [f64; ROW_LEN],
) -> Result<(), String> {
    let k = y.tick;
    let input = sensor_input_from_payload(y, side.atmospheric_pa());
    let u = side.step(k, &input);
    let msg = commands_payload(&u, MonotonicClock.now_ns(), flags);
    if ports.withhold.binary_search(&k).is_err() {
        ports.commands.send(&msg).map_err(|e| e.to_string())?;
    }
    row[0] = k as f64;
    side.record(k, &input, &u, &mut row[1..]);
    ports.ring.push(row);
    Ok(())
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
        answer(side, ports, &y, 0, &mut row)?;
        if k % STATUS_EVERY_TICKS == 0 {
            ports.publish_status(ProcessState::Running, k)?;
        }
    }
    Ok(())
}

fn run_realtime(
    cfg: &RunConfig,
    side: &mut ControlSide,
    ports: &mut Ports,
    anchor: u64,
) -> Result<(), String> {
    let period = cfg.period_ns;
    let exec_cfg = ExecConfig::new(period)
        .with_phase_ns(cfg.controller_phase_ns)
        .with_policy(StallPolicy::SkipToLatest);
    let mut exec = Executor::new(MonotonicClock, exec_cfg).map_err(|e| e.to_string())?;
    exec.start(anchor, 0, Some(cfg.ticks));
    // A late sample: short sleeps for at most one period (DESIGN.md section 2), then the tick is skipped.
    let late_wait = WaitPolicy::sleeping(LATE_SAMPLE_SLEEP_NS, period);
    // Then the next sample is waited for as long as the plant may stall (its own re-anchor covers it).
    let next_wait = WaitPolicy::sleeping(period / 2, cfg.lockstep_timeout_ns);
    let mut row = [0.0; ROW_LEN];
    let mut wake_max = 0u64;
    let mut answered = 0u64;
    let mut skipped_before = false;
    // Preallocated: recording allocates nothing.
    let mut age = LatencyHist::new(HIST_HIGHEST_NS);
    let start_wall = std::time::SystemTime::now();
    let start_mono = MonotonicClock.now_ns();
    while let Some(tick) = exec.next_tick() {
        let k = tick.index;
        wake_max = wake_max.max(tick.wake_latency_ns);
        if process::stop_requested()
            || (k % STATUS_EVERY_TICKS == 0 && ports.supervisor_says_stop())
        {
            return Err(format!("stopped at tick {k}"));
        }
        let mut sample = newest_from(ports, k, None)?;
        if sample.is_none() {
            sample = newest_from(ports, k, Some(&late_wait))?;
        }
        if sample.is_none() {
            // y_k did not come within a period: k is skipped; answer the next sample when it comes.
            skipped_before = true;
            if k + 1 < cfg.ticks {
                sample = newest_from(ports, k + 1, Some(&next_wait))?;
            }
        }
        if let Some(y) = sample {
            if y.tick > k {
                skipped_before = true;
            }
            exec.skip_to(y.tick + 1);
            // How old the sample is when used.
            age.record(MonotonicClock.now_ns().saturating_sub(y.publish_ns));
            let flags = if skipped_before || tick.skipped_before > 0 {
                command_flags::SKIPPED_BEFORE
            } else {
                0
            };
            answer(side, ports, &y, flags, &mut row)?;
            answered += 1;
            skipped_before = false;
            // Follow the plant: tick y.tick + 1 releases at y's release + T + phase.
            if y.release_ns > 0 {
                exec.set_anchor(y.release_ns.saturating_sub(y.tick * period));
            }
        }
        if k % STATUS_EVERY_TICKS == 0 {
            let c = exec.counters();
            let s = &mut ports.status_msg;
            // Every tick before the next one is answered or skipped.
            s.skips = exec.next_index().saturating_sub(answered);
            s.overruns = c.overruns;
            s.stalls = c.stalls;
            s.stall_ns_total = c.stall_ns_total;
            s.wake_latency_ns_max = wake_max;
            ports.publish_status(ProcessState::Running, k)?;
        }
        exec.finish(&tick);
    }
    let c = *exec.counters();
    let s = &mut ports.status_msg;
    s.skips = cfg.ticks.saturating_sub(answered);
    s.overruns = c.overruns;
    s.stalls = c.stalls;
    s.stall_ns_total = c.stall_ns_total;
    s.wake_latency_ns_max = exec.wake_hist().summary().max_ns;
    s.exec_ns_max = exec.exec_hist().summary().max_ns;
    let length =
        std::time::Duration::from_nanos(MonotonicClock.now_ns().saturating_sub(start_mono));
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
    )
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
