//! `eha soak`: the two-process system on a repeating mission profile for a long time, watched interval by
//! interval (docs/DESIGN.md sections 5 and 8).
//!
//! The run is `eha run`'s ([`super::run_cmd::run_with`]) on a generated scenario: the mission profile (or the
//! given scenario's set-point and flight profiles) tiled to fill `--duration`. Each `--interval` the soak
//! closes one interval per process: wake-up latency of the 1 kHz status samples (max, p99.9) as an
//! HdrHistogram interval log entry (`soak.hlog`, tags `plant` / `control`), the deltas of the processes'
//! counters (misses = overruns, late commands, skips, stalls, trips, loop allocations), and the loop thread's
//! kernel counters from /proc (minor and major page faults, voluntary and involuntary context switches), the
//! processes' RSS; one `soak.csv` row per process and interval. At the end (or at Ctrl-C: the run stops and
//! reports what ran) `report.json` gets a `soak` key and the soak plots are drawn. While it goes, the
//! supervisor's loop (never the real-time processes) reports its progress on stderr: run time of
//! `--duration`, intervals closed, misses and trips so far ([`crate::outputs::progress`]).
//!
//! What grows with time: `soak.csv` and `soak.hlog` (one line per interval), the decimated `trace.csv`
//! (its disk rate is reported) and `records.bin` only with `--keep-records`. The in-memory trace copy is
//! decimated to 10 Hz and bounded; the intervals kept for the report are one small struct per interval.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime};

use latency::export::interval_log::IntervalLogWriter;
use latency::LatencyHist;
use rt_core::contract::payloads::StatusV3;
use rt_core::contract::scenario::{FlightPoint, Segment};
use rt_core::units::parse_duration_ns;
use serde::Serialize;

use super::run_cmd::{run_with, LoopView, RunArgs, RunHooks};
use crate::error::{CliError, CliResult};
use crate::outputs::progress::{Progress, Shown, Tally, Task};
use crate::studies::scenarios::load_at;
use crate::tools::load::{Load, LoadKind};

/// Highest wake-up latency the interval histograms hold (larger values are clamped and counted).
const HIST_HIGHEST_NS: u64 = 1_000_000_000;
/// The in-memory trace copy keeps one row in this many ticks (10 Hz at 10 kHz): enough for the report's
/// tracking figures and plots, small for an hour.
const MEMORY_DECIMATE: u32 = 1000;
/// Length of one cycle of the built-in mission profile, s.
const MISSION_CYCLE_S: f64 = 40.0;
/// The processes' names, in the order of [`LoopView::latest`].
const WHO: [&str; 2] = ["plant", "control"];

/// Arguments of `eha soak`.
#[derive(Debug, clap::Args)]
pub struct SoakArgs {
    /// Scenario file or built-in name whose set-point and flight profiles are repeated (default: the built-in
    /// mission profile, set-point sweeps over 4 to 13.5 deg and flight-condition changes).
    pub scenario: Option<String>,
    /// How long to run (`20s`, `10min`, `1h`).
    #[arg(long, default_value = "1h", value_name = "DURATION")]
    pub duration: String,
    /// Interval of the interval log and of the per-interval figures.
    #[arg(long, default_value = "10s", value_name = "DURATION")]
    pub interval: String,
    /// Background load during the soak: none, builtin, stress-ng.
    #[arg(long, default_value = "none", value_name = "LOAD")]
    pub load: String,
    /// The interlock re-arms after a trip (`[interlock] rearm = true`) and the soak goes on counting.
    #[arg(long)]
    pub rearm: bool,
    /// trace.csv rate: `1kHz` (default), `100Hz`, `10kHz` (full rate) or `none`.
    #[arg(long, default_value = "1kHz", value_name = "RATE")]
    pub trace_rate: String,
    /// Keep the full-rate records (records.bin), so that `eha replay` works on the soak.
    #[arg(long)]
    pub keep_records: bool,
    /// Output directory (must not exist). Default: runs/<UTC time>-soak.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Where eha-plant and eha-control are (default: next to this executable).
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
    /// The CPU of both real-time processes (default: the last CPU).
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// The plant's SCHED_FIFO priority, 1 to 98; the controller runs one above it.
    #[arg(long, default_value_t = 80, value_name = "P",
          value_parser = clap::value_parser!(u8).range(1..=98))]
    pub priority: u8,
    /// Do not hold the PM QoS request /dev/cpu_dma_latency = 0 us (held by default, and by the scenario's
    /// `[realtime] pm_qos`; it costs power: idle CPUs poll instead of halting).
    #[arg(long)]
    pub no_pm_qos: bool,
    /// Print report.json instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// No progress on stderr (by default a bar on a terminal, else a line per 10 % of the duration or per
    /// minute; JSON lines under --json).
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub rate: crate::studies::rate::RateArg,
}

