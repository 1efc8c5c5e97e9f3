//! `eha bench --ipc`: one-way latency through the project's channels between two processes, beside a raw
//! iceoryx2 ping-pong of the same payload sizes, interleaved in one run (docs/DESIGN.md section 8: median <= 2 us,
//! within 1.2x of raw iceoryx2).
//!
//! The `ipc` part of `eha bench` ([`run_part`]), measured for `--duration`; it does not depend on the
//! period.
//!
//! Two processes, one per CPU, both at normal priority (SCHED_OTHER, never SCHED_FIFO: they busy-poll):
//! this one (the "bench", playing the plant) and a peer, the same `eha` binary started with the hidden
//! subcommand `eha __ipc-peer` (playing the controller). Two arms alternate in slices:
//! - `project`: the bench publishes a `SensorsV1` on `eha/<run>/sensors` through `rt_core::ipc`, the peer
//!   looks it up with `take_tick` and answers a `CommandsV2` on `eha/<run>/commands`, which the bench looks up
//!   with `take_tick`: exactly the exchange of a real run;
//! - `raw`: the same exchange on bare iceoryx2 (default service settings, `loan_uninit` / `receive`) with
//!   payloads of the same sizes (136 and 144 bytes).
//!
//! The peer polls both arms in every iteration, so both pay the same for the arm that is idle.
//!
//! One-way latency = round trip / 2, both ends read on the bench's CLOCK_MONOTONIC. One clock needs no
//! assumption about the two CPUs' clocks and includes every cost of both directions; halving assumes the two
//! directions cost the same, which is why the forward one-way latency from timestamps (the peer's
//! CLOCK_MONOTONIC when it answers minus the bench's before it sent: same machine, same clock) is reported
//! beside it. Round trips that get no answer within 10 ms are counted as missed, never dropped.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, SystemTime};

use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use latency::baseline::{monotonic_now_ns, sleep_until_ns};
use latency::hist::LatencyHist;
use latency::Summary;
use rt_core::contract::channels::{Channel, RunId};
use rt_core::contract::payloads::{CommandsV2, SensorsV1};
use rt_core::ipc::{Publisher, Role, RunNode, TickSubscriber};
use rt_core::os::{self, RtRequest};
use rt_core::units::Ns;
use serde::Serialize;

use super::bench::parse_dur;
use super::bench::{BenchArgs, Goal, Part, Ratios};
use super::bench_files::{write_bench_files, LoggedSlice};
use crate::error::{CliError, CliResult, EXIT_OK};

/// Histograms resolve latencies up to 10 s; longer ones are clamped and counted.
const HIST_HIGHEST_NS: u64 = 10_000_000_000;
/// A round trip without an answer after this long is counted as missed and the bench moves on.
const ROUND_TRIP_TIMEOUT_NS: u64 = 10_000_000;
/// This many missed round trips in a row mean the peer is gone: the bench stops with an error.
const MAX_CONSECUTIVE_MISSES: u32 = 100;
/// Unrecorded round trips per arm before the first slice (connections made, caches warm).
const WARM_UP_ROUND_TRIPS: u64 = 2_000;
/// How long the bench waits for the peer to connect.
const PEER_CONNECT_TIMEOUT_NS: u64 = 10_000_000_000;
/// The peer exits by itself after this long without a ping (a bench that died without killing it).
const PEER_IDLE_EXIT_NS: u64 = 5_000_000_000;
/// How long the bench waits for the peer to exit after the stop ping, before SIGKILL.
const PEER_EXIT_WAIT: Duration = Duration::from_secs(2);
/// cyclictest-format histogram: 1 us bins up to 1 ms.
const CYCLICTEST_MAX_US: usize = 1_000;
/// `words[0]` of a raw ping that asks the peer to exit.
const STOP_TICK: u64 = u64::MAX;
/// Goals of docs/DESIGN.md section 8.
const GOAL_MEDIAN_NS: u64 = 2_000;
const GOAL_RATIO: f64 = 1.2;

/// The raw arm's ping: as large as a `SensorsV1`. `words[0]` is the tick, `words[1]` the send time.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("eha::bench::RawPingV1")]
#[repr(C)]
struct RawPing {
    words: [u64; 17],
}

/// The raw arm's pong: as large as a `CommandsV2`. `words[0]` is the tick, `words[1]` the peer's time.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("eha::bench::RawPongV2")]
#[repr(C)]
struct RawPong {
    words: [u64; 19],
}

