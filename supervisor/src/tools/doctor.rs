//! `eha doctor`: is this machine fit for real-time work, and what will a real-time run here get?
//!
//! One verdict line per item (`ok`, `degraded`, `unavailable`) and a summary line, or one JSON object with
//! `--json`. Permissions are tried, not guessed: SCHED_FIFO, mlockall and CPU affinity are each applied in a
//! throwaway thread through [`rt_core::os`] and read back from the OS (mlockall is process-wide and is undone
//! with munlockall at once). Then a bare `clock_nanosleep` loop (cyclictest's method) measures the wake-up
//! latency for `--duration` at `--period`, on the last CPU, at SCHED_FIFO [`MEASURE_PRIORITY`] when that is
//! permitted (the report says which policy it got). The loop sleeps between wake-ups: nothing spins at
//! SCHED_FIFO.
//!
//! Verdicts mean: `ok` fit for real-time work; `degraded` works, with worse or less predictable latency;
//! `unavailable` not there or not permitted. The doctor reports, it does not fail: the exit code is 0
//! whatever the verdicts, 2 for invalid arguments.
//!
//! [`machine_description`] is the part that reports and benches embed.
//!
//! As a run would, the doctor holds the PM QoS request `/dev/cpu_dma_latency` = 0 us while it measures (the
//! `cpu_dma_latency` item says requested vs in effect). Further items on the host a run's timing rests on
//! (kernel tick rate, real-time group scheduling, whether `eha run`'s placement keeps the design's
//! exchange) are in [`super::doctor_host`].
//!
//! Recommendations: from the measured wake-up latency the doctor derives the interlock's timing thresholds
//! (`[interlock]` of a scenario, `rt_core::contract::interlock::InterlockPolicy`, whose doc comment gives the
//! reasons for the defaults). Each names the measured figure, the formula and the default:
//! - `watchdog_ticks` and `stale_sample_ticks` = max(2, ceil(max wake-up latency / period) * 2): a wake-up
//!   as late as the worst one measured makes ceil(max / period) commands late in a row; twice that keeps the
//!   watchdog from tripping on the host alone (the default 10 is twice the longest run of late commands seen
//!   while designing). At least 2, the policy's lower bound; at most its upper bound 10000.
//! - `heartbeat_deadline_ms` = max(10, ceil(5 * max wake-up latency in ms)): statuses come at 1 kHz, so 10
//!   ms is 10 missed heartbeats; five times the worst stall is the defaults' margin (100 ms = 5 x 20 ms).
//! - `supervisor_deadline_ms` = ceil(2.5 * heartbeat_deadline_ms): the defaults' ratio (250 / 100): the
//!   processes, the last line, must not trip before the supervisor's own deadline would have.
//!
//! A short measurement under-samples rare stalls (host stalls of 10-20 ms come minutes apart on a shared
//! VM): recommendations below the defaults are stated as such, and should be confirmed by a long `eha bench`
//! or soak before a scenario lowers them.

use std::path::Path;

use latency::{LatencyHist, Summary};
use rt_core::contract::interlock::InterlockPolicy;
use rt_core::os::{self, RtReport, RtRequest, Verdict};
use rt_core::units::{parse_duration_ns, Ns};
use serde::Serialize;

use crate::error::{CliError, CliResult};

/// Shortest `--period` accepted.
const PERIOD_MIN_NS: u64 = 1_000;
/// Longest `--period` accepted.
const PERIOD_MAX_NS: u64 = 1_000_000_000;
/// Longest `--duration` accepted.
const DURATION_MAX_NS: u64 = 3_600_000_000_000;
/// SCHED_FIFO priority of the measured loop: cyclictest's customary 80, below the kernel's own priority-99
/// threads (migration, watchdog) and above the interrupt threads of PREEMPT_RT (50).
const MEASURE_PRIORITY: u8 = 80;
/// Top of the latency histogram: host stalls on a VM reach tens of milliseconds; a second is far beyond.
const HIST_HIGHEST_NS: u64 = 1_000_000_000;
/// Stack prefaulted in the measuring thread (its stack is [`MEASURE_STACK_BYTES`]).
const MEASURE_PREFAULT_STACK_BYTES: usize = 128 * 1024;
const MEASURE_STACK_BYTES: usize = 1 << 20;
/// Latency verdict: `ok` when p99 <= 50 us, p99.9 <= 100 us and at most 1 in 1000 periods missed. At the
/// 10 kHz base rate 100 us is one period: past it a wake-up is a late command (DESIGN.md section 2), and at
/// p99 50 us half of the period is still left for the tick's work. Anything worse is `degraded`; no sample
/// at all is `unavailable`.
const LATENCY_OK_P99_NS: u64 = 50_000;
const LATENCY_OK_P999_NS: u64 = 100_000;
const LATENCY_OK_MISSED_PER_MILLE: u64 = 1;
/// `sched_rt_runtime_us` at or above this fraction (per mille) of `sched_rt_period_us` is `ok`: the default
/// 95 % throttle never touches a loop that sleeps between ticks.
const RT_RUNTIME_OK_PER_MILLE: i64 = 900;

/// Arguments of `eha doctor`.
#[derive(Debug, clap::Args)]
pub struct DoctorArgs {
    /// Print one JSON object instead of the verdict lines.
    #[arg(long)]
    pub json: bool,
    /// How long to measure the bare loop's wake-up latency (at least one --period, at most 1h).
    #[arg(long, default_value = "2s")]
    pub duration: String,
    /// Period of the measured loop (1us..=1s; 100us is the 10 kHz base rate).
    #[arg(long, default_value = "100us")]
    pub period: String,
}