/// The loop thread's kernel counters and the process's RSS, read from /proc.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct ProcCounters {
    pub minflt: u64,
    pub majflt: u64,
    pub voluntary_ctxt: u64,
    pub nonvoluntary_ctxt: u64,
    pub rss_kib: u64,
    pub threads: u64,
}

/// Reads the counters of the loop thread of `pid`. The loop runs on the process's main thread (tid = pid:
/// both binaries run setup and loop on `main`), so that thread is read.
pub fn read_proc(pid: u32) -> Option<ProcCounters> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces): field 3 (state) first.
    let rest = &stat[stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let num = |i: usize| f.get(i).and_then(|s| s.parse::<u64>().ok());
    let status = std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/status")).ok()?;
    let pstatus = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    Some(ProcCounters {
        // stat field 10 minflt, 12 majflt (1-based; index 0 here is field 3).
        minflt: num(7)?,
        majflt: num(9)?,
        voluntary_ctxt: status_field(&status, "voluntary_ctxt_switches")?,
        nonvoluntary_ctxt: status_field(&status, "nonvoluntary_ctxt_switches")?,
        rss_kib: status_field(&pstatus, "VmRSS")?,
        threads: status_field(&pstatus, "Threads")?,
    })
}

fn status_field(text: &str, key: &str) -> Option<u64> {
    text.lines()
        .find_map(|l| l.strip_prefix(key)?.strip_prefix(':'))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
}

/// One interval of one process.
#[derive(Debug, Clone, Serialize)]
pub struct IntervalRow {
    pub index: u64,
    pub process: &'static str,
    pub start_s: f64,
    pub length_s: f64,
    /// Ticks the process ran in the interval (its status tick advanced by this much).
    pub ticks: u64,
    pub samples: u64,
    pub wake_max_ns: u64,
    pub wake_p999_ns: u64,
    pub misses: u64,
    pub late_commands: u64,
    pub skips: u64,
    pub stalls: u64,
    pub trips: u64,
    pub loop_allocs: u64,
    pub minflt: Option<u64>,
    pub majflt: Option<u64>,
    pub voluntary_ctxt: Option<u64>,
    pub nonvoluntary_ctxt: Option<u64>,
    pub voluntary_ctxt_per_tick: Option<f64>,
    pub rss_kib: Option<u64>,
    pub records_dropped: u64,
}

const CSV_HEADER: &str = "index,process,start_s,length_s,ticks,samples,wake_max_ns,wake_p999_ns,misses,late_commands,skips,stalls,trips,loop_allocs,minflt,majflt,voluntary_ctxt,nonvoluntary_ctxt,voluntary_ctxt_per_tick,rss_kib,records_dropped";

impl IntervalRow {
    fn csv(&self) -> String {
        let o = |v: Option<u64>| v.map_or(String::new(), |v| v.to_string());
        format!(
            "{},{},{:.3},{:.3},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.index,
            self.process,
            self.start_s,
            self.length_s,
            self.ticks,
            self.samples,
            self.wake_max_ns,
            self.wake_p999_ns,
            self.misses,
            self.late_commands,
            self.skips,
            self.stalls,
            self.trips,
            self.loop_allocs,
            o(self.minflt),
            o(self.majflt),
            o(self.voluntary_ctxt),
            o(self.nonvoluntary_ctxt),
            self.voluntary_ctxt_per_tick
                .map_or(String::new(), |v| format!("{v:.4}")),
            o(self.rss_kib),
            self.records_dropped
        )
    }
}