const _: () = assert!(std::mem::size_of::<RawPing>() == std::mem::size_of::<SensorsV1>());
const _: () = assert!(std::mem::size_of::<RawPong>() == std::mem::size_of::<CommandsV2>());

/// Service names of the raw arm, under the bench's run id.
fn raw_ping_name(run: &RunId) -> String {
    format!("{}raw-ping", run.service_prefix())
}
fn raw_pong_name(run: &RunId) -> String {
    format!("{}raw-pong", run.service_prefix())
}

/// Arguments of the hidden `eha __ipc-peer` (started by `eha bench --ipc`, not by users).
#[derive(Debug, clap::Args)]
pub struct PeerArgs {
    /// Run id of the bench's services.
    #[arg(long, value_name = "ID")]
    pub run_id: String,
    /// CPU to pin the peer to.
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// Exit after this long whatever happens.
    #[arg(long, default_value = "60s", value_name = "DURATION")]
    pub timeout: String,
}

/// Validated settings of an IPC benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct IpcBenchConfig {
    pub duration_ns: u64,
    pub slice_ns: u64,
    pub bench_cpu: usize,
    pub peer_cpu: usize,
    pub ping_bytes: usize,
    pub pong_bytes: usize,
    pub round_trip_timeout_ns: u64,
}

