//! `eha run`: the two real-time processes under the supervisor, in real time or lockstep.
//!
//! [`run_with`] goes through the run's steps in order, each a function:
//! 1. [`RunOptions::parse`]: the flags (mode, CPU, lockstep timeout), checked before anything is created.
//! 2. [`prepare_run_dir`]: the scenario's timing resolved, the binaries found ([`super::children`]), the
//!    output directory created (it must not exist), leftovers of killed runs cleaned, the resolved scenario
//!    and parameter sets written (each must read back exactly).
//! 3. [`placements`], the PM QoS request, the record rings, the run configuration `run.toml`.
//! 4. The supervisor's node and ports ([`super::supervise::Ports`]), the two children started, their Ready,
//!    `pids.json`, the trace writer, the Run command with the common anchor, the supervisor's layer of the
//!    interlock ([`super::guard`]).
//! 5. [`super::supervise::Session::supervise`]: the loop while they run (drain the rings into the trace,
//!    relay telemetry to monitors, watch the children, deliver process faults).
//! 6. The end: the trace finished, the rings removed, the applied inputs (`schedule.json`, for
//!    `eha replay`) written, the report ([`super::run_report`], same keys as `eha sim`) and the run
//!    directory.

use std::path::{Path, PathBuf};

use control_proc::side::CONTROL_COLUMNS;
use plant_proc::side::{PlantSide, PLANT_COLUMNS};
use rt_core::contract::channels::RunId;
use rt_core::contract::params::EhaParams;
use rt_core::contract::payloads::{StatusV3, SupervisorCommand};
use rt_core::contract::process_faults::{ProcessFaultKind, ProcessFaultPlan};
use rt_core::contract::run_config::{Placement, RunConfig, RunMode, TrimBits};
use rt_core::contract::scenario::Scenario;
use rt_core::exec::clock::{Clock, MonotonicClock};
use rt_core::ipc::cleanup_stale;
use rt_core::os::pm_qos::PmQos;
use rt_core::shm_ring::{remove_stale, ring_dir, ring_path, RingReader};

use super::applied_inputs::AppliedInputs;
use super::children::{find_binaries, Children};
use super::guard::Guard;
use super::merge::Merger;
use super::run_report::{assemble, RunEnd};
use super::supervise::{Ports, Session, READY_TIMEOUT};
use crate::error::{CliError, CliResult};
use crate::outputs::run_dir::create_run_dir;
use crate::outputs::trace::{TraceFiles, TraceOptions, TraceWriter};
use crate::studies::scenarios::{load_at, Loaded};
use crate::studies::sim::{operating_point, resolve_timing, trace_schema, RunTiming};
use crate::studies::sim_cmd::{finish, write_run_dir};

/// Records each ring holds: 2 s at 10 kHz (the supervisor drains every millisecond).
const RING_SECONDS: u64 = 2;
/// Real time: the anchor is this far after the Run command, so both processes are waiting when it comes.
const START_LEAD_NS: u64 = 50_000_000;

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
    #[command(flatten)]
    pub rate: crate::studies::rate::RateArg,
    #[command(flatten)]
    pub junit: crate::outputs::junit::JunitArg,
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

/// A real-time `supervisor_hang` needs a harness to stop and resume the supervisor (a stopped process
/// cannot resume itself); without one (no [`HARNESS_ENV`] in the environment) the run is refused.
///
/// [`HARNESS_ENV`]: rt_core::process::hang_harness::HARNESS_ENV
fn refuse_unharnessed_supervisor_hang(l: &Loaded, mode: RunMode) -> Result<(), CliError> {
    use rt_core::process::hang_harness::HARNESS_ENV;
    let hang = l.scenario.faults.iter().position(|f| {
        ProcessFaultKind::from_name(&f.kind) == Some(ProcessFaultKind::SupervisorHang)
    });
    match hang {
        Some(i) if mode == RunMode::Realtime && std::env::var_os(HARNESS_ENV).is_none() => {
            Err(CliError::invalid(format!(
                "{}: faults[{i}].kind: supervisor_hang in real time needs the harness that stops and \
                 resumes the supervisor (`eha campaign run`, or a test that sets {HARNESS_ENV}); run it \
                 --mode in-process or lockstep, or through `eha campaign run`",
                l.source
            )))
        }
        _ => Ok(()),
    }
}

