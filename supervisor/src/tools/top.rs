//! `eha top`: a live terminal view of a running `eha run`, attached to the supervisor's relay only
//! (docs/DESIGN.md section 3): the `telemetry` service the supervisor publishes. It never opens the real-time processes' own channels
//! (sensors, commands, status/*), so attaching and detaching costs the real-time loops nothing, and any
//! number of views may attach at once (up to the service's subscriber limit).
//!
//! Shows, per loop, the wake-up latency and execution time percentiles the relay computes from the
//! processes' status samples (over the last second and since the relay started) with the processes' own
//! maxima, the miss / late / skip / stall counters (last second and total), the interlock state and the events
//! seen since attaching, and the key plant signals with sparklines. `q` or Ctrl-C quits (exit 0). When the
//! run ends (no telemetry for 2 s, or its publisher gone) the view says so and stays until `q`
//! (`--exit-on-end`: exits 0). `--once N` prints one text frame after N samples, without a terminal.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::{ipc, PortFactory as _, ServiceName};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use ratatui::backend::TestBackend;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Row, Sparkline, Table};
use ratatui::{Frame, Terminal};
use rt_core::contract::channels::{Channel, RunId};
use rt_core::contract::payloads::{
    InterlockLayer, InterlockReason, LoopFigures, Payload, ProcessRole, ProcessState, TelemetryV2,
};
use rt_core::ipc::{list_eha_services, Role, RunNode};

use crate::error::{CliError, CliResult, EXIT_INVALID, EXIT_OK};

/// Frames per second of the live view.
const REFRESH: Duration = Duration::from_millis(100);
/// No new telemetry for this long: the run has ended (or its supervisor hangs).
const ENDED_AFTER: Duration = Duration::from_secs(2);
/// `--once`: how long to wait for the samples asked for.
const ONCE_TIMEOUT: Duration = Duration::from_secs(20);
/// Points kept per sparkline (one per frame: 24 s at 10 Hz, wider than any terminal's sparkline).
const SPARK_POINTS: usize = 240;
/// Events listed in the interlock panel (the newest).
const EVENTS_KEPT: usize = 64;
/// `--once` frames are drawn at this size.
const ONCE_SIZE: (u16, u16) = (150, 46);

/// The signals shown: label, trace column name, unit shown, factor from the column's unit.
const SIGNALS: [(&str, &str, &str, f64); 6] = [
    ("set point", "setpoint_deg", "deg", 1.0),
    ("elevator angle", "elevator_angle_deg", "deg", 1.0),
    ("motor speed", "omega_motor_rad_s", "rad/s", 1.0),
    ("p1", "p1_pa", "bar", 1e-5),
    ("p2", "p2_pa", "bar", 1e-5),
    ("isq", "isq_a", "A", 1.0),
];