/// One arm's results.
#[derive(Debug, Clone, Serialize)]
pub struct IpcArmResult {
    pub name: &'static str,
    pub description: &'static str,
    pub slices: u64,
    /// Round trips answered (each one sample of both distributions).
    pub round_trips: u64,
    /// Round trips without an answer within the timeout (the `missed` of both distributions).
    pub missed: u64,
    /// Round trip / 2, on the bench's clock.
    pub one_way: Summary,
    /// The round trip itself, on the bench's clock.
    pub round_trip: Summary,
    /// Peer's answer time minus bench's send time, both CLOCK_MONOTONIC.
    pub forward: Summary,
    #[serde(skip)]
    one_way_hist: LatencyHist,
    #[serde(skip)]
    round_trip_hist: LatencyHist,
    #[serde(skip)]
    forward_hist: LatencyHist,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Goals {
    median_one_way_ns: u64,
    median_goal_ns: u64,
    median_met: bool,
    ratio_p50: Option<f64>,
    ratio_goal: f64,
    ratio_met: bool,
}

const METHOD: &str = "one-way = round trip / 2 on the bench process's CLOCK_MONOTONIC (one clock); forward = \
                      peer's CLOCK_MONOTONIC at its answer minus the bench's before sending (same machine)";

/// One slice, kept for the interval log.
struct SliceRecord {
    arm: usize,
    start: Duration,
    length: Duration,
    /// One-way (round trip / 2).
    hist: LatencyHist,
    rt_hist: LatencyHist,
}

struct IpcBenchRun {
    arms: Vec<IpcArmResult>,
    slices: Vec<SliceRecord>,
    start_wall: SystemTime,
}

/// The IPC part of `eha bench`: measures, writes its files into `dir` and describes what it found. Uses
/// `--duration`, `--slice`; the bench runs on the first available CPU and the peer on the last.
pub fn run_part(cfg: &IpcBenchConfig, dir: &Path) -> Result<Part, CliError> {
    let run = run_bench(cfg)?;
    write_files(dir, &run)?;
    let arms = run.arms;
    let ratio = Ratios::of(&arms[0].one_way, &arms[1].one_way);
    let ratio_round_trip = Ratios::of(&arms[0].round_trip, &arms[1].round_trip);
    let goals = Goals {
        median_one_way_ns: arms[0].one_way.p50_ns,
        median_goal_ns: GOAL_MEDIAN_NS,
        median_met: arms[0].one_way.count > 0 && arms[0].one_way.p50_ns <= GOAL_MEDIAN_NS,
        ratio_p50: ratio.p50,
        ratio_goal: GOAL_RATIO,
        ratio_met: ratio.p50.is_some_and(|r| r <= GOAL_RATIO),
    };
    let suite_goals = vec![
        Goal::at_most(
            "ipc",
            "project one-way median, ns",
            (arms[0].one_way.count > 0).then_some(arms[0].one_way.p50_ns as f64),
            GOAL_MEDIAN_NS as f64,
        ),
        Goal::at_most("ipc", "project / raw one-way at p50", ratio.p50, GOAL_RATIO),
    ];
    let mut lines = vec![format!(
        "ipc: project channels vs raw iceoryx2, {} B ping / {} B pong, busy polling at normal priority, bench \
         on CPU {}, peer on CPU {}, {} in slices of {} (independent of --period)",
        cfg.ping_bytes,
        cfg.pong_bytes,
        cfg.bench_cpu,
        cfg.peer_cpu,
        Ns(cfg.duration_ns),
        Ns(cfg.slice_ns)
    )];
    lines.push("  one-way = round trip / 2 on one clock (unanswered round trips = missed):".into());
    for a in &arms {
        lines.push(format!("    {:<8} {}", a.name, a.one_way.line_us()));
    }
    lines.push("  round trip:".into());
    for a in &arms {
        lines.push(format!("    {:<8} {}", a.name, a.round_trip.line_us()));
    }
    lines
        .push("  forward one-way from CLOCK_MONOTONIC stamps (includes the peer's lookup):".into());
    for a in &arms {
        lines.push(format!("    {:<8} {}", a.name, a.forward.line_us()));
    }
    lines.push(format!("  project/raw one-way {}", ratio.line()));
    lines.push(format!(
        "  project/raw round trip {}",
        ratio_round_trip.line()
    ));
    let json = serde_json::json!({
        "method": METHOD,
        "config": cfg,
        "arms": arms,
        "ratio_project_vs_raw": ratio,
        "ratio_round_trip_project_vs_raw": ratio_round_trip,
        "goals": goals,
    });
    Ok(Part {
        name: "ipc",
        json,
        lines,
        goals: suite_goals,
    })
}

/// Checks the arguments `eha bench --ipc` uses and picks the two CPUs.
pub fn validate(args: &BenchArgs) -> Result<IpcBenchConfig, CliError> {
    let duration_ns = parse_dur(
        "--duration",
        &args.duration,
        100_000_000,
        86_400_000_000_000,
    )?;
    let slice_ns = parse_dur("--slice", &args.slice, 10_000_000, duration_ns)?;
    let cpus =
        os::available_cpus().map_err(|e| CliError::infra(format!("cannot read the CPUs: {e}")))?;
    let (bench_cpu, peer_cpu) = match (cpus.first(), cpus.last()) {
        (Some(&a), Some(&b)) if a != b => (a, b),
        _ => {
            return Err(CliError::infra(format!(
                "eha bench --ipc needs two CPUs (one per busy-polling process); this process may use {}",
                os::format_cpu_list(&cpus)
            )))
        }
    };
    Ok(IpcBenchConfig {
        duration_ns,
        slice_ns,
        bench_cpu,
        peer_cpu,
        ping_bytes: std::mem::size_of::<SensorsV1>(),
        pong_bytes: std::mem::size_of::<CommandsV2>(),
        round_trip_timeout_ns: ROUND_TRIP_TIMEOUT_NS,
    })
}

/// Keeps the normal time-sharing policy for a busy-polling thread: a SCHED_FIFO policy inherited from the
/// parent (`chrt -f eha bench --ipc`) would let the spin starve everything else on its CPU.
fn ensure_normal_priority() -> Result<(), CliError> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_setscheduler on the calling thread (pid 0) with a valid parameter block.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
    if rc != 0 {
        return Err(CliError::infra(format!(
            "cannot set SCHED_OTHER for a busy-polling loop: {}",
            std::io::Error::last_os_error()
        )));
    }
    Ok(())
}

fn pin_to(cpu: usize) -> Result<(), CliError> {
    let report = os::apply_to_current_thread(&RtRequest {
        cpus: Some(vec![cpu]),
        ..RtRequest::default()
    });
    if !report.fully_applied() {
        return Err(CliError::infra(format!(
            "cannot pin to CPU {cpu}: {}",
            report.warnings().collect::<Vec<_>>().join("; ")
        )));
    }
    Ok(())
}

/// The peer process, ended by pid whatever happens (Drop sends SIGKILL and reaps it).
struct PeerGuard {
    child: Child,
}

