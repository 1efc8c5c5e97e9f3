//! `eha bench`: the benchmark suite, and its loop part (`--loop`): the executor's loop against a bare
//! clock_nanosleep loop (cyclictest's method).
//!
//! The suite runs its parts one after the other, each for `--duration`, under one background load
//! ([`super::load`]): `loop` (this file), `ipc` ([`super::bench_ipc`]) and `e2e` ([`super::bench_e2e`]). It
//! writes `bench.json` (every part, the machine, the load, the goals), `summary.txt` (what the terminal
//! shows) and one subdirectory of files per part ([`super::bench_files`]).
//!
//! Both loops use the same wait strategy (sleep to an absolute release on CLOCK_MONOTONIC) and the same
//! handling of missed periods (skip to the newest release, every skipped period counted). They alternate in
//! slices within one run, on one thread with the same CPU and priority, so the comparison holds whatever the
//! noisy host does in that run. A sleep-then-spin variant of the executor (`--spin MARGIN`) is measured as a
//! third arm of the same rotation and reported beside it, separately. When cyclictest (rt-tests) is installed,
//! one cyclictest slice of the same length joins every rotation on the same CPU, priority and interval
//! ([`super::bench_cyclictest`]; at least 5 rotations then), and the executor is compared with it too.
//!
//! The bench holds the PM QoS request `/dev/cpu_dma_latency` = 0 us while it measures, as cyclictest does by
//! default (`--no-pm-qos`: neither holds it; cyclictest then gets `--laptop`), so every loop runs under the
//! same request. It costs power while held: idle CPUs poll instead of halting.

use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use latency::hist::LatencyHist;
use latency::Summary;
use rt_core::exec::clock::{Clock, MonotonicClock};
use rt_core::exec::executor::{ExecConfig, Executor, WaitStrategy, MAX_SPIN_MARGIN_NS};
use rt_core::exec::schedule::StallPolicy;
use rt_core::os::{self, RtRequest};
use rt_core::units::{parse_duration_ns, Ns};
use serde::Serialize;

use super::bench_cyclictest::{self as ct, CtHist};
use super::bench_files::{write_bench_files, LoggedSlice};
use super::load::{Load, LoadDescription, LoadKind};
use crate::error::{CliError, CliResult, EXIT_OK};
use crate::machine::MachineInfo;
use crate::outputs::run_dir::create_run_dir;

/// cyclictest-format histogram: 1 us bins up to this many microseconds (overflows counted beyond).
const CYCLICTEST_MAX_US: usize = 10_000;
/// Histograms resolve latencies up to 10 s; longer ones are clamped and counted, never dropped.
const HIST_HIGHEST_NS: u64 = 10_000_000_000;

/// Arguments of `eha bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Part: timer baseline vs the executor's loop (a bare clock_nanosleep loop and the executor with the
    /// same wait strategy, alternating in slices within one run on the same CPU and priority). With no part
    /// flag, `eha bench` runs every part (loop, ipc, e2e).
    #[arg(long = "loop")]
    pub loop_part: bool,
    /// Part: IPC latency, one-way and round trip through the project's channels between two processes (busy
    /// polling, normal priority, one process per CPU) beside a raw iceoryx2 ping-pong of the same payload
    /// sizes, alternating in slices within one run.
    #[arg(long)]
    pub ipc: bool,
    /// Part: end to end in the running two-process system: `eha run` of a generated scenario at --period
    /// for --duration; sensor -> applied command, command age, both processes' wake-up and execution times.
    #[arg(long)]
    pub e2e: bool,
    /// Loop period (e.g. 100us, 50us, 20us; 10us to 1s).
    #[arg(
        long,
        default_value = "100us",
        value_name = "DURATION",
        allow_hyphen_values = true
    )]
    pub period: String,
    /// Loop rate instead of --period (e.g. 10kHz, 20kHz, 50kHz; 1Hz to 100kHz, a whole number of ns).
    #[arg(
        long,
        value_name = "RATE",
        allow_hyphen_values = true,
        conflicts_with = "period"
    )]
    pub rate: Option<String>,
    /// Background load during every part: none, builtin (CPU spinners, a memory streamer and a syscall
    /// thread at normal priority) or stress-ng (when installed).
    #[arg(
        long,
        default_value = "none",
        value_name = "LOAD",
        allow_hyphen_values = true
    )]
    pub load: String,
    /// Measuring time of each part.
    #[arg(
        long,
        default_value = "10s",
        value_name = "DURATION",
        allow_hyphen_values = true
    )]
    pub duration: String,
    /// Length of one slice of a rotation (loop and ipc parts).
    #[arg(
        long,
        default_value = "500ms",
        value_name = "DURATION",
        allow_hyphen_values = true
    )]
    pub slice: String,
    /// CPU the loop part runs on (default: the last CPU, where the real-time processes run).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub cpu: Option<String>,
    /// SCHED_FIFO priority of the loop part, 1-99 (a one-line warning and SCHED_OTHER where not permitted).
    #[arg(
        long,
        default_value = "80",
        value_name = "P",
        allow_hyphen_values = true
    )]
    pub priority: String,
    /// Loop part: also measure the executor with sleep-then-spin (sleep to release minus MARGIN, then a
    /// bounded spin).
    #[arg(long, value_name = "MARGIN", allow_hyphen_values = true)]
    pub spin: Option<String>,
    /// Do not hold the PM QoS request /dev/cpu_dma_latency = 0 us while measuring (held by default, as
    /// cyclictest does; it costs power: idle CPUs poll instead of halting). cyclictest then runs with
    /// --laptop, and the e2e part's run with --no-pm-qos.
    #[arg(long)]
    pub no_pm_qos: bool,
    /// Output directory (must not exist). Default: runs/<UTC time>-bench. One subdirectory per part.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the results as one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