/// What benches and reports say about the machine they ran on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MachineInfo {
    pub hostname: String,
    /// `model name` of /proc/cpuinfo.
    pub cpu_model: Option<String>,
    /// `uname -r`.
    pub kernel: String,
    /// `uname -v`.
    pub kernel_version: String,
    /// `uname -m`.
    pub arch: String,
    pub preemption: Preemption,
    pub cpus_online: Vec<usize>,
    /// The process's allowed CPUs (its main thread's affinity).
    pub cpus_allowed: Vec<usize>,
    /// /sys/devices/system/cpu/isolated (isolcpus=).
    pub cpus_isolated: Vec<usize>,
    /// /sys/devices/system/cpu/nohz_full; `None` when the kernel has no NO_HZ_FULL.
    pub cpus_nohz_full: Option<Vec<usize>>,
    pub clocksource: Option<String>,
    pub clocksources_available: Vec<String>,
    /// /proc/sys/kernel/sched_rt_runtime_us (-1: no throttling).
    pub rt_runtime_us: Option<i64>,
    /// /proc/sys/kernel/sched_rt_period_us.
    pub rt_period_us: Option<i64>,
}

/// The kernel's preemption model and where it was read.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Preemption {
    /// `rt`, `full`, `lazy`, `voluntary`, `none` or `unknown`.
    pub model: String,
    /// Built with PREEMPT_DYNAMIC (the model is chosen at boot, `preempt=`).
    pub dynamic: bool,
    /// Where the model was read.
    pub source: String,
}

/// One checked item.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Item {
    pub name: &'static str,
    pub verdict: Verdict,
    pub value: String,
    pub note: Option<String>,
}

/// The measured bare loop.
#[derive(Debug, Clone, Serialize)]
pub struct LatencyRun {
    pub period_ns: u64,
    /// Wake-ups measured (missed periods come on top of them, counted in `summary.missed`).
    pub cycles: u64,
    /// From the loop's first clock read to its last wake-up.
    pub elapsed_ns: u64,
    pub cpu: Option<usize>,
    /// The policy the loop ran at, as read back: `SCHED_FIFO 80` or `SCHED_OTHER`.
    pub policy: String,
    pub rt_setup: RtReport,
    pub summary: Summary,
}

/// A setting the doctor recommends from what it measured: an `[interlock]` key of a scenario.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Recommendation {
    /// The `[interlock]` key, e.g. `watchdog_ticks`.
    pub name: String,
    /// The recommended value, as it would be written in the scenario.
    pub value: String,
    /// The same as a number (ticks or ms, as the key's unit).
    pub value_num: u64,
    /// The policy's built-in default.
    pub default: u64,
    /// The measured figure the value comes from.
    pub measured: String,
    /// How the value is computed.
    pub formula: String,
    pub reason: String,
}

/// Counts of verdicts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Tally {
    pub ok: usize,
    pub degraded: usize,
    pub unavailable: usize,
}

/// Everything `eha doctor` found; `--json` prints it as it is.
#[derive(Debug, Clone, Serialize)]
pub struct DoctorReport {
    pub machine: MachineInfo,
    pub items: Vec<Item>,
    pub latency: Option<LatencyRun>,
    pub recommendations: Vec<Recommendation>,
    pub summary: Tally,
}

/// Runs `eha doctor`.
pub fn run(args: &DoctorArgs) -> CliResult {
    let (period_ns, duration_ns) = parse_args(args)?;
    let report = diagnose(period_ns, duration_ns / period_ns);
    if args.json {
        let text = serde_json::to_string_pretty(&report)
            .map_err(|e| CliError::infra(format!("cannot write the doctor's JSON: {e}")))?;
        println!("{text}");
    } else {
        print!("{}", render_text(&report));
    }
    Ok(0)
}

/// `--period` and `--duration` in nanoseconds, or the one-line error naming the flag and the valid range.
fn parse_args(args: &DoctorArgs) -> Result<(u64, u64), CliError> {
    let range = format!("valid {}..={}", Ns(PERIOD_MIN_NS), Ns(PERIOD_MAX_NS));
    let period_ns = parse_duration_ns(&args.period)
        .map_err(|e| CliError::invalid(format!("--period: {e} ({range})")))?;
    if !(PERIOD_MIN_NS..=PERIOD_MAX_NS).contains(&period_ns) {
        return Err(CliError::invalid(format!(
            "--period {} is out of range ({range})",
            args.period.trim()
        )));
    }
    let drange = format!(
        "valid {}..={}, at least one --period",
        Ns(period_ns),
        Ns(DURATION_MAX_NS)
    );
    let duration_ns = parse_duration_ns(&args.duration)
        .map_err(|e| CliError::invalid(format!("--duration: {e} ({drange})")))?;
    if !(period_ns..=DURATION_MAX_NS).contains(&duration_ns) {
        return Err(CliError::invalid(format!(
            "--duration {} is out of range ({drange})",
            args.duration.trim()
        )));
    }
    Ok((period_ns, duration_ns))
}

/// Checks every item and measures the bare loop for `cycles` periods.
pub fn diagnose(period_ns: u64, cycles: u64) -> DoctorReport {
    let machine = machine_description();
    let available = os::available_cpus().unwrap_or_default();
    let last_cpu = available.last().copied();

    let mut items = vec![
        kernel_item(&machine),
        preemption_item(&machine.preemption),
        rt_runtime_item(&machine),
        fifo_item(),
        mlockall_item(),
        affinity_item(last_cpu),
        cpus_item(&machine),
        isolated_item(&machine, last_cpu),
        clocksource_item(&machine),
        timer_slack_item(),
    ];
    let config = kernel_config(&machine.kernel);
    items.push(super::doctor_host::kernel_hz_item(config.as_ref()));
    items.push(super::doctor_host::rt_group_sched_item(
        config.as_ref(),
        cgroup_rt_runtime_us(),
    ));
    items.push(super::doctor_host::placement_item(last_cpu));
    // Held while the loop is measured, as a run holds it.
    let before = super::doctor_host::cpu_dma_latency_now();
    let pm_qos = rt_core::os::pm_qos::PmQos::acquire(true);
    items.push(super::doctor_host::cpu_dma_latency_item(
        pm_qos.report(),
        before,
    ));
    let latency = measure_latency(period_ns, cycles, last_cpu);
    drop(pm_qos);
    items.push(latency_item(latency.as_ref(), period_ns, cycles));
    let recommendations = recommendations(latency.as_ref().ok());
    let summary = tally(&items);
    DoctorReport {
        machine,
        items,
        latency: latency.ok(),
        recommendations,
        summary,
    }
}

