//! Running a campaign's entries: in process on N workers (the default), or each as `eha run` (lockstep on
//! N workers; real time one at a time), and the row each entry gives.

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use serde::Serialize;
use serde_json::Value;

use super::results::RowAppender;
use super::spec::{Entry, Mode};
use crate::error::CliError;
use crate::outputs::progress::{Progress, Shown, Tally, Task};
use crate::outputs::trace::{read_trace_csv, TraceData};
use crate::studies::detectability::detectability;
use crate::studies::evaluate::controlled_deg;
use crate::studies::scenarios::Loaded;
use crate::studies::sim::{resolve_timing, run_in_process, SimOptions};
use crate::studies::sim_cmd::{build_report, write_run_dir};

/// The outcomes of an entry: what happened (documented in `supervisor/campaigns/README.md`).
pub const OUTCOMES: [&str; 7] = [
    "detected",
    "tolerated",
    "missed",
    "false_trip",
    "nominal",
    "failed",
    "error",
];

/// One row of the results: one entry.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    pub entry_id: usize,
    /// The fault kind, or `none`.
    pub fault: String,
    pub magnitude: Option<f64>,
    pub t_inject_s: Option<f64>,
    pub duration_s: Option<f64>,
    /// Swept / drawn values, in the campaign's order.
    #[serde(serialize_with = "params_as_map")]
    pub params: Vec<(String, f64)>,
    pub seed: u64,
    /// What happened: one of [`OUTCOMES`].
    pub outcome: String,
    /// The outcomes the entry expects, `|`-separated (its fault group's `expect`; `nominal` without a
    /// fault).
    pub expected_outcomes: String,
    /// Whether the entry's own expectation held: `met` (the outcome is one it expects), `not_met`, or
    /// `unknown` (an `error` entry: it did not run).
    pub expectation: String,
    /// The first detection (null when nothing tripped).
    pub layer: Option<String>,
    pub reason: Option<String>,
    pub fault_tick: Option<u64>,
    pub trip_tick: Option<u64>,
    pub detection_latency_ticks: Option<u64>,
    /// The same latency in ms (ticks x the entry's period).
    pub detection_latency_ms: Option<f64>,
    pub attribution: Option<String>,
    /// Every interlock event of the run.
    pub trips: usize,
    /// Max |controlled - set point| from the injection to the end, deg (null without a fault).
    pub max_error_after_fault_deg: Option<f64>,
    /// With every monitor off (in process): max |surface angle - the surface angle of the same scenario
    /// without its fault| from the injection to the end, deg (null without a fault, or when the plant
    /// diverged with monitors off). See [`crate::studies::detectability`].
    pub surface_error_monitors_off_deg: Option<f64>,
    /// The fault is detectable: with every monitor off it drives the surface error above the tolerated
    /// bound (or the plant diverges) within the run. Null without a fault, or when the entry did not run.
    pub detectable: Option<bool>,
    /// Max |error| over every set-point segment's last 50 ms, deg.
    pub max_hold_error_deg: Option<f64>,
    /// Max of both chamber pressures over the run, bar (absolute).
    pub max_chamber_pressure_bar: Option<f64>,
    pub final_surface_angle_deg: Option<f64>,
    pub trace_blake3: String,
    /// The controller's peak residuals (in-process entries; empty otherwise): max |compensated position
    /// disagreement|, deg, and max |filtered hydraulic flow residual|, m3/s.
    pub peak_disagreement_deg: Option<f64>,
    pub peak_flow_residual_m3_s: Option<f64>,
    /// The entry's run directory, relative to the campaign's (empty when not kept).
    pub run_dir: String,
    /// What went wrong for an `error` outcome.
    pub error: String,
    /// Wall-clock time of the entry, s (not part of the comparisons: it is the one wall-clock field).
    pub wall_s: f64,
}

impl Row {
    /// A failure in the campaign's progress: the entry's expectation is `not_met`, or it could not run.
    pub fn is_failure(&self) -> bool {
        self.expectation == "not_met" || self.outcome == "error"
    }
}

