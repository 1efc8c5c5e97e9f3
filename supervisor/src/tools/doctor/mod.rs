//! `eha doctor`: is this machine fit for real-time work, and what will a real-time run here get?
//!
//! One verdict line per item (`ok`, `degraded`, `unavailable`) and a summary line, or one JSON object with
//! `--json`. Verdicts mean: `ok` fit for real-time work; `degraded` works, with worse or less predictable
//! latency; `unavailable` not there or not permitted. The doctor reports, it does not fail: the exit code is
//! 0 whatever the verdicts, 2 for invalid arguments.
//!
//! The order of [`diagnose`]: the items of [`checks`] (kernel, preemption, real-time throttling, and the
//! rights SCHED_FIFO, mlockall and CPU affinity, tried in throwaway threads), the items of [`host`] (kernel
//! tick rate, real-time group scheduling, whether `eha run`'s placement keeps the design's exchange); then,
//! holding the PM QoS request `/dev/cpu_dma_latency` = 0 us as a run would (the `cpu_dma_latency` item says
//! requested vs in effect), the loop of [`measure`]; last the interlock thresholds [`thresholds`] derives
//! from that measurement. [`render`] writes the text output. The machine description that reports and
//! benches embed too is [`crate::machine`].

mod checks;
mod host;
mod measure;
mod render;
mod thresholds;

use rt_core::os::{self, Verdict};
use rt_core::units::{parse_duration_ns, Ns};
use serde::Serialize;

use measure::LatencyRun;
use thresholds::Recommendation;

use crate::error::{CliError, CliResult};
use crate::machine::{kernel_config, machine_description, MachineInfo};

/// Shortest `--period` accepted.
const PERIOD_MIN_NS: u64 = 1_000;
/// Longest `--period` accepted.
const PERIOD_MAX_NS: u64 = 1_000_000_000;
/// Longest `--duration` accepted.
const DURATION_MAX_NS: u64 = 3_600_000_000_000;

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

/// One checked item.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Item {
    pub name: &'static str,
    pub verdict: Verdict,
    pub value: String,
    pub note: Option<String>,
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
        print!("{}", render::render_text(&report));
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
        checks::kernel_item(&machine),
        checks::preemption_item(&machine.preemption),
        checks::rt_runtime_item(&machine),
        checks::fifo_item(),
        checks::mlockall_item(),
        checks::affinity_item(last_cpu),
        checks::cpus_item(&machine),
        checks::isolated_item(&machine, last_cpu),
        checks::clocksource_item(&machine),
        checks::timer_slack_item(),
    ];
    let config = kernel_config(&machine.kernel);
    items.push(host::kernel_hz_item(config.as_ref()));
    items.push(host::rt_group_sched_item(
        config.as_ref(),
        checks::cgroup_rt_runtime_us(),
    ));
    items.push(host::placement_item(last_cpu));
    // Held while the loop is measured, as a run holds it.
    let before = host::cpu_dma_latency_now();
    let pm_qos = rt_core::os::pm_qos::PmQos::acquire(true);
    items.push(host::cpu_dma_latency_item(pm_qos.report(), before));
    let latency = measure::measure_latency(period_ns, cycles, last_cpu);
    drop(pm_qos);
    items.push(measure::latency_item(latency.as_ref(), period_ns, cycles));
    let recommendations = thresholds::recommendations(latency.as_ref().ok());
    let summary = tally(&items);
    DoctorReport {
        machine,
        items,
        latency: latency.ok(),
        recommendations,
        summary,
    }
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

/// One checked item, as the items of every part build it.
fn item(name: &'static str, verdict: Verdict, value: String, note: Option<String>) -> Item {
    Item {
        name,
        verdict,
        value,
        note,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
