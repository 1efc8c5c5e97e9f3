//! The progress of a long run on stderr (`eha campaign run`, `eha soak`, `eha sim`), never on stdout.
//!
//! On a terminal it is an indicatif bar, cleared at the end. Otherwise (a pipe, a file, a batch log) it is one
//! line each time another 10 % of the run is done or a minute has passed since the last line, whichever comes
//! first, and a last line at the end if the run moved since the line before ([`LineRule`]). The lines are
//! [`text_line`]s (`eha campaign: 19/38 entries (50 %), 2 failures, 4.1 s elapsed, eta 4.0 s`), or under
//! `--json` [`json_line`]s (`{"progress":{...}}`, one JSON object a line like `--json`'s warnings), so stdout
//! is the same with or without progress. `--quiet` turns it off ([`Shown::Quiet`]).
//!
//! A sim reports nothing before it has run [`SIM_DELAY`] of wall time (short sims and the test suite stay
//! silent); a campaign and a soak report from their start. A campaign's entries may take long, so its line
//! rule is also evaluated every second by a thread of this module (the minute line comes on time); a sim and
//! a soak call [`Progress::set`] often enough themselves.

use std::io::{IsTerminal, Write};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A line each time the run's done part crosses another tenth.
const TENTHS: u64 = 10;
/// ... or when this long has passed since the last line.
pub const LINE_EVERY: Duration = Duration::from_secs(60);
/// A sim shows nothing before this much wall time.
pub const SIM_DELAY: Duration = Duration::from_secs(2);
/// How often a campaign's line rule is evaluated between entries.
const HEARTBEAT: Duration = Duration::from_secs(1);
/// The bar's text (its figures) is rebuilt at most this often.
const BAR_TEXT_EVERY: Duration = Duration::from_millis(100);

/// How progress is shown, from the command's flags.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shown {
    /// `--quiet` (and every run inside another, such as a campaign's entries): nothing.
    Quiet,
    /// A bar on a terminal, else text lines.
    Text,
    /// `--json`: a bar on a terminal, else JSON lines.
    Json,
}

impl Shown {
    /// From `--quiet` and `--json`.
    pub fn of(quiet: bool, json: bool) -> Shown {
        match (quiet, json) {
            (true, _) => Shown::Quiet,
            (false, true) => Shown::Json,
            (false, false) => Shown::Text,
        }
    }
}

/// What runs, and how much of it there is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    /// A campaign (or shard) of this many entries; done counts entries.
    Campaign { entries: u64 },
    /// A soak of this duration; done counts ms of the run.
    Soak { duration_ms: u64 },
    /// A sim of this many ticks of this period; done counts ticks.
    Sim { ticks: u64, period_ns: u64 },
}

impl Task {
    fn total(&self) -> u64 {
        match *self {
            Task::Campaign { entries } => entries,
            Task::Soak { duration_ms } => duration_ms,
            Task::Sim { ticks, .. } => ticks,
        }
    }

    fn command(&self) -> &'static str {
        match self {
            Task::Campaign { .. } => "campaign",
            Task::Soak { .. } => "soak",
            Task::Sim { .. } => "sim",
        }
    }

    /// Wall time before anything is shown.
    fn delay(&self) -> Duration {
        match self {
            Task::Sim { .. } => SIM_DELAY,
            Task::Campaign { .. } | Task::Soak { .. } => Duration::ZERO,
        }
    }
}

/// The figures of a run so far besides how much of it is done (each task reads its own).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Tally {
    /// Campaign: entries whose expectation is `not_met` or whose outcome is `error`.
    pub failures: u64,
    /// Soak: intervals closed.
    pub intervals: u64,
    /// Soak: deadline misses (overruns) of both processes.
    pub misses: u64,
    /// Soak: interlock trips, every layer.
    pub trips: u64,
}

/// Where a run is: how much is done, its tally, the wall time since it started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Snapshot {
    pub done: u64,
    pub tally: Tally,
    pub elapsed: Duration,
}

/// The time still to go: the rest of a soak's duration; for a campaign or a sim, the elapsed time scaled
/// by what is left (unknown while nothing is done).
pub fn eta(task: &Task, s: &Snapshot) -> Option<Duration> {
    let total = task.total();
    let left = total.saturating_sub(s.done);
    match task {
        Task::Soak { .. } => Some(Duration::from_millis(left)),
        Task::Campaign { .. } | Task::Sim { .. } if s.done == 0 => None,
        Task::Campaign { .. } | Task::Sim { .. } => {
            Some(s.elapsed.mul_f64(left as f64 / s.done as f64))
        }
    }
}