impl Row {
    /// A row of entry `id` with this fault, outcome and expectation, every other field empty (no fault
    /// details, no parameters, seed 0, nothing measured).
    fn empty(id: usize, fault: String, outcome: &str, expectation: &str) -> Row {
        Row {
            entry_id: id,
            fault,
            magnitude: None,
            t_inject_s: None,
            duration_s: None,
            params: Vec::new(),
            seed: 0,
            outcome: outcome.into(),
            expected_outcomes: String::new(),
            expectation: expectation.into(),
            layer: None,
            reason: None,
            fault_tick: None,
            trip_tick: None,
            detection_latency_ticks: None,
            detection_latency_ms: None,
            attribution: None,
            trips: 0,
            max_error_after_fault_deg: None,
            surface_error_monitors_off_deg: None,
            detectable: None,
            max_hold_error_deg: None,
            max_chamber_pressure_bar: None,
            final_surface_angle_deg: None,
            trace_blake3: String::new(),
            peak_disagreement_deg: None,
            peak_flow_residual_m3_s: None,
            run_dir: String::new(),
            error: String::new(),
            wall_s: 0.0,
        }
    }

    /// [`Row::empty`] with seed 1 and the default expectation `detected|tolerated`: for tests.
    #[cfg(test)]
    pub fn for_tests(id: usize, fault: &str, outcome: &str, expectation: &str) -> Row {
        Row {
            seed: 1,
            expected_outcomes: "detected|tolerated".into(),
            ..Row::empty(id, fault.into(), outcome, expectation)
        }
    }
}

fn params_as_map<S: serde::Serializer>(p: &[(String, f64)], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(p.len()))?;
    for (k, v) in p {
        m.serialize_entry(k, v)?;
    }
    m.end()
}

/// How to run the entries.
pub struct RunPlan<'a> {
    pub mode: Mode,
    pub jobs: usize,
    pub tolerated_error_max_deg: f64,
    /// The campaign's output directory (entry run directories go to `entries/` in it).
    pub out_dir: &'a Path,
    /// In process: also write each entry's run directory.
    pub keep_runs: bool,
    /// Progress on stderr (entries done, failures so far).
    pub progress: Shown,
    /// Where each finished row is appended as it finishes (the directory's journal, which a resumed run
    /// reads back: [`super::resume`]).
    pub journal: Option<&'a Mutex<RowAppender>>,
}

/// How `entries` run under `plan`: the workers, and where an in-process entry records its trace.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Workers {
    /// Worker threads: `--jobs`, at most one per entry; 1 for real-time entries.
    pub jobs: usize,
    /// In-process entries record on a thread of their own while the workers leave CPUs free (one job on
    /// two CPUs: the recorder takes the second); once the workers take every CPU, a recorder thread per
    /// entry would only compete with them, and each entry records on its worker's thread.
    pub threaded_recorder: bool,
}

impl Workers {
    /// The workers for `n` entries on a machine of `cpus` CPUs.
    pub fn of(plan: &RunPlan<'_>, n: usize, cpus: usize) -> Workers {
        let jobs = if plan.mode == Mode::Realtime {
            1
        } else {
            plan.jobs.max(1).min(n.max(1))
        };
        Workers {
            jobs,
            threaded_recorder: jobs < cpus,
        }
    }

    /// The recorder, as [`super::throughput::Throughput`] names it.
    pub fn recorder_name(&self, mode: Mode) -> &'static str {
        match mode {
            Mode::InProcess if self.threaded_recorder => "threaded",
            Mode::InProcess => "inline",
            Mode::Lockstep | Mode::Realtime => "child",
        }
    }
}

