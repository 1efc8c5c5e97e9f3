//! `eha run`: the two real-time processes under the supervisor, in real time or lockstep.
//!
//! Before anything starts: the scenario is validated, the binaries found, the output directory created (it
//! must not exist), leftovers of killed runs cleaned. Then: the run's files (resolved scenario, parameter
//! sets, run configuration, record rings), the supervisor's node and ports, the two children, their Ready,
//! the common anchor, and while they run: drain the rings into the trace, watch the children and their
//! status, relay nothing yet. At the end: the report (same keys as `eha sim`), the schedule for replay.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use control_proc::side::CONTROL_COLUMNS;
use plant_proc::side::{PlantSide, PLANT_COLUMNS};
use rt_core::contract::channels::{Channel, RunId};
use rt_core::contract::params::EhaParams;
use rt_core::contract::payloads::{
    InterlockV1, ProcessRole, ProcessState, StatusV3, SupervisorCommand, TelemetryV2,
    TELEMETRY_MAX_SIGNALS,
};
use rt_core::contract::run_config::{Placement, RunConfig, RunMode, TrimBits};
use rt_core::contract::scenario::Scenario;
use rt_core::exec::clock::{Clock, MonotonicClock};
use rt_core::ipc::{cleanup_stale, Role, RunNode};
use rt_core::shm_ring::{remove_stale, ring_dir, ring_path, RingReader};

use super::guard::{Guard, CONTROL, PLANT};
use super::merge::Merger;
use super::relay::Relay;
use super::schedule::Schedule;
use crate::error::{CliError, CliResult};
use crate::outputs::report::Counters;
use crate::outputs::run_dir::create_run_dir;
use crate::outputs::trace::{TraceFiles, TraceOptions, TraceWriter};
use crate::studies::scenarios::load;
use crate::studies::sim::{operating_point, resolve_timing, trace_schema, ControllerTrip, SimRun};
use crate::studies::sim_cmd::{build_report, finish, write_run_dir};
use rt_core::contract::process_faults::ProcessFaultPlan;

/// Records each ring holds: 2 s at 10 kHz (the supervisor drains every millisecond).
const RING_SECONDS: u64 = 2;
/// How long the children may take to report Ready.
const READY_TIMEOUT: Duration = Duration::from_secs(20);
/// Real time: the anchor is this far after the Run command, so both processes are waiting when it comes.
const START_LEAD_NS: u64 = 50_000_000;
/// The supervisor's loop period (drain, watch, heartbeat).
const SUPERVISOR_PERIOD: Duration = Duration::from_millis(1);

/// Lockstep: a child whose status heartbeat does not move for this long is taken as hung and the run is
/// stopped. Real time: the controller must end this soon after the plant did (else it is stopped). Real
/// time's interlock has its own, tighter deadlines (`[interlock]`).
const HEARTBEAT_DEADLINE: Duration = Duration::from_secs(2);