/// Validated settings of a loop benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct LoopBenchConfig {
    pub period_ns: u64,
    pub duration_ns: u64,
    pub slice_ns: u64,
    pub cpu: usize,
    pub priority: u8,
    pub spin_margin_ns: Option<u64>,
    /// The bench holds the PM QoS request (cyclictest runs without `--laptop`).
    pub pm_qos: bool,
}

/// One measured loop: its wake-up latency distribution over all its slices.
#[derive(Debug, Clone, Serialize)]
pub struct ArmResult {
    pub name: &'static str,
    pub description: &'static str,
    pub slices: u64,
    /// Wake-ups measured (cyclictest's loops); missed periods come on top and are counted.
    pub wakes_expected: u64,
    pub wake_latency: Summary,
    /// Execution time of the (empty) tick body plus the executor's bookkeeping, for executor arms.
    pub exec_time: Option<Summary>,
    #[serde(skip)]
    pub hist: LatencyHist,
}

/// One slice of the rotation, kept for the interval log.
pub struct SliceRecord {
    pub arm: usize,
    /// From the start of the measurement.
    pub start: Duration,
    pub length: Duration,
    pub hist: LatencyHist,
}

/// Everything one loop benchmark measured.
pub struct LoopBenchRun {
    pub arms: Vec<ArmResult>,
    pub slices: Vec<SliceRecord>,
    pub start_wall: SystemTime,
    steps: Vec<StepJson>,
    /// cyclictest's part of the rotation.
    pub cyclictest: CtOutcome,
}

/// What became of cyclictest in the rotation.
pub enum CtOutcome {
    NotInstalled,
    /// Installed but not run (the reason).
    Skipped(String),
    /// A slice failed (the error); the slices before it are dropped.
    Failed(String),
    /// One histogram per rotation, in order.
    Ran {
        program: PathBuf,
        args: ct::SliceArgs,
        slices: Vec<CtHist>,
    },
}

/// A measured figure over its baseline from the same run (interleaved slices), at each percentile, tails
/// first. `None` where the baseline is 0 (no samples).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Ratios {
    pub max: Option<f64>,
    pub p9999: Option<f64>,
    pub p999: Option<f64>,
    pub p99: Option<f64>,
    pub p90: Option<f64>,
    pub p50: Option<f64>,
}