/// The CPUs this process may run on.
pub fn cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs `entries` on `workers` and returns their rows sorted by id. Each worker takes the next entry from
/// a shared counter (one atomic add per entry) and runs it alone; the workers share nothing else until an
/// entry's row is done. An entry that cannot run gives an `error` row (nothing is lost); only a failure of
/// this process's own I/O ends the campaign.
pub fn run_entries(
    entries: &[&Entry],
    plan: &RunPlan<'_>,
    workers: Workers,
) -> Result<Vec<Row>, CliError> {
    let jobs = workers.jobs;
    let progress = Progress::start(
        plan.progress,
        Task::Campaign {
            entries: entries.len() as u64,
        },
    );
    let next = AtomicUsize::new(0);
    let rows: Mutex<Vec<Row>> = Mutex::new(Vec::with_capacity(entries.len()));
    let fatal: Mutex<Option<CliError>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(e) = entries.get(i) else { break };
                if fatal.lock().map(|f| f.is_some()).unwrap_or(true) {
                    break;
                }
                match run_entry(e, plan, workers.threaded_recorder).and_then(|row| {
                    if let Some(j) = plan.journal {
                        j.lock()
                            .map_err(|_| {
                                CliError::infra("campaign: the journal's lock is poisoned")
                            })?
                            .append(&row)?;
                    }
                    Ok(row)
                }) {
                    Ok(row) => {
                        let failures = u64::from(row.is_failure());
                        if let Ok(mut r) = rows.lock() {
                            r.push(row);
                        }
                        progress.add(
                            1,
                            Tally {
                                failures,
                                ..Tally::default()
                            },
                        );
                    }
                    Err(err) => {
                        if let Ok(mut f) = fatal.lock() {
                            f.get_or_insert(err);
                        }
                    }
                }
            });
        }
    });
    progress.finish();
    if let Some(e) = fatal.into_inner().ok().flatten() {
        return Err(e);
    }
    let mut rows = rows
        .into_inner()
        .map_err(|_| CliError::infra("campaign: a worker panicked"))?;
    rows.sort_by_key(|r| r.entry_id);
    Ok(rows)
}

/// The directory name of entry `id`'s run, relative to the campaign's directory.
pub fn entry_dir_name(id: usize) -> String {
    format!("entries/{id:06}")
}

fn run_entry(e: &Entry, plan: &RunPlan<'_>, threaded_recorder: bool) -> Result<Row, CliError> {
    let t0 = Instant::now();
    let mut row = match plan.mode {
        Mode::InProcess => run_in_process_entry(e, plan, threaded_recorder)?,
        Mode::Lockstep | Mode::Realtime => run_child_entry(e, plan)?,
    };
    row.wall_s = t0.elapsed().as_secs_f64();
    Ok(row)
}

fn run_in_process_entry(
    e: &Entry,
    plan: &RunPlan<'_>,
    threaded_recorder: bool,
) -> Result<Row, CliError> {
    let mut l = e.loaded.clone();
    let dir = if plan.keep_runs {
        let d = plan.out_dir.join(entry_dir_name(e.id));
        std::fs::create_dir_all(&d)
            .map_err(|err| CliError::infra(format!("{}: {err}", d.display())))?;
        Some(d)
    } else {
        None
    };
    let opts = SimOptions {
        decimate: 10,
        records: false,
        out_dir: dir.clone(),
        progress: Shown::Quiet,
        threaded_recorder,
        monitors_off: false,
    };
    let outcome = run_in_process(&mut l, &opts).and_then(|run| {
        let report = build_report(&l, &run, "in-process")?;
        if let Some(d) = &dir {
            write_run_dir(d, &l, &run.timing, &report, &run)?;
        }
        let value = serde_json::to_value(&report).map_err(|x| CliError::infra(x.to_string()))?;
        Ok((value, run.trace.data))
    });
    let run_dir = dir.map(|_| entry_dir_name(e.id)).unwrap_or_default();
    Ok(match outcome {
        Ok((report, data)) => {
            let mut r = row_of(e, &l, &report, &data, plan, run_dir);
            let own = data.column("elevator_angle_deg").filter(|_| r.trips == 0);
            judge_detectability(&mut r, e, plan, own);
            r
        }
        Err(err) => error_row(e, run_dir, &err.to_string()),
    })
}

/// Sets `r`'s detectability (a fault entry that ran): with every monitor off, in process, whatever mode
/// the entry ran in ([`crate::studies::detectability`]). `own`: the entry's surface angles when its run
/// (in process) tripped nothing, so it was the monitors-off run.
fn judge_detectability(r: &mut Row, e: &Entry, plan: &RunPlan<'_>, own: Option<&[f64]>) {
    let Some(f) = e.fault.as_ref() else { return };
    if r.outcome == "error" {
        return;
    }
    let mut l = e.loaded.clone();
    let judged = resolve_timing(&mut l).and_then(|t| {
        let inject = rt_core::contract::scenario::tick_of(f.t_s, t.period_ns);
        detectability(&e.loaded, inject, own, plan.tolerated_error_max_deg)
    });
    match judged {
        Ok(d) => {
            r.surface_error_monitors_off_deg = d.surface_error_deg;
            r.detectable = Some(d.detectable);
        }
        Err(err) => {
            r.error = format!("detectability (monitors off): {err}").replace(['\n', '\r'], " ");
        }
    }
}