/// The report's interlock events of a real-time or lockstep run: the plant's trips from its records, the
/// controller's latched monitor, the supervisor layer's latches with what it knew then. `inputs`: the
/// scenario, the plan, the late ticks and the divergence the attribution looks at.
fn realtime_events(
    l: &crate::studies::scenarios::Loaded,
    timing: &crate::studies::sim::RunTiming,
    inputs: &crate::studies::trips::TripInputs<'_>,
    seen: &super::merge::InterlockSeen,
    // None in lockstep (the supervisor layer is the twin's there).
    guard: Option<&Guard>,
    trip: Option<ControllerTrip>,
) -> Vec<crate::outputs::report::InterlockEvent> {
    let plan = inputs.plan;
    let stall_near = |k: u64, w: u64| guard.is_some_and(|g| g.stall_near(k, w));
    // The wake-up lateness of both processes when the supervisor saw process `c`'s latch of `trip_tick`
    // (real time only: a process's latch reaches the supervisor in its status).
    let late_reported = |c: usize, trip_tick: u64| {
        guard.and_then(|g| {
            g.reported
                .iter()
                .zip(&g.reported_late)
                .find(|((rc, _, _, t), _)| *rc == c && *t == trip_tick)
                .map(|(_, l)| *l)
        })
    };
    use crate::studies::trips::role_name;
    use rt_core::contract::interlock::Trip;
    use rt_core::contract::payloads::{InterlockLayer, InterlockReason};
    let n = u64::from(l.scenario.interlock.watchdog_ticks);
    let window = 2 * n;
    let mut out = Vec::new();
    {
        for &(k, code) in &seen.plant_trips {
            let Some(reason) = InterlockReason::from_u32(code) else {
                continue;
            };
            let fault_tick = if reason == InterlockReason::PlantWatchdog {
                k + 1 - n
            } else {
                k
            };
            let t = Trip {
                reason,
                layer: InterlockLayer::Plant,
                detail: 1,
                fault_tick,
                trip_tick: k,
            };
            let stall = stall_near(k, window);
            let mut e = inputs.event(&t, reason.as_str().into(), Some("plant"), stall);
            set_lateness(&mut e, late_reported(PLANT, k));
            out.push(e);
        }
    }
    if let Some(t) = trip {
        let mut e = inputs.controller_event(t.code.name(), t.code as u32, None, t.tick);
        e.host_stall = stall_near(t.tick, window);
        set_lateness(&mut e, late_reported(CONTROL, t.tick));
        out.push(e);
    }
    // A latch the controller reported that its records cannot show (a plant silent in wall-clock time:
    // no sample, so no row).
    for &(c, code, fault_tick, trip_tick) in guard.map_or(&[][..], |g| &g.reported[..]) {
        if c != CONTROL || trip.is_some_and(|t| t.tick == trip_tick) {
            continue;
        }
        let Some(fc) = u16::try_from(code)
            .ok()
            .and_then(control_proc::FaultCode::from_code)
        else {
            continue;
        };
        let mut e = inputs.controller_event(fc.name(), code, Some(fault_tick), trip_tick);
        e.host_stall = stall_near(trip_tick, window);
        set_lateness(&mut e, late_reported(CONTROL, trip_tick));
        out.push(e);
    }
    let Some(guard) = guard else {
        // Lockstep: the supervisor layer is the twin's (its wall-clock deadlines are off).
        for e in plan.supervisor_twin(&l.scenario.interlock, timing.period_ns, timing.ticks) {
            let t = Trip {
                reason: e.reason,
                layer: InterlockLayer::Supervisor,
                detail: e.role,
                fault_tick: e.fault_tick,
                trip_tick: e.trip_tick,
            };
            out.push(inputs.event(&t, e.reason.as_str().into(), role_name(e.role), false));
        }
        return out;
    };
    for st in &guard.trips {
        let t = &st.trip;
        let mut e = inputs.event(
            t,
            t.reason.as_str().into(),
            role_name(t.detail),
            st.host_stall,
        );
        e.plant_wake_late_ns = st.plant_wake_late_ns;
        e.control_wake_late_ns = st.control_wake_late_ns;
        e.supervisor_latency_ns = st.fault_wall_ns.map(|f| st.wall_ns.saturating_sub(f));
        out.push(e);
    }
    out
}

/// Fills an event's wake-up lateness of both processes (plant, controller), when known.
fn set_lateness(
    e: &mut crate::outputs::report::InterlockEvent,
    late: Option<(Option<u64>, Option<u64>)>,
) {
    if let Some((plant, control)) = late {
        e.plant_wake_late_ns = plant;
        e.control_wake_late_ns = control;
    }
}

/// Version of the telemetry names table (`telemetry_names.json`: the trace's first columns, in order).
const TELEMETRY_NAMES_VERSION: u32 = 1;

/// The supervisor's view of one child's heartbeat.
struct Watch {
    who: &'static str,
    heartbeat: u64,
    seen: Instant,
    finished: bool,
}

impl Watch {
    fn new(who: &'static str, now: Instant) -> Watch {
        Watch {
            who,
            heartbeat: 0,
            seen: now,
            finished: false,
        }
    }
}

/// Arguments of `eha run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file or built-in name (default: paper-case).
    pub scenario: Option<String>,
    /// realtime (time-triggered, SCHED_FIFO where permitted) or lockstep (no wall clock, bit-reproducible).
    #[arg(long, default_value = "realtime", value_name = "MODE")]
    pub mode: String,
    /// Output directory (must not exist). Default: runs/<UTC time>-<scenario>.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Where eha-plant and eha-control are (default: next to this executable).
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
    /// trace.csv keeps every Nth tick, 1 to 1000000 (the hash and records.bin cover every tick).
    #[arg(long, default_value_t = 10, value_name = "N",
          value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub decimate: u32,
    /// Real time: the CPU of both real-time processes (default: the last CPU).
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// Real time: the plant's SCHED_FIFO priority, 1 to 98; the controller runs one above it (default 80).
    #[arg(long, default_value_t = 80, value_name = "P",
          value_parser = clap::value_parser!(u8).range(1..=98))]
    pub priority: u8,
    /// Lockstep: the longest wait for the peer's sample before the run fails.
    #[arg(long, default_value = "10s", value_name = "DURATION")]
    pub lockstep_timeout: String,
    /// Injected misses: the controller computes u_k for these ticks (comma-separated) but does not send it,
    /// so the plant counts a late command there and holds the older one (tests of replay and accounting).
    #[arg(long, value_name = "TICKS", value_delimiter = ',')]
    pub withhold_commands: Vec<u64>,
    /// Real time: do not hold the PM QoS request /dev/cpu_dma_latency = 0 us (held by default, and by the
    /// scenario's `[realtime] pm_qos`; it costs power: idle CPUs poll instead of halting).
    #[arg(long)]
    pub no_pm_qos: bool,
    /// Print the report as JSON instead of the summary.
    #[arg(long)]
    pub json: bool,
}