/// Per process: what was seen at the start of the interval and the interval's histogram.
struct Track {
    hist: LatencyHist,
    heartbeat: u64,
    last: Option<StatusV3>,
    at_start: StatusV3,
    proc_start: Option<ProcCounters>,
    trips: u64,
    trip_tick: u64,
}

/// The soak's interval bookkeeping, fed by the run's loop.
struct Intervals {
    interval: Duration,
    t0: Option<Instant>,
    start: Duration,
    index: u64,
    tracks: [Track; 2],
    pids: [u32; 2],
    supervisor_trips: usize,
    log: IntervalLogWriter<BufWriter<File>>,
    csv: BufWriter<File>,
    rows: Vec<IntervalRow>,
    supervisor_rss_kib: Vec<u64>,
    dropped: u64,
    rows_merged: u64,
    /// Misses and trips of the closed intervals, both processes.
    closed: Tally,
    error: Option<String>,
}

impl Intervals {
    fn on_loop(&mut self, v: &LoopView<'_>) {
        let now = Instant::now();
        let t0 = *self.t0.get_or_insert(now);
        if self.index == 0 && self.tracks[0].proc_start.is_none() {
            self.pids = v.pids;
            for (i, t) in self.tracks.iter_mut().enumerate() {
                t.proc_start = read_proc(v.pids[i]);
            }
        }
        self.dropped = v.dropped;
        self.rows_merged = v.rows;
        for (t, st) in self.tracks.iter_mut().zip(v.latest) {
            let Some(st) = st else { continue };
            if st.heartbeat == t.heartbeat {
                continue;
            }
            if t.last.is_none() {
                t.at_start = st;
            }
            t.heartbeat = st.heartbeat;
            if st.tick > 0 {
                t.hist.record(st.wake_latency_ns_last);
            }
            if st.trip_tick != 0 && st.trip_tick != t.trip_tick {
                t.trips += 1;
            }
            t.trip_tick = st.trip_tick;
            t.last = Some(st);
        }
        let sup_new = v.supervisor_trips.saturating_sub(self.supervisor_trips);
        self.supervisor_trips = v.supervisor_trips;
        // A supervisor-layer trip is counted on the plant's row (the interlock is one word for both).
        self.tracks[0].trips += sup_new as u64;
        if now.duration_since(t0) >= self.start + self.interval {
            self.close(now.duration_since(t0));
        }
    }

    /// Closes the interval that ends at `end` (from the start).
    fn close(&mut self, end: Duration) {
        let length = end.saturating_sub(self.start);
        let sup_rss = read_proc(std::process::id()).map_or(0, |c| c.rss_kib);
        self.supervisor_rss_kib.push(sup_rss);
        for (i, t) in self.tracks.iter_mut().enumerate() {
            let cur = t.last.unwrap_or(t.at_start);
            let a = &t.at_start;
            let proc_now = read_proc(self.pids[i]);
            let d = |f: fn(&ProcCounters) -> u64| match (t.proc_start, proc_now) {
                (Some(s), Some(n)) => Some(f(&n).saturating_sub(f(&s))),
                _ => None,
            };
            let ticks = cur.tick.saturating_sub(a.tick);
            let misses = cur.overruns.saturating_sub(a.overruns);
            t.hist.add_missed(misses);
            let s = t.hist.summary();
            let vol = d(|c| c.voluntary_ctxt);
            let row = IntervalRow {
                index: self.index,
                process: WHO[i],
                start_s: self.start.as_secs_f64(),
                length_s: length.as_secs_f64(),
                ticks,
                samples: s.count,
                wake_max_ns: s.max_ns,
                wake_p999_ns: s.p999_ns,
                misses,
                late_commands: cur.late_commands.saturating_sub(a.late_commands),
                skips: cur.skips.saturating_sub(a.skips),
                stalls: cur.stalls.saturating_sub(a.stalls),
                trips: t.trips,
                loop_allocs: cur.loop_allocs.saturating_sub(a.loop_allocs),
                minflt: d(|c| c.minflt),
                majflt: d(|c| c.majflt),
                voluntary_ctxt: vol,
                nonvoluntary_ctxt: d(|c| c.nonvoluntary_ctxt),
                voluntary_ctxt_per_tick: vol.filter(|_| ticks > 0).map(|v| v as f64 / ticks as f64),
                rss_kib: proc_now.map(|c| c.rss_kib),
                records_dropped: cur.records_dropped.saturating_sub(a.records_dropped),
            };
            let r = self
                .log
                .write_interval(WHO[i], self.start, length, &t.hist)
                .and_then(|_| writeln!(self.csv, "{}", row.csv()));
            if let Err(e) = r {
                self.error.get_or_insert(e.to_string());
            }
            self.closed.misses += row.misses;
            self.closed.trips += row.trips;
            self.rows.push(row);
            t.hist.reset();
            t.at_start = cur;
            t.trips = 0;
            if proc_now.is_some() {
                t.proc_start = proc_now;
            }
        }
        let _ = self.log.flush();
        let _ = self.csv.flush();
        self.index += 1;
        self.start = end;
    }