/// Recommended interlock thresholds from the measured wake-up latency (formulas in the module doc); none
/// without a measurement.
pub fn recommendations(latency: Option<&LatencyRun>) -> Vec<Recommendation> {
    let Some(run) = latency.filter(|r| r.summary.count > 0) else {
        return Vec::new();
    };
    let defaults = InterlockPolicy::default();
    let max_ns = run.summary.max_ns;
    let period_ns = run.period_ns.max(1);
    let measured = format!(
        "max wake-up latency {} over {} wake-ups at period {} ({} missed periods)",
        Ns(max_ns),
        run.summary.count,
        Ns(period_ns),
        run.summary.missed
    );
    let sampling = format!(
        "{:.1} s of measurement under-samples rare host stalls (10-20 ms on a shared VM, minutes apart)",
        run.elapsed_ns as f64 / 1e9
    );
    let compare = |value: u64, default: u64| {
        if value < default {
            format!(
                "below the default {default}: confirm with a long `eha bench` or soak before lowering it, {sampling}"
            )
        } else if value > default {
            format!("above the default {default}: this host's stalls would trip the default; {sampling}")
        } else {
            format!("equal to the default; {sampling}")
        }
    };
    let late_in_a_row = max_ns.div_ceil(period_ns);
    let ticks = (late_in_a_row.saturating_mul(2)).clamp(2, 10_000);
    let tick_formula = format!(
        "max(2, ceil({} / {}) * 2) = max(2, {late_in_a_row} * 2), at most 10000",
        Ns(max_ns),
        Ns(period_ns)
    );
    let max_ms = max_ns as f64 / 1e6;
    let heartbeat = ((5.0 * max_ms).ceil() as u64).clamp(10, 60_000);
    let supervisor = (heartbeat * 5).div_ceil(2).min(60_000);
    let mut out = vec![
        Recommendation {
            name: "watchdog_ticks".into(),
            value: ticks.to_string(),
            value_num: ticks,
            default: defaults.watchdog_ticks.into(),
            measured: measured.clone(),
            formula: tick_formula.clone(),
            reason: format!(
                "a wake-up as late as the worst measured makes {late_in_a_row} commands late in a row; twice that keeps the plant's watchdog off the host's own lateness; {}",
                compare(ticks, defaults.watchdog_ticks.into())
            ),
        },
        Recommendation {
            name: "stale_sample_ticks".into(),
            value: ticks.to_string(),
            value_num: ticks,
            default: defaults.stale_sample_ticks.into(),
            measured: measured.clone(),
            formula: tick_formula,
            reason: format!(
                "the controller's stale-sample monitor sees the same lateness from the other side; {}",
                compare(ticks, defaults.stale_sample_ticks.into())
            ),
        },
        Recommendation {
            name: "heartbeat_deadline_ms".into(),
            value: heartbeat.to_string(),
            value_num: heartbeat,
            default: defaults.heartbeat_deadline_ms.into(),
            measured: measured.clone(),
            formula: format!("max(10, ceil(5 * {max_ms:.3} ms)), at most 60000"),
            reason: format!(
                "statuses come at 1 kHz (10 ms = 10 missed heartbeats); five times the worst stall, the defaults' margin; the supervisor runs at normal priority, whose latency this SCHED_FIFO loop does not measure; {}",
                compare(heartbeat, defaults.heartbeat_deadline_ms.into())
            ),
        },
        Recommendation {
            name: "supervisor_deadline_ms".into(),
            value: supervisor.to_string(),
            value_num: supervisor,
            default: defaults.supervisor_deadline_ms.into(),
            measured,
            formula: format!("ceil(2.5 * heartbeat_deadline_ms {heartbeat})"),
            reason: format!(
                "the defaults' ratio 250/100: the processes, the last line, go safe after the supervisor's own deadline would have tripped; {}",
                compare(supervisor, defaults.supervisor_deadline_ms.into())
            ),
        },
    ];
    out.retain(|r| r.value_num > 0);
    out
}

fn tally(items: &[Item]) -> Tally {
    let mut t = Tally::default();
    for i in items {
        match i.verdict {
            Verdict::Ok => t.ok += 1,
            Verdict::Degraded => t.degraded += 1,
            Verdict::Unavailable => t.unavailable += 1,
        }
    }
    t
}

fn render_text(report: &DoctorReport) -> String {
    let mut out = String::new();
    for i in &report.items {
        out.push_str(&format!(
            "{:<11} {:<16} {}",
            i.verdict.as_str(),
            i.name,
            i.value
        ));
        if let Some(n) = &i.note {
            out.push_str(&format!(" -- {n}"));
        }
        out.push('\n');
    }
    for r in &report.recommendations {
        out.push_str(&format!(
            "recommend   {} = {} (default {}): {}, from the {}\n            why: {}\n",
            r.name, r.value, r.default, r.formula, r.measured, r.reason
        ));
    }
    out.push_str(&summary_line(report));
    out.push('\n');
    out
}

