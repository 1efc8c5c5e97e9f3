//! The `eha sim` command: load, run in process, evaluate, write the run directory, summarise.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::evaluate::{controlled_deg, evaluate, SetpointReport};
use super::injected::{fault_reports, FaultInputs};
use super::scenarios::{load_at, Loaded};
use super::sim::{run_in_process, RunTiming, SimOptions, SimRun};
use crate::error::{CliError, CliResult, EXIT_FAILED, EXIT_OK};
use crate::outputs::fixed;
use crate::outputs::progress::Shown;
use crate::outputs::report::{
    result_of, Check, Counters, DivergenceReport, FaultReport, InterlockReport, MonitorPeaksReport,
    RESULT_FAIL, RESULT_PASS, RESULT_RAN, SCHEMA_VERSION,
};
use crate::outputs::run_dir::create_run_dir;

/// Arguments of `eha sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Scenario file or built-in name (default: paper-case).
    pub scenario: Option<String>,
    /// Output directory (must not exist). Default: runs/<UTC time>-<scenario>.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// trace.csv keeps every Nth tick, 1 to 1000000 (10 = 1 kHz at 10 kHz; 1 = every tick). The hash
    /// covers every tick.
    #[arg(long, default_value_t = 10, value_name = "N",
          value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub decimate: u32,
    /// Also keep the full-rate binary records (records.bin).
    #[arg(long)]
    pub records: bool,
    /// Print the report as JSON instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// No progress on stderr (by default a sim that lasts over 2 s shows a bar on a terminal, else a line
    /// per 10 % or per minute; JSON lines under --json).
    #[arg(long)]
    pub quiet: bool,
    /// Every detecting layer off: the controller's monitors only report, the plant's command watchdog and
    /// supervisor watch never latch, the supervisor twin trips nothing. What a fault does undetected (the
    /// run campaigns judge detectability by: docs/FAULTS.md, "Coverage").
    #[arg(long)]
    pub monitors_off: bool,
    #[command(flatten)]
    pub rate: super::rate::RateArg,
    #[command(flatten)]
    pub junit: crate::outputs::junit::JunitArg,
}

/// The report of a run (every mode writes these keys).
#[derive(Debug, Serialize)]
pub struct RunReport {
    pub schema_version: u32,
    pub scenario: String,
    pub scenario_source: String,
    pub mode: &'static str,
    /// `pass` (every check against a declared bound passed), `fail` (see `failures`) or `ran` (nothing
    /// failed, no bound was declared).
    pub result: &'static str,
    /// Why the run failed, one line each (the plant's divergence, failed checks, the run's own failures).
    pub failures: Vec<String>,
    /// The plant's state turned non-finite: the tick and the first non-finite variable (null: it did not).
    pub divergence: Option<DivergenceReport>,
    /// Every criterion evaluated: name, where, measured value, bound, pass or fail.
    pub checks: Vec<Check>,
    /// Every injected fault as scheduled, and the tick it took effect.
    pub faults: Vec<FaultReport>,
    pub duration_s: f64,
    pub ticks: u64,
    pub wall_s: f64,
    pub realtime_factor: f64,
    pub trace_blake3: String,
    /// Every detecting layer was off (`eha sim --monitors-off`): the interlock could not trip.
    pub monitors_off: bool,
    pub setpoints: Vec<SetpointReport>,
    pub interlock: InterlockReport,
    /// The controller's peak residuals (null unless the controller ran in process).
    pub monitors: Option<MonitorPeaksReport>,
    pub counters: Counters,
    pub timing: serde_json::Value,
    pub machine: serde_json::Value,
    pub seed: u64,
    pub revision: &'static str,
    pub files: Vec<String>,
}

/// The project's revision, recorded at build time.
pub const REVISION: &str = env!("EHA_REVISION");

/// `eha sim`.
pub fn run(args: &SimArgs) -> CliResult {
    let mut l = load_at(args.scenario.as_deref(), args.rate.period_ns()?)?;
    let junit = args.junit.claim(args.out.as_deref())?;
    let dir = create_run_dir(args.out.as_deref(), &l.scenario.name)?;
    let opts = SimOptions {
        decimate: args.decimate,
        records: args.records,
        out_dir: Some(dir.clone()),
        progress: Shown::of(args.quiet, args.json),
        threaded_recorder: true,
        monitors_off: args.monitors_off,
    };
    let run = run_in_process(&mut l, &opts)?;
    let report = build_report(&l, &run, "in-process")?;
    write_run_dir(&dir, &l, &run.timing, &report, &run)?;
    if let Some(j) = &junit {
        j.write(&super::run_junit::run_junit("eha sim", &report, &dir))?;
    }
    finish(&dir, &report, args.json)
}

/// The interlock part of a run's report: every layer's trips, the first marked.
pub fn interlock_of(run: &SimRun) -> InterlockReport {
    InterlockReport::from_events(run.events.clone())
}