/// `eha run`.
pub fn run(args: &RunArgs) -> CliResult {
    let l = load_at(args.scenario.as_deref(), args.rate.period_ns()?)?;
    run_with(args, l, &mut RunHooks::default())
}

/// `eha run` of an already loaded scenario, with `hooks`.
pub fn run_with(args: &RunArgs, l: Loaded, hooks: &mut RunHooks) -> CliResult {
    let opts = RunOptions::parse(args)?;
    refuse_unharnessed_supervisor_hang(&l, opts.mode)?;
    let junit = args.junit.claim(args.out.as_deref())?;
    let mut l = l;
    let timing = resolve_timing(&mut l)?;
    let files = prepare_run_dir(args, &l, &timing)?;
    let dir = files.dir.clone();
    hooks.dir = Some(dir.clone());

    let pm_qos =
        super::placement::pm_qos_requested(opts.mode, args.no_pm_qos, l.scenario.realtime.pm_qos);
    let (plant_place, control_place) = placements(opts.mode, args, &opts.cpus, pm_qos);
    if let Some(w) = super::placement::warning(opts.mode, &plant_place, &control_place) {
        crate::error::warn(args.json, &w);
    }
    // The supervisor holds the request too while the run goes (the processes hold their own): the value in
    // effect is read back here once both are ready.
    let mut pm_qos_guard = PmQos::acquire(pm_qos);
    if let Some(w) = pm_qos_guard.warning() {
        crate::error::warn(args.json, &w);
    }
    let (rings, cfg) = rings_and_config(
        args,
        &l,
        &timing,
        &opts,
        &files,
        [plant_place, control_place],
    )?;
    let config_file = write_file(&dir, "run.toml", &cfg.to_toml())?;

    let _ = rt_core::process::install_stop_signals();
    let mut ports = Ports::open(&files.run_id, timing.period_ns, timing.ticks, &dir)?;
    let mut children = Children::spawn(&files.bins, &config_file, &dir)?;
    ports.await_ready(&mut children, &dir)?;

    pm_qos_guard.refresh();
    let [plant_pid, control_pid] = children.pids();
    let writer = trace_writer(args, hooks, &timing, &dir)?;
    let merger = Merger::new(timing.period_ns);

    ports.word.command = SupervisorCommand::Run.as_u32();
    ports.word.anchor_ns = MonotonicClock.now_ns() + START_LEAD_NS;
    ports.publish();
    // Written once both processes are ready and the start is set: a tool that waits for it finds a run
    // that is starting, and its time base (the harness of a supervisor hang sleeps to a tick's time).
    write_file(
        &dir,
        "pids.json",
        &serde_json::json!({
            "supervisor": std::process::id(),
            "plant": plant_pid,
            "control": control_pid,
            "run_id": files.run_id.as_str(),
            "anchor_ns": ports.word.anchor_ns,
            "period_ns": timing.period_ns,
        })
        .to_string(),
    )?;
    // The supervisor layer of the interlock, and the process faults it delivers. Lockstep: the
    // supervisor's wall-clock deadlines are off (docs/DESIGN.md section 2); the twins act in the processes.
    let plan = ProcessFaultPlan::from_scenario(&l.scenario, timing.period_ns)
        .map_err(|e| CliError::invalid(format!("{}: {e}", l.source)))?;
    let mut guard = Guard::new(&l.scenario.interlock, &plan, timing.period_ns);
    guard.start(ports.word.anchor_ns);
    let mut session = Session {
        ports,
        rings,
        merger,
        writer,
        guard,
        children,
        realtime: opts.mode == RunMode::Realtime,
        period_ns: timing.period_ns,
    };
    let watched = session.supervise(&dir, hooks)?;

    let Session {
        mut ports,
        rings: [plant_ring, control_ring],
        mut merger,
        writer,
        guard,
        mut children,
        ..
    } = session;
    let trace = writer.finish()?;
    let dropped = plant_ring.dropped() + control_ring.dropped();
    let _ = plant_ring.remove();
    let _ = control_ring.remove();
    let final_status = ports.final_statuses();
    ports.close();

    let exit = children.exit_summary();
    let applied = applied_inputs(&mut merger, &guard, &l, &timing)?;
    write_file(
        &dir,
        "schedule.json",
        &serde_json::to_string(&applied).map_err(|e| CliError::infra(e.to_string()))?,
    )?;
    let (report, sim_run) = assemble(RunEnd {
        l: &l,
        timing,
        mode: opts.mode,
        dir: &dir,
        run_id: files.run_id.as_str(),
        plan: &plan,
        merger: &merger,
        guard: &guard,
        applied: &applied,
        trace,
        wall_s: watched.wall_s,
        final_status,
        exit: &exit,
        dropped,
        pm_qos: pm_qos_guard.report(),
        hung: watched.hung,
        interrupted: watched.interrupted,
    })?;
    write_run_dir(&dir, &l, &timing, &report, &sim_run)?;
    if let Some(j) = &junit {
        j.write(&crate::studies::run_junit::run_junit(
            "eha run", &report, &dir,
        ))?;
    }
    if !exit.ok && !watched.interrupted {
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

/// The flags of `eha run` that are checked before anything is created.
struct RunOptions {
    mode: RunMode,
    /// This machine's online CPUs.
    cpus: Vec<usize>,
    lockstep_timeout_ns: u64,
}

impl RunOptions {
    /// `--mode`, `--cpu` (a CPU of this machine), `--withhold-commands` (real time only) and
    /// `--lockstep-timeout`, or the one-line error naming the flag.
    fn parse(args: &RunArgs) -> Result<RunOptions, CliError> {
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
        Ok(RunOptions {
            mode,
            cpus,
            lockstep_timeout_ns,
        })
    }
}

/// The run directory as [`prepare_run_dir`] leaves it, and what the later steps take from that step.
struct RunFiles {
    dir: PathBuf,
    bins: super::children::Binaries,
    run_id: RunId,
    /// The plant's operating point (the trim the processes start from).
    op: control_proc::OperatingPoint,
    scenario_file: String,
    plant_params_file: String,
    controller_params_file: String,
}

/// Finds the binaries, creates the run directory (it must not exist), cleans what killed runs left, and
/// writes the resolved scenario and parameter sets (each must read back exactly as the supervisor has it:
/// the processes build from them).
fn prepare_run_dir(args: &RunArgs, l: &Loaded, timing: &RunTiming) -> Result<RunFiles, CliError> {
    let bins = find_binaries(args.bin_dir.as_deref())?;
    let dir = create_run_dir(args.out.as_deref(), &l.scenario.name)?;
    let dir = std::fs::canonicalize(&dir).unwrap_or(dir);

    // Leftovers of killed runs: never an error for the user.
    let _ = cleanup_stale();
    let _ = remove_stale(&ring_dir());

    let run_id = RunId::unique("run");
    let plant_side = PlantSide::new(&l.plant, &l.scenario, timing.period_ns)
        .map_err(|e| CliError::invalid(format!("{}: {e}", l.source)))?;
    let op = operating_point(&plant_side);
    drop(plant_side);

    let scenario_file = write_file(&dir, "scenario.toml", &l.scenario.to_toml())?;
    let plant_params_file = write_file(&dir, "params.plant.toml", &l.plant.to_toml())?;
    let controller_params_file =
        write_file(&dir, "params.controller.toml", &l.controller.to_toml())?;
    check_round_trip(&l.scenario, &l.plant, &l.controller, &dir)?;
    Ok(RunFiles {
        dir,
        bins,
        run_id,
        op,
        scenario_file,
        plant_params_file,
        controller_params_file,
    })
}

/// Writes `name` in the run directory and returns its path. Written to a temporary name and renamed: a
/// tool that polls for the file (pids.json) never reads it half-written.
pub(super) fn write_file(dir: &Path, name: &str, text: &str) -> Result<String, CliError> {
    let p = dir.join(name);
    let tmp = dir.join(format!(".{name}.tmp"));
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, &p))
        .map_err(|e| CliError::infra(format!("{}: {e}", p.display())))?;
    Ok(p.display().to_string())
}