fn summary_line(report: &DoctorReport) -> String {
    let t = report.summary;
    let names = |v: Verdict| {
        report
            .items
            .iter()
            .filter(|i| i.verdict == v)
            .map(|i| i.name)
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut line = format!(
        "summary: {} ok, {} degraded, {} unavailable",
        t.ok, t.degraded, t.unavailable
    );
    if t.degraded > 0 {
        line.push_str(&format!("; degraded: {}", names(Verdict::Degraded)));
    }
    if t.unavailable > 0 {
        line.push_str(&format!("; unavailable: {}", names(Verdict::Unavailable)));
    }
    let fifo_ok = report
        .items
        .iter()
        .any(|i| i.name == "sched_fifo" && i.verdict == Verdict::Ok);
    line.push_str(if fifo_ok {
        "; real-time runs here get SCHED_FIFO"
    } else {
        "; real-time runs here get no SCHED_FIFO (run as root or grant CAP_SYS_NICE / RLIMIT_RTPRIO)"
    });
    line
}

// ---------------------------------------------------------------------------------------------------------
// The machine

/// Describes the machine: kernel, preemption model, CPUs (online, allowed, isolated, nohz_full), clocksource,
/// real-time throttling, host name and CPU model. Reads only; never fails (what cannot be read is `None`
/// or empty).
pub fn machine_description() -> MachineInfo {
    let uts = uname();
    let hostname = uts
        .as_ref()
        .map(|u| u.nodename.clone())
        .or_else(|| read_trimmed("/proc/sys/kernel/hostname"))
        .unwrap_or_default();
    let (kernel, kernel_version, arch) = uts
        .map(|u| (u.release, u.version, u.machine))
        .unwrap_or_default();
    let cpu_list = |path: &str| read_trimmed(path).and_then(|t| os::parse_cpu_list(&t).ok());
    MachineInfo {
        hostname,
        cpu_model: read_trimmed("/proc/cpuinfo").and_then(|t| cpu_model(&t)),
        preemption: detect_preemption(&kernel, &kernel_version),
        kernel,
        kernel_version,
        arch,
        cpus_online: os::online_cpus().unwrap_or_default(),
        cpus_allowed: os::process_allowed_cpus().unwrap_or_default(),
        cpus_isolated: cpu_list("/sys/devices/system/cpu/isolated").unwrap_or_default(),
        cpus_nohz_full: cpu_list("/sys/devices/system/cpu/nohz_full"),
        clocksource: read_trimmed(
            "/sys/devices/system/clocksource/clocksource0/current_clocksource",
        ),
        clocksources_available: read_trimmed(
            "/sys/devices/system/clocksource/clocksource0/available_clocksource",
        )
        .map(|t| t.split_whitespace().map(str::to_string).collect())
        .unwrap_or_default(),
        rt_runtime_us: read_trimmed("/proc/sys/kernel/sched_rt_runtime_us")
            .and_then(|t| t.parse().ok()),
        rt_period_us: read_trimmed("/proc/sys/kernel/sched_rt_period_us")
            .and_then(|t| t.parse().ok()),
    }
}

/// The machine in one line, for the headers of benches: host, CPU model, kernel, preemption model, CPUs
/// (online, allowed, isolated), clocksource, real-time throttling.
pub fn machine_line(m: &MachineInfo) -> String {
    let list = |v: &[usize]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            os::format_cpu_list(v)
        }
    };
    let throttle = match (m.rt_runtime_us, m.rt_period_us) {
        (Some(-1), _) => "off".to_string(),
        (Some(r), Some(p)) => format!("{r}/{p} us"),
        _ => "unknown".to_string(),
    };
    format!(
        "{} ({}), {} {}, preemption {}{}, CPUs online {} allowed {} isolated {}, clocksource {}, RT throttle {}",
        m.hostname,
        m.cpu_model.as_deref().unwrap_or("unknown CPU"),
        m.kernel,
        m.arch,
        m.preemption.model,
        if m.preemption.dynamic { " (dynamic)" } else { "" },
        list(&m.cpus_online),
        list(&m.cpus_allowed),
        list(&m.cpus_isolated),
        m.clocksource.as_deref().unwrap_or("unknown"),
        throttle
    )
}

fn read_trimmed(path: impl AsRef<Path>) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_string())
}

struct Uname {
    nodename: String,
    release: String,
    version: String,
    machine: String,
}

fn uname() -> Option<Uname> {
    // SAFETY: utsname is plain data; uname fills it with NUL-terminated strings.
    let mut u: libc::utsname = unsafe { std::mem::zeroed() };
    // SAFETY: the pointer is valid.
    if unsafe { libc::uname(&mut u) } != 0 {
        return None;
    }
    let field = |f: &[libc::c_char]| {
        let bytes: Vec<u8> = f
            .iter()
            .take_while(|&&c| c != 0)
            .map(|&c| c as u8)
            .collect();
        String::from_utf8_lossy(&bytes).into_owned()
    };
    Some(Uname {
        nodename: field(&u.nodename),
        release: field(&u.release),
        version: field(&u.version),
        machine: field(&u.machine),
    })
}

fn cpu_model(cpuinfo: &str) -> Option<String> {
    cpuinfo.lines().find_map(|l| {
        let (k, v) = l.split_once(':')?;
        (k.trim() == "model name").then(|| v.trim().to_string())
    })
}

/// The current model in /sys/kernel/debug/sched/preempt: `none voluntary (full) lazy` -> `full`.
fn preempt_from_debugfs(text: &str) -> Option<String> {
    text.split_whitespace()
        .find(|w| w.starts_with('(') && w.ends_with(')'))
        .map(|w| w.trim_matches(|c| c == '(' || c == ')').to_string())
}

/// `preempt=full` on the kernel command line.
fn preempt_from_cmdline(cmdline: &str) -> Option<String> {
    cmdline
        .split_whitespace()
        .take_while(|w| *w != "--")
        .find_map(|w| w.strip_prefix("preempt="))
        .map(str::to_string)
}

/// The model the kernel configuration selects (for PREEMPT_DYNAMIC: the boot default).
fn preempt_from_config(config: &str) -> Option<String> {
    let set = |name: &str| config.lines().any(|l| l.trim() == format!("{name}=y"));
    if set("CONFIG_PREEMPT_RT") {
        Some("rt".into())
    } else if set("CONFIG_PREEMPT_LAZY") {
        Some("lazy".into())
    } else if set("CONFIG_PREEMPT") {
        Some("full".into())
    } else if set("CONFIG_PREEMPT_VOLUNTARY") {
        Some("voluntary".into())
    } else if set("CONFIG_PREEMPT_NONE") {
        Some("none".into())
    } else {
        None
    }
}

/// The kernel's configuration: /boot/config-RELEASE, or /proc/config.gz through `gzip -dc` (no gzip
/// decoder in this program; without gzip this source is skipped).
fn kernel_config(release: &str) -> Option<(String, String)> {
    let boot = format!("/boot/config-{release}");
    if let Ok(text) = std::fs::read_to_string(&boot) {
        return Some((text, boot));
    }
    let out = std::process::Command::new("gzip")
        .args(["-dc", "/proc/config.gz"])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    out.status.success().then(|| {
        (
            String::from_utf8_lossy(&out.stdout).into_owned(),
            "/proc/config.gz".to_string(),
        )
    })
}

/// Tokens of `uname -v` that name the build's preemption: `PREEMPT_RT`, `PREEMPT_DYNAMIC`, ...
fn uname_preempt_tokens(version: &str) -> Vec<&str> {
    version
        .split_whitespace()
        .filter(|w| *w == "PREEMPT" || w.starts_with("PREEMPT_"))
        .collect()
}

