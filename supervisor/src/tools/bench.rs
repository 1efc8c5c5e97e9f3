//! `eha bench --loop`: the executor's loop against a bare clock_nanosleep loop (cyclictest's method).
//!
//! Both loops use the same wait strategy (sleep to an absolute release on CLOCK_MONOTONIC) and the same
//! handling of missed periods (skip to the newest release, every skipped period counted). They alternate in
//! slices within one run, on one thread with the same CPU and priority, so the comparison holds whatever the
//! noisy host does in that run. A sleep-then-spin variant of the executor (`--spin MARGIN`) is measured as a
//! third arm of the same rotation and reported beside it, separately.

use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use latency::hist::LatencyHist;
use latency::Summary;
use rt_core::exec::clock::{Clock, MonotonicClock};
use rt_core::exec::executor::{ExecConfig, Executor, WaitStrategy, MAX_SPIN_MARGIN_NS};
use rt_core::exec::rt_setup::{self, RtRequest};
use rt_core::exec::schedule::StallPolicy;
use rt_core::units::{parse_duration_ns, Ns};
use serde::Serialize;

use super::bench_files::{write_bench_files, LoggedSlice};
use crate::error::{CliError, CliResult, EXIT_OK};
use crate::outputs::run_dir::create_run_dir;

/// cyclictest-format histogram: 1 us bins up to this many microseconds (overflows counted beyond).
const CYCLICTEST_MAX_US: usize = 10_000;
/// Histograms resolve latencies up to 10 s; longer ones are clamped and counted, never dropped.
const HIST_HIGHEST_NS: u64 = 10_000_000_000;

/// Arguments of `eha bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Timer baseline vs the executor's loop: a bare clock_nanosleep loop and the executor with the same wait
    /// strategy, alternating in slices within one run on the same CPU and priority. (The only part so far;
    /// `eha bench` with no part runs it.)
    #[arg(long = "loop")]
    pub loop_part: bool,
    /// IPC latency: one-way latency through the project's channels between two processes (busy polling,
    /// normal priority, one process per CPU) beside a raw iceoryx2 ping-pong of the same payload sizes,
    /// alternating in slices within one run. Uses --duration, --slice, --out and --json.
    #[arg(long)]
    pub ipc: bool,
    /// Loop period (e.g. 100us, 50us).
    #[arg(
        long,
        default_value = "100us",
        value_name = "DURATION",
        allow_hyphen_values = true
    )]
    pub period: String,
    /// Total measuring time, shared by the loops.
    #[arg(
        long,
        default_value = "10s",
        value_name = "DURATION",
        allow_hyphen_values = true
    )]
    pub duration: String,
    /// Length of one slice of the rotation.
    #[arg(
        long,
        default_value = "500ms",
        value_name = "DURATION",
        allow_hyphen_values = true
    )]
    pub slice: String,
    /// CPU to run on (default: the last CPU, where the real-time processes run).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub cpu: Option<String>,
    /// SCHED_FIFO priority, 1-99 (a one-line warning and SCHED_OTHER where not permitted).
    #[arg(
        long,
        default_value = "80",
        value_name = "P",
        allow_hyphen_values = true
    )]
    pub priority: String,
    /// Also measure the executor with sleep-then-spin: sleep to release minus MARGIN, then spin (bounded).
    #[arg(long, value_name = "MARGIN", allow_hyphen_values = true)]
    pub spin: Option<String>,
    /// Output directory (must not exist). Default: runs/<UTC time>-bench-loop.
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
}

/// Executor over bare loop, at one percentile.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Ratios {
    pub p50: Option<f64>,
    pub p99: Option<f64>,
    pub p999: Option<f64>,
}

impl Ratios {
    fn of(num: &Summary, den: &Summary) -> Ratios {
        let r = |a: u64, b: u64| {
            if b == 0 {
                None
            } else {
                Some(a as f64 / b as f64)
            }
        };
        Ratios {
            p50: r(num.p50_ns, den.p50_ns),
            p99: r(num.p99_ns, den.p99_ns),
            p999: r(num.p999_ns, den.p999_ns),
        }
    }
    /// `ratio p50=1.02 p99=1.05 p99.9=1.08`
    pub fn line(&self) -> String {
        let f = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.2}"));
        format!(
            "ratio p50={} p99={} p99.9={}",
            f(self.p50),
            f(self.p99),
            f(self.p999)
        )
    }
}

#[derive(Debug, Serialize)]
struct LoopBenchReport<'a> {
    schema_version: u32,
    bench: &'static str,
    config: &'a LoopBenchConfig,
    rt_setup: Vec<StepJson>,
    machine: serde_json::Value,
    arms: &'a [ArmResult],
    /// executor / bare, same run, interleaved.
    ratio_executor_vs_bare: Ratios,
    ratio_spin_vs_bare: Option<Ratios>,
    out_dir: String,
}