fn run_child_entry(e: &Entry, plan: &RunPlan<'_>) -> Result<Row, CliError> {
    let name = entry_dir_name(e.id);
    let dir = plan.out_dir.join(&name);
    let scenario_file = plan.out_dir.join(format!("{name}.toml"));
    if let Some(p) = scenario_file.parent() {
        std::fs::create_dir_all(p)
            .map_err(|err| CliError::infra(format!("{}: {err}", p.display())))?;
    }
    std::fs::write(&scenario_file, e.loaded.scenario.to_toml())
        .map_err(|err| CliError::infra(format!("{}: {err}", scenario_file.display())))?;
    let exe = std::env::current_exe()
        .map_err(|err| CliError::infra(format!("cannot find this executable: {err}")))?;
    let mut cmd = Command::new(exe);
    cmd.arg("run")
        .arg(&scenario_file)
        .arg("--mode")
        .arg(plan.mode.name())
        .arg("--out")
        .arg(&dir)
        .arg("--json")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let hangs = supervisor_hangs(&e.loaded.scenario, plan.mode);
    let out = if hangs.is_empty() {
        cmd.output()
    } else {
        run_with_hangs(&mut cmd, &dir, &hangs)
    }
    .map_err(|err| CliError::infra(format!("cannot start eha run: {err}")))?;
    let code = out.status.code();
    if !matches!(code, Some(0) | Some(1)) {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let last = stderr.lines().last().unwrap_or("").trim().to_string();
        return Ok(error_row(
            e,
            name,
            &format!(
                "eha run {}: {last}",
                code.map_or("was killed by a signal".to_string(), |c| format!(
                    "exited {c}"
                ))
            ),
        ));
    }
    let report = std::fs::read_to_string(dir.join("report.json"))
        .map_err(|err| err.to_string())
        .and_then(|t| serde_json::from_str::<Value>(&t).map_err(|err| err.to_string()));
    let data = read_trace_csv(&dir.join("trace.csv")).map_err(|err| err.to_string());
    Ok(match (report, data) {
        (Ok(r), Ok(d)) => {
            let mut row = row_of(e, &e.loaded, &r, &d, plan, name);
            judge_detectability(&mut row, e, plan, None);
            row
        }
        (Err(err), _) | (_, Err(err)) => error_row(e, name, &format!("run directory: {err}")),
    })
}

/// A real-time entry's supervisor hangs (start s, duration s): this runner is their harness.
fn supervisor_hangs(s: &rt_core::contract::scenario::Scenario, mode: Mode) -> Vec<(f64, f64)> {
    use rt_core::contract::process_faults::ProcessFaultKind;
    if mode != Mode::Realtime {
        return Vec::new();
    }
    let mut v: Vec<(f64, f64)> = s
        .faults
        .iter()
        .filter(|f| ProcessFaultKind::from_name(&f.kind) == Some(ProcessFaultKind::SupervisorHang))
        .map(|f| (f.t_s, f.duration_s.unwrap_or(0.0)))
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v
}

/// `eha run` with the harness of its supervisor hangs: started, its `pids.json` awaited, its supervisor
/// stopped at each hang's tick and resumed after the duration, then waited for. A hang that cannot be
/// delivered leaves the run to end as it does (its report says what the supervisor found).
fn run_with_hangs(
    cmd: &mut Command,
    dir: &Path,
    hangs: &[(f64, f64)],
) -> std::io::Result<std::process::Output> {
    use rt_core::process::hang_harness::{await_pids, hang, HARNESS_ENV};
    let mut child = cmd.env(HARNESS_ENV, "1").spawn()?;
    let pids = await_pids(dir, std::time::Duration::from_secs(60), || {
        matches!(child.try_wait(), Ok(None))
    });
    if let Ok(p) = pids {
        for &(t_s, d_s) in hangs {
            let tick = rt_core::contract::scenario::tick_of(t_s, p.period_ns);
            let ns = (d_s * 1e9).round() as u64;
            if hang(p.supervisor, &p, tick, ns).is_err() {
                break;
            }
        }
    }
    child.wait_with_output()
}