#[derive(Debug, clap::Args)]
pub struct TopArgs {
    /// Run directory of a running `eha run` (its pids.json names the run). Without it and without
    /// --run-id: the one run running on this machine.
    pub run_dir: Option<PathBuf>,
    /// Attach to the run with this id (as `eha run` prints it and pids.json holds it).
    #[arg(long, conflicts_with = "run_dir")]
    pub run_id: Option<String>,
    /// Print one text frame to stdout after N telemetry samples (1 to 1000000) and exit (no terminal
    /// needed).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub once: Option<u64>,
    /// Exit (0) when the run ends instead of keeping the last view until `q`.
    #[arg(long)]
    pub exit_on_end: bool,
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_stop_signal(_sig: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

pub fn run(args: &TopArgs) -> CliResult {
    if args.once == Some(0) {
        return Err(CliError::invalid("--once: N must be at least 1"));
    }
    let (run, dir) = resolve_run(args)?;
    let names = load_names(dir.as_deref());
    let node = RunNode::open(&run, Role::Monitor).map_err(|e| CliError::infra(e.to_string()))?;
    let mut feed = Feed::attach(&node, &run)?;
    let mut view = View::new(run.as_str().to_string(), names);
    match args.once {
        Some(n) => once(&mut feed, &mut view, n),
        None => live(&mut feed, &mut view, args.exit_on_end),
    }
}

/// `--once N`: wait (bounded) for N samples, print one frame.
fn once(feed: &mut Feed, view: &mut View, n: u64) -> CliResult {
    let t0 = Instant::now();
    let mut last_frame = t0;
    while view.samples < n {
        feed.poll(view)?;
        if view.ended {
            return Err(CliError::infra(format!(
                "run {} ended after {} of {n} telemetry samples",
                view.run_id, view.samples
            )));
        }
        if t0.elapsed() > ONCE_TIMEOUT {
            return Err(CliError::infra(format!(
                "{} of {n} telemetry samples from run {} within {} s",
                view.samples,
                view.run_id,
                ONCE_TIMEOUT.as_secs()
            )));
        }
        // Sparkline points at the live view's rate, whatever the polling rate.
        if last_frame.elapsed() >= REFRESH {
            view.frame_tick();
            last_frame = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    view.frame_tick();
    print!("{}", render_text(view, ONCE_SIZE.0, ONCE_SIZE.1));
    Ok(EXIT_OK)
}

/// The live view until `q`, Ctrl-C, SIGINT/SIGTERM/SIGHUP (or the run's end with `--exit-on-end`).
fn live(feed: &mut Feed, view: &mut View, exit_on_end: bool) -> CliResult {
    use crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
    // SAFETY: the handler only stores to an atomic.
    unsafe {
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::signal(sig, on_stop_signal as *const () as libc::sighandler_t);
        }
    }
    let mut terminal = ratatui::try_init().map_err(|e| {
        CliError::invalid(format!(
            "eha top needs a terminal ({e}); --once N prints one text frame instead"
        ))
    })?;
    let result = (|| -> CliResult {
        loop {
            feed.poll(view)?;
            view.frame_tick();
            terminal.draw(|f| draw(f, view))?;
            if view.ended && exit_on_end {
                return Ok(EXIT_OK);
            }
            let frame_end = Instant::now() + REFRESH;
            loop {
                if STOP.load(Ordering::Relaxed) {
                    return Ok(EXIT_OK);
                }
                let left = frame_end.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    break;
                }
                // Wait for input ourselves: crossterm's reader spins without end on a terminal that went
                // away (its tmux pane or ssh session closed), which must end the view instead.
                match wait_input(left.min(Duration::from_millis(50))) {
                    Input::HungUp => return Ok(EXIT_OK),
                    Input::Nothing => continue,
                    Input::Ready => {}
                }
                while event::poll(Duration::ZERO)? {
                    if let Event::Key(k) = event::read()? {
                        let ctrl_c = k.code == KeyCode::Char('c')
                            && k.modifiers.contains(KeyModifiers::CONTROL);
                        if k.kind == KeyEventKind::Press
                            && (ctrl_c || matches!(k.code, KeyCode::Char('q' | 'Q')))
                        {
                            return Ok(EXIT_OK);
                        }
                    }
                }
            }
        }
    })();
    ratatui::restore();
    result
}

enum Input {
    Ready,
    Nothing,
    HungUp,
}

/// Waits up to `timeout` for the terminal (standard input) to have input, or to hang up.
fn wait_input(timeout: Duration) -> Input {
    let mut fd = libc::pollfd {
        fd: 0,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd.
    let n = unsafe { libc::poll(&mut fd, 1, timeout.as_millis() as libc::c_int) };
    if n < 0 {
        return if std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted {
            Input::Nothing
        } else {
            Input::HungUp
        };
    }
    if fd.revents & (libc::POLLHUP | libc::POLLERR | libc::POLLNVAL) != 0 {
        Input::HungUp
    } else if fd.revents & libc::POLLIN != 0 {
        Input::Ready
    } else {
        Input::Nothing
    }
}

/// Which run: RUN_DIR's pids.json, --run-id, or the single run whose telemetry service exists.
fn resolve_run(args: &TopArgs) -> Result<(RunId, Option<PathBuf>), CliError> {
    if let Some(dir) = &args.run_dir {
        let pids = dir.join("pids.json");
        let text = std::fs::read_to_string(&pids).map_err(|e| {
            CliError::invalid(format!(
                "{}: {e} (RUN_DIR must be the directory of a running `eha run`, which writes it when the \
                 processes start)",
                pids.display()
            ))
        })?;
        let id = serde_json::from_str::<serde_json::Value>(&text)
            .ok()
            .and_then(|v| v["run_id"].as_str().map(str::to_string))
            .ok_or_else(|| {
                CliError::invalid(format!(
                    "{}: field `run_id`: missing or not a string",
                    pids.display()
                ))
            })?;
        let run = RunId::new(&id)
            .map_err(|e| CliError::invalid(format!("{}: field `run_id`: {e}", pids.display())))?;
        return Ok((run, Some(dir.clone())));
    }
    if let Some(id) = &args.run_id {
        let run = RunId::new(id).map_err(|e| CliError::invalid(format!("--run-id: {e}")))?;
        let dir = find_run_dir(&run);
        return Ok((run, dir));
    }
    let suffix = format!("/{}", Channel::Telemetry.suffix());
    let mut runs: Vec<String> = list_eha_services()
        .map_err(|e| CliError::infra(e.to_string()))?
        .iter()
        .filter_map(|s| {
            s.strip_suffix(&suffix)
                .and_then(|s| s.split_once('/'))
                .map(|(_, id)| id.to_string())
        })
        .collect();
    runs.dedup();
    match runs.as_slice() {
        [] => Err(CliError::invalid(
            "no running `eha run` found on this machine (no eha/<run-id>/telemetry service): start one, \
             or name it with RUN_DIR or --run-id",
        )),
        [one] => {
            let run = RunId::new(one).map_err(|e| CliError::infra(e.to_string()))?;
            let dir = find_run_dir(&run);
            Ok((run, dir))
        }
        several => {
            eprintln!("eha top: {} runs are running:", several.len());
            for r in several {
                eprintln!("  {r}");
            }
            eprintln!("choose one: eha top RUN_DIR, or eha top --run-id ID");
            std::process::exit(EXIT_INVALID);
        }
    }
}

/// The run directory under `./runs` whose pids.json names `run` (for its names table), if any.
fn find_run_dir(run: &RunId) -> Option<PathBuf> {
    let entries = std::fs::read_dir("runs").ok()?;
    entries.flatten().map(|e| e.path()).find(|p| {
        std::fs::read_to_string(p.join("pids.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|v| v["run_id"].as_str() == Some(run.as_str()))
    })
}

/// The signal names: the run directory's `telemetry_names.json`, else this build's trace columns (the
/// table `eha run` writes).
fn load_names(dir: Option<&Path>) -> Names {
    let from_file = dir.and_then(|d| {
        let text = std::fs::read_to_string(d.join("telemetry_names.json")).ok()?;
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        let names = v["names"]
            .as_array()?
            .iter()
            .filter_map(|n| n.as_str().map(str::to_string))
            .collect();
        Some(Names {
            version: v["names_version"].as_u64().map(|n| n as u32),
            names,
            source: "telemetry_names.json",
        })
    });
    from_file.unwrap_or_else(|| Names {
        version: None,
        names: crate::studies::sim::trace_schema()
            .map(|s| s.names().map(str::to_string).collect())
            .unwrap_or_default(),
        source: "this build's trace columns",
    })
}

struct Names {
    version: Option<u32>,
    names: Vec<String>,
    source: &'static str,
}

/// The view's subscriber on the run's `telemetry` service: the service is opened (never created) with the
/// payload type the supervisor publishes.
struct Feed {
    service: PortFactory<ipc::Service, TelemetryV2, ()>,
    port: IoxSubscriber<ipc::Service, TelemetryV2, ()>,
}

impl Feed {
    fn attach(node: &RunNode, run: &RunId) -> Result<Feed, CliError> {
        let name = run.service_name(Channel::Telemetry);
        let not_running = |e: String| {
            CliError::invalid(format!(
                "run {run} is not running here: cannot attach to {name} as {}: {e}",
                TelemetryV2::TYPE_NAME
            ))
        };
        let sname = ServiceName::new(&name).map_err(|e| not_running(format!("{e:?}")))?;
        let service = node
            .node()
            .service_builder(&sname)
            .publish_subscribe::<TelemetryV2>()
            // Only the settings we rely on are checked: open whatever the supervisor created.
            .open()
            .map_err(|e| not_running(format!("{e:?}")))?;
        let port = service
            .subscriber_builder()
            // The channel's queue: at 10 Hz polling the oldest samples are dropped, never the publisher held.
            .buffer_size(Channel::Telemetry.spec().subscriber_buffer)
            .create()
            .map_err(|e| not_running(format!("{e:?}")))?;
        Ok(Feed { service, port })
    }

    /// Takes what arrived since the last call into the view: the newest queued sample (the queue is
    /// emptied) and how many there were.
    fn poll(&mut self, view: &mut View) -> Result<(), CliError> {
        let mut newest = None;
        let mut n = 0;
        while let Some(s) = self
            .port
            .receive()
            .map_err(|e| CliError::infra(format!("telemetry: receive: {e:?}")))?
        {
            newest = Some(*s.payload());
            n += 1;
        }
        let publishers = self.service.dynamic_config().number_of_publishers();
        view.take(newest, n, publishers);
        Ok(())
    }
}

/// Everything the view shows, updated by [`Feed::poll`] and once per frame.
struct View {
    run_id: String,
    names: Names,
    /// Index in `values` of each of [`SIGNALS`].
    signal_index: [Option<usize>; 6],
    attached: Instant,
    /// Samples received (each telemetry publication counts, the dropped-by-queue ones too when seen).
    samples: u64,
    last: Option<TelemetryV2>,
    last_new: Instant,
    ended: bool,
    history: [VecDeque<f64>; 6],
    /// (when, plant, control) once per frame, for the counters of the last second.
    snapshots: VecDeque<(Instant, LoopFigures, LoopFigures)>,
    events: VecDeque<String>,
}

impl View {
    fn new(run_id: String, names: Names) -> View {
        let signal_index = SIGNALS.map(|(_, col, _, _)| names.names.iter().position(|n| n == col));
        View {
            run_id,
            names,
            signal_index,
            attached: Instant::now(),
            samples: 0,
            last: None,
            last_new: Instant::now(),
            ended: false,
            history: Default::default(),
            snapshots: VecDeque::new(),
            events: VecDeque::new(),
        }
    }

    fn event(&mut self, tick: u64, text: String) {
        if self.events.len() == EVENTS_KEPT {
            self.events.pop_front();
        }
        self.events.push_back(format!("tick {tick:>8}  {text}"));
    }

    /// A new sample (or none) from the feed; `publishers` 0 means the supervisor has gone.
    fn take(&mut self, sample: Option<TelemetryV2>, n: u64, publishers: usize) {
        let now = Instant::now();
        if let Some(s) = sample {
            self.samples += n;
            self.last_new = now;
            self.ended = false;
            if let Some(prev) = self.last {
                self.events_between(&prev, &s);
            } else {
                self.event(
                    s.tick,
                    format!(
                        "attached: interlock {}",
                        if s.is_latched() { "LATCHED" } else { "clear" }
                    ),
                );
            }
            self.last = Some(s);
        } else if !self.ended
            && (publishers == 0 || now.duration_since(self.last_new) > ENDED_AFTER)
        {
            self.ended = true;
            let tick = self.last.map_or(0, |s| s.tick);
            self.event(tick, "run ended (no telemetry)".into());
        }
    }

    /// The interlock and process-state changes from `a` to `b`.
    fn events_between(&mut self, a: &TelemetryV2, b: &TelemetryV2) {
        if a.is_latched() != b.is_latched() || a.interlock_reason != b.interlock_reason {
            let text = if b.is_latched() {
                format!(
                    "interlock LATCHED: {} (layer {}, fault tick {}, trip tick {})",
                    reason_name(b.interlock_reason),
                    layer_name(b.interlock_layer),
                    b.interlock_fault_tick,
                    b.interlock_trip_tick
                )
            } else {
                "interlock cleared".to_string()
            };
            self.event(b.tick, text);
        }
        if b.interlock_reset_seq != a.interlock_reset_seq {
            self.event(
                b.tick,
                format!("interlock reset (#{})", b.interlock_reset_seq),
            );
        }
        for role in [ProcessRole::Plant, ProcessRole::Control] {
            let (fa, fb) = (a.loop_figures(role), b.loop_figures(role));
            if fa.state != fb.state {
                self.event(
                    b.tick,
                    format!(
                        "{role}: {} -> {}",
                        state_name(fa.state),
                        state_name(fb.state)
                    ),
                );
            }
            if fa.safe_reason != fb.safe_reason && fb.safe_reason != 0 {
                self.event(
                    b.tick,
                    format!("{role}: own latch {}", reason_name(fb.safe_reason)),
                );
            }
        }
    }

    /// Once per frame: a sparkline point per signal and a counters snapshot.
    fn frame_tick(&mut self) {
        let Some(s) = self.last else { return };
        if self.ended {
            return;
        }
        for (i, idx) in self.signal_index.iter().enumerate() {
            let v = idx
                .and_then(|k| s.signals().get(k).copied())
                .map_or(f64::NAN, |v| v * SIGNALS[i].3);
            let h = &mut self.history[i];
            if h.len() == SPARK_POINTS {
                h.pop_front();
            }
            h.push_back(v);
        }
        let now = Instant::now();
        self.snapshots.push_back((
            now,
            *s.loop_figures(ProcessRole::Plant),
            *s.loop_figures(ProcessRole::Control),
        ));
        while self
            .snapshots
            .front()
            .is_some_and(|(t, ..)| now.duration_since(*t) > Duration::from_millis(1100))
        {
            self.snapshots.pop_front();
        }
    }

    /// The figures of `role` about 1 s ago (the oldest snapshot kept).
    fn second_ago(&self, role: ProcessRole) -> Option<LoopFigures> {
        self.snapshots.front().map(|(_, p, c)| match role {
            ProcessRole::Plant => *p,
            ProcessRole::Control => *c,
        })
    }
}

fn reason_name(code: u32) -> String {
    InterlockReason::from_u32(code).map_or_else(|| format!("code {code}"), |r| r.to_string())
}
fn layer_name(code: u32) -> String {
    InterlockLayer::from_u32(code).map_or_else(|| format!("code {code}"), |r| r.to_string())
}
fn state_name(code: u32) -> String {
    ProcessState::from_u32(code).map_or_else(|| "-".into(), |s| s.to_string())
}

/// Nanoseconds as microseconds with one decimal; "-" for "no figure".
fn us(ns: u64, have: bool) -> String {
    if have {
        format!("{:.1}", ns as f64 / 1000.0)
    } else {
        "-".into()
    }
}

/// One frame as text (for `--once`), `w` x `h` characters, trailing blanks trimmed.
fn render_text(view: &View, w: u16, h: u16) -> String {
    let mut t = match Terminal::new(TestBackend::new(w, h)) {
        Ok(t) => t,
        Err(e) => return format!("cannot render: {e}\n"),
    };
    if let Err(e) = t.draw(|f| draw(f, view)) {
        return format!("cannot render: {e}\n");
    }
    let buf = t.backend().buffer();
    let mut out = String::new();
    for y in 0..buf.area.height {
        let mut line = String::new();
        for x in 0..buf.area.width {
            line.push_str(buf[(x, y)].symbol());
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

fn draw(f: &mut Frame, v: &View) {
    let [header, loops, counters, interlock, signals, footer] = Layout::vertical([
        Constraint::Length(2),
        Constraint::Length(7),
        Constraint::Length(5),
        Constraint::Length(8),
        Constraint::Min(6),
        Constraint::Length(1),
    ])
    .areas(f.area());
    draw_header(f, header, v);
    draw_timing(f, loops, v);
    draw_counters(f, counters, v);
    draw_interlock(f, interlock, v);
    draw_signals(f, signals, v);
    f.render_widget(
        Paragraph::new(Line::from(vec![
            Span::styled("q", Style::new().add_modifier(Modifier::BOLD)),
            Span::raw(
                " quit   (attached to the supervisor's relay only: detaching leaves the run alone)",
            ),
        ])),
        footer,
    );
}

fn draw_header(f: &mut Frame, area: Rect, v: &View) {
    let bold = Style::new().add_modifier(Modifier::BOLD);
    let s = v.last.unwrap_or_default();
    let tick = match (v.last, s.ticks_total) {
        (None, _) => "-".to_string(),
        (Some(_), 0) => format!("{}", s.tick),
        (Some(_), n) => format!("{} / {n}", s.tick),
    };
    let sim_s = s.signals().first().copied().unwrap_or(0.0);
    let mut first = vec![
        Span::styled("eha top", bold),
        Span::raw(format!("   run {}", v.run_id)),
        Span::raw(format!("   tick {tick}")),
        Span::raw(format!("   sim time {sim_s:.3} s")),
        Span::raw(format!(
            "   attached {:.1} s",
            v.attached.elapsed().as_secs_f64()
        )),
    ];
    if v.ended {
        first.push(Span::styled("   RUN ENDED", bold.fg(Color::Yellow)));
    } else if v.last.is_none() {
        first.push(Span::raw("   waiting for telemetry"));
    }
    let names_note = match (v.names.version, v.last) {
        (Some(a), Some(s)) if a != s.names_version => format!(
            "   names table version {a} but the run relays version {} (values may be misnamed)",
            s.names_version
        ),
        _ => String::new(),
    };
    let second = Line::from(format!(
        "{} samples of {} · names from {}{names_note}",
        v.samples,
        TelemetryV2::TYPE_NAME,
        v.names.source
    ));
    f.render_widget(Paragraph::new(vec![Line::from(first), second]), area);
}

fn draw_timing(f: &mut Frame, area: Rect, v: &View) {
    let title = " per loop timing, us: the relay's percentiles of the status samples (1 tick in 10), last 1 s \
                 and since start; max = the process's own, every tick ";
    let block = Block::default().borders(Borders::ALL).title(title);
    let s = v.last.unwrap_or_default();
    let mut rows = Vec::new();
    for role in [ProcessRole::Plant, ProcessRole::Control] {
        let l = s.loop_figures(role);
        let w = l.wake_1s_samples > 0;
        let wa = l.status_samples > 0;
        rows.push(Row::new(vec![
            format!("{role}"),
            "wake-up latency".into(),
            format!("{}", l.wake_1s_samples),
            us(l.wake_1s_p50_ns, w),
            us(l.wake_1s_p99_ns, w),
            us(l.wake_1s_p999_ns, w),
            us(l.wake_1s_max_ns, w),
            us(l.wake_all_p50_ns, wa),
            us(l.wake_all_p99_ns, wa),
            us(l.wake_all_p999_ns, wa),
            us(l.wake_ns_max, wa),
        ]));
        let e = l.exec_1s_samples > 0;
        let ea = l.exec_all_p50_ns > 0 || l.exec_ns_max > 0;
        rows.push(Row::new(vec![
            String::new(),
            if ea {
                "execution time".into()
            } else {
                "execution time (not reported)".into()
            },
            format!("{}", l.exec_1s_samples),
            us(l.exec_1s_p50_ns, e),
            us(l.exec_1s_p99_ns, e),
            us(l.exec_1s_p999_ns, e),
            us(l.exec_1s_max_ns, e),
            us(l.exec_all_p50_ns, ea),
            us(l.exec_all_p99_ns, ea),
            us(l.exec_all_p999_ns, ea),
            us(l.exec_ns_max, l.exec_ns_max > 0),
        ]));
    }
    let header = Row::new(vec![
        "loop", "figure", "n 1s", "1s p50", "p99", "p99.9", "max", "all p50", "p99", "p99.9", "max",
    ])
    .style(Style::new().add_modifier(Modifier::BOLD));
    let widths = [
        Constraint::Length(8),
        Constraint::Length(30),
        Constraint::Length(6),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
    ];
    f.render_widget(Table::new(rows, widths).header(header).block(block), area);
}

fn draw_counters(f: &mut Frame, area: Rect, v: &View) {
    let block = Block::default()
        .borders(Borders::ALL)
        .title(" per loop counters: last 1 s / since the process started ");
    let s = v.last.unwrap_or_default();
    let mut rows = Vec::new();
    for role in [ProcessRole::Plant, ProcessRole::Control] {
        let l = s.loop_figures(role);
        let ago = v.second_ago(role).unwrap_or(*l);
        let pair = |now: u64, then: u64| format!("{} / {now}", now.saturating_sub(then));
        rows.push(Row::new(vec![
            format!("{role}"),
            state_name(l.state),
            pair(l.overruns, ago.overruns),
            format!("{}", l.miss_run),
            pair(l.late_commands, ago.late_commands),
            pair(l.skips, ago.skips),
            pair(l.stalls, ago.stalls),
            format!("{}", l.records_dropped),
            if l.safe_reason == 0 {
                "-".into()
            } else {
                reason_name(l.safe_reason)
            },
        ]));
    }
    let header = Row::new(vec![
        "loop",
        "state",
        "misses",
        "miss run",
        "late commands",
        "skips",
        "stalls",
        "dropped",
        "own latch",
    ])
    .style(Style::new().add_modifier(Modifier::BOLD));
    let widths = [
        Constraint::Length(8),
        Constraint::Length(9),
        Constraint::Length(14),
        Constraint::Length(9),
        Constraint::Length(15),
        Constraint::Length(14),
        Constraint::Length(12),
        Constraint::Length(8),
        Constraint::Length(18),
    ];
    f.render_widget(Table::new(rows, widths).header(header).block(block), area);
}

fn draw_interlock(f: &mut Frame, area: Rect, v: &View) {
    let s = v.last.unwrap_or_default();
    let state = if v.last.is_none() {
        Span::raw("-")
    } else if s.is_latched() {
        Span::styled(
            format!(
                "LATCHED  reason {}  layer {}  fault tick {}  trip tick {}  (detection {} ticks)",
                reason_name(s.interlock_reason),
                layer_name(s.interlock_layer),
                s.interlock_fault_tick,
                s.interlock_trip_tick,
                s.interlock_trip_tick.saturating_sub(s.interlock_fault_tick)
            ),
            Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
        )
    } else {
        Span::styled("clear", Style::new().fg(Color::Green))
    };
    let mut lines = vec![Line::from(vec![
        Span::raw("state: "),
        state,
        Span::raw(format!("   resets {}", s.interlock_reset_seq)),
    ])];
    let room = area.height.saturating_sub(3) as usize;
    let skip = v.events.len().saturating_sub(room);
    lines.extend(v.events.iter().skip(skip).map(|e| Line::from(e.as_str())));
    f.render_widget(
        Paragraph::new(lines).block(
            Block::default()
                .borders(Borders::ALL)
                .title(" interlock (events seen since attaching) "),
        ),
        area,
    );
}

fn draw_signals(f: &mut Frame, area: Rect, v: &View) {
    let block = Block::default()
        .borders(Borders::ALL)
        .title(" signals (one point per frame, 10 Hz; scaled to the min..max shown) ");
    let inner = block.inner(area);
    f.render_widget(block, area);
    let rows =
        Layout::vertical([Constraint::Ratio(1, SIGNALS.len() as u32); SIGNALS.len()]).split(inner);
    for (i, (label, col, unit, _)) in SIGNALS.iter().enumerate() {
        let [text, spark] =
            Layout::horizontal([Constraint::Length(58), Constraint::Min(10)]).areas(rows[i]);
        let h = &v.history[i];
        let now = h.back().copied().unwrap_or(f64::NAN);
        let (lo, hi) = h
            .iter()
            .filter(|x| x.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let desc = if v.signal_index[i].is_none() {
            format!("{label:<15} (no column {col})")
        } else if lo.is_finite() {
            format!("{label:<15}{now:>10.3} {unit:<5} [{lo:.2} .. {hi:.2}]")
        } else {
            format!("{label:<15}{:>10} {unit}", "-")
        };
        f.render_widget(Paragraph::new(desc), text);
        let width = spark.width as usize;
        let span = if hi > lo { hi - lo } else { 1.0 };
        let data: Vec<u64> = h
            .iter()
            .skip(h.len().saturating_sub(width))
            .map(|x| {
                if x.is_finite() {
                    1 + ((x - lo) / span * 99.0).round() as u64
                } else {
                    0
                }
            })
            .collect();
        f.render_widget(
            Sparkline::default()
                .data(&data)
                .max(100)
                .style(Style::new().fg(Color::Cyan)),
            spark,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names() -> Names {
        Names {
            version: Some(1),
            names: ["t_s", "tick", "setpoint_deg", "elevator_angle_deg", "p1_pa"]
                .map(String::from)
                .to_vec(),
            source: "test",
        }
    }

    fn sample(tick: u64) -> TelemetryV2 {
        let mut t = TelemetryV2 {
            tick,
            names_version: 1,
            count: 5,
            ticks_total: 30_000,
            plant: LoopFigures {
                state: ProcessState::Running.as_u32(),
                status_samples: 10,
                wake_1s_samples: 10,
                wake_1s_p99_ns: 12_300,
                ..LoopFigures::default()
            },
            ..TelemetryV2::default()
        };
        t.values[..5].copy_from_slice(&[tick as f64 * 1e-4, tick as f64, 1.5, 1.25, 2e6]);
        t
    }

    #[test]
    fn a_frame_shows_the_labels_and_the_figures() {
        let mut v = View::new("r1".into(), names());
        v.take(Some(sample(100)), 1, 1);
        v.frame_tick();
        let text = render_text(&v, 150, 46);
        for label in [
            "run r1",
            "tick 100 / 30000",
            "wake-up latency",
            "execution time (not reported)",
            "12.3",
            "misses",
            "late commands",
            "interlock",
            "clear",
            "set point",
            "elevator angle",
            "motor speed",
            "(no column omega_motor_rad_s)",
            "20.000 bar",
            "q quit",
        ] {
            assert!(text.contains(label), "`{label}` missing in\n{text}");
        }
    }

    #[test]
    fn interlock_and_state_changes_become_events_and_silence_ends_the_run() {
        let mut v = View::new("r1".into(), names());
        v.take(Some(sample(100)), 1, 1);
        let mut s = sample(200);
        s.interlock_latched = 1;
        s.interlock_reason = InterlockReason::PlantWatchdog.as_u32();
        s.interlock_layer = InterlockLayer::Plant.as_u32();
        s.interlock_fault_tick = 150;
        s.interlock_trip_tick = 159;
        s.plant.state = ProcessState::Safe.as_u32();
        v.take(Some(s), 1, 1);
        let ev: Vec<&String> = v.events.iter().collect();
        assert!(ev[1].contains("interlock LATCHED: plant-watchdog (layer plant, fault tick 150"));
        assert!(ev[2].contains("plant: running -> safe"), "{ev:?}");
        assert!(!v.ended);
        v.take(None, 0, 0);
        assert!(v.ended, "publisher gone: the run ended");
        let text = render_text(&v, 150, 46);
        assert!(
            text.contains("RUN ENDED") && text.contains("LATCHED"),
            "{text}"
        );
    }
}