impl Ratios {
    /// `num / den` at every percentile, both from the same run.
    pub fn of(num: &Summary, den: &Summary) -> Ratios {
        let r = |a: u64, b: u64| (b > 0).then(|| a as f64 / b as f64);
        Ratios {
            max: r(num.max_ns, den.max_ns),
            p9999: r(num.p9999_ns, den.p9999_ns),
            p999: r(num.p999_ns, den.p999_ns),
            p99: r(num.p99_ns, den.p99_ns),
            p90: r(num.p90_ns, den.p90_ns),
            p50: r(num.p50_ns, den.p50_ns),
        }
    }
    /// `ratio max=1.30 p99.9=1.08 p99.99=1.10 p99=1.05 p90=1.01 p50=1.02` (max and p99.9 first).
    pub fn line(&self) -> String {
        let f = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.2}"));
        format!(
            "ratio max={} p99.9={} p99.99={} p99={} p90={} p50={}",
            f(self.max),
            f(self.p999),
            f(self.p9999),
            f(self.p99),
            f(self.p90),
            f(self.p50)
        )
    }
}

/// A goal of docs/DESIGN.md section 8, judged on this run's figures.
#[derive(Debug, Clone, Serialize)]
pub struct Goal {
    pub part: &'static str,
    pub name: String,
    /// The figure judged (a ratio or nanoseconds); `None` when not measurable in this run.
    pub value: Option<f64>,
    pub limit: f64,
    pub met: bool,
}

impl Goal {
    pub fn at_most(
        part: &'static str,
        name: impl Into<String>,
        value: Option<f64>,
        limit: f64,
    ) -> Goal {
        Goal {
            part,
            name: name.into(),
            value,
            limit,
            met: value.is_some_and(|v| v <= limit),
        }
    }
    pub fn line(&self) -> String {
        format!(
            "{:<4} {}: {} <= {}: {}",
            self.part,
            self.name,
            self.value.map_or("n/a".to_string(), |v| format!("{v:.3}")),
            self.limit,
            if self.met { "met" } else { "NOT met" }
        )
    }
}

/// What one part of the suite measured: its JSON object, its summary lines and its goals.
pub struct Part {
    pub name: &'static str,
    pub json: serde_json::Value,
    pub lines: Vec<String>,
    pub goals: Vec<Goal>,
}

/// The executor's goal (docs/DESIGN.md section 8): within 1.1x of the bare loop at p99 and p99.9.
pub const LOOP_GOAL_RATIO: f64 = 1.1;

/// The suite's settings shared by every part.
#[derive(Debug, Clone, Serialize)]
pub struct SuiteConfig {
    pub parts: Vec<&'static str>,
    pub period_ns: u64,
    pub rate_hz: f64,
    /// Measuring time of each part.
    pub duration_ns: u64,
    pub load: LoadKind,
}

#[derive(Debug, Serialize)]
struct SuiteReport<'a> {
    schema_version: u32,
    bench: &'static str,
    config: &'a SuiteConfig,
    load: &'a LoadDescription,
    machine: &'a MachineInfo,
    /// The PM QoS request the bench held while it measured: requested vs in effect.
    pm_qos: &'a rt_core::os::pm_qos::PmQosReport,
    /// Each part's object, by name (`loop`, `ipc`, `e2e`).
    parts: serde_json::Map<String, serde_json::Value>,
    goals: Vec<Goal>,
    reading: &'static str,
    out_dir: String,
}

const READING: &str = "figures in ns (summary lines in us), max and p99.9 first; missed periods are counted, never \
                       dropped; ratios divide figures of the same run, whose arms alternate in slices; files per \
                       part: <name>.percentiles.txt (HdrHistogram percentile distribution, us), latency.hlog \
                       (HdrHistogram interval log, ns, one tagged interval per slice: HistogramLogProcessor -i \
                       latency.hlog -tag <name> -outputValueUnitRatio 1000), histogram.txt (cyclictest \
                       --histfile format, 1 us bins), percentiles.svg, histogram.svg";

/// The period from `--rate` or `--period`.
pub fn resolve_period(args: &BenchArgs) -> Result<u64, CliError> {
    match &args.rate {
        None => parse_dur("--period", &args.period, 10_000, 1_000_000_000),
        Some(text) => parse_rate(text),
    }
}