/// Where each process runs (plant, control). Real time: both on `--cpu` (default the last CPU), the plant
/// at `--priority`, the controller one above. Lockstep: normal priority, each process on its own CPU
/// where there are two.
fn placements(
    mode: RunMode,
    args: &RunArgs,
    cpus: &[usize],
    pm_qos: bool,
) -> (Placement, Placement) {
    let last_cpu = *cpus.last().unwrap_or(&0);
    match mode {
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
    }
}

/// The two record rings (plant, control; [`RING_SECONDS`] of records each) and the run configuration the
/// processes read (`run.toml`).
fn rings_and_config(
    args: &RunArgs,
    l: &Loaded,
    timing: &RunTiming,
    opts: &RunOptions,
    files: &RunFiles,
    [plant_place, control_place]: [Placement; 2],
) -> Result<([RingReader; 2], RunConfig), CliError> {
    let plant_ring_path = ring_path(files.run_id.as_str(), "plant");
    let control_ring_path = ring_path(files.run_id.as_str(), "control");
    let capacity = RING_SECONDS * 1_000_000_000 / timing.period_ns;
    let plant_ring = RingReader::create(&plant_ring_path, 1 + PLANT_COLUMNS.len(), capacity)
        .map_err(|e| CliError::infra(e.to_string()))?;
    let control_ring = RingReader::create(&control_ring_path, 1 + CONTROL_COLUMNS.len(), capacity)
        .map_err(|e| CliError::infra(e.to_string()))?;
    let cfg = RunConfig {
        run_id: files.run_id.as_str().to_string(),
        mode: opts.mode,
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
            files.op.x_jack_m,
            files.op.elevator_angle_rad,
            files.op.isq_a,
            files.op.omega_motor_rad_s,
            files.op.p1_pa,
            files.op.p2_pa,
        ]),
        plant: plant_place,
        control: control_place,
        scenario_file: files.scenario_file.clone(),
        plant_params_file: files.plant_params_file.clone(),
        controller_params_file: files.controller_params_file.clone(),
        run_dir: files.dir.display().to_string(),
        plant_ring: plant_ring_path.display().to_string(),
        control_ring: control_ring_path.display().to_string(),
        lockstep_timeout_ns: opts.lockstep_timeout_ns,
        start_timeout_ns: READY_TIMEOUT.as_nanos() as u64,
        // The controller's bound on a silent plant: the start's bound, the value it has always had.
        realtime_sample_wait_ns: READY_TIMEOUT.as_nanos() as u64,
        withhold_command_ticks: args.withhold_commands.clone(),
    };
    Ok(([plant_ring, control_ring], cfg))
}