/// What a caller other than `eha run` (the soak) changes in a run, and sees of it while it goes.
#[derive(Default)]
pub struct RunHooks<'a> {
    /// Write `trace.csv` (default true).
    pub csv: Option<bool>,
    /// Keep the full-rate `records.bin` (default true).
    pub records: Option<bool>,
    /// Decimation of the in-memory trace copy (default: every tick up to 600 000 ticks, else `--decimate`).
    pub memory_decimate: Option<u32>,
    /// Called once per supervisor loop (1 ms) while the processes run.
    pub on_loop: Option<&'a mut dyn FnMut(&LoopView<'_>)>,
    /// Set by the run: its directory, once created.
    pub dir: Option<PathBuf>,
    /// Print nothing at the end (the caller prints its own summary); the exit code is the same.
    pub quiet: bool,
}

/// What the supervisor knows at one pass of its loop (for [`RunHooks::on_loop`]).
pub struct LoopView<'a> {
    /// The run's directory.
    pub dir: &'a Path,
    /// The newest status of each process (plant, control), if any came yet.
    pub latest: [Option<StatusV3>; 2],
    /// The processes' pids (plant, control).
    pub pids: [u32; 2],
    /// Records the rings could not take, both rings.
    pub dropped: u64,
    /// Trips the supervisor layer latched so far.
    pub supervisor_trips: usize,
    /// Rows merged so far (ticks whose records both ends wrote).
    pub rows: u64,
}

/// `eha run`.
pub fn run(args: &RunArgs) -> CliResult {
    let l = load(args.scenario.as_deref())?;
    run_with(args, l, &mut RunHooks::default())
}