/// `10kHz`, `20kHz`, `50kHz`, `10000Hz`, `1MHz` -> period in ns (1 Hz to 100 kHz, a whole number of ns).
pub fn parse_rate(text: &str) -> Result<u64, CliError> {
    let bad = |why: &str| {
        CliError::invalid(format!(
            "--rate {text}: {why} (valid 1Hz to 100kHz giving a whole number of ns, e.g. 10kHz, 20kHz, 50kHz)"
        ))
    };
    let t = text.trim();
    let lower = t.to_ascii_lowercase();
    let (num, mult) = if let Some(n) = lower.strip_suffix("khz") {
        (n, 1_000.0)
    } else if let Some(n) = lower.strip_suffix("mhz") {
        (n, 1_000_000.0)
    } else if let Some(n) = lower.strip_suffix("hz") {
        (n, 1.0)
    } else {
        return Err(bad("needs a unit Hz, kHz or MHz"));
    };
    let v: f64 = num.trim().parse().map_err(|_| bad("not a number"))?;
    let hz = v * mult;
    if !hz.is_finite() || !(1.0..=100_000.0).contains(&hz) {
        return Err(bad("out of range"));
    }
    let period = 1e9 / hz;
    if (period - period.round()).abs() > 1e-6 {
        return Err(bad("the period is not a whole number of ns"));
    }
    Ok(period.round() as u64)
}

/// Runs `eha bench`: the selected parts (all of them without a part flag) under the chosen load.
pub fn run(args: &BenchArgs) -> CliResult {
    let mut parts = Vec::new();
    if args.loop_part {
        parts.push("loop");
    }
    if args.ipc {
        parts.push("ipc");
    }
    if args.e2e {
        parts.push("e2e");
    }
    if parts.is_empty() {
        parts = vec!["loop", "ipc", "e2e"];
    }
    // Every flag is checked before anything runs or is written.
    let period_ns = resolve_period(args)?;
    let loop_cfg = validate(args)?;
    let ipc_cfg = if parts.contains(&"ipc") {
        Some(super::bench_ipc::validate(args)?)
    } else {
        None
    };
    let e2e_cfg = super::bench_e2e::validate(args, period_ns)?;
    let load_kind = LoadKind::parse(&args.load)?;
    Load::check(load_kind)?;
    let suite = SuiteConfig {
        parts: parts.clone(),
        period_ns,
        rate_hz: 1e9 / period_ns as f64,
        duration_ns: loop_cfg.duration_ns,
        load: load_kind,
    };
    let out = create_run_dir(args.out.as_deref(), "bench")?;
    let machine = crate::machine::machine_description();
    // Bounds stress-ng's own run time should this process die: every part, plus start-up, with a margin.
    let max_s = (suite.duration_ns / 1_000_000_000 + 30) * parts.len() as u64 + 60;
    let load = Load::start(load_kind, online_cpus().len(), max_s)?;
    // Held until every part has measured (the request is machine-wide: it covers the ipc peer and the e2e
    // run's processes, which hold their own too).
    let pm_qos = rt_core::os::pm_qos::PmQos::acquire(!args.no_pm_qos);
    if let Some(w) = pm_qos.warning() {
        crate::error::warn(args.json, &w);
    }
    let mut results = Vec::new();
    for &name in &parts {
        let dir = out.join(name);
        std::fs::create_dir_all(&dir)
            .map_err(|e| CliError::infra(format!("{}: cannot create: {e}", dir.display())))?;
        let part = match name {
            "loop" => run_loop_part(&loop_cfg, &dir)?,
            "ipc" => super::bench_ipc::run_part(ipc_cfg.as_ref().expect("validated"), &dir)?,
            _ => super::bench_e2e::run_part(&e2e_cfg, &dir)?,
        };
        results.push(part);
    }
    let load = load.stop();
    let mut map = serde_json::Map::new();
    let mut goals = Vec::new();
    for p in &results {
        map.insert(p.name.to_string(), p.json.clone());
        goals.extend(p.goals.iter().cloned());
    }
    let report = SuiteReport {
        schema_version: 2,
        bench: "suite",
        config: &suite,
        load: &load,
        machine: &machine,
        pm_qos: pm_qos.report(),
        parts: map,
        goals,
        reading: READING,
        out_dir: out.display().to_string(),
    };
    let json = serde_json::to_string_pretty(&report)
        .map_err(|e| CliError::infra(format!("bench report: {e}")))?;
    let path = out.join("bench.json");
    std::fs::write(&path, &json)
        .map_err(|e| CliError::infra(format!("{}: {e}", path.display())))?;
    let text = summary_text(&report, &results);
    let path = out.join("summary.txt");
    std::fs::write(&path, &text)
        .map_err(|e| CliError::infra(format!("{}: {e}", path.display())))?;
    if args.json {
        println!("{json}");
    } else {
        print!("{text}");
    }
    Ok(EXIT_OK)
}