    /// The progress figures so far: intervals closed, misses and trips including the open interval's.
    fn so_far(&self) -> Tally {
        let mut t = Tally {
            intervals: self.index,
            ..self.closed
        };
        for track in &self.tracks {
            let cur = track.last.unwrap_or(track.at_start);
            t.misses += cur.overruns.saturating_sub(track.at_start.overruns);
            t.trips += track.trips;
        }
        t
    }

    /// How long the run has gone, from the first loop pass.
    fn run_time(&self) -> Duration {
        self.t0.map_or(Duration::ZERO, |t0| t0.elapsed())
    }
}

fn duration_arg(
    flag: &str,
    text: &str,
    min_ns: u64,
    max_ns: u64,
    valid: &str,
) -> Result<u64, CliError> {
    let v =
        parse_duration_ns(text).map_err(|e| CliError::invalid(format!("{flag} {text}: {e}")))?;
    if !(min_ns..=max_ns).contains(&v) {
        return Err(CliError::invalid(format!(
            "{flag} {text}: out of range (valid {valid})"
        )));
    }
    Ok(v)
}

/// The built-in mission cycle (t from the cycle's start): set-point steps and ramps over 4..13.5 deg.
fn mission_segments(t0: f64) -> Vec<Segment> {
    let ramp = |t: f64, d: f64, x: f64| Segment::Ramp {
        t_s: t0 + t,
        duration_s: d,
        target_deg: x,
    };
    let step = |t: f64, x: f64| Segment::Step {
        t_s: t0 + t,
        target_deg: x,
    };
    vec![
        step(1.0, 8.0),
        ramp(5.0, 4.0, 13.5),
        step(12.0, 6.0),
        ramp(17.0, 3.0, 11.0),
        step(24.0, 13.5),
        ramp(29.0, 6.0, 4.0),
    ]
}

/// The built-in mission's flight condition over one cycle (linear in between).
fn mission_flight(t0: f64) -> Vec<FlightPoint> {
    let p = |t: f64, a: f64, v: f64| FlightPoint {
        t_s: t0 + t,
        altitude_m: a,
        airspeed_kmh: v,
    };
    vec![
        p(0.0, 5000.0, 500.0),
        p(10.0, 4000.0, 450.0),
        p(25.0, 6000.0, 550.0),
    ]
}