#[derive(Debug, Serialize)]
struct StepJson {
    name: &'static str,
    requested: String,
    in_effect: String,
    verdict: String,
}

/// Runs `eha bench`.
pub fn run(args: &BenchArgs) -> CliResult {
    if args.ipc {
        return super::bench_ipc::run(args);
    }
    let cfg = validate(args)?;
    let _ = args.loop_part; // the only part for now: runs with or without the flag
    let out = create_run_dir(args.out.as_deref(), "bench-loop")?;
    let run = run_loop_bench(&cfg)?;
    write_files(&out, &run)?;
    let (arms, steps) = (run.arms, run.steps);
    let ratio = Ratios::of(&arms[1].wake_latency, &arms[0].wake_latency);
    let spin_ratio = arms
        .get(2)
        .map(|a| Ratios::of(&a.wake_latency, &arms[0].wake_latency));
    let report = LoopBenchReport {
        schema_version: 1,
        bench: "loop",
        config: &cfg,
        rt_setup: steps,
        machine: serde_json::to_value(super::doctor::machine_description())
            .unwrap_or(serde_json::Value::Null),
        arms: &arms,
        ratio_executor_vs_bare: ratio,
        ratio_spin_vs_bare: spin_ratio,
        out_dir: out.display().to_string(),
    };
    let json = serde_json::to_string_pretty(&report)
        .map_err(|e| CliError::infra(format!("bench report: {e}")))?;
    std::fs::write(out.join("bench.json"), &json)
        .map_err(|e| CliError::infra(format!("{}: {e}", out.join("bench.json").display())))?;
    if args.json {
        println!("{json}");
    } else {
        print_summary(&report, &arms);
    }
    Ok(EXIT_OK)
}

fn print_summary(report: &LoopBenchReport<'_>, arms: &[ArmResult]) {
    let c = report.config;
    println!(
        "eha bench --loop: period {}, {} in slices of {} rotating {} loops, CPU {}, requested SCHED_FIFO {}",
        Ns(c.period_ns),
        Ns(c.duration_ns),
        Ns(c.slice_ns),
        arms.len(),
        c.cpu,
        c.priority
    );
    for s in &report.rt_setup {
        println!("  rt {:<14} {:<9} {}", s.name, s.verdict, s.in_effect);
    }
    println!("wake-up latency (max and p99.9 first; missed periods counted, never dropped):");
    for a in arms {
        println!("  {:<14} {}", a.name, a.wake_latency.line_us());
    }
    println!("executor/bare {}", report.ratio_executor_vs_bare.line());
    if let Some(r) = &report.ratio_spin_vs_bare {
        println!("executor-spin/bare {}", r.line());
    }
    println!("files: {}", report.out_dir);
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
    let period_ns = parse_dur("--period", &args.period, 10_000, 1_000_000_000)?;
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
                    rt_setup::format_cpu_list(&online)
                ))
            })?;
            if !online.contains(&n) {
                return Err(CliError::invalid(format!(
                    "--cpu {n}: no such CPU on this machine (valid {})",
                    rt_setup::format_cpu_list(&online)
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
    })
}

/// The CPUs this process may run on (online and in its affinity set).
pub(crate) fn online_cpus() -> Vec<usize> {
    rt_setup::available_cpus().unwrap_or_else(|_| vec![0])
}

/// Runs the rotation on a dedicated thread with the requested real-time setup.
pub fn run_loop_bench(cfg: &LoopBenchConfig) -> Result<LoopBenchRun, CliError> {
    let cfg = cfg.clone();
    let handle = std::thread::Builder::new()
        .name("eha-bench-loop".into())
        .spawn(move || measure(&cfg))
        .map_err(|e| CliError::infra(format!("cannot start the measuring thread: {e}")))?;
    handle
        .join()
        .map_err(|_| CliError::infra("the measuring thread failed"))
}

fn measure(cfg: &LoopBenchConfig) -> LoopBenchRun {
    let report = rt_setup::apply_to_current_thread(&RtRequest {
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
    let rounds = (cfg.duration_ns / cfg.slice_ns / n_arms).max(1);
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
    let cols: Vec<&LatencyHist> = run.arms.iter().map(|a| &a.hist).collect();
    write_bench_files(
        out,
        &percentiles,
        run.start_wall,
        "[eha bench --loop: one interval per slice, tagged by loop]",
        &slices,
        &cols,
        CYCLICTEST_MAX_US,
    )
}