impl PeerGuard {
    fn spawn(run: &RunId, cfg: &IpcBenchConfig) -> Result<PeerGuard, CliError> {
        let exe = std::env::current_exe()
            .map_err(|e| CliError::infra(format!("cannot find the eha executable: {e}")))?;
        let timeout_s = cfg.duration_ns / 1_000_000_000 + 60;
        let child = Command::new(&exe)
            .arg("__ipc-peer")
            .args(["--run-id", run.as_str()])
            .args(["--cpu", &cfg.peer_cpu.to_string()])
            .args(["--timeout", &format!("{timeout_s}s")])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| {
                CliError::infra(format!("cannot start {} __ipc-peer: {e}", exe.display()))
            })?;
        Ok(PeerGuard { child })
    }

    /// Waits up to `PEER_EXIT_WAIT` for a voluntary exit, then kills. Returns the exit status if it exited.
    fn finish(mut self) -> Option<std::process::ExitStatus> {
        let deadline = monotonic_now_ns() + PEER_EXIT_WAIT.as_nanos() as u64;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => return Some(status),
                Ok(None) if monotonic_now_ns() < deadline => {
                    sleep_until_ns(monotonic_now_ns() + 1_000_000)
                }
                _ => return None, // Drop kills it by pid
            }
        }
    }
}

impl Drop for PeerGuard {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill(); // SIGKILL to the child's pid
            let _ = self.child.wait();
        }
    }
}

/// The bench's ports: both arms.
struct BenchPorts {
    sensors: Publisher<SensorsV1>,
    commands: TickSubscriber<CommandsV2>,
    raw_ping: IoxPublisher<ipc::Service, RawPing, ()>,
    raw_pong: IoxSubscriber<ipc::Service, RawPong, ()>,
    raw_ping_service:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, RawPing, ()>,
    raw_pong_service:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, RawPong, ()>,
}

fn infra<E: std::fmt::Debug>(what: &str) -> impl Fn(E) -> CliError + '_ {
    move |e| CliError::infra(format!("{what}: {e:?}"))
}

fn service_name(name: &str) -> Result<ServiceName, CliError> {
    ServiceName::new(name).map_err(infra("service name"))
}

/// Runs both arms on a thread pinned to the bench CPU, with the peer on the other.
fn run_bench(cfg: &IpcBenchConfig) -> Result<IpcBenchRun, CliError> {
    let cfg = cfg.clone();
    std::thread::Builder::new()
        .name("eha-bench-ipc".into())
        .spawn(move || measure(&cfg))
        .map_err(|e| CliError::infra(format!("cannot start the measuring thread: {e}")))?
        .join()
        .map_err(|_| CliError::infra("the measuring thread failed"))?
}

fn measure(cfg: &IpcBenchConfig) -> Result<IpcBenchRun, CliError> {
    ensure_normal_priority()?;
    pin_to(cfg.bench_cpu)?;
    // Leftovers of a killed earlier bench never stand in the way (node creation cleans too).
    let _ = rt_core::ipc::cleanup_stale();
    let run = RunId::unique("bench-ipc");
    let node = RunNode::open(&run, Role::Tool).map_err(|e| CliError::infra(e.to_string()))?;
    let ports = open_bench_ports(&node, &run)?;
    let peer = PeerGuard::spawn(&run, cfg)?;
    let result = measure_with_peer(cfg, ports);
    // The stop ping was sent by measure_with_peer when it could; the guard ends the peer by pid regardless.
    let status = peer.finish();
    let run_result = result?;
    if let Some(s) = status {
        if !s.success() {
            return Err(CliError::infra(format!("the IPC peer failed: {s}")));
        }
    }
    Ok(run_result)
}

fn open_bench_ports(node: &RunNode, run: &RunId) -> Result<BenchPorts, CliError> {
    let e = |e: rt_core::ipc::IpcError| CliError::infra(e.to_string());
    let sensors = node.publisher::<SensorsV1>(Channel::Sensors).map_err(e)?;
    let commands = node
        .tick_subscriber::<CommandsV2>(Channel::Commands)
        .map_err(e)?;
    let raw_ping_service = node
        .node()
        .service_builder(&service_name(&raw_ping_name(run))?)
        .publish_subscribe::<RawPing>()
        .open_or_create()
        .map_err(infra("raw ping service"))?;
    let raw_pong_service = node
        .node()
        .service_builder(&service_name(&raw_pong_name(run))?)
        .publish_subscribe::<RawPong>()
        .open_or_create()
        .map_err(infra("raw pong service"))?;
    let raw_ping = raw_ping_service
        .publisher_builder()
        .create()
        .map_err(infra("raw ping publisher"))?;
    let raw_pong = raw_pong_service
        .subscriber_builder()
        .create()
        .map_err(infra("raw pong subscriber"))?;
    Ok(BenchPorts {
        sensors,
        commands,
        raw_ping,
        raw_pong,
        raw_ping_service,
        raw_pong_service,
    })
}