/// Reads the preemption model from, in order: /sys/kernel/realtime, `uname -v`, and for PREEMPT_DYNAMIC
/// builds the current model in /sys/kernel/debug/sched/preempt (root, debugfs mounted), `preempt=` on the
/// kernel command line, or the configured boot default.
fn detect_preemption(release: &str, version: &str) -> Preemption {
    let tokens = uname_preempt_tokens(version);
    let dynamic = tokens.contains(&"PREEMPT_DYNAMIC");
    let found = |model: &str, source: String| Preemption {
        model: model.to_string(),
        dynamic,
        source,
    };
    if read_trimmed("/sys/kernel/realtime").as_deref() == Some("1") {
        return found("rt", "/sys/kernel/realtime is 1".into());
    }
    if tokens.contains(&"PREEMPT_RT") {
        return found("rt", "uname -v says PREEMPT_RT".into());
    }
    if dynamic {
        if let Some(m) =
            read_trimmed("/sys/kernel/debug/sched/preempt").and_then(|t| preempt_from_debugfs(&t))
        {
            return found(&m, "/sys/kernel/debug/sched/preempt".into());
        }
        if let Some(m) = read_trimmed("/proc/cmdline").and_then(|t| preempt_from_cmdline(&t)) {
            return found(&m, "preempt= on the kernel command line".into());
        }
        if let Some((cfg, path)) = kernel_config(release) {
            if let Some(m) = preempt_from_config(&cfg) {
                return found(
                    &m,
                    format!("boot default in {path}, no preempt= on the command line"),
                );
            }
        }
        return found(
            "unknown",
            "PREEMPT_DYNAMIC, current model not readable".into(),
        );
    }
    if tokens.contains(&"PREEMPT_LAZY") {
        return found("lazy", "uname -v says PREEMPT_LAZY".into());
    }
    if tokens.contains(&"PREEMPT") {
        return found("full", "uname -v says PREEMPT".into());
    }
    match kernel_config(release)
        .and_then(|(cfg, path)| preempt_from_config(&cfg).map(|m| (m, path)))
    {
        Some((m, path)) => found(&m, path),
        None => found("unknown", "uname -v names no preemption model".into()),
    }
}

// ---------------------------------------------------------------------------------------------------------
// The items

pub(super) fn item(
    name: &'static str,
    verdict: Verdict,
    value: String,
    note: Option<String>,
) -> Item {
    Item {
        name,
        verdict,
        value,
        note,
    }
}

fn kernel_item(m: &MachineInfo) -> Item {
    if m.kernel.is_empty() {
        return item("kernel", Verdict::Unavailable, "uname failed".into(), None);
    }
    item(
        "kernel",
        Verdict::Ok,
        format!("Linux {} {} {}", m.kernel, m.kernel_version, m.arch),
        None,
    )
}

fn preemption_item(p: &Preemption) -> Item {
    let dynamic = if p.dynamic { "PREEMPT_DYNAMIC, " } else { "" };
    let value = format!("{} ({dynamic}from {})", p.model, p.source);
    let (verdict, note) = match p.model.as_str() {
        "rt" => (Verdict::Ok, None),
        "full" | "lazy" => (
            Verdict::Degraded,
            Some("preemptible but not PREEMPT_RT: wake-ups wait for non-preemptible kernel sections".into()),
        ),
        "none" | "voluntary" => (
            Verdict::Degraded,
            Some("kernel code is not preempted: a wake-up can wait for a long system call of another task".into()),
        ),
        _ => (Verdict::Degraded, Some("cannot tell whether the kernel is preemptible".into())),
    };
    item("preemption", verdict, value, note)
}