/// The report of an in-process or lockstep run.
pub fn build_report(l: &Loaded, run: &SimRun, mode: &'static str) -> Result<RunReport, CliError> {
    let interlock = interlock_of(run);
    let d = &run.trace.data;
    let eval = evaluate(
        d,
        &l.scenario,
        &l.plant,
        &interlock,
        run.divergence.as_ref(),
    )?;
    let measured = controlled_deg(d, &l.scenario, &l.plant)?;
    let column = |n: &str| d.column(n).unwrap_or(&[]);
    let faults = fault_reports(&FaultInputs {
        scenario: &l.scenario,
        period_ns: run.timing.period_ns,
        fault_mask: &run.fault_mask,
        delivered: &run.delivered,
        realtime: mode == "realtime",
        diverged_at: run.divergence.as_ref().map(|d| d.tick),
        series: (column("t_s"), column("setpoint_deg"), &measured),
    });
    let sim_s = run.timing.ticks as f64 * run.timing.period_ns as f64 * 1e-9;
    Ok(RunReport {
        schema_version: SCHEMA_VERSION,
        scenario: l.scenario.name.clone(),
        scenario_source: l.source.clone(),
        mode,
        result: result_of(&eval.failures, &eval.checks),
        failures: eval.failures,
        divergence: run.divergence.clone(),
        checks: eval.checks,
        faults,
        duration_s: sim_s,
        ticks: run.timing.ticks,
        wall_s: run.wall_s,
        realtime_factor: if run.wall_s > 0.0 {
            sim_s / run.wall_s
        } else {
            0.0
        },
        trace_blake3: run.trace.trace_blake3.clone(),
        monitors_off: run.monitors_off,
        setpoints: eval.setpoints,
        interlock,
        monitors: run.monitors,
        counters: Counters {
            late_commands: run.late_commands,
            ..Counters::default()
        },
        timing: serde_json::to_value(run.timing).unwrap_or_default(),
        machine: serde_json::to_value(crate::machine::machine_description()).unwrap_or_default(),
        seed: l.scenario.seed,
        revision: REVISION,
        files: Vec::new(),
    })
}

fn write(path: &Path, text: &str) -> Result<(), CliError> {
    std::fs::write(path, text).map_err(|e| CliError::infra(format!("{}: {e}", path.display())))
}

/// Writes the resolved scenario, the parameter sets, the plots and report.json.
pub fn write_run_dir(
    dir: &Path,
    l: &Loaded,
    _timing: &RunTiming,
    report: &RunReport,
    run: &SimRun,
) -> Result<(), CliError> {
    write(&dir.join("scenario.toml"), &l.scenario.to_toml())?;
    write(&dir.join("params.plant.toml"), &l.plant.to_toml())?;
    write(&dir.join("params.controller.toml"), &l.controller.to_toml())?;
    let mut files = vec![
        "report.json".to_string(),
        "scenario.toml".into(),
        "params.plant.toml".into(),
        "params.controller.toml".into(),
        "trace.csv".into(),
        "trace.columns.json".into(),
    ];
    if run.trace.records_rows > 0 {
        files.push("records.bin".into());
    }
    files.extend(crate::outputs::plots::write_run_figures(
        dir,
        &run.trace.data,
        &l.scenario.name,
    )?);
    let mut value = serde_json::to_value(report).map_err(|e| CliError::infra(e.to_string()))?;
    value["files"] = serde_json::to_value(files).unwrap_or_default();
    let text = serde_json::to_string_pretty(&value).map_err(|e| CliError::infra(e.to_string()))?;
    write(&dir.join("report.json"), &text)
}

/// Prints the summary (or the JSON report) and returns the exit code.
pub fn finish(dir: &Path, report: &RunReport, json: bool) -> CliResult {
    if json {
        let text = std::fs::read_to_string(dir.join("report.json"))
            .map_err(|e| CliError::infra(format!("{}: {e}", dir.display())))?;
        println!("{text}");
    } else {
        print_summary(dir, report);
    }
    Ok(exit_code(report.result))
}

/// The exit code of a run's result: 1 for `fail`, 0 for `pass` and `ran`.
pub fn exit_code(result: &str) -> i32 {
    if result == RESULT_FAIL {
        EXIT_FAILED
    } else {
        EXIT_OK
    }
}

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or("-".to_string(), |x| fixed(x, prec))
}

fn opt_tick(v: Option<u64>) -> String {
    v.map_or("-".to_string(), |k| k.to_string())
}