fn summary_text(report: &SuiteReport<'_>, parts: &[Part]) -> String {
    let c = report.config;
    let mut t = format!(
        "eha bench: {} at period {} ({:.0} Hz), {} per part, load {}\n",
        c.parts.join(" + "),
        Ns(c.period_ns),
        c.rate_hz,
        Ns(c.duration_ns),
        report.load.what
    );
    t.push_str(&format!(
        "machine: {}\n",
        crate::machine::machine_line(report.machine)
    ));
    t.push_str(&format!(
        "{}{}\n",
        report.pm_qos.line(),
        if report.pm_qos.requested_us.is_some() {
            " (costs power while held: idle CPUs poll instead of halting)"
        } else {
            ""
        }
    ));
    t.push_str("(max and p99.9 first; missed periods counted, never dropped; ratios from the same run, interleaved)\n");
    for p in parts {
        for l in &p.lines {
            t.push_str(l);
            t.push('\n');
        }
    }
    if !report.goals.is_empty() {
        t.push_str("goals (docs/DESIGN.md section 8):\n");
        for g in &report.goals {
            t.push_str(&format!("  {}\n", g.line()));
        }
    }
    t.push_str(&format!("files: {}\n", report.out_dir));
    t
}

/// The loop part: measures, writes its files into `dir` and describes what it found.
pub fn run_loop_part(cfg: &LoopBenchConfig, dir: &Path) -> Result<Part, CliError> {
    let run = run_loop_bench(cfg)?;
    write_files(dir, &run)?;
    let (ct_json, ct_lines) = cyclictest_part(&run);
    let (arms, steps) = (run.arms, run.steps);
    let ratio = Ratios::of(&arms[1].wake_latency, &arms[0].wake_latency);
    let spin_ratio = arms
        .get(2)
        .map(|a| Ratios::of(&a.wake_latency, &arms[0].wake_latency));
    let goals = vec![
        Goal::at_most(
            "loop",
            "executor / bare wake-up latency at p99",
            ratio.p99,
            LOOP_GOAL_RATIO,
        ),
        Goal::at_most(
            "loop",
            "executor / bare wake-up latency at p99.9",
            ratio.p999,
            LOOP_GOAL_RATIO,
        ),
    ];
    let mut lines = vec![format!(
        "loop: bare clock_nanosleep loop vs executor, period {}, {} in slices of {} rotating {} loops, CPU {}, \
         requested SCHED_FIFO {}",
        Ns(cfg.period_ns),
        Ns(cfg.duration_ns),
        Ns(cfg.slice_ns),
        arms.len() + usize::from(ct_json.is_object() && ct_json.get("rounds").is_some()),
        cfg.cpu,
        cfg.priority
    )];
    for s in &steps {
        if s.verdict != "ok" {
            lines.push(format!(
                "  rt {:<14} {:<9} {}",
                s.name, s.verdict, s.in_effect
            ));
        }
    }
    lines.push("  wake-up latency:".into());
    for a in &arms {
        lines.push(format!("    {:<14} {}", a.name, a.wake_latency.line_us()));
    }
    for a in &arms {
        if let Some(e) = &a.exec_time {
            lines.push(format!(
                "    {:<14} exec (empty body + bookkeeping) {}",
                a.name,
                e.line_us()
            ));
        }
    }
    lines.push(format!("  executor/bare {}", ratio.line()));
    if let Some(r) = &spin_ratio {
        lines.push(format!("  executor-spin/bare {}", r.line()));
    }
    lines.extend(ct_lines);
    for a in &arms {
        let s = &a.wake_latency;
        let releases = s.count + s.missed;
        if s.missed > 0 {
            lines.push(format!(
                "  {}: {} of {} periods missed ({:.2} %){}",
                a.name,
                s.missed,
                releases,
                100.0 * s.missed as f64 / releases.max(1) as f64,
                if s.p50_ns >= cfg.period_ns / 2 {
                    ": the host's wake-up latency is of the order of the period; it cannot keep up here"
                } else {
                    ""
                }
            ));
        }
    }
    let json = serde_json::json!({
        "config": cfg,
        "rt_setup": steps,
        "arms": arms,
        "ratio_executor_vs_bare": ratio,
        "ratio_spin_vs_bare": spin_ratio,
        "cyclictest": ct_json,
    });
    Ok(Part {
        name: "loop",
        json,
        lines,
        goals,
    })
}