/// The trace writer: `trace.csv` every `--decimate`th tick, `records.bin` every tick, the in-memory copy
/// the report is evaluated from (as `hooks` change them).
fn trace_writer(
    args: &RunArgs,
    hooks: &RunHooks,
    timing: &RunTiming,
    dir: &Path,
) -> Result<TraceWriter, CliError> {
    let mut files = TraceFiles::in_dir(dir, hooks.records.unwrap_or(true));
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
    TraceWriter::create(trace_schema()?, &files, &topts)
}

/// The applied inputs of the run (for `eha replay`): what the merge saw of late commands, unanswered
/// samples and the interlock, and the faults the supervisor delivered.
fn applied_inputs(
    merger: &mut Merger,
    guard: &Guard,
    l: &Loaded,
    timing: &RunTiming,
) -> Result<AppliedInputs, CliError> {
    let mut applied = AppliedInputs {
        schema_version: 2,
        ticks: timing.ticks,
        controller_skipped: std::mem::take(&mut merger.skipped_ticks),
        applied_exceptions: std::mem::take(&mut merger.applied_exceptions),
        delivered: guard.delivered.clone(),
        ..AppliedInputs::default()
    };
    applied.take_interlock_from(&merger.seen, &l.scenario, timing.period_ns);
    Ok(applied)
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