/// `eha run` of an already loaded scenario, with `hooks`.
pub fn run_with(
    args: &RunArgs,
    l: crate::studies::scenarios::Loaded,
    hooks: &mut RunHooks,
) -> CliResult {
    let mode = match args.mode.as_str() {
        "realtime" => RunMode::Realtime,
        "lockstep" => RunMode::Lockstep,
        m => {
            return Err(CliError::invalid(format!(
                "--mode {m}: unknown mode (valid: realtime, lockstep)"
            )))
        }
    };
    let cpus = crate::tools::bench::online_cpus();
    if let Some(c) = args.cpu {
        if !cpus.contains(&c) {
            return Err(CliError::invalid(format!(
                "--cpu {c}: no such CPU on this machine (valid {})",
                cpus.iter()
                    .map(|c| c.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    if mode == RunMode::Lockstep && !args.withhold_commands.is_empty() {
        return Err(CliError::invalid(
            "--withhold-commands: real time only (lockstep waits for every command; its logical twin is a scenario fault)",
        ));
    }
    let lockstep_timeout_ns = crate::tools::bench::parse_dur(
        "--lockstep-timeout",
        &args.lockstep_timeout,
        1_000_000,
        3_600_000_000_000,
    )?;
    let mut l = l;
    let timing = resolve_timing(&mut l)?;
    let bins = find_binaries(args.bin_dir.as_deref())?;
    let dir = create_run_dir(args.out.as_deref(), &l.scenario.name)?;
    let dir = std::fs::canonicalize(&dir).unwrap_or(dir);
    hooks.dir = Some(dir.clone());

    // Leftovers of killed runs: never an error for the user.
    let _ = cleanup_stale();
    let _ = remove_stale(&ring_dir());

    let run_id = RunId::unique("run");
    let plant_side = PlantSide::new(&l.plant, &l.scenario, timing.period_ns)
        .map_err(|e| CliError::invalid(format!("{}: {e}", l.source)))?;
    let op = operating_point(&plant_side);
    drop(plant_side);

    // The processes' files; each must read back exactly as the supervisor has it.
    let write = |name: &str, text: &str| -> Result<String, CliError> {
        // Written to a temporary name and renamed: a tool that polls for the file (pids.json) never
        // reads it half-written.
        let p = dir.join(name);
        let tmp = dir.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, text)
            .and_then(|()| std::fs::rename(&tmp, &p))
            .map_err(|e| CliError::infra(format!("{}: {e}", p.display())))?;
        Ok(p.display().to_string())
    };
    let scenario_file = write("scenario.toml", &l.scenario.to_toml())?;
    let plant_params_file = write("params.plant.toml", &l.plant.to_toml())?;
    let controller_params_file = write("params.controller.toml", &l.controller.to_toml())?;
    check_round_trip(&l.scenario, &l.plant, &l.controller, &dir)?;

    let last_cpu = *cpus.last().unwrap_or(&0);
    let pm_qos =
        super::placement::pm_qos_requested(mode, args.no_pm_qos, l.scenario.realtime.pm_qos);
    let (plant_place, control_place) = match mode {
        RunMode::Realtime => {
            let cpu = Some(args.cpu.unwrap_or(last_cpu));
            (
                Placement {
                    cpu,
                    priority: Some(args.priority),
                    pm_qos,
                },
                Placement {
                    cpu,
                    priority: Some(args.priority + 1),
                    pm_qos,
                },
            )
        }
        // Lockstep: normal priority, each process on its own CPU where there are two.
        RunMode::Lockstep => {
            let first = cpus.first().copied();
            let (a, b) = if cpus.len() >= 2 {
                (Some(last_cpu), first)
            } else {
                (None, None)
            };
            (
                Placement {
                    cpu: a,
                    priority: None,
                    pm_qos,
                },
                Placement {
                    cpu: b,
                    priority: None,
                    pm_qos,
                },
            )
        }
    };
    if let Some(w) = super::placement::warning(mode, &plant_place, &control_place) {
        crate::error::warn(args.json, &w);
    }
    // The supervisor holds the request too while the run goes (the processes hold their own): the value in
    // effect is read back here once both are ready.
    let mut pm_qos_guard = rt_core::exec::pm_qos::PmQos::acquire(pm_qos);
    if let Some(w) = pm_qos_guard.warning() {
        crate::error::warn(args.json, &w);
    }
    let plant_ring_path = ring_path(run_id.as_str(), "plant");
    let control_ring_path = ring_path(run_id.as_str(), "control");
    let capacity = RING_SECONDS * 1_000_000_000 / timing.period_ns;
    let mut plant_ring = RingReader::create(&plant_ring_path, 1 + PLANT_COLUMNS.len(), capacity)
        .map_err(|e| CliError::infra(e.to_string()))?;
    let mut control_ring =
        RingReader::create(&control_ring_path, 1 + CONTROL_COLUMNS.len(), capacity)
            .map_err(|e| CliError::infra(e.to_string()))?;
    let cfg = RunConfig {
        run_id: run_id.as_str().to_string(),
        mode,
        period_ns: timing.period_ns,
        outer_loop_divider: timing.outer_loop_divider,
        ticks: timing.ticks,
        plant_stall_policy: l
            .scenario
            .timing
            .plant_stall_policy
            .clone()
            .unwrap_or_else(|| "re-anchor".into()),
        trim: TrimBits::from_values([
            op.x_jack_m,
            op.elevator_angle_rad,
            op.isq_a,
            op.omega_motor_rad_s,
            op.p1_pa,
            op.p2_pa,
        ]),
        plant: plant_place,
        control: control_place,
        scenario_file,
        plant_params_file,
        controller_params_file,
        run_dir: dir.display().to_string(),
        plant_ring: plant_ring_path.display().to_string(),
        control_ring: control_ring_path.display().to_string(),
        lockstep_timeout_ns,
        start_timeout_ns: READY_TIMEOUT.as_nanos() as u64,
        withhold_command_ticks: args.withhold_commands.clone(),
    };
    let config_file = write("run.toml", &cfg.to_toml())?;

    let _ = rt_core::process::install_stop_signals();
    let node =
        RunNode::open(&run_id, Role::Supervisor).map_err(|e| CliError::infra(e.to_string()))?;
    let mut interlock = node
        .publisher::<InterlockV1>(Channel::Interlock)
        .map_err(|e| CliError::infra(e.to_string()))?;
    let mut status_plant = node
        .subscriber::<StatusV3>(Channel::StatusPlant)
        .map_err(|e| CliError::infra(e.to_string()))?;
    let mut status_control = node
        .subscriber::<StatusV3>(Channel::StatusControl)
        .map_err(|e| CliError::infra(e.to_string()))?;
    // The relay for monitors (DESIGN.md section 3): whatever comes and goes attaches here, never to the
    // real-time processes' publishers.
    let mut telemetry = node
        .publisher::<TelemetryV2>(Channel::Telemetry)
        .map_err(|e| CliError::infra(e.to_string()))?;
    let mut relay = Relay::new(TELEMETRY_NAMES_VERSION, timing.period_ns, timing.ticks);
    let names: Vec<String> = trace_schema()?
        .names()
        .take(TELEMETRY_MAX_SIGNALS)
        .map(str::to_string)
        .collect();
    write(
        "telemetry_names.json",
        &serde_json::json!({"names_version": TELEMETRY_NAMES_VERSION, "names": names}).to_string(),
    )?;
    let relay_every = (1_000_000 / timing.period_ns).max(1);
    let mut word = InterlockV1 {
        command: SupervisorCommand::Wait.as_u32(),
        ..InterlockV1::default()
    };
    let publish = |w: &mut InterlockV1, pub_: &mut rt_core::ipc::Publisher<InterlockV1>| {
        w.supervisor_heartbeat += 1;
        w.publish_ns = MonotonicClock.now_ns();
        let _ = pub_.send(w);
    };
    publish(&mut word, &mut interlock);

    let mut children = Children::spawn(&bins, &config_file, &dir)?;

    // Both Ready, bounded; a child that dies first ends the run.
    let t0 = Instant::now();
    loop {
        let p = status_plant.latest().ok().flatten();
        let c = status_control.latest().ok().flatten();
        let ready =
            |s: Option<StatusV3>| s.is_some_and(|s| s.state >= ProcessState::Ready.as_u32());
        if ready(p) && ready(c) {
            break;
        }
        if let Some(msg) = children.exited_early() {
            return Err(CliError::infra(format!(
                "{msg} before it was ready (see {}/*.log)",
                dir.display()
            )));
        }
        if rt_core::process::stop_requested() || t0.elapsed() > READY_TIMEOUT {
            children.stop();
            return Err(CliError::infra(format!(
                "the processes did not report ready within {} s (see {}/*.log)",
                READY_TIMEOUT.as_secs(),
                dir.display()
            )));
        }
        publish(&mut word, &mut interlock);
        std::thread::sleep(SUPERVISOR_PERIOD);
    }

    pm_qos_guard.refresh();
    // Written once both processes are ready: a tool that waits for it finds a run that is starting.
    write(
        "pids.json",
        &serde_json::json!({
            "supervisor": std::process::id(),
            "plant": children.plant.id(),
            "control": children.control.id(),
            "run_id": run_id.as_str(),
        })
        .to_string(),
    )?;

    let mut files = TraceFiles::in_dir(&dir, hooks.records.unwrap_or(true));
    if hooks.csv == Some(false) {
        files.csv = None;
    }
    let topts = TraceOptions {
        decimate: args.decimate,
        memory_decimate: hooks.memory_decimate.unwrap_or(if timing.ticks <= 600_000 {
            1
        } else {
            args.decimate
        }),
        expected_rows: timing.ticks,
        tick_period_ns: Some(timing.period_ns),
        ..TraceOptions::default()
    };
    let mut writer = TraceWriter::create(trace_schema()?, &files, &topts)?;
    let mut merger = Merger::new(timing.period_ns);

    word.command = SupervisorCommand::Run.as_u32();
    word.anchor_ns = MonotonicClock.now_ns() + START_LEAD_NS;
    publish(&mut word, &mut interlock);
    // The supervisor layer of the interlock, and the process faults it delivers. Lockstep: the
    // supervisor's wall-clock deadlines are off (DESIGN.md section 2); the twins act in the processes.
    let plan = ProcessFaultPlan::from_scenario(&l.scenario, timing.period_ns)
        .map_err(|e| CliError::invalid(format!("{}: {e}", l.source)))?;
    let mut guard = Guard::new(&l.scenario.interlock, &plan, timing.period_ns);
    guard.start(word.anchor_ns);
    let realtime = mode == RunMode::Realtime;
    let pids = [children.plant.id(), children.control.id()];
    let wall0 = Instant::now();
    let mut watch = [Watch::new("plant", wall0), Watch::new("control", wall0)];
    let mut hung: Option<String> = None;
    let mut interrupted = false;
    let mut push_err: Option<CliError> = None;
    let mut plant_gone_at: Option<Instant> = None;
    let mut latest: [Option<StatusV3>; 2] = [None, None];
    loop {
        plant_ring.drain(|r| merger.push_plant(r));
        control_ring.drain(|r| merger.push_control(r));
        merger.emit(false, |row| {
            if push_err.is_none() {
                if let Err(e) = writer.push(row) {
                    push_err = Some(e);
                }
            }
            if (row[1] as u64).is_multiple_of(relay_every) {
                relay.on_row(row);
                let _ = relay.publish(&mut telemetry);
            }
        });
        let now = Instant::now();
        let [wp, wc] = &mut watch;
        for (i, (w, sub)) in [(wp, &mut status_plant), (wc, &mut status_control)]
            .into_iter()
            .enumerate()
        {
            if let Ok(Some(st)) = sub.latest() {
                if st.heartbeat != w.heartbeat {
                    w.heartbeat = st.heartbeat;
                    w.seen = now;
                }
                w.finished = st.state == ProcessState::Exited.as_u32()
                    || st.state == ProcessState::Fault.as_u32();
                relay.on_status([ProcessRole::Plant, ProcessRole::Control][i], &st);
                latest[i] = Some(st);
            }
        }
        if children.all_exited() {
            break;
        }
        children.poll();
        let exited = [
            children.plant_status.is_some(),
            children.control_status.is_some(),
        ];
        if realtime {
            let now_ns = MonotonicClock.now_ns();
            let plant_st = latest[PLANT].unwrap_or_default();
            guard.deliver(now_ns, &plant_st, [pids[0], pids[1]]);
            let finished = [watch[0].finished, watch[1].finished];
            let early = [exited[0] && !finished[0], exited[1] && !finished[1]];
            guard.look(
                now_ns,
                [latest[PLANT].as_ref(), latest[CONTROL].as_ref()],
                early,
                finished,
            );
        }
        if let Some(f) = hooks.on_loop.as_mut() {
            f(&LoopView {
                dir: &dir,
                latest,
                pids: [pids[0], pids[1]],
                dropped: plant_ring.dropped() + control_ring.dropped(),
                supervisor_trips: guard.trips.len(),
                rows: merger.counts().rows,
            });
        }
        // The plant is gone (finished, or died): the controller has nothing left to answer. One that does not
        // end by itself within the deadline (stopped by a hang fault, or hung) is stopped.
        if exited[PLANT] && plant_gone_at.is_none() {
            plant_gone_at = Some(now);
        }
        if plant_gone_at.is_some_and(|t| now.duration_since(t) > HEARTBEAT_DEADLINE)
            && !exited[CONTROL]
        {
            if hung.is_none() && !watch[CONTROL].finished {
                hung = Some(format!(
                    "the control process did not end within {} ms of the plant: it was stopped",
                    HEARTBEAT_DEADLINE.as_millis()
                ));
            }
            // SAFETY: signals to our own child.
            unsafe {
                libc::kill(pids[CONTROL] as libc::pid_t, libc::SIGCONT);
            }
            children.stop();
        }
        // A lockstep child whose heartbeat stopped ends the run (no interlock in lockstep: nothing to wait
        // for).
        if !realtime && hung.is_none() {
            if let Some(w) = watch
                .iter()
                .find(|w| !w.finished && now.duration_since(w.seen) > HEARTBEAT_DEADLINE)
            {
                hung = Some(format!(
                    "the {} process's heartbeat stopped at {} for more than {} ms: the run was stopped",
                    w.who,
                    w.heartbeat,
                    HEARTBEAT_DEADLINE.as_millis()
                ));
                word.command = SupervisorCommand::Stop.as_u32();
                publish(&mut word, &mut interlock);
                children.stop();
            }
        }
        if rt_core::process::stop_requested() && !interrupted {
            interrupted = true;
            word.command = SupervisorCommand::Stop.as_u32();
        }
        let g = &guard.word;
        word.latched = g.latched;
        word.reason = g.reason;
        word.layer = g.layer;
        word.fault_tick = g.fault_tick;
        word.trip_tick = g.trip_tick;
        word.reset_seq = g.reset_seq;
        publish(&mut word, &mut interlock);
        relay.on_interlock(&word);
        // Sleep a loop period, or exactly until a fault's delivery time when that comes sooner.
        let next = MonotonicClock.now_ns() + SUPERVISOR_PERIOD.as_nanos() as u64;
        let due = if realtime {
            guard
                .next_delivery_ns(&latest[PLANT].unwrap_or_default())
                .filter(|&d| d < next)
        } else {
            None
        };
        latency::baseline::sleep_until_ns(due.unwrap_or(next));
    }
    let wall_s = wall0.elapsed().as_secs_f64();
    plant_ring.drain(|r| merger.push_plant(r));
    control_ring.drain(|r| merger.push_control(r));
    merger.emit(true, |row| {
        if push_err.is_none() {
            if let Err(e) = writer.push(row) {
                push_err = Some(e);
            }
        }
    });
    if let Some(e) = push_err {
        return Err(e);
    }
    let trace = writer.finish()?;
    let dropped = plant_ring.dropped() + control_ring.dropped();
    let _ = plant_ring.remove();
    let _ = control_ring.remove();
    let final_plant = status_plant.latest().ok().flatten().unwrap_or_default();
    let final_control = status_control.latest().ok().flatten().unwrap_or_default();
    drop(interlock);
    drop(telemetry);
    drop(status_plant);
    drop(status_control);
    drop(node);

    let exit = children.exit_summary();
    let counts = merger.counts();
    let mut schedule = Schedule {
        schema_version: 2,
        ticks: timing.ticks,
        controller_skipped: std::mem::take(&mut merger.skipped_ticks),
        applied_exceptions: std::mem::take(&mut merger.applied_exceptions),
        delivered: guard.delivered.clone(),
        ..Schedule::default()
    };
    schedule.take_interlock_from(&merger.seen, &l.scenario, timing.period_ns);
    write(
        "schedule.json",
        &serde_json::to_string(&schedule).map_err(|e| CliError::infra(e.to_string()))?,
    )?;

    let trip = merger.controller_trip.and_then(|(tick, code)| {
        control_proc::FaultCode::from_code(code).map(|code| ControllerTrip { code, tick })
    });
    // Late ticks: every tick the plant applied anything but u_{k-1}.
    let late: Vec<u64> = schedule.applied_exceptions.iter().map(|e| e.0).collect();
    // The plant's divergence: its trip in the records (the tick), its status (the variable).
    let divergence = merger
        .seen
        .plant_trips
        .iter()
        .find(|t| t.1 == rt_core::contract::payloads::InterlockReason::PlantDiverged.as_u32())
        .map(|&(tick, _)| crate::outputs::report::DivergenceReport {
            tick,
            t_s: crate::studies::sim::tick_time_s(tick, timing.period_ns),
            signal: plant_proc::side::Divergence::signal_of_code(final_plant.fault_code)
                .unwrap_or("unknown")
                .to_string(),
        });
    let inputs = crate::studies::trips::TripInputs {
        scenario: &l.scenario,
        plan: &plan,
        period_ns: timing.period_ns,
        late: &late,
        diverged_at: divergence.as_ref().map(|d| d.tick),
    };
    let events = realtime_events(
        &l,
        &timing,
        &inputs,
        &merger.seen,
        realtime.then_some(&guard),
        trip,
    );
    let sim_run = SimRun {
        timing,
        trace,
        wall_s,
        late_commands: counts.late_commands,
        events,
        fault_mask: merger.seen.fault_mask.clone(),
        delivered: guard.delivered.clone(),
        divergence,
    };
    let mut report = build_report(&l, &sim_run, mode.name())?;
    report.counters = Counters {
        late_commands: counts.late_commands,
        controller_skips: counts.controller_skips,
        stalls: final_plant.stalls + final_control.stalls,
        stall_ns_total: final_plant.stall_ns_total + final_control.stall_ns_total,
        overruns: final_plant.overruns + final_control.overruns,
        controller_overruns: final_control.overruns,
        plant_misses_by_controller: final_plant.peer_misses,
        dropped_records: dropped,
    };
    report.timing = serde_json::json!({
        "period_ns": timing.period_ns,
        "outer_loop_divider": timing.outer_loop_divider,
        "controller_release": "sample",
        "run_id": run_id.as_str(),
        // Requested vs in effect (read back while both processes ran); each process holds its own too.
        "pm_qos": pm_qos_guard.report(),
        "processes": {
            "plant": status_json(&final_plant, &exit.plant),
            "control": status_json(&final_control, &exit.control),
        },
        "merge": {
            "rows": counts.rows,
            "misordered": counts.misordered,
        },
        // Per loop, written by each process at exit (real time only): wake-up latency, execution time,
        // sample age, round trip, in ns; max and p99.9 are the figures to read first.
        "loops": {
            "plant": loop_histograms(&dir, "plant"),
            "control": loop_histograms(&dir, "control"),
        },
    });
    if counts.rows != timing.ticks {
        report.failures.push(format!(
            "the records hold {} of {} ticks (a process ended early: {}; {})",
            counts.rows, timing.ticks, exit.plant, exit.control
        ));
    }
    if interrupted {
        report
            .failures
            .push("interrupted (SIGINT/SIGTERM): the run stopped early".into());
    }
    if let Some(h) = hung {
        report.failures.push(h);
    }
    report.result = crate::outputs::report::result_of(&report.failures, &report.checks);
    write_run_dir(&dir, &l, &timing, &report, &sim_run)?;
    if !exit.ok && !interrupted {
        crate::error::warn(
            args.json,
            &format!(
                "a process failed: {}; {} (see {}/*.log)",
                exit.plant,
                exit.control,
                dir.display()
            ),
        );
    }
    if hooks.quiet {
        return Ok(crate::studies::sim_cmd::exit_code(report.result));
    }
    finish(&dir, &report, args.json)
}

fn loop_histograms(dir: &Path, who: &str) -> serde_json::Value {
    std::fs::read_to_string(dir.join(format!("{who}.histograms.json")))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null)
}

fn status_json(s: &StatusV3, exit: &str) -> serde_json::Value {
    serde_json::json!({
        "exit": exit,
        "heartbeat": s.heartbeat,
        "last_tick": s.tick,
        "late_commands": s.late_commands,
        "skips": s.skips,
        "overruns": s.overruns,
        "stalls": s.stalls,
        "stall_ns_total": s.stall_ns_total,
        "peer_misses": s.peer_misses,
        "exec_ns_max": s.exec_ns_max,
        "wake_latency_ns_max": s.wake_latency_ns_max,
        "records_written": s.records_written,
        "records_dropped": s.records_dropped,
        "state": ProcessState::from_u32(s.state).map_or("unknown", |p| p.as_str()),
    })
}

/// The scenario and parameter files must read back exactly as the supervisor holds them: the processes
/// build from them.
fn check_round_trip(
    s: &Scenario,
    plant: &EhaParams,
    ctrl: &EhaParams,
    dir: &Path,
) -> Result<(), CliError> {
    let read = |n: &str| {
        std::fs::read_to_string(dir.join(n)).map_err(|e| CliError::infra(format!("{n}: {e}")))
    };
    let s2 = Scenario::from_resolved_toml(&read("scenario.toml")?)
        .map_err(|e| CliError::infra(e.to_string()))?;
    let p2 = EhaParams::from_toml(&read("params.plant.toml")?)
        .map_err(|e| CliError::infra(e.to_string()))?;
    let c2 = EhaParams::from_toml(&read("params.controller.toml")?)
        .map_err(|e| CliError::infra(e.to_string()))?;
    if &s2 != s || &p2 != plant || &c2 != ctrl {
        return Err(CliError::infra(
            "the resolved scenario or parameters do not read back exactly",
        ));
    }
    Ok(())
}

/// The two binaries: next to this executable, or in `--bin-dir`.
pub struct Binaries {
    pub plant: PathBuf,
    pub control: PathBuf,
}

pub fn find_binaries(bin_dir: Option<&Path>) -> Result<Binaries, CliError> {
    let dir = match bin_dir {
        Some(d) => d.to_path_buf(),
        None => std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(Path::to_path_buf))
            .ok_or_else(|| {
                CliError::infra("cannot tell where this executable is; give --bin-dir")
            })?,
    };
    let find = |name: &str| {
        let p = dir.join(name);
        if p.is_file() {
            Ok(p)
        } else {
            Err(CliError::invalid(format!(
                "missing binary {name} in {} (build with `cargo build --release --workspace`, or give --bin-dir)",
                dir.display()
            )))
        }
    };
    Ok(Binaries {
        plant: find("eha-plant")?,
        control: find("eha-control")?,
    })
}

/// The two children: spawned, watched, reaped by pid.
struct Children {
    plant: Child,
    control: Child,
    plant_status: Option<std::process::ExitStatus>,
    control_status: Option<std::process::ExitStatus>,
}

/// How the children ended.
struct ExitSummary {
    ok: bool,
    plant: String,
    control: String,
}

impl Children {
    fn spawn(bins: &Binaries, config: &str, dir: &Path) -> Result<Children, CliError> {
        let start = |bin: &Path, log: &str| -> Result<Child, CliError> {
            let log_path = dir.join(log);
            let out = std::fs::File::create(&log_path)
                .map_err(|e| CliError::infra(format!("{}: {e}", log_path.display())))?;
            let err = out
                .try_clone()
                .map_err(|e| CliError::infra(format!("{}: {e}", log_path.display())))?;
            Command::new(bin)
                .arg("--config")
                .arg(config)
                .stdin(Stdio::null())
                .stdout(out)
                .stderr(err)
                .spawn()
                .map_err(|e| CliError::infra(format!("{}: cannot start: {e}", bin.display())))
        };
        let plant = start(&bins.plant, "plant.log")?;
        let control = match start(&bins.control, "control.log") {
            Ok(c) => c,
            Err(e) => {
                let mut plant = plant;
                let _ = plant.kill();
                let _ = plant.wait();
                return Err(e);
            }
        };
        Ok(Children {
            plant,
            control,
            plant_status: None,
            control_status: None,
        })
    }

    fn poll(&mut self) {
        if self.plant_status.is_none() {
            self.plant_status = self.plant.try_wait().ok().flatten();
        }
        if self.control_status.is_none() {
            self.control_status = self.control.try_wait().ok().flatten();
        }
    }

    fn all_exited(&mut self) -> bool {
        self.poll();
        self.plant_status.is_some() && self.control_status.is_some()
    }

    fn exited_early(&mut self) -> Option<String> {
        self.poll();
        if let Some(s) = self.plant_status {
            self.stop();
            return Some(format!("eha-plant exited ({s})"));
        }
        if let Some(s) = self.control_status {
            self.stop();
            return Some(format!("eha-control exited ({s})"));
        }
        None
    }

    /// SIGTERM both, then SIGKILL what is left after 2 s; reaps both.
    fn stop(&mut self) {
        for c in [&self.plant, &self.control] {
            // SAFETY: kill on our own child's pid.
            unsafe {
                libc::kill(c.id() as libc::pid_t, libc::SIGTERM);
            }
        }
        let t0 = Instant::now();
        while !self.all_exited() && t0.elapsed() < Duration::from_secs(2) {
            std::thread::sleep(Duration::from_millis(5));
        }
        if self.plant_status.is_none() {
            let _ = self.plant.kill();
            self.plant_status = self.plant.wait().ok();
        }
        if self.control_status.is_none() {
            let _ = self.control.kill();
            self.control_status = self.control.wait().ok();
        }
    }

    fn exit_summary(&mut self) -> ExitSummary {
        self.poll();
        let d = |s: Option<std::process::ExitStatus>, who: &str| match s {
            Some(s) if s.success() => (true, format!("{who} exited 0")),
            Some(s) => (false, format!("{who} {s}")),
            None => (false, format!("{who} still running")),
        };
        let (a, plant) = d(self.plant_status, "eha-plant");
        let (b, control) = d(self.control_status, "eha-control");
        ExitSummary {
            ok: a && b,
            plant,
            control,
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        if !self.all_exited() {
            self.stop();
        }
    }
}