/// The soak scenario: `base`'s set-point and flight profiles (or the mission's) tiled to `duration_s`.
fn soak_scenario(
    arg: Option<&str>,
    duration_s: f64,
    rearm: bool,
    rate_ns: Option<u64>,
) -> Result<crate::studies::scenarios::Loaded, CliError> {
    let mut l = load_at(arg, rate_ns)?;
    let s = &mut l.scenario;
    let (cycle, segs, flight): (f64, Vec<Segment>, Vec<FlightPoint>) = if arg.is_none() {
        s.setpoint.initial_deg = 4.0;
        s.expect = Default::default();
        s.faults.clear();
        (MISSION_CYCLE_S, mission_segments(0.0), mission_flight(0.0))
    } else {
        (
            s.duration_s,
            s.setpoint.segments.clone(),
            s.flight.profile.clone(),
        )
    };
    let shift = |g: &Segment, dt: f64| {
        let mut g = g.clone();
        match &mut g {
            Segment::Step { t_s, .. }
            | Segment::Ramp { t_s, .. }
            | Segment::Sine { t_s, .. }
            | Segment::Chirp { t_s, .. } => *t_s += dt,
        }
        g
    };
    let mut out_segs = Vec::new();
    let mut out_flight = Vec::new();
    let mut c = 0.0;
    while c * cycle < duration_s {
        let t0 = c * cycle;
        // Each cycle starts from the initial set point again (a step back, except in the first cycle).
        if c > 0.0 {
            out_segs.push(Segment::Step {
                t_s: t0,
                target_deg: s.setpoint.initial_deg,
            });
        }
        for g in &segs {
            let g = shift(g, t0);
            let end = match &g {
                Segment::Step { t_s, .. } => *t_s,
                Segment::Ramp {
                    t_s, duration_s, ..
                }
                | Segment::Sine {
                    t_s, duration_s, ..
                }
                | Segment::Chirp {
                    t_s, duration_s, ..
                } => t_s + duration_s,
            };
            if end <= duration_s {
                out_segs.push(g);
            }
        }
        for p in &flight {
            let t = t0 + p.t_s;
            if t < duration_s {
                out_flight.push(FlightPoint { t_s: t, ..*p });
            }
        }
        c += 1.0;
    }
    out_flight.dedup_by(|b, a| b.t_s <= a.t_s);
    s.setpoint.segments = out_segs;
    s.flight.profile = out_flight;
    s.duration_s = duration_s;
    s.name = "soak".into();
    if rearm {
        s.interlock.rearm = true;
    }
    Ok(l)
}