/// What one round trip gave: (round trip ns, forward ns), or `None` when unanswered within the timeout.
type RoundTrip = Option<(u64, u64)>;

fn project_round_trip(p: &mut BenchPorts, tick: u64) -> Result<RoundTrip, CliError> {
    let t0 = monotonic_now_ns();
    p.sensors
        .send(&SensorsV1 {
            tick,
            release_ns: t0,
            publish_ns: t0,
            ..Default::default()
        })
        .map_err(|e| CliError::infra(e.to_string()))?;
    loop {
        let lookup = p
            .commands
            .take_tick(tick)
            .map_err(|e| CliError::infra(e.to_string()))?;
        let t1 = monotonic_now_ns();
        if let Some(c) = lookup.found {
            return Ok(Some((t1 - t0, c.publish_ns.saturating_sub(t0))));
        }
        if t1 - t0 > ROUND_TRIP_TIMEOUT_NS {
            return Ok(None);
        }
    }
}

fn raw_round_trip(p: &mut BenchPorts, tick: u64) -> Result<RoundTrip, CliError> {
    let t0 = monotonic_now_ns();
    let mut words = [0u64; 17];
    words[0] = tick;
    words[1] = t0;
    p.raw_ping
        .loan_uninit()
        .map_err(infra("raw loan"))?
        .write_payload(RawPing { words })
        .send()
        .map_err(infra("raw send"))?;
    loop {
        while let Some(sample) = p.raw_pong.receive().map_err(infra("raw receive"))? {
            let w = sample.payload().words;
            if w[0] == tick {
                let t1 = monotonic_now_ns();
                return Ok(Some((t1 - t0, w[1].saturating_sub(t0))));
            }
        }
        if monotonic_now_ns() - t0 > ROUND_TRIP_TIMEOUT_NS {
            return Ok(None);
        }
    }
}

fn measure_with_peer(cfg: &IpcBenchConfig, mut p: BenchPorts) -> Result<IpcBenchRun, CliError> {
    // The peer connects its four ports.
    let e =
        |e: rt_core::ipc::IpcError| CliError::infra(format!("the IPC peer did not connect: {e}"));
    p.sensors
        .wait_for_subscribers(1, PEER_CONNECT_TIMEOUT_NS)
        .map_err(e)?;
    p.commands
        .subscriber()
        .wait_for_publisher(PEER_CONNECT_TIMEOUT_NS)
        .map_err(e)?;
    let start = monotonic_now_ns();
    while p.raw_ping_service.dynamic_config().number_of_subscribers() == 0
        || p.raw_pong_service.dynamic_config().number_of_publishers() == 0
    {
        if monotonic_now_ns() - start > PEER_CONNECT_TIMEOUT_NS {
            return Err(CliError::infra(
                "the IPC peer did not connect its raw ports within 10 s",
            ));
        }
        sleep_until_ns(monotonic_now_ns() + 100_000);
    }
    let result = rotate(cfg, &mut p);
    // Ask the peer to exit, whatever happened.
    let mut words = [0u64; 17];
    words[0] = STOP_TICK;
    if let Ok(s) = p.raw_ping.loan_uninit() {
        let _ = s.write_payload(RawPing { words }).send();
    }
    result
}