/// Percent done, rounded down (100 only when all is done; 100 for an empty run).
pub fn percent(done: u64, total: u64) -> u64 {
    (done.min(total) * 100).checked_div(total).unwrap_or(100)
}

/// Simulated seconds of `ticks` ticks of `period_ns`.
fn simulated_s(ticks: u64, period_ns: u64) -> f64 {
    (u128::from(ticks) * u128::from(period_ns)) as f64 / 1e9
}

fn seconds(d: Duration) -> String {
    format!("{:.1} s", d.as_secs_f64())
}

/// The figures of the line after the count, each `, `-separated.
fn figures(task: &Task, s: &Snapshot) -> String {
    match *task {
        Task::Campaign { .. } => format!(", {} failures", s.tally.failures),
        Task::Soak { .. } => format!(
            ", {} intervals, {} misses, {} trips",
            s.tally.intervals, s.tally.misses, s.tally.trips
        ),
        Task::Sim { ticks, period_ns } => format!(
            ", {:.1}/{:.1} s simulated",
            simulated_s(s.done, period_ns),
            simulated_s(ticks, period_ns)
        ),
    }
}

/// The count: `19/38 entries`, `120000/300000 ticks`, `60.0/3600.0 s run`.
fn count(task: &Task, done: u64) -> String {
    match *task {
        Task::Campaign { entries } => format!("{done}/{entries} entries"),
        Task::Sim { ticks, .. } => format!("{done}/{ticks} ticks"),
        Task::Soak { duration_ms } => format!(
            "{:.1}/{:.1} s run",
            done as f64 * 1e-3,
            duration_ms as f64 * 1e-3
        ),
    }
}

/// One text line: `eha <command>: <count> (<percent> %)<figures>, <elapsed> elapsed, eta <eta>`.
pub fn text_line(task: &Task, s: &Snapshot) -> String {
    format!(
        "eha {}: {} ({} %){}, {} elapsed, eta {}",
        task.command(),
        count(task, s.done),
        percent(s.done, task.total()),
        figures(task, s),
        seconds(s.elapsed),
        eta(task, s).map_or_else(|| "unknown".to_string(), seconds)
    )
}

/// One JSON line: `{"progress": {"command", "done", "total", "unit", "percent", <the task's figures>,
/// "elapsed_s", "eta_s"}}` (times in s, to the ms; `eta_s` null while unknown).
pub fn json_line(task: &Task, s: &Snapshot) -> String {
    let ms = |d: Duration| (d.as_secs_f64() * 1e3).round() / 1e3;
    let mut p = serde_json::json!({
        "command": task.command(),
        "done": s.done,
        "total": task.total(),
        "unit": match task {
            Task::Campaign { .. } => "entries",
            Task::Soak { .. } => "ms",
            Task::Sim { .. } => "ticks",
        },
        "percent": percent(s.done, task.total()),
    });
    match *task {
        Task::Campaign { .. } => p["failures"] = s.tally.failures.into(),
        Task::Soak { .. } => {
            p["intervals"] = s.tally.intervals.into();
            p["misses"] = s.tally.misses.into();
            p["trips"] = s.tally.trips.into();
        }
        Task::Sim { ticks, period_ns } => {
            p["simulated_s"] = (simulated_s(s.done, period_ns)).into();
            p["duration_s"] = (simulated_s(ticks, period_ns)).into();
        }
    }
    p["elapsed_s"] = ms(s.elapsed).into();
    p["eta_s"] = eta(task, s).map(ms).into();
    serde_json::json!({ "progress": p }).to_string()
}

/// When a text or JSON line is due: after the delay, each time the done part reaches another tenth of the
/// total, or when [`LINE_EVERY`] has passed since the last line (or the start); at the end, once more if
/// the run moved since the last line. Several tenths crossed between two looks give one line. Fed the
/// elapsed time, so it is exact under a fake clock.
#[derive(Debug, Clone)]
pub struct LineRule {
    delay: Duration,
    /// Tenths reached at the last line.
    tenths: u64,
    /// Elapsed time and done count at the last line.
    last: Option<(Duration, u64)>,
}

impl LineRule {
    pub fn new(delay: Duration) -> LineRule {
        LineRule {
            delay,
            tenths: 0,
            last: None,
        }
    }

    /// Whether a line is due at `done` of `total` after `elapsed` (and if so, it is taken as printed).
    pub fn due(&mut self, done: u64, total: u64, elapsed: Duration) -> bool {
        if elapsed < self.delay {
            return false;
        }
        let tenths = (done.min(total) * TENTHS)
            .checked_div(total)
            .unwrap_or(TENTHS);
        let since = elapsed.saturating_sub(self.last.map_or(Duration::ZERO, |(t, _)| t));
        if tenths > self.tenths || since >= LINE_EVERY {
            self.tenths = self.tenths.max(tenths);
            self.last = Some((elapsed, done));
            return true;
        }
        false
    }