/// `eha soak`.
pub fn soak(args: &SoakArgs) -> CliResult {
    let duration_ns = duration_arg(
        "--duration",
        &args.duration,
        1_000_000_000,
        86_400_000_000_000,
        "1s to 24h",
    )?;
    let interval_ns = duration_arg(
        "--interval",
        &args.interval,
        100_000_000,
        duration_ns,
        "100ms to --duration",
    )?;
    let load_kind = LoadKind::parse(&args.load)?;
    Load::check(load_kind)?;
    let decimate: Option<u32> = match args.trace_rate.as_str() {
        "none" => None,
        "100Hz" => Some(100),
        "1kHz" => Some(10),
        "10kHz" => Some(1),
        r => {
            return Err(CliError::invalid(format!(
                "--trace-rate {r}: not a rate (valid 100Hz, 1kHz, 10kHz, none)"
            )))
        }
    };
    let l = soak_scenario(
        args.scenario.as_deref(),
        duration_ns as f64 * 1e-9,
        args.rearm,
        args.rate.period_ns()?,
    )?;
    let run_args = RunArgs {
        scenario: None,
        mode: "realtime".into(),
        out: args.out.clone(),
        bin_dir: args.bin_dir.clone(),
        decimate: decimate.unwrap_or(10),
        cpu: args.cpu,
        priority: args.priority,
        lockstep_timeout: "10s".into(),
        withhold_commands: Vec::new(),
        no_pm_qos: args.no_pm_qos,
        json: false,
        rate: crate::studies::rate::RateArg::default(),
        junit: crate::outputs::junit::JunitArg::default(),
    };
    // The interval files go where the run puts its directory; they are opened at the first loop pass.
    let mut state: Option<Intervals> = None;
    let mut open_err: Option<String> = None;
    let dir_cell: std::cell::RefCell<Option<PathBuf>> = std::cell::RefCell::new(None);
    let interval = Duration::from_nanos(interval_ns);
    let load = Load::start(
        load_kind,
        crate::tools::bench::online_cpus().len(),
        duration_ns / 1_000_000_000 + 60,
    )?;
    let wall0 = Instant::now();
    let progress = Progress::start(
        Shown::of(args.quiet, args.json),
        Task::Soak {
            duration_ms: duration_ns / 1_000_000,
        },
    );
    let mut on_loop = |v: &LoopView<'_>| {
        if state.is_none() && open_err.is_none() {
            match open_intervals(v.dir, interval) {
                Ok(s) => state = Some(s),
                Err(e) => open_err = Some(e),
            }
        }
        if let Some(s) = state.as_mut() {
            s.on_loop(v);
            let ms = u64::try_from(s.run_time().as_millis()).unwrap_or(u64::MAX);
            progress.set(ms.min(duration_ns / 1_000_000), s.so_far());
        }
    };
    let code = {
        let mut hooks = RunHooks {
            csv: Some(decimate.is_some()),
            records: Some(args.keep_records),
            memory_decimate: Some(MEMORY_DECIMATE),
            on_loop: Some(&mut on_loop),
            dir: None,
            quiet: true,
        };
        let r = run_with(&run_args, l, &mut hooks);
        *dir_cell.borrow_mut() = hooks.dir.take();
        r
    };
    let wall_s = wall0.elapsed().as_secs_f64();
    progress.finish();
    let load_desc = load.stop();
    let code = code?;
    let dir = dir_cell
        .borrow()
        .clone()
        .ok_or_else(|| CliError::infra("the soak's run directory is unknown"))?;
    if let Some(e) = open_err {
        return Err(CliError::infra(e));
    }
    let Some(mut st) = state else {
        return Err(CliError::infra("the soak ended before its processes ran"));
    };
    if st
        .t0
        .is_some_and(|t0| t0.elapsed() > st.start + Duration::from_millis(1))
    {
        let end = st.t0.map_or(Duration::ZERO, |t| t.elapsed());
        st.close(end);
    }
    if let Some(e) = &st.error {
        return Err(CliError::infra(format!("{}: {e}", dir.display())));
    }
    let soak = soak_json(
        &st,
        &dir,
        wall_s,
        duration_ns,
        interval_ns,
        decimate,
        args,
        &load_desc,
    );
    let report_path = dir.join("report.json");
    let text = std::fs::read_to_string(&report_path)
        .map_err(|e| CliError::infra(format!("{}: {e}", report_path.display())))?;
    let mut report: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| CliError::infra(format!("{}: {e}", report_path.display())))?;
    report["soak"] = soak;
    std::fs::write(
        &report_path,
        serde_json::to_string_pretty(&report).map_err(|e| CliError::infra(e.to_string()))?,
    )
    .map_err(|e| CliError::infra(format!("{}: {e}", report_path.display())))?;
    soak_plots(&st, &dir)?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        );
    } else {
        print_soak(&report["soak"]);
    }
    Ok(code)
}

fn open_intervals(dir: &std::path::Path, interval: Duration) -> Result<Intervals, String> {
    let open = |n: &str| {
        File::create(dir.join(n))
            .map(BufWriter::new)
            .map_err(|e| format!("{}: {e}", dir.join(n).display()))
    };
    let log =
        IntervalLogWriter::new(open("soak.hlog")?, SystemTime::now()).map_err(|e| e.to_string())?;
    let mut csv = open("soak.csv")?;
    writeln!(csv, "{CSV_HEADER}").map_err(|e| e.to_string())?;
    let track = || Track {
        hist: LatencyHist::new(HIST_HIGHEST_NS),
        heartbeat: 0,
        last: None,
        at_start: StatusV3::default(),
        proc_start: None,
        trips: 0,
        trip_tick: 0,
    };
    Ok(Intervals {
        interval,
        t0: None,
        start: Duration::ZERO,
        index: 0,
        tracks: [track(), track()],
        pids: [0, 0],
        supervisor_trips: 0,
        log,
        csv,
        rows: Vec::new(),
        supervisor_rss_kib: Vec::new(),
        dropped: 0,
        rows_merged: 0,
        closed: Tally::default(),
        error: None,
    })
}