fn rotate(cfg: &IpcBenchConfig, p: &mut BenchPorts) -> Result<IpcBenchRun, CliError> {
    const NAMES: [(&str, &str); 2] = [
        (
            "project",
            "rt_core::ipc: SensorsV1 on eha/<run>/sensors, take_tick; CommandsV2 back on commands",
        ),
        (
            "raw",
            "bare iceoryx2 0.10, default service settings, loan_uninit/send/receive, same payload sizes",
        ),
    ];
    let mut ticks = [0u64; 2];
    // Warm-up, not recorded; the first round trips also make the connections.
    for (arm, tick) in ticks.iter_mut().enumerate() {
        let mut answered = 0;
        let mut misses_in_a_row = 0;
        while answered < WARM_UP_ROUND_TRIPS {
            *tick += 1;
            let rt = if arm == 0 {
                project_round_trip(p, *tick)?
            } else {
                raw_round_trip(p, *tick)?
            };
            if rt.is_some() {
                answered += 1;
                misses_in_a_row = 0;
            } else {
                misses_in_a_row += 1;
                if misses_in_a_row >= MAX_CONSECUTIVE_MISSES {
                    return Err(CliError::infra(format!(
                        "the IPC peer does not answer on the {} arm (warm-up)",
                        NAMES[arm].0
                    )));
                }
            }
        }
    }
    let mut one_way: Vec<LatencyHist> = (0..2).map(|_| LatencyHist::new(HIST_HIGHEST_NS)).collect();
    let mut forward: Vec<LatencyHist> = (0..2).map(|_| LatencyHist::new(HIST_HIGHEST_NS)).collect();
    let mut round: Vec<LatencyHist> = (0..2).map(|_| LatencyHist::new(HIST_HIGHEST_NS)).collect();
    let mut slice_counts = [0u64; 2];
    let rounds = (cfg.duration_ns / cfg.slice_ns / 2).max(1);
    let mut slices = Vec::with_capacity(2 * rounds as usize);
    let start_wall = SystemTime::now();
    let start_mono = monotonic_now_ns();
    let mut misses_in_a_row = 0;
    for _ in 0..rounds {
        for arm in 0..2 {
            // Allocated before the slice: the measuring loop itself allocates nothing of ours.
            let mut slice_hist = LatencyHist::new(HIST_HIGHEST_NS);
            let mut slice_fwd = LatencyHist::new(HIST_HIGHEST_NS);
            let mut slice_rt = LatencyHist::new(HIST_HIGHEST_NS);
            let t_start = monotonic_now_ns();
            let t_end = t_start + cfg.slice_ns;
            loop {
                ticks[arm] += 1;
                let rt = if arm == 0 {
                    project_round_trip(p, ticks[arm])?
                } else {
                    raw_round_trip(p, ticks[arm])?
                };
                match rt {
                    Some((round_trip_ns, forward_ns)) => {
                        slice_hist.record(round_trip_ns / 2);
                        slice_fwd.record(forward_ns);
                        slice_rt.record(round_trip_ns);
                        misses_in_a_row = 0;
                    }
                    None => {
                        slice_hist.add_missed(1);
                        slice_fwd.add_missed(1);
                        slice_rt.add_missed(1);
                        misses_in_a_row += 1;
                        if misses_in_a_row >= MAX_CONSECUTIVE_MISSES {
                            return Err(CliError::infra(format!(
                                "the IPC peer stopped answering ({MAX_CONSECUTIVE_MISSES} round trips \
                                 without an answer in a row)"
                            )));
                        }
                    }
                }
                if monotonic_now_ns() >= t_end {
                    break;
                }
            }
            let t_stop = monotonic_now_ns();
            one_way[arm].add(&slice_hist);
            forward[arm].add(&slice_fwd);
            round[arm].add(&slice_rt);
            slice_counts[arm] += 1;
            slices.push(SliceRecord {
                arm,
                start: Duration::from_nanos(t_start - start_mono),
                length: Duration::from_nanos(t_stop - t_start),
                hist: slice_hist,
                rt_hist: slice_rt,
            });
        }
    }
    let arms = one_way
        .into_iter()
        .zip(forward)
        .zip(round)
        .enumerate()
        .map(|(i, ((ow, fw), rt))| IpcArmResult {
            name: NAMES[i].0,
            description: NAMES[i].1,
            slices: slice_counts[i],
            round_trips: ow.count(),
            missed: ow.missed(),
            one_way: ow.summary(),
            forward: fw.summary(),
            round_trip: rt.summary(),
            round_trip_hist: rt,
            one_way_hist: ow,
            forward_hist: fw,
        })
        .collect();
    Ok(IpcBenchRun {
        arms,
        slices,
        start_wall,
    })
}