/// The checks as a table: name, where, measured, bound, result.
fn print_checks(checks: &[Check]) {
    let rows: Vec<[String; 5]> = checks
        .iter()
        .map(|c| {
            let unit = match (&c.measured, c.unit) {
                (
                    crate::outputs::report::Measured::Number(_)
                    | crate::outputs::report::Measured::Count(_),
                    Some(u),
                ) => format!(" {u}"),
                _ => String::new(),
            };
            [
                c.name.to_string(),
                c.at.clone().unwrap_or_else(|| "run".into()),
                format!("{}{unit}", c.measured.text()),
                c.condition(),
                c.result().to_uppercase(),
            ]
        })
        .collect();
    let head = ["check", "where", "measured", "bound", "result"];
    let mut w = head.map(str::len);
    for r in &rows {
        for (i, c) in r.iter().enumerate() {
            w[i] = w[i].max(c.chars().count());
        }
    }
    let line = |r: &[&str; 5]| {
        println!(
            "    {:<w0$}  {:<w1$}  {:<w2$}  {:<w3$}  {}",
            r[0],
            r[1],
            r[2],
            r[3],
            r[4],
            w0 = w[0],
            w1 = w[1],
            w2 = w[2],
            w3 = w[3]
        )
    };
    line(&head);
    for r in &rows {
        line(&[&r[0], &r[1], &r[2], &r[3], &r[4]]);
    }
}

fn print_summary(dir: &Path, r: &RunReport) {
    println!(
        "{} ({}): {} s simulated in {:.2} s wall, {:.1}x real time, {} ticks",
        r.scenario, r.mode, r.duration_s, r.wall_s, r.realtime_factor, r.ticks
    );
    if r.monitors_off {
        println!("  monitors off: no layer could trip (the fault's undetected physics)");
    }
    println!(
        "  {:<6} {:>7} {:>9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>9}",
        "kind", "t_s", "target", "final", "ss_err", "rise_s", "settle_s", "oversh%", "surf_err"
    );
    for s in &r.setpoints {
        let m = &s.step;
        println!(
            "  {:<6} {:>7.3} {:>9.3} {:>9} {:>8} {:>8} {:>9} {:>9} {:>9}",
            s.kind,
            m.t_s,
            m.target_deg,
            opt(m.final_deg, 3),
            opt(m.steady_state_error_deg, 4),
            opt(m.rise_time_s, 3),
            opt(m.settling_time_s, 3),
            opt(m.overshoot_pct, 2),
            opt(m.surface_error_deg, 3),
        );
    }
    if let Some(dv) = &r.divergence {
        println!(
            "  PLANT DIVERGED at tick {} ({} s): {} turned non-finite; physics stopped, safe state commanded, every metric null",
            dv.tick,
            fixed(dv.t_s, 4),
            dv.signal
        );
    }
    let il = &r.interlock;
    if il.tripped {
        let attribution = il
            .events
            .iter()
            .find(|e| e.first)
            .map_or("unexplained", |e| e.attribution.as_str());
        println!(
            "  interlock: TRIPPED ({} by the {} layer, fault tick {}, trip tick {}, attributed to {attribution}; {})",
            il.reason.as_deref().unwrap_or("unknown"),
            il.layer.as_deref().unwrap_or("unknown"),
            opt_tick(il.fault_tick),
            opt_tick(il.trip_tick),
            crate::outputs::count(il.events.len(), "detection")
        );
    } else {
        println!("  interlock: not tripped");
    }
    if r.faults.is_empty() {
        println!("  faults: none injected");
    } else {
        println!(
            "  faults: {}",
            crate::outputs::count(r.faults.len(), "injected fault")
        );
        for f in &r.faults {
            let took = match f.effective_tick {
                Some(k) => format!("took effect at tick {k}"),
                None => "never took effect".to_string(),
            };
            let after = f.max_error_after_deg.map_or(String::new(), |e| {
                format!(", max error after {} deg", fixed(e, 3))
            });
            println!(
                "    {} ({}) at {} s (tick {}), magnitude {}: {took}{after}",
                f.kind, f.class, f.t_s, f.scheduled_tick, f.magnitude
            );
        }
    }
    let c = &r.counters;
    println!(
        "  counters: late commands {}, controller skips {}, stalls {} ({} ns), overruns {}, dropped records {}",
        c.late_commands, c.controller_skips, c.stalls, c.stall_ns_total, c.overruns, c.dropped_records
    );
    println!("  trace blake3 {}", r.trace_blake3);
    if r.checks.is_empty() {
        if r.divergence.is_some() {
            println!("  checks: none evaluated (the plant diverged)");
        } else {
            println!("  checks: none evaluated");
        }
    } else {
        println!("  checks:");
        print_checks(&r.checks);
    }
    match r.result {
        RESULT_PASS => println!(
            "  result: pass ({} evaluated, every one met)",
            crate::outputs::count(r.checks.len(), "check")
        ),
        RESULT_RAN => println!(
            "  result: ran (no bound declared: nothing was checked beyond the default rule that a trip fails the run)"
        ),
        _ => {
            println!("  result: FAIL");
            for f in &r.failures {
                println!("    - {f}");
            }
        }
    }
    println!("  files: {}", dir.display());
}