#[allow(clippy::too_many_arguments)]
fn soak_json(
    st: &Intervals,
    dir: &std::path::Path,
    wall_s: f64,
    duration_ns: u64,
    interval_ns: u64,
    decimate: Option<u32>,
    args: &SoakArgs,
    load: &crate::tools::load::LoadDescription,
) -> serde_json::Value {
    let size = |n: &str| std::fs::metadata(dir.join(n)).map_or(0, |m| m.len());
    let trace_bytes = size("trace.csv");
    let records_bytes = size("records.bin");
    let allocs = |who: &str| {
        std::fs::read_to_string(dir.join(format!("{who}.allocs.json")))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .unwrap_or(serde_json::Value::Null)
    };
    let mut per = serde_json::Map::new();
    for who in WHO {
        let rows: Vec<&IntervalRow> = st.rows.iter().filter(|r| r.process == who).collect();
        // Steady state: every interval but the first (start-up: page-ins, the first sends) whose /proc
        // counters were read at both ends (the last, partial one may end after the processes exited).
        let steady: Vec<&&IntervalRow> = rows
            .iter()
            .skip(1)
            .filter(|r| r.voluntary_ctxt.is_some())
            .collect();
        let sum = |f: fn(&IntervalRow) -> Option<u64>| -> Option<u64> {
            Some(steady.iter().filter_map(|r| f(r)).sum::<u64>())
        };
        let ticks: u64 = steady.iter().map(|r| r.ticks).sum();
        let rss: Vec<u64> = rows.iter().filter_map(|r| r.rss_kib).collect();
        let rss_after_warmup = rss.get(1).copied();
        let rss_growth =
            rss_after_warmup.and_then(|a| rss.iter().skip(1).max().map(|m| m.saturating_sub(a)));
        let vol = sum(|r| r.voluntary_ctxt);
        per.insert(
            who.into(),
            serde_json::json!({
                "ticks": rows.iter().map(|r| r.ticks).sum::<u64>(),
                "wake_max_ns": rows.iter().map(|r| r.wake_max_ns).max(),
                "misses": rows.iter().map(|r| r.misses).sum::<u64>(),
                "late_commands": rows.iter().map(|r| r.late_commands).sum::<u64>(),
                "skips": rows.iter().map(|r| r.skips).sum::<u64>(),
                "stalls": rows.iter().map(|r| r.stalls).sum::<u64>(),
                "trips": rows.iter().map(|r| r.trips).sum::<u64>(),
                "rss_kib_first": rss.first(),
                "rss_kib_after_warmup": rss_after_warmup,
                "rss_kib_last": rss.last(),
                "rss_growth_kib_after_warmup": rss_growth,
                "allocations": allocs(who),
                // The counting proof (docs/DESIGN.md section 8), over the steady-state intervals.
                "steady_state": {
                    "intervals": steady.len(),
                    "ticks": ticks,
                    "minflt": sum(|r| r.minflt),
                    "majflt": sum(|r| r.majflt),
                    "voluntary_ctxt": vol,
                    "nonvoluntary_ctxt": sum(|r| r.nonvoluntary_ctxt),
                    "voluntary_ctxt_per_tick": vol.filter(|_| ticks > 0).map(|v| v as f64 / ticks as f64),
                    "loop_allocs": steady.iter().map(|r| r.loop_allocs).sum::<u64>(),
                },
            }),
        );
    }
    let sup_rss = &st.supervisor_rss_kib;
    serde_json::json!({
        "schema": "eha-soak-1",
        "duration_requested_s": duration_ns as f64 * 1e-9,
        "duration_s": wall_s,
        "interval_s": interval_ns as f64 * 1e-9,
        "intervals_closed": st.index,
        "rearm": args.rearm,
        "load": load,
        "dropped_records": st.dropped,
        "supervisor_rows_merged": st.rows_merged,
        "trace": {
            "rate": args.trace_rate,
            "decimate": decimate,
            "trace_csv_bytes": trace_bytes,
            "trace_csv_bytes_per_s": trace_bytes as f64 / wall_s.max(1e-9),
            "records_bin_bytes": records_bytes,
            "records_bin_bytes_per_s": records_bytes as f64 / wall_s.max(1e-9),
            "keep_records": args.keep_records,
        },
        "files": {"intervals_csv": "soak.csv", "interval_log": "soak.hlog", "plots": ["soak_latency.svg", "soak_misses.svg", "soak_rss.svg"]},
        "processes": per,
        "supervisor_rss_kib": {"first": sup_rss.first(), "after_warmup": sup_rss.get(1), "last": sup_rss.last()},
        "loop_thread": "the main thread (tid = pid): both binaries set up and run their loop on main",
        "intervals": st.rows,
    })
}