/// One step of the real-time setup, as requested and as read back.
#[derive(Debug, Serialize)]
struct StepJson {
    name: &'static str,
    requested: String,
    in_effect: String,
    verdict: String,
}

/// A duration flag in `min_ns ..= max_ns`; the error names the flag, the value and the range.
pub(crate) fn parse_dur(flag: &str, text: &str, min_ns: u64, max_ns: u64) -> Result<u64, CliError> {
    let v =
        parse_duration_ns(text).map_err(|e| CliError::invalid(format!("{flag} {text}: {e}")))?;
    if v < min_ns || v > max_ns {
        return Err(CliError::invalid(format!(
            "{flag} {text}: out of range (valid {} to {})",
            Ns(min_ns),
            Ns(max_ns)
        )));
    }
    Ok(v)
}

/// Checks every argument; each error names the flag, the value and the valid range.
pub fn validate(args: &BenchArgs) -> Result<LoopBenchConfig, CliError> {
    let period_ns = resolve_period(args)?;
    let duration_ns = parse_dur(
        "--duration",
        &args.duration,
        100_000_000,
        86_400_000_000_000,
    )?;
    let slice_ns = parse_dur("--slice", &args.slice, 10 * period_ns, duration_ns)?;
    let priority: u8 = args
        .priority
        .parse::<u8>()
        .ok()
        .filter(|p| (1..=99).contains(p))
        .ok_or_else(|| {
            CliError::invalid(format!(
                "--priority {}: out of range (valid 1 to 99)",
                args.priority
            ))
        })?;
    let online = online_cpus();
    let cpu = match &args.cpu {
        None => *online.last().unwrap_or(&0),
        Some(text) => {
            let n: usize = text.parse().map_err(|_| {
                CliError::invalid(format!(
                    "--cpu {text}: not a CPU number (valid {})",
                    os::format_cpu_list(&online)
                ))
            })?;
            if !online.contains(&n) {
                return Err(CliError::invalid(format!(
                    "--cpu {n}: no such CPU on this machine (valid {})",
                    os::format_cpu_list(&online)
                )));
            }
            n
        }
    };
    let spin_margin_ns = match &args.spin {
        None => None,
        Some(text) => Some(parse_dur(
            "--spin",
            text,
            1_000,
            MAX_SPIN_MARGIN_NS.min(period_ns / 2 - 1),
        )?),
    };
    Ok(LoopBenchConfig {
        period_ns,
        duration_ns,
        slice_ns,
        cpu,
        priority,
        spin_margin_ns,
        pm_qos: !args.no_pm_qos,
    })
}

/// The CPUs this process may run on (online and in its affinity set).
pub(crate) fn online_cpus() -> Vec<usize> {
    os::available_cpus().unwrap_or_else(|_| vec![0])
}

/// Runs the rotation on a dedicated thread with the requested real-time setup.
pub fn run_loop_bench(cfg: &LoopBenchConfig) -> Result<LoopBenchRun, CliError> {
    let cfg = cfg.clone();
    let peer = match ct::find() {
        None => CtOutcome::NotInstalled,
        Some(_) if !cfg.period_ns.is_multiple_of(1000) => CtOutcome::Skipped(format!(
            "the period {} is not a whole number of us (cyclictest's -i)",
            Ns(cfg.period_ns)
        )),
        Some(program) => CtOutcome::Ran {
            program,
            args: ct::SliceArgs {
                cpu: cfg.cpu,
                priority: cfg.priority,
                interval_us: cfg.period_ns / 1000,
                wakes: cfg.slice_ns / cfg.period_ns,
                hist_max_us: CYCLICTEST_MAX_US,
                pm_qos: cfg.pm_qos,
            },
            slices: Vec::new(),
        },
    };
    let handle = std::thread::Builder::new()
        .name("eha-bench-loop".into())
        .spawn(move || measure(&cfg, peer))
        .map_err(|e| CliError::infra(format!("cannot start the measuring thread: {e}")))?;
    handle
        .join()
        .map_err(|_| CliError::infra("the measuring thread failed"))
}