fn base_row(e: &Entry, run_dir: String) -> Row {
    Row {
        magnitude: e.fault.as_ref().map(|f| f.magnitude),
        t_inject_s: e.fault.as_ref().map(|f| f.t_s),
        duration_s: e.fault.as_ref().and_then(|f| f.duration_s),
        params: e.params.clone(),
        seed: e.seed,
        expected_outcomes: e.expect.join("|"),
        run_dir,
        ..Row::empty(
            e.id,
            e.fault
                .as_ref()
                .map_or("none".to_string(), |f| f.kind.clone()),
            "error",
            "unknown",
        )
    }
}

fn error_row(e: &Entry, run_dir: String, msg: &str) -> Row {
    let mut r = base_row(e, run_dir);
    r.error = msg.replace(['\n', '\r'], " ");
    r
}

fn max_of(v: impl Iterator<Item = f64>) -> Option<f64> {
    v.filter(|x| x.is_finite())
        .fold(None, |a, x| Some(a.map_or(x, |a: f64| a.max(x))))
}

/// The row of a finished run, from its report (as JSON: the same keys every mode writes) and its trace.
fn row_of(
    e: &Entry,
    l: &Loaded,
    report: &Value,
    data: &TraceData,
    plan: &RunPlan<'_>,
    run_dir: String,
) -> Row {
    let mut r = base_row(e, run_dir);
    // The run's own verdict on its scenario's [expect]: only an entry without a fault uses it (`failed`
    // when it is `fail`; `pass`, `ran` - nothing was checked - or any value this version does not know
    // count as nothing failed). A fault entry is judged by the campaign's outcome alone.
    let run_result = report["result"].as_str().unwrap_or("ran");
    r.trace_blake3 = report["trace_blake3"].as_str().unwrap_or("").to_string();
    r.peak_disagreement_deg = report["monitors"]["peak_disagreement_deg"].as_f64();
    r.peak_flow_residual_m3_s = report["monitors"]["peak_flow_residual_m3_s"].as_f64();
    let events = report["interlock"]["events"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    r.trips = events.len();
    let first = events
        .iter()
        .find(|ev| ev["first"].as_bool() == Some(true))
        .or_else(|| events.first());
    if let Some(ev) = first {
        r.layer = ev["layer"].as_str().map(str::to_string);
        r.reason = ev["reason"].as_str().map(str::to_string);
        r.fault_tick = ev["fault_tick"].as_u64();
        r.trip_tick = ev["trip_tick"].as_u64();
        r.detection_latency_ticks = ev["detection_latency_ticks"].as_u64();
        r.attribution = ev["attribution"].as_str().map(str::to_string);
    }
    r.max_hold_error_deg = report["setpoints"]
        .as_array()
        .and_then(|s| max_of(s.iter().filter_map(|sp| sp["hold_error_max_deg"].as_f64())));
    let t = data.column("t_s").unwrap_or(&[]);
    if let (Some(f), Some(sp), Ok(c)) = (
        e.fault.as_ref(),
        data.column("setpoint_deg"),
        controlled_deg(data, &l.scenario, &l.plant),
    ) {
        r.max_error_after_fault_deg = max_of(
            t.iter()
                .zip(sp.iter().zip(&c))
                .filter(|(ts, _)| **ts >= f.t_s - 1e-9)
                .map(|(_, (a, b))| (b - a).abs()),
        );
    }
    if let (Some(p1), Some(p2)) = (data.column("p1_pa"), data.column("p2_pa")) {
        r.max_chamber_pressure_bar = max_of(p1.iter().chain(p2).copied()).map(|p| p * 1e-5);
    }
    r.final_surface_angle_deg = data
        .column("elevator_angle_deg")
        .and_then(|c| c.last().copied());
    let period_ns = report["timing"]["period_ns"]
        .as_u64()
        .filter(|p| *p > 0)
        .or_else(|| resolve_timing(&mut l.clone()).ok().map(|t| t.period_ns))
        .unwrap_or(100_000);
    r.detection_latency_ms = r
        .detection_latency_ticks
        .map(|t| (t as f64 * period_ns as f64) / 1e6);
    let inject_tick = e
        .fault
        .as_ref()
        .map(|f| rt_core::contract::scenario::tick_of(f.t_s, period_ns));
    r.outcome = classify(
        inject_tick,
        r.trip_tick,
        r.max_error_after_fault_deg,
        run_result,
        plan.tolerated_error_max_deg,
    )
    .to_string();
    // A plant that diverged gave no physics to judge: the entry did not run to a result.
    if let Some(d) = report["divergence"].as_object() {
        r.outcome = "error".to_string();
        r.error = format!(
            "plant diverged at tick {} ({})",
            d.get("tick").and_then(Value::as_u64).unwrap_or(0),
            d.get("signal").and_then(Value::as_str).unwrap_or("?")
        );
    }
    r.expectation = expectation(&r.outcome, &e.expect).to_string();
    r
}

/// Whether an entry's outcome is one it expects: `met`, `not_met`, or `unknown` for an `error` entry.
pub fn expectation(outcome: &str, expect: &[String]) -> &'static str {
    if outcome == "error" {
        "unknown"
    } else if expect.iter().any(|x| x == outcome) {
        "met"
    } else {
        "not_met"
    }
}