    /// Whether the run's end owes a last line: it lasted past the delay and moved since the last line.
    pub fn due_at_end(&mut self, done: u64, elapsed: Duration) -> bool {
        let owed = elapsed >= self.delay && self.last.is_none_or(|(_, d)| d != done);
        if owed {
            self.last = Some((elapsed, done));
        }
        owed
    }
}

/// How the progress is drawn.
enum Render {
    /// Lines, JSON ones if `json`.
    Lines { json: bool },
    /// A bar, created once the delay has passed.
    Bar,
}

/// What changes as the run goes.
struct State {
    done: u64,
    tally: Tally,
    rule: LineRule,
    bar: Option<indicatif::ProgressBar>,
    /// When the bar's text was last rebuilt, and with what.
    bar_text: Option<(Duration, u64, Tally)>,
    finished: bool,
}

struct Shared {
    task: Task,
    render: Render,
    t0: Instant,
    state: Mutex<State>,
    wake: Condvar,
}

/// The progress of one run: shown or not, as [`Shown`] and stderr say. Its methods take `&self`, so the
/// workers of a campaign share one. Finished on drop.
pub struct Progress {
    shared: Option<Arc<Shared>>,
    heartbeat: Option<JoinHandle<()>>,
}

impl Progress {
    /// Progress that shows nothing.
    pub fn off() -> Progress {
        Progress {
            shared: None,
            heartbeat: None,
        }
    }

    /// The progress of `task`, from now.
    pub fn start(shown: Shown, task: Task) -> Progress {
        let render = match shown {
            Shown::Quiet => return Progress::off(),
            _ if std::io::stderr().is_terminal() => Render::Bar,
            Shown::Text => Render::Lines { json: false },
            Shown::Json => Render::Lines { json: true },
        };
        let lines = matches!(render, Render::Lines { .. });
        let shared = Arc::new(Shared {
            task,
            render,
            t0: Instant::now(),
            state: Mutex::new(State {
                done: 0,
                tally: Tally::default(),
                rule: LineRule::new(task.delay()),
                bar: None,
                bar_text: None,
                finished: false,
            }),
            wake: Condvar::new(),
        });
        let heartbeat = (lines && matches!(task, Task::Campaign { .. })).then(|| {
            let s = Arc::clone(&shared);
            std::thread::spawn(move || s.beat())
        });
        let p = Progress {
            shared: Some(shared),
            heartbeat,
        };
        p.update(|_| {});
        p
    }

    /// The run has done `done` with `tally` so far.
    pub fn set(&self, done: u64, tally: Tally) {
        self.update(|st| {
            st.done = done;
            st.tally = tally;
        });
    }

    /// The run has done `done` more, with `tally` more (a campaign's entry: 1, its failure or none).
    pub fn add(&self, done: u64, tally: Tally) {
        self.update(|st| {
            st.done += done;
            st.tally.failures += tally.failures;
            st.tally.intervals += tally.intervals;
            st.tally.misses += tally.misses;
            st.tally.trips += tally.trips;
        });
    }

    fn update(&self, change: impl FnOnce(&mut State)) {
        let Some(s) = &self.shared else { return };
        let elapsed = s.t0.elapsed();
        if let Ok(mut st) = s.state.lock() {
            if st.finished {
                return;
            }
            change(&mut st);
            s.show(&mut st, elapsed);
        }
    }

    /// The end: the last line if one is owed, the bar cleared.
    pub fn finish(mut self) {
        self.end();
    }

    fn end(&mut self) {
        let Some(s) = self.shared.take() else { return };
        let elapsed = s.t0.elapsed();
        if let Ok(mut st) = s.state.lock() {
            st.finished = true;
            let snap = Snapshot {
                done: st.done,
                tally: st.tally,
                elapsed,
            };
            match s.render {
                Render::Bar => {
                    if let Some(b) = st.bar.take() {
                        b.finish_and_clear();
                    }
                }
                Render::Lines { .. } => {
                    if st.rule.due_at_end(snap.done, elapsed) {
                        s.print(&snap);
                    }
                }
            }
        }
        s.wake.notify_all();
        if let Some(h) = self.heartbeat.take() {
            let _ = h.join();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.end();
    }
}

impl Shared {
    fn show(&self, st: &mut State, elapsed: Duration) {
        let snap = Snapshot {
            done: st.done,
            tally: st.tally,
            elapsed,
        };
        match self.render {
            Render::Lines { .. } => {
                if st.rule.due(snap.done, self.task.total(), elapsed) {
                    self.print(&snap);
                }
            }
            Render::Bar => self.draw(st, &snap),
        }
    }