fn measure(cfg: &LoopBenchConfig, mut peer: CtOutcome) -> LoopBenchRun {
    let report = os::apply_to_current_thread(&RtRequest {
        fifo_priority: Some(cfg.priority),
        cpus: Some(vec![cfg.cpu]),
        lock_memory: true,
        prefault_stack_bytes: 256 * 1024,
        prefault_heap_bytes: 0,
        timer_slack_ns: Some(1),
    });
    for w in report.warnings() {
        eprintln!("eha: warning: {w}");
    }
    let steps = report
        .steps
        .iter()
        .map(|s| StepJson {
            name: s.name,
            requested: s.requested.clone(),
            in_effect: s.in_effect.clone(),
            verdict: format!("{:?}", s.verdict).to_lowercase(),
        })
        .collect();

    let n_arms: u64 = if cfg.spin_margin_ns.is_some() { 3 } else { 2 };
    let cycles_per_slice = cfg.slice_ns / cfg.period_ns;
    let with_ct = matches!(peer, CtOutcome::Ran { .. });
    let rounds = if with_ct {
        (cfg.duration_ns / cfg.slice_ns / (n_arms + 1)).max(MIN_ROUNDS_WITH_CYCLICTEST)
    } else {
        (cfg.duration_ns / cfg.slice_ns / n_arms).max(1)
    };
    let cpus = online_cpus();
    let defs = arm_defs(cfg);
    let mut totals: Vec<LatencyHist> = defs
        .iter()
        .map(|_| LatencyHist::new(HIST_HIGHEST_NS))
        .collect();
    let mut slice_counts = vec![0u64; defs.len()];
    // Everything the loops use is allocated here, before the first slice.
    let mut slice_hist = LatencyHist::new(HIST_HIGHEST_NS);
    let mut exec_sleep = new_executor(cfg.period_ns, WaitStrategy::Sleep);
    let mut exec_spin = cfg
        .spin_margin_ns
        .map(|m| new_executor(cfg.period_ns, WaitStrategy::SleepThenSpin { margin_ns: m }));
    let mut exec_times: Vec<LatencyHist> = (0..n_arms)
        .map(|_| LatencyHist::new(HIST_HIGHEST_NS))
        .collect();

    let mut slices = Vec::with_capacity((rounds * n_arms) as usize);
    let start_wall = SystemTime::now();
    let start_mono = MonotonicClock.now_ns();
    for _ in 0..rounds {
        for (i, total) in totals.iter_mut().enumerate() {
            slice_hist.reset();
            let t0 = MonotonicClock.now_ns();
            match i {
                0 => {
                    latency::baseline::bare_loop(cfg.period_ns, cycles_per_slice, &mut slice_hist);
                }
                _ => {
                    let exec = if i == 1 {
                        &mut exec_sleep
                    } else {
                        exec_spin.as_mut().expect("spin arm exists when configured")
                    };
                    run_executor_slice(exec, cycles_per_slice);
                    slice_hist.add(exec.wake_hist());
                    exec_times[i].add(exec.exec_hist());
                }
            }
            let t1 = MonotonicClock.now_ns();
            total.add(&slice_hist);
            let mut kept = LatencyHist::new(HIST_HIGHEST_NS);
            kept.add(&slice_hist);
            slices.push(SliceRecord {
                arm: i,
                start: Duration::from_nanos(t0 - start_mono),
                length: Duration::from_nanos(t1 - t0),
                hist: kept,
            });
            slice_counts[i] += 1;
        }
        if let CtOutcome::Ran {
            program,
            args,
            slices,
        } = &mut peer
        {
            match ct::run_slice(program, args, &cpus) {
                Ok(h) => slices.push(h),
                Err(e) => peer = CtOutcome::Failed(e),
            }
        }
    }
    let arms = defs
        .iter()
        .zip(totals)
        .enumerate()
        .map(|(i, (&(name, description), hist))| ArmResult {
            name,
            description,
            slices: slice_counts[i],
            wakes_expected: slice_counts[i] * cycles_per_slice,
            wake_latency: hist.summary(),
            exec_time: (i > 0).then(|| exec_times[i].summary()),
            hist,
        })
        .collect();
    LoopBenchRun {
        arms,
        slices,
        start_wall,
        steps,
        cyclictest: peer,
    }
}

/// Rotations at least, when cyclictest is one of the loops (the ratios' spread needs several).
const MIN_ROUNDS_WITH_CYCLICTEST: u64 = 5;