/// The outcome of a finished run (README: outcomes): `inject_tick` is the fault's (None: no fault),
/// `trip_tick` the first detection's, `run_result` the run's own verdict (report.json `result`).
pub fn classify(
    inject_tick: Option<u64>,
    trip_tick: Option<u64>,
    max_error_after_fault_deg: Option<f64>,
    run_result: &str,
    tolerated: f64,
) -> &'static str {
    match (inject_tick, trip_tick) {
        (Some(k), Some(t)) if t >= k => "detected",
        (_, Some(_)) => "false_trip",
        (Some(_), None) if max_error_after_fault_deg.is_some_and(|x| x <= tolerated) => "tolerated",
        (Some(_), None) => "missed",
        (None, None) if run_result == "fail" => "failed",
        (None, None) => "nominal",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::campaign::spec;

    fn exp(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn outcomes_are_what_happened() {
        let c = |inject, trip, err, result| classify(inject, trip, err, result, 0.5);
        assert_eq!(c(Some(1000), Some(1000), None, "fail"), "detected");
        assert_eq!(c(Some(1000), Some(999), None, "pass"), "false_trip");
        assert_eq!(c(None, Some(5), None, "pass"), "false_trip");
        // A fault entry is judged by the campaign alone: the run's own `fail` (say, the base's hold bound
        // of 0.05 deg) does not make a tolerated fault anything else.
        assert_eq!(c(Some(1000), None, Some(0.4), "fail"), "tolerated");
        assert_eq!(c(Some(1000), None, Some(0.6), "pass"), "missed");
        assert_eq!(c(Some(1000), None, None, "pass"), "missed");
        assert_eq!(c(None, None, None, "fail"), "failed");
        // `pass`, `ran` (nothing checked) and a value this version does not know: nothing failed.
        for r in ["pass", "ran", "checked-later"] {
            assert_eq!(c(None, None, None, r), "nominal", "{r}");
        }
    }

    #[test]
    fn workers_record_inline_once_they_take_every_cpu() {
        let plan = |mode, jobs| RunPlan {
            mode,
            jobs,
            tolerated_error_max_deg: 0.5,
            out_dir: Path::new("/nonexistent"),
            keep_runs: false,
            progress: Shown::Quiet,
            journal: None,
        };
        let w = |mode, jobs, n, cpus| Workers::of(&plan(mode, jobs), n, cpus);
        let threaded = |jobs| Workers {
            jobs,
            threaded_recorder: true,
        };
        let inline = |jobs| Workers {
            jobs,
            threaded_recorder: false,
        };
        assert_eq!(w(Mode::InProcess, 1, 38, 2), threaded(1));
        assert_eq!(w(Mode::InProcess, 2, 38, 2), inline(2));
        assert_eq!(w(Mode::InProcess, 4, 38, 2), inline(4));
        assert_eq!(w(Mode::InProcess, 2, 38, 4), threaded(2));
        // At most one worker per entry: one entry on two CPUs records threaded.
        assert_eq!(w(Mode::InProcess, 8, 1, 2), threaded(1));
        assert_eq!(w(Mode::Realtime, 8, 38, 2).jobs, 1);
        assert_eq!(
            w(Mode::InProcess, 2, 38, 2).recorder_name(Mode::InProcess),
            "inline"
        );
        assert_eq!(
            w(Mode::InProcess, 1, 38, 2).recorder_name(Mode::InProcess),
            "threaded"
        );
        assert_eq!(
            w(Mode::Lockstep, 2, 38, 2).recorder_name(Mode::Lockstep),
            "child"
        );
    }

    #[test]
    fn expectation_is_whether_the_outcome_is_expected() {
        let handled = exp(&spec::DEFAULT_FAULT_EXPECT);
        assert_eq!(expectation("detected", &handled), "met");
        assert_eq!(expectation("tolerated", &handled), "met");
        assert_eq!(expectation("missed", &handled), "not_met");
        assert_eq!(expectation("false_trip", &handled), "not_met");
        assert_eq!(expectation("tolerated", &exp(&["detected"])), "not_met");
        assert_eq!(expectation("missed", &exp(&["missed"])), "met");
        assert_eq!(expectation("nominal", &exp(&["nominal"])), "met");
        assert_eq!(expectation("failed", &exp(&["nominal"])), "not_met");
        assert_eq!(expectation("error", &handled), "unknown");
    }

    fn entry(faults: &str) -> spec::Entry {
        let text = format!("name = \"x\"\nbase = \"base-short.toml\"\n{faults}");
        let c = spec::from_text(&text, "c.toml", spec::BaseFrom::Builtin, None).unwrap();
        c.entries[0].clone()
    }

    fn row(e: &spec::Entry, report: Value) -> Row {
        let trace = TraceData::from_columns(
            vec!["t_s".into(), "setpoint_deg".into()],
            vec![vec![0.0, 0.2, 0.4], vec![8.0, 8.0, 8.0]],
        )
        .unwrap();
        let plan = RunPlan {
            mode: Mode::InProcess,
            jobs: 1,
            tolerated_error_max_deg: 0.5,
            out_dir: Path::new("/nonexistent"),
            keep_runs: false,
            progress: Shown::Quiet,
            journal: None,
        };
        row_of(e, &e.loaded, &report, &trace, &plan, String::new())
    }

    #[test]
    fn rows_read_the_report_gracefully() {
        // Without a fault the run's `result` decides nominal / failed; an unknown value or none is read
        // like `ran`.
        let e = entry("");
        for (result, outcome, expectation) in [
            (Some("pass"), "nominal", "met"),
            (Some("ran"), "nominal", "met"),
            (Some("something-new"), "nominal", "met"),
            (None, "nominal", "met"),
            (Some("fail"), "failed", "not_met"),
        ] {
            let mut report = serde_json::json!({"interlock": {"events": []}});
            if let Some(r) = result {
                report["result"] = r.into();
            }
            let r = row(&e, report);
            assert_eq!(
                (r.outcome.as_str(), r.expectation.as_str()),
                (outcome, expectation),
                "{result:?}"
            );
            assert_eq!(r.expected_outcomes, "nominal");
        }
        // A detection: its latency in ticks and in ms of the run's period.
        let e = entry(
            "[[faults]]\nkind = \"controller_kill\"\ntimes_s = [0.1]\nexpect = [\"detected\"]\n",
        );
        let ev = serde_json::json!({"first": true, "layer": "plant", "reason": "plant-watchdog",
            "fault_tick": 1001, "trip_tick": 1010, "detection_latency_ticks": 9});
        let r = row(
            &e,
            serde_json::json!({"result": "fail", "timing": {"period_ns": 100_000},
                "interlock": {"events": [ev.clone()]}}),
        );
        assert_eq!(
            (r.outcome.as_str(), r.expectation.as_str()),
            ("detected", "met")
        );
        assert_eq!(r.expected_outcomes, "detected");
        assert_eq!(r.detection_latency_ticks, Some(9));
        assert_eq!(r.detection_latency_ms, Some(0.9));
        let r = row(
            &e,
            serde_json::json!({"timing": {"period_ns": 50_000}, "interlock": {"events": [ev]}}),
        );
        assert_eq!(r.detection_latency_ms, Some(0.45));
        // No trip and no controlled variable in the trace: missed, not what it expects.
        let r = row(
            &e,
            serde_json::json!({"result": "pass", "interlock": {"events": []}}),
        );
        assert_eq!(
            (r.outcome.as_str(), r.expectation.as_str()),
            ("missed", "not_met")
        );
        assert_eq!(r.detection_latency_ms, None);
    }
}