/// The cgroup-v1 `cpu.rt_runtime_us` of this process's cgroup (CONFIG_RT_GROUP_SCHED), when readable.
fn cgroup_rt_runtime_us() -> Option<i64> {
    let cgroups = read_trimmed("/proc/self/cgroup")?;
    cgroups.lines().find_map(|l| {
        let mut parts = l.splitn(3, ':');
        let (_, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
        if !controllers.split(',').any(|c| c == "cpu") {
            return None;
        }
        let file = format!("/sys/fs/cgroup/{controllers}{path}/cpu.rt_runtime_us");
        read_trimmed(file.replace("//", "/")).and_then(|t| t.parse().ok())
    })
}

fn rt_runtime_item(m: &MachineInfo) -> Item {
    let cgroup = cgroup_rt_runtime_us();
    let cgroup_note = cgroup.map(|c| format!("this cgroup's cpu.rt_runtime_us is {c}"));
    let Some(runtime) = m.rt_runtime_us else {
        return item(
            "sched_rt_runtime",
            Verdict::Unavailable,
            "/proc/sys/kernel/sched_rt_runtime_us unreadable".into(),
            None,
        );
    };
    let period = m.rt_period_us.unwrap_or(1_000_000);
    let (verdict, value, note) = if runtime < 0 {
        (Verdict::Ok, format!("{runtime} (no throttling)"), None)
    } else if runtime == 0 {
        (
            Verdict::Unavailable,
            "0 (real-time threads get no CPU time)".to_string(),
            None,
        )
    } else {
        let per_mille = runtime.saturating_mul(1000) / period.max(1);
        let value = format!("{runtime}us of every {period}us for real-time threads");
        if per_mille >= RT_RUNTIME_OK_PER_MILLE {
            (
                Verdict::Ok,
                value,
                Some("the throttle never touches a loop that sleeps between ticks".to_string()),
            )
        } else {
            (
                Verdict::Degraded,
                value,
                Some("a busy real-time thread is paused for the rest of each period".to_string()),
            )
        }
    };
    let note = match (note, cgroup_note) {
        (Some(a), Some(b)) => Some(format!("{a}; {b}")),
        (a, b) => a.or(b),
    };
    let verdict = if cgroup == Some(0) {
        Verdict::Unavailable
    } else {
        verdict
    };
    item("sched_rt_runtime", verdict, value, note)
}

/// Applies `req` in a throwaway thread and returns its report (`None` if the thread could not run).
fn try_in_thread(req: RtRequest, undo_mlock: bool) -> Option<RtReport> {
    std::thread::Builder::new()
        .name("eha-doctor-try".into())
        .stack_size(MEASURE_STACK_BYTES)
        .spawn(move || {
            let report = os::apply_to_current_thread(&req);
            if undo_mlock {
                // SAFETY: munlockall has no memory-safety preconditions.
                unsafe { libc::munlockall() };
            }
            report
        })
        .ok()?
        .join()
        .ok()
}

/// An item from the one step of a tried request.
fn tried_item(name: &'static str, step: &str, report: Option<RtReport>) -> Item {
    match report.as_ref().and_then(|r| r.step(step)) {
        Some(s) => {
            let value = match s.verdict {
                Verdict::Ok => format!("permitted: set {}, read back {}", s.requested, s.in_effect),
                _ => format!(
                    "not permitted: asked {}, read back {}",
                    s.requested, s.in_effect
                ),
            };
            item(name, s.verdict, value, s.note.clone())
        }
        None => item(
            name,
            Verdict::Unavailable,
            "could not be tried (no thread)".into(),
            None,
        ),
    }
}

fn fifo_item() -> Item {
    let req = RtRequest {
        fifo_priority: Some(1),
        ..RtRequest::default()
    };
    tried_item("sched_fifo", "sched_fifo", try_in_thread(req, false))
}

fn mlockall_item() -> Item {
    let req = RtRequest {
        lock_memory: true,
        ..RtRequest::default()
    };
    let mut it = tried_item("mlockall", "mlockall", try_in_thread(req, true));
    if it.verdict == Verdict::Ok {
        it.value.push_str(", then munlockall");
    }
    it
}

fn affinity_item(last_cpu: Option<usize>) -> Item {
    let Some(cpu) = last_cpu else {
        return item(
            "cpu_affinity",
            Verdict::Unavailable,
            "no CPU available to this process".into(),
            None,
        );
    };
    let req = RtRequest {
        cpus: Some(vec![cpu]),
        ..RtRequest::default()
    };
    let mut it = tried_item("cpu_affinity", "affinity", try_in_thread(req, false));
    it.value = it
        .value
        .replacen("set ", "set CPU ", 1)
        .replacen("asked ", "asked CPU ", 1);
    it
}

fn cpus_item(m: &MachineInfo) -> Item {
    let value = format!(
        "{} online ({}), allowed {}",
        m.cpus_online.len(),
        os::format_cpu_list(&m.cpus_online),
        os::format_cpu_list(&m.cpus_allowed)
    );
    match m.cpus_online.len() {
        0 => item(
            "cpus",
            Verdict::Unavailable,
            value,
            Some("cannot read the online CPUs".into()),
        ),
        1 => item(
            "cpus",
            Verdict::Degraded,
            value,
            Some(
                "one CPU: the real-time loop shares it with the supervisor and the writers".into(),
            ),
        ),
        _ => item("cpus", Verdict::Ok, value, None),
    }
}

fn isolated_item(m: &MachineInfo, last_cpu: Option<usize>) -> Item {
    let nohz = m
        .cpus_nohz_full
        .as_ref()
        .map_or_else(|| "n/a".to_string(), |c| os::format_cpu_list(c));
    let value = format!(
        "isolated {}, nohz_full {nohz}",
        os::format_cpu_list(&m.cpus_isolated)
    );
    if m.cpus_isolated.is_empty() {
        let cpu = last_cpu.map_or_else(|| "its CPU".to_string(), |c| format!("CPU {c}"));
        return item(
            "isolated_cpus",
            Verdict::Degraded,
            value,
            Some(format!(
                "no isolcpus=: the real-time loop shares {cpu} with the rest of the system"
            )),
        );
    }
    item("isolated_cpus", Verdict::Ok, value, None)
}

fn clocksource_item(m: &MachineInfo) -> Item {
    let available = m.clocksources_available.join(" ");
    match m.clocksource.as_deref() {
        None => item(
            "clocksource",
            Verdict::Unavailable,
            "unreadable".into(),
            None,
        ),
        Some("tsc") => item(
            "clocksource",
            Verdict::Ok,
            format!("tsc (available: {available})"),
            None,
        ),
        Some(cs) => item(
            "clocksource",
            Verdict::Degraded,
            format!("{cs} (available: {available})"),
            Some("not tsc: every clock read is slower (and on a VM may exit to the host)".into()),
        ),
    }
}

fn timer_slack_item() -> Item {
    let process = os::current_timer_slack_ns();
    let tried = try_in_thread(
        RtRequest {
            timer_slack_ns: Some(1),
            ..RtRequest::default()
        },
        false,
    );
    let process_text = process.map_or_else(|| "unknown".to_string(), |v| format!("{v}ns"));
    match tried.as_ref().and_then(|r| r.step("timer_slack")) {
        Some(s) if s.verdict == Verdict::Ok => item(
            "timer_slack",
            Verdict::Ok,
            format!(
                "process {process_text}; a thread can set {}, read back {}",
                s.requested, s.in_effect
            ),
            Some("real-time threads set 1ns through rt_setup".into()),
        ),
        Some(s) => item(
            "timer_slack",
            s.verdict,
            format!(
                "process {process_text}; a thread asked {}, read back {}",
                s.requested, s.in_effect
            ),
            s.note.clone(),
        ),
        None => item(
            "timer_slack",
            Verdict::Unavailable,
            format!("process {process_text}; could not be tried"),
            None,
        ),
    }
}

// ---------------------------------------------------------------------------------------------------------
// The measured loop

/// Runs the bare loop in its own thread, set up as a real-time thread would be (SCHED_FIFO
/// [`MEASURE_PRIORITY`] if permitted, pinned to `cpu`, memory locked if permitted, timer slack 1 ns).
fn measure_latency(period_ns: u64, cycles: u64, cpu: Option<usize>) -> Result<LatencyRun, String> {
    let req = RtRequest {
        fifo_priority: Some(MEASURE_PRIORITY),
        cpus: cpu.map(|c| vec![c]),
        lock_memory: true,
        prefault_stack_bytes: MEASURE_PREFAULT_STACK_BYTES,
        prefault_heap_bytes: 0,
        timer_slack_ns: Some(1),
    };
    let handle = std::thread::Builder::new()
        .name("eha-doctor-loop".into())
        .stack_size(MEASURE_STACK_BYTES)
        .spawn(move || {
            // Allocated (and prefaulted by LatencyHist::new) before memory is locked and the loop starts.
            let mut hist = LatencyHist::new(HIST_HIGHEST_NS);
            let rt = os::apply_to_current_thread(&req);
            let policy = os::current_thread_sched_text();
            let stats = latency::baseline::bare_loop(period_ns, cycles, &mut hist);
            let locked = rt
                .step("mlockall")
                .is_some_and(|s| s.verdict == Verdict::Ok);
            if locked {
                // SAFETY: munlockall has no memory-safety preconditions.
                unsafe { libc::munlockall() };
            }
            LatencyRun {
                period_ns,
                cycles,
                cpu,
                policy,
                elapsed_ns: stats.elapsed_ns,
                rt_setup: rt,
                summary: hist.summary(),
            }
        })
        .map_err(|e| format!("cannot start the measuring thread: {e}"))?;
    handle
        .join()
        .map_err(|_| "the measuring thread failed".to_string())
}

/// The latency verdict of a summary of `cycles` periods (thresholds at [`LATENCY_OK_P99_NS`]).
fn latency_verdict(s: &Summary, cycles: u64) -> (Verdict, Option<String>) {
    if s.count == 0 {
        return (Verdict::Unavailable, Some("no wake-up was measured".into()));
    }
    let missed_ok =
        s.missed.saturating_mul(1000) <= cycles.saturating_mul(LATENCY_OK_MISSED_PER_MILLE);
    let mut over = Vec::new();
    if s.p99_ns > LATENCY_OK_P99_NS {
        over.push(format!("p99 above {}", Ns(LATENCY_OK_P99_NS)));
    }
    if s.p999_ns > LATENCY_OK_P999_NS {
        over.push(format!("p99.9 above {}", Ns(LATENCY_OK_P999_NS)));
    }
    if !missed_ok {
        over.push(format!(
            "more than {LATENCY_OK_MISSED_PER_MILLE} in 1000 periods missed"
        ));
    }
    if over.is_empty() {
        (Verdict::Ok, None)
    } else {
        (Verdict::Degraded, Some(over.join(", ")))
    }
}

fn latency_item(run: Result<&LatencyRun, &String>, period_ns: u64, cycles: u64) -> Item {
    match run {
        Err(e) => item("wakeup_latency", Verdict::Unavailable, e.clone(), None),
        Ok(r) => {
            let (verdict, note) = latency_verdict(&r.summary, cycles);
            let cpu = r
                .cpu
                .map_or_else(|| "any CPU".to_string(), |c| format!("CPU {c}"));
            let value = format!(
                "{} ({} periods of {}, {} on {cpu})",
                r.summary.line_us(),
                cycles,
                Ns(period_ns),
                r.policy
            );
            item("wakeup_latency", verdict, value, note)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_with_max(max_ns: u64, period_ns: u64) -> LatencyRun {
        let mut h = LatencyHist::new(HIST_HIGHEST_NS);
        h.record(1_000);
        h.record(max_ns);
        LatencyRun {
            period_ns,
            cycles: 2,
            elapsed_ns: 2_000_000_000,
            cpu: None,
            policy: "SCHED_OTHER".into(),
            rt_setup: os::apply_to_current_thread(&RtRequest::default()),
            summary: h.summary(),
        }
    }

    fn rec<'a>(r: &'a [Recommendation], name: &str) -> &'a Recommendation {
        r.iter().find(|x| x.name == name).expect(name)
    }

    #[test]
    fn recommendations_follow_their_formulas() {
        // max 250 us at 100 us: 3 late in a row, twice that = 6; heartbeat max(10, ceil(1.25)) = 10 ms.
        let r = recommendations(Some(&run_with_max(250_000, 100_000)));
        let max = run_with_max(250_000, 100_000).summary.max_ns;
        let late = max.div_ceil(100_000);
        assert_eq!(rec(&r, "watchdog_ticks").value_num, (late * 2).max(2));
        assert_eq!(rec(&r, "stale_sample_ticks").value_num, (late * 2).max(2));
        assert_eq!(rec(&r, "heartbeat_deadline_ms").value_num, 10);
        assert_eq!(rec(&r, "supervisor_deadline_ms").value_num, 25);
        assert_eq!(rec(&r, "watchdog_ticks").default, 10);
        assert!(rec(&r, "watchdog_ticks")
            .reason
            .contains("below the default"));
        assert!(rec(&r, "watchdog_ticks").reason.contains("under-samples"));
        // A 20 ms stall: 200 late in a row -> 400 ticks; heartbeat ceil(5 * 20) = 100 ms; supervisor 250.
        let r = recommendations(Some(&run_with_max(20_000_000, 100_000)));
        let max = run_with_max(20_000_000, 100_000).summary.max_ns;
        assert_eq!(
            rec(&r, "watchdog_ticks").value_num,
            max.div_ceil(100_000) * 2
        );
        let hb = ((5.0 * max as f64 / 1e6).ceil() as u64).max(10);
        assert_eq!(rec(&r, "heartbeat_deadline_ms").value_num, hb);
        assert_eq!(
            rec(&r, "supervisor_deadline_ms").value_num,
            (hb * 5).div_ceil(2)
        );
        // A tiny latency still gives the policy's lower bound.
        let r = recommendations(Some(&run_with_max(1_500, 100_000)));
        assert_eq!(rec(&r, "watchdog_ticks").value_num, 2);
        assert!(recommendations(None).is_empty());
    }

    #[test]
    fn recommended_values_pass_the_policy_validation() {
        for max in [1_000, 150_000, 5_000_000, 900_000_000] {
            let r = recommendations(Some(&run_with_max(max, 100_000)));
            let p = InterlockPolicy {
                watchdog_ticks: rec(&r, "watchdog_ticks").value_num as u32,
                stale_sample_ticks: rec(&r, "stale_sample_ticks").value_num as u32,
                heartbeat_deadline_ms: rec(&r, "heartbeat_deadline_ms").value_num as u32,
                supervisor_deadline_ms: rec(&r, "supervisor_deadline_ms").value_num as u32,
                ..InterlockPolicy::default()
            };
            assert!(p.validate(1.0).is_ok(), "{max}: {p:?}");
        }
    }

    fn args(period: &str, duration: &str) -> DoctorArgs {
        DoctorArgs {
            json: false,
            period: period.into(),
            duration: duration.into(),
        }
    }

    #[test]
    fn bad_arguments_are_invalid_and_name_the_flag_and_range() {
        for (p, d, flag) in [
            ("0s", "2s", "--period"),
            ("0us", "2s", "--period"),
            ("abc", "2s", "--period"),
            ("100", "2s", "--period"),
            ("2s", "2s", "--period"),
            ("100us", "2 parsecs", "--duration"),
            ("100us", "50us", "--duration"),
            ("100us", "0s", "--duration"),
            ("100us", "2h", "--duration"),
        ] {
            match parse_args(&args(p, d)) {
                Err(CliError::Invalid(msg)) => {
                    assert!(msg.starts_with(flag), "{p} {d}: {msg}");
                    assert!(msg.contains("valid "), "{p} {d}: {msg}");
                    assert!(!msg.contains('\n'), "{msg}");
                }
                other => panic!("{p} {d}: expected Invalid, got {other:?}"),
            }
        }
        assert_eq!(
            parse_args(&args("100us", "2s")).unwrap(),
            (100_000, 2_000_000_000)
        );
        assert_eq!(parse_args(&args("1us", "1us")).unwrap(), (1_000, 1_000));
    }

    #[test]
    fn preemption_sources_parse() {
        assert_eq!(
            preempt_from_debugfs("none voluntary (full) lazy").as_deref(),
            Some("full")
        );
        assert_eq!(
            preempt_from_debugfs("(none) voluntary full").as_deref(),
            Some("none")
        );
        assert_eq!(preempt_from_debugfs("none voluntary full"), None);
        assert_eq!(
            preempt_from_cmdline("quiet preempt=voluntary root=/dev/vda").as_deref(),
            Some("voluntary")
        );
        assert_eq!(preempt_from_cmdline("quiet -- preempt=full"), None);
        let cfg = "CONFIG_PREEMPT_NONE=y\n# CONFIG_PREEMPT is not set\nCONFIG_PREEMPT_DYNAMIC=y\n";
        assert_eq!(preempt_from_config(cfg).as_deref(), Some("none"));
        assert_eq!(
            preempt_from_config("CONFIG_PREEMPT=y\nCONFIG_PREEMPT_RT=y\n").as_deref(),
            Some("rt")
        );
        assert_eq!(
            preempt_from_config("CONFIG_PREEMPT=y\n").as_deref(),
            Some("full")
        );
        assert_eq!(preempt_from_config("CONFIG_HZ=250\n"), None);
        assert_eq!(
            uname_preempt_tokens("#1 SMP PREEMPT_DYNAMIC @0"),
            vec!["PREEMPT_DYNAMIC"]
        );
        assert_eq!(
            uname_preempt_tokens("#1 SMP PREEMPT_RT Tue Jan 1"),
            vec!["PREEMPT_RT"]
        );
        assert!(uname_preempt_tokens("#1 SMP Debian").is_empty());
    }

    fn summary(p99_us: u64, p999_us: u64, missed: u64, count: u64) -> Summary {
        Summary {
            count,
            missed,
            clamped: 0,
            min_ns: 1_000,
            p50_ns: 2_000,
            p90_ns: 3_000,
            p99_ns: p99_us * 1_000,
            p999_ns: p999_us * 1_000,
            p9999_ns: p999_us * 1_000,
            max_ns: p999_us * 1_000,
            mean_ns: 2_000.0,
        }
    }

    #[test]
    fn latency_thresholds() {
        assert_eq!(
            latency_verdict(&summary(50, 100, 20, 20_000), 20_000).0,
            Verdict::Ok
        );
        assert_eq!(
            latency_verdict(&summary(51, 100, 0, 20_000), 20_000).0,
            Verdict::Degraded
        );
        assert_eq!(
            latency_verdict(&summary(10, 101, 0, 20_000), 20_000).0,
            Verdict::Degraded
        );
        let (v, note) = latency_verdict(&summary(10, 20, 21, 20_000), 20_000);
        assert_eq!(v, Verdict::Degraded);
        assert!(note.unwrap().contains("missed"));
        assert_eq!(
            latency_verdict(&summary(0, 0, 0, 0), 20_000).0,
            Verdict::Unavailable
        );
    }

    #[test]
    fn verdicts_serialise_lowercase_and_tally() {
        let items = vec![
            item("a", Verdict::Ok, "x".into(), None),
            item("b", Verdict::Degraded, "y".into(), Some("n".into())),
            item("c", Verdict::Unavailable, "z".into(), None),
            item("d", Verdict::Ok, "w".into(), None),
        ];
        let json = serde_json::to_value(&items).unwrap();
        let verdicts: Vec<&str> = json
            .as_array()
            .unwrap()
            .iter()
            .map(|i| i["verdict"].as_str().unwrap())
            .collect();
        assert_eq!(verdicts, ["ok", "degraded", "unavailable", "ok"]);
        assert_eq!(
            tally(&items),
            Tally {
                ok: 2,
                degraded: 1,
                unavailable: 1
            }
        );
    }

    #[test]
    fn machine_description_matches_the_kernel_files() {
        let m = machine_description();
        let online = std::fs::read_to_string("/sys/devices/system/cpu/online").unwrap();
        assert_eq!(m.cpus_online, os::parse_cpu_list(&online).unwrap());
        assert!(!m.kernel.is_empty());
        let release = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap();
        assert_eq!(m.kernel, release.trim());
        let json = serde_json::to_value(&m).unwrap();
        for key in [
            "kernel",
            "preemption",
            "cpus_online",
            "cpus_isolated",
            "clocksource",
            "rt_runtime_us",
            "hostname",
            "cpu_model",
        ] {
            assert!(json.get(key).is_some(), "{key} missing in {json}");
        }
    }
}