/// cyclictest's part of bench.json (`"not installed"`, `{"skipped": ..}`, `{"error": ..}` or the comparison)
/// and of the summary.
fn cyclictest_part(run: &LoopBenchRun) -> (serde_json::Value, Vec<String>) {
    match &run.cyclictest {
        CtOutcome::NotInstalled => (
            serde_json::json!("not installed"),
            vec!["  cyclictest: not installed (rt-tests): no comparison with it".into()],
        ),
        CtOutcome::Skipped(why) => (
            serde_json::json!({ "skipped": why }),
            vec![format!("  cyclictest: not run: {why}")],
        ),
        CtOutcome::Failed(e) => (
            serde_json::json!({ "error": e }),
            vec![format!("  cyclictest: failed: {e}")],
        ),
        CtOutcome::Ran {
            program,
            args,
            slices,
        } => {
            let n_arms = run.arms.len();
            let summary_of = |arm: usize, round: usize| {
                run.slices
                    .get(round * n_arms + arm)
                    .filter(|s| s.arm == arm)
                    .map(|s| s.hist.summary())
                    .unwrap_or_else(|| LatencyHist::new(HIST_HIGHEST_NS).summary())
            };
            let rounds: Vec<(Summary, Summary)> = (0..slices.len())
                .map(|r| (summary_of(0, r), summary_of(1, r)))
                .collect();
            let c = ct::Comparison::new(
                args,
                program,
                &rounds,
                (&run.arms[0].wake_latency, &run.arms[1].wake_latency),
                slices,
            );
            let lines = c.lines();
            (serde_json::to_value(&c).unwrap_or_default(), lines)
        }
    }
}

fn arm_defs(cfg: &LoopBenchConfig) -> Vec<(&'static str, &'static str)> {
    let mut v = vec![
        ("bare", "clock_nanosleep(TIMER_ABSTIME) loop, cyclictest's method, missed periods skipped and counted"),
        ("executor", "rt-core executor, wait strategy sleep, policy skip-to-latest, empty tick body"),
    ];
    if cfg.spin_margin_ns.is_some() {
        v.push((
            "executor-spin",
            "rt-core executor, sleep to release minus the margin then spin, skip-to-latest, empty body",
        ));
    }
    v
}

fn new_executor(period_ns: u64, wait: WaitStrategy) -> Executor<MonotonicClock> {
    let cfg = ExecConfig::new(period_ns)
        .with_phase_ns(0)
        .with_policy(StallPolicy::SkipToLatest)
        .with_wait(wait);
    Executor::new(MonotonicClock, cfg).expect("validated bench configuration")
}

/// One slice of the executor's loop: the same release arithmetic and bookkeeping a real-time process uses.
/// Like the bare loop (cyclictest's `-l`), a slice is `wakes` wake-ups; skipped periods come on top, counted.
fn run_executor_slice(exec: &mut Executor<MonotonicClock>, wakes: u64) {
    exec.reset_records();
    let anchor = exec.clock().now_ns() + exec.timeline().period_ns;
    exec.start(anchor, 0, None);
    while exec.counters().ran < wakes {
        let Some(tick) = exec.next_tick() else { break };
        exec.finish(&tick);
    }
}

/// Writes the percentile files, the interval log and the cyclictest-format histogram.
fn write_files(out: &Path, run: &LoopBenchRun) -> Result<(), CliError> {
    let percentiles: Vec<(String, &LatencyHist)> = run
        .arms
        .iter()
        .map(|a| (a.name.to_string(), &a.hist))
        .collect();
    let slices: Vec<LoggedSlice<'_>> = run
        .slices
        .iter()
        .map(|s| LoggedSlice {
            tag: run.arms[s.arm].name,
            start: s.start,
            length: s.length,
            hist: &s.hist,
        })
        .collect();
    let cols: Vec<(String, &LatencyHist)> = run
        .arms
        .iter()
        .map(|a| (a.name.to_string(), &a.hist))
        .collect();
    write_bench_files(
        out,
        "eha bench --loop: wake-up latency",
        &percentiles,
        run.start_wall,
        "[eha bench --loop: one interval per slice, tagged by loop]",
        &slices,
        &cols,
        CYCLICTEST_MAX_US,
    )
}