fn soak_plots(st: &Intervals, dir: &std::path::Path) -> Result<(), CliError> {
    use crate::outputs::plots::plot_time_series;
    let col = |who: &str, f: fn(&IntervalRow) -> f64| -> (Vec<f64>, Vec<f64>) {
        st.rows
            .iter()
            .filter(|r| r.process == who)
            .map(|r| (r.start_s + r.length_s, f(r)))
            .unzip()
    };
    if st.rows.is_empty() {
        return Ok(());
    }
    let (xp, pmax) = col("plant", |r| r.wake_max_ns as f64 * 1e-3);
    let (_, p999) = col("plant", |r| r.wake_p999_ns as f64 * 1e-3);
    let (xc, cmax) = col("control", |r| r.wake_max_ns as f64 * 1e-3);
    let (_, c999) = col("control", |r| r.wake_p999_ns as f64 * 1e-3);
    plot_time_series(
        &dir.join("soak_latency.svg"),
        "Wake-up latency per interval",
        "time (s)",
        "latency (us)",
        &[
            ("plant max", &xp, &pmax),
            ("plant p99.9", &xp, &p999),
            ("control max", &xc, &cmax),
            ("control p99.9", &xc, &c999),
        ],
    )?;
    let (_, pm) = col("plant", |r| r.misses as f64);
    let (_, pl) = col("plant", |r| r.late_commands as f64);
    let (_, cm) = col("control", |r| r.misses as f64);
    let (_, cs) = col("control", |r| r.skips as f64);
    plot_time_series(
        &dir.join("soak_misses.svg"),
        "Misses per interval",
        "time (s)",
        "count",
        &[
            ("plant misses", &xp, &pm),
            ("late commands", &xp, &pl),
            ("control misses", &xc, &cm),
            ("control skips", &xc, &cs),
        ],
    )?;
    let (_, pr) = col("plant", |r| {
        r.rss_kib.map_or(f64::NAN, |v| v as f64 / 1024.0)
    });
    let (_, cr) = col("control", |r| {
        r.rss_kib.map_or(f64::NAN, |v| v as f64 / 1024.0)
    });
    let xs: Vec<f64> = xp.clone();
    let sr: Vec<f64> = st
        .supervisor_rss_kib
        .iter()
        .map(|&v| v as f64 / 1024.0)
        .collect();
    let n = xs.len().min(sr.len());
    plot_time_series(
        &dir.join("soak_rss.svg"),
        "Resident memory",
        "time (s)",
        "RSS (MiB)",
        &[
            ("eha-plant", &xp, &pr),
            ("eha-control", &xc, &cr),
            ("supervisor", &xs[..n], &sr[..n]),
        ],
    )
}

fn print_soak(s: &serde_json::Value) {
    println!(
        "soak: {:.1} s, {} intervals, dropped records {}",
        s["duration_s"].as_f64().unwrap_or(0.0),
        s["intervals_closed"],
        s["dropped_records"]
    );
    for who in WHO {
        let p = &s["processes"][who];
        let ss = &p["steady_state"];
        println!(
            "  {who}: ticks {} wake max {} ns, misses {}, late {}, skips {}, stalls {}, trips {}; RSS {} -> {} KiB; steady state: minflt {} majflt {} vol ctx/tick {} loop allocs {} (iceoryx2 send allocs {})",
            p["ticks"], p["wake_max_ns"], p["misses"], p["late_commands"], p["skips"], p["stalls"], p["trips"],
            p["rss_kib_after_warmup"], p["rss_kib_last"], ss["minflt"], ss["majflt"],
            ss["voluntary_ctxt_per_tick"], ss["loop_allocs"], p["allocations"]["ipc_send_allocs"]
        );
    }
    println!(
        "  trace.csv {:.0} B/s, records.bin {:.0} B/s",
        s["trace"]["trace_csv_bytes_per_s"].as_f64().unwrap_or(0.0),
        s["trace"]["records_bin_bytes_per_s"]
            .as_f64()
            .unwrap_or(0.0)
    );
}