/// Writes the percentile files (one-way, round trip and forward per arm), the interval log of the slices
/// (one-way tagged by arm, round trip tagged `<arm>-round-trip`), the cyclictest-format histogram of the
/// one-way and round-trip latencies and the plots, as the loop part does.
fn write_files(out: &Path, run: &IpcBenchRun) -> Result<(), CliError> {
    let mut percentiles: Vec<(String, &LatencyHist)> = Vec::new();
    for a in &run.arms {
        percentiles.push((a.name.to_string(), &a.one_way_hist));
        percentiles.push((format!("{}-round-trip", a.name), &a.round_trip_hist));
        percentiles.push((format!("{}-forward", a.name), &a.forward_hist));
    }
    let rt_tags: Vec<String> = run
        .arms
        .iter()
        .map(|a| format!("{}-round-trip", a.name))
        .collect();
    let mut slices: Vec<LoggedSlice<'_>> = Vec::new();
    for s in &run.slices {
        slices.push(LoggedSlice {
            tag: run.arms[s.arm].name,
            start: s.start,
            length: s.length,
            hist: &s.hist,
        });
        slices.push(LoggedSlice {
            tag: &rt_tags[s.arm],
            start: s.start,
            length: s.length,
            hist: &s.rt_hist,
        });
    }
    let mut cols: Vec<(String, &LatencyHist)> = Vec::new();
    for a in &run.arms {
        cols.push((format!("{} one-way", a.name), &a.one_way_hist));
    }
    for a in &run.arms {
        cols.push((format!("{} round trip", a.name), &a.round_trip_hist));
    }
    write_bench_files(
        out,
        "eha bench --ipc: project channels vs raw iceoryx2",
        &percentiles,
        run.start_wall,
        "[eha bench --ipc: one-way latency (round trip / 2) tagged by arm, round trip tagged <arm>-round-trip, \
         one interval per slice]",
        &slices,
        &cols,
        CYCLICTEST_MAX_US,
    )
}