    fn print(&self, snap: &Snapshot) {
        let line = match self.render {
            Render::Lines { json: true } => json_line(&self.task, snap),
            Render::Lines { json: false } => text_line(&self.task, snap),
            Render::Bar => return,
        };
        // A closed stderr does not end the run.
        let _ = writeln!(std::io::stderr().lock(), "{line}");
    }

    fn draw(&self, st: &mut State, snap: &Snapshot) {
        if snap.elapsed < self.task.delay() {
            return;
        }
        let bar = st.bar.get_or_insert_with(|| self.new_bar(snap.elapsed));
        bar.set_position(snap.done);
        let stale = st.bar_text.is_none_or(|(t, done, tally)| {
            tally != snap.tally || (done != snap.done && snap.elapsed >= t + BAR_TEXT_EVERY)
        });
        if stale {
            let text = match self.task {
                Task::Soak { .. } => count(&self.task, snap.done) + &figures(&self.task, snap),
                Task::Campaign { .. } | Task::Sim { .. } => figures(&self.task, snap)
                    .trim_start_matches(", ")
                    .to_string(),
            };
            bar.set_message(text);
            st.bar_text = Some((snap.elapsed, snap.done, snap.tally));
        }
    }

    fn new_bar(&self, elapsed: Duration) -> indicatif::ProgressBar {
        let unit = match self.task {
            Task::Campaign { .. } => "{pos}/{len} entries ",
            Task::Sim { .. } => "{pos}/{len} ticks ",
            Task::Soak { .. } => "",
        };
        let template = format!(
            "eha {} [{{bar:30}}] {unit}({{percent}} %), {{msg}}, {{elapsed}} elapsed, eta {{eta}}",
            self.task.command()
        );
        let style = indicatif::ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> ");
        let b = indicatif::ProgressBar::new(self.task.total())
            .with_style(style)
            .with_elapsed(elapsed);
        b.enable_steady_tick(Duration::from_millis(500));
        b
    }

    /// A campaign's heartbeat: evaluates the line rule every second until the end.
    fn beat(&self) {
        let Ok(mut st) = self.state.lock() else {
            return;
        };
        while !st.finished {
            let elapsed = self.t0.elapsed();
            self.show(&mut st, elapsed);
            st = match self.wake.wait_timeout(st, HEARTBEAT) {
                Ok((g, _)) => g,
                Err(_) => return,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(secs: f64) -> Duration {
        Duration::from_secs_f64(secs)
    }

    /// Feeds `rule` (done, elapsed) pairs and returns those a line was due at.
    fn lines_at(rule: &mut LineRule, total: u64, feed: &[(u64, f64)]) -> Vec<(u64, f64)> {
        feed.iter()
            .copied()
            .filter(|&(d, t)| rule.due(d, total, s(t)))
            .collect()
    }

    #[test]
    fn a_line_per_tenth() {
        let mut rule = LineRule::new(Duration::ZERO);
        let feed: Vec<(u64, f64)> = (1..=38).map(|d| (d, d as f64 * 0.2)).collect();
        let at: Vec<u64> = lines_at(&mut rule, 38, &feed).iter().map(|p| p.0).collect();
        // 38 entries: the tenths are reached at 4, 8, 12, 16, 19, 23, 27, 31, 35, 38.
        assert_eq!(at, [4, 8, 12, 16, 19, 23, 27, 31, 35, 38]);
        assert!(!rule.due_at_end(38, s(7.7)), "the 100 % line was printed");
    }

    #[test]
    fn tenths_crossed_together_give_one_line() {
        let mut rule = LineRule::new(Duration::ZERO);
        assert_eq!(
            lines_at(&mut rule, 100, &[(5, 1.0), (35, 2.0), (36, 3.0), (40, 4.0)]),
            [(35, 2.0), (40, 4.0)]
        );
    }

    #[test]
    fn a_line_per_minute_when_tenths_are_slow() {
        let mut rule = LineRule::new(Duration::ZERO);
        // 1000 entries, one every 10 s: a tenth takes 1000 s, so the minute rules.
        let feed: Vec<(u64, f64)> = (0..=30).map(|i| (i, i as f64 * 10.0)).collect();
        assert_eq!(
            lines_at(&mut rule, 1000, &feed),
            [
                (6, 60.0),
                (12, 120.0),
                (18, 180.0),
                (24, 240.0),
                (30, 300.0)
            ]
        );
        // Nothing done yet still gives the minute line.
        let mut idle = LineRule::new(Duration::ZERO);
        assert!(!idle.due(0, 10, s(59.9)));
        assert!(idle.due(0, 10, s(60.0)));
        // A tenth resets the minute.
        let mut r = LineRule::new(Duration::ZERO);
        assert!(r.due(1, 10, s(50.0)));
        assert!(!r.due(1, 10, s(109.0)));
        assert!(r.due(1, 10, s(110.0)));
    }

    #[test]
    fn nothing_before_the_delay_and_a_last_line_after_it() {
        let mut short = LineRule::new(SIM_DELAY);
        assert!(!short.due(500, 1000, s(1.0)));
        assert!(!short.due(1000, 1000, s(1.9)));
        assert!(!short.due_at_end(1000, s(1.9)), "a short sim stays silent");
        let mut long = LineRule::new(SIM_DELAY);
        assert!(!long.due(50, 1000, s(1.0)));
        assert!(long.due(230, 1000, s(2.0)), "the tenths reached so far");
        assert!(!long.due(250, 1000, s(2.5)));
        assert!(long.due(300, 1000, s(2.6)));
        assert!(long.due_at_end(310, s(2.7)), "the run moved since");
        assert!(!long.due_at_end(310, s(2.8)));
        let mut empty = LineRule::new(Duration::ZERO);
        assert!(empty.due(0, 0, Duration::ZERO), "an empty campaign is done");
    }

    #[test]
    fn text_lines_read_as_documented() {
        let snap = |done, tally, t| Snapshot {
            done,
            tally,
            elapsed: s(t),
        };
        let failures = Tally {
            failures: 2,
            ..Tally::default()
        };
        assert_eq!(
            text_line(&Task::Campaign { entries: 38 }, &snap(19, failures, 4.1)),
            "eha campaign: 19/38 entries (50 %), 2 failures, 4.1 s elapsed, eta 4.1 s"
        );
        assert_eq!(
            text_line(
                &Task::Campaign { entries: 38 },
                &snap(0, Tally::default(), 60.0)
            ),
            "eha campaign: 0/38 entries (0 %), 0 failures, 60.0 s elapsed, eta unknown"
        );
        let sim = Task::Sim {
            ticks: 300_000,
            period_ns: 100_000,
        };
        assert_eq!(
            text_line(&sim, &snap(120_000, Tally::default(), 2.0)),
            "eha sim: 120000/300000 ticks (40 %), 12.0/30.0 s simulated, 2.0 s elapsed, eta 3.0 s"
        );
        let soak = Task::Soak {
            duration_ms: 3_600_000,
        };
        let t = Tally {
            intervals: 6,
            misses: 1,
            trips: 0,
            ..Tally::default()
        };
        assert_eq!(
            text_line(&soak, &snap(60_000, t, 61.2)),
            "eha soak: 60.0/3600.0 s run (1 %), 6 intervals, 1 misses, 0 trips, 61.2 s elapsed, eta 3540.0 s"
        );
    }

    #[test]
    fn json_lines_are_one_object_each() {
        let snap = Snapshot {
            done: 38,
            tally: Tally {
                failures: 3,
                ..Tally::default()
            },
            elapsed: s(7.25),
        };
        let v: serde_json::Value =
            serde_json::from_str(&json_line(&Task::Campaign { entries: 38 }, &snap)).unwrap();
        let p = &v["progress"];
        assert_eq!(p["command"], "campaign");
        assert_eq!(
            (p["done"].as_u64(), p["total"].as_u64()),
            (Some(38), Some(38))
        );
        assert_eq!(
            (p["percent"].as_u64(), p["failures"].as_u64()),
            (Some(100), Some(3))
        );
        assert_eq!(p["elapsed_s"].as_f64(), Some(7.25));
        assert_eq!(p["eta_s"].as_f64(), Some(0.0));
        let none = Snapshot { done: 0, ..snap };
        let v: serde_json::Value =
            serde_json::from_str(&json_line(&Task::Campaign { entries: 38 }, &none)).unwrap();
        assert!(v["progress"]["eta_s"].is_null());
    }

    #[test]
    fn quiet_progress_is_off() {
        let p = Progress::start(Shown::Quiet, Task::Campaign { entries: 3 });
        assert!(p.shared.is_none());
        p.add(1, Tally::default());
        p.finish();
        assert_eq!(Shown::of(true, true), Shown::Quiet);
        assert_eq!(Shown::of(false, true), Shown::Json);
        assert_eq!(Shown::of(false, false), Shown::Text);
    }
}