/// Runs the hidden `eha __ipc-peer`: answers the bench's pings on both arms until the stop ping, the
/// timeout, `PEER_IDLE_EXIT_NS` without a ping, or the death of the bench (PR_SET_PDEATHSIG).
pub fn run_peer(args: &PeerArgs) -> CliResult {
    let run = RunId::new(&args.run_id)
        .map_err(|e| CliError::invalid(format!("--run-id {}: {e}", args.run_id)))?;
    let timeout_ns = parse_dur(
        "--timeout",
        &args.timeout,
        1_000_000_000,
        86_400_000_000_000,
    )?;
    // SAFETY: prctl(PR_SET_PDEATHSIG) with a valid signal number; affects only this process.
    unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong) };
    ensure_normal_priority()?;
    if let Some(cpu) = args.cpu {
        pin_to(cpu)?;
    }
    let e = |e: rt_core::ipc::IpcError| CliError::infra(e.to_string());
    let node = RunNode::open(&run, Role::Control).map_err(e)?;
    let mut sensors = node
        .tick_subscriber::<SensorsV1>(Channel::Sensors)
        .map_err(e)?;
    let mut commands = node.publisher::<CommandsV2>(Channel::Commands).map_err(e)?;
    let ping_service = node
        .node()
        .service_builder(&service_name(&raw_ping_name(&run))?)
        .publish_subscribe::<RawPing>()
        .open_or_create()
        .map_err(infra("raw ping service"))?;
    let pong_service = node
        .node()
        .service_builder(&service_name(&raw_pong_name(&run))?)
        .publish_subscribe::<RawPong>()
        .open_or_create()
        .map_err(infra("raw pong service"))?;
    let ping = ping_service
        .subscriber_builder()
        .create()
        .map_err(infra("raw ping subscriber"))?;
    let pong = pong_service
        .publisher_builder()
        .create()
        .map_err(infra("raw pong publisher"))?;
    commands
        .wait_for_subscribers(1, PEER_CONNECT_TIMEOUT_NS)
        .map_err(e)?;

    let start = monotonic_now_ns();
    let mut last_ping = start;
    let mut expected = 1u64;
    let mut polls = 0u32;
    loop {
        // Project arm: the lookup a controller makes.
        let lookup = sensors.take_tick(expected).map_err(e)?;
        let sample = match lookup.found {
            Some(s) => Some(s),
            None if lookup.newer_seen() => sensors.take_newest().map_err(e)?,
            None => None,
        };
        if let Some(s) = sample {
            commands
                .send(&CommandsV2 {
                    tick: s.tick,
                    publish_ns: monotonic_now_ns(),
                    ..Default::default()
                })
                .map_err(e)?;
            expected = s.tick + 1;
            last_ping = monotonic_now_ns();
        }
        // Raw arm.
        while let Some(sample) = ping.receive().map_err(infra("raw receive"))? {
            let w = sample.payload().words;
            drop(sample);
            if w[0] == STOP_TICK {
                return Ok(EXIT_OK);
            }
            let mut words = [0u64; 19];
            words[0] = w[0];
            words[1] = monotonic_now_ns();
            pong.loan_uninit()
                .map_err(infra("raw loan"))?
                .write_payload(RawPong { words })
                .send()
                .map_err(infra("raw send"))?;
            last_ping = monotonic_now_ns();
        }
        // The clock is read for the exits only every 1024 idle polls.
        polls = polls.wrapping_add(1);
        if polls & 1023 == 0 {
            let now = monotonic_now_ns();
            if now - start > timeout_ns {
                return Err(CliError::infra("the IPC peer reached its timeout"));
            }
            if now - last_ping > PEER_IDLE_EXIT_NS {
                return Err(CliError::infra(format!(
                    "the IPC peer got no ping for {}",
                    Ns(PEER_IDLE_EXIT_NS)
                )));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        bench: BenchArgs,
    }

    fn bench_args(args: &[&str]) -> BenchArgs {
        let mut argv = vec!["eha-bench"];
        argv.extend_from_slice(args);
        Cli::try_parse_from(argv).expect("valid flags").bench
    }

    #[test]
    fn bad_durations_name_the_flag_and_are_invalid_input() {
        for (args, flag) in [
            (&["--duration", "10"][..], "--duration 10"),
            (&["--duration", "1ms"][..], "--duration 1ms"),
            (&["--duration", "1s", "--slice", "2s"][..], "--slice 2s"),
            (&["--slice", "1ms"][..], "--slice 1ms"),
        ] {
            let err = validate(&bench_args(args)).expect_err("refused");
            assert_eq!(err.exit_code(), crate::error::EXIT_INVALID, "{err}");
            assert!(err.to_string().starts_with(flag), "{err}");
        }
    }

    #[test]
    fn one_process_per_cpu_or_a_clear_error() {
        match validate(&bench_args(&["--duration", "2s", "--slice", "100ms"])) {
            Ok(cfg) => {
                assert_ne!(cfg.bench_cpu, cfg.peer_cpu);
                assert_eq!(
                    (cfg.duration_ns, cfg.slice_ns),
                    (2_000_000_000, 100_000_000)
                );
                assert_eq!((cfg.ping_bytes, cfg.pong_bytes), (136, 152));
            }
            Err(e) => assert!(e.to_string().contains("needs two CPUs"), "{e}"),
        }
    }

    #[test]
    fn ratios_are_project_over_raw_and_na_without_samples() {
        let mut a = LatencyHist::new(HIST_HIGHEST_NS);
        let mut b = LatencyHist::new(HIST_HIGHEST_NS);
        for v in 1..=1000 {
            a.record(v * 2);
            b.record(v);
        }
        let r = Ratios::of(&a.summary(), &b.summary());
        assert_eq!(r.p50, Some(2.0));
        assert_eq!(r.p99, Some(2.0));
        let empty = LatencyHist::new(HIST_HIGHEST_NS).summary();
        assert_eq!(Ratios::of(&a.summary(), &empty).p50, None);
        assert_eq!(
            Ratios::of(&a.summary(), &empty).line(),
            "ratio max=n/a p99.9=n/a p99.99=n/a p99=n/a p90=n/a p50=n/a"
        );
    }

    #[test]
    fn the_peer_refuses_a_bad_run_id_before_anything_starts() {
        let err = run_peer(&PeerArgs {
            run_id: "no/slash".into(),
            cpu: None,
            timeout: "10s".into(),
        })
        .expect_err("refused");
        assert_eq!(err.exit_code(), crate::error::EXIT_INVALID);
        assert!(err.to_string().contains("--run-id no/slash"), "{err}");
    }

    #[test]
    fn raw_services_live_under_the_bench_run() {
        let run = RunId::new("bench-x").unwrap();
        assert_eq!(raw_ping_name(&run), "eha/bench-x/raw-ping");
        assert_eq!(raw_pong_name(&run), "eha/bench-x/raw-pong");
    }
}
