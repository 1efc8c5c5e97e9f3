//! `report.json`: the keys every mode writes (docs/DESIGN.md section 5). Later tools and checks
//! read them; `schema_version` moves when a key changes meaning.

use serde::Serialize;

/// Version of the report's layout. 2: `result` may be `ran` (no bound declared), `checks`, `faults` and
/// `divergence` added, metrics of a diverged run are null.
pub const SCHEMA_VERSION: u32 = 2;

/// `result`: every check evaluated against a declared bound passed (at least one was).
pub const RESULT_PASS: &str = "pass";
/// `result`: a check failed, or the run itself failed (the plant diverged, records incomplete, a process
/// hung, interrupted); `failures` says why. Exit 1.
pub const RESULT_FAIL: &str = "fail";
/// `result`: the run completed and nothing failed, but no bound was declared (or none applied), so nothing
/// was checked beyond the default rule that a trip fails the run. Exit 0.
pub const RESULT_RAN: &str = "ran";

/// The result of a run from its failures and its checks.
pub fn result_of(failures: &[String], checks: &[Check]) -> &'static str {
    if !failures.is_empty() || checks.iter().any(|c| !c.passed()) {
        RESULT_FAIL
    } else if checks.iter().any(|c| c.declared) {
        RESULT_PASS
    } else {
        RESULT_RAN
    }
}

/// The plant's state turned non-finite: the run's physics stopped at `tick`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DivergenceReport {
    /// The first tick whose state holds a NaN or an infinity (the plant's `plant-diverged` trip tick).
    pub tick: u64,
    pub t_s: f64,
    /// The first non-finite state variable (plant-proc's state order), `unknown` if the plant did not say.
    pub signal: String,
}

impl DivergenceReport {
    /// The failure line: `plant diverged at tick k (signal)`.
    pub fn message(&self) -> String {
        format!("plant diverged at tick {} ({})", self.tick, self.signal)
    }
}

/// What a check measured: a number, a count, a description, or nothing (with why).
#[derive(Debug, Clone, PartialEq)]
pub enum Measured {
    Number(f64),
    Count(u64),
    Text(String),
    /// Nothing to measure (JSON null); the text says why (`never settled`, `no sample`).
    Missing(&'static str),
}

impl Measured {
    /// As the summary prints it.
    pub fn text(&self) -> String {
        match self {
            Measured::Number(v) => super::fixed(*v, 4),
            Measured::Count(n) => n.to_string(),
            Measured::Text(t) => t.clone(),
            Measured::Missing(why) => (*why).to_string(),
        }
    }
}

impl Serialize for Measured {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Measured::Number(v) => s.serialize_f64(*v),
            Measured::Count(n) => s.serialize_u64(*n),
            Measured::Text(t) => s.serialize_str(t),
            Measured::Missing(_) => s.serialize_none(),
        }
    }
}

/// A check's bound.
#[derive(Debug, Clone, PartialEq)]
pub enum Bound {
    /// measured <= the bound.
    Max(f64),
    /// |measured| <= the bound.
    AbsMax(f64),
    /// measured <= the bound, a count.
    MaxCount(u64),
    /// A condition in words (`no trip`, `trip`, `detected by the plant layer`).
    Is(String),
}

impl Bound {
    /// The condition as the summary prints it, with the unit.
    pub fn condition(&self, unit: Option<&str>) -> String {
        let u = unit.map_or(String::new(), |u| format!(" {u}"));
        match self {
            Bound::Max(b) => format!("<= {b}{u}"),
            Bound::AbsMax(b) => format!("|x| <= {b}{u}"),
            Bound::MaxCount(b) => format!("<= {b}{u}"),
            Bound::Is(t) => t.clone(),
        }
    }
}

impl Serialize for Bound {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Bound::Max(b) | Bound::AbsMax(b) => s.serialize_f64(*b),
            Bound::MaxCount(b) => s.serialize_u64(*b),
            Bound::Is(t) => s.serialize_str(t),
        }
    }
}

/// One evaluated criterion (report.json `checks`): what was measured where, against which bound, and
/// whether it passed.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// `steady_state_error`, `settling_time`, `overshoot`, `hold_error`, `tracking_rms`, `interlock`,
    /// `trip_layer`, `detection_latency`, `error_after_fault`.
    pub name: &'static str,
    /// Where it was measured (`set point 1 (step to 13.5 deg at 0.2 s)`); None: over the run.
    pub at: Option<String>,
    pub measured: Measured,
    pub unit: Option<&'static str>,
    pub bound: Bound,
    /// Pass or fail.
    pub pass: bool,
    /// The bound was declared by the scenario (false: the default rule that a trip fails the run). A run
    /// passes only when at least one declared check was evaluated.
    pub declared: bool,
}

impl Check {
    pub fn passed(&self) -> bool {
        self.pass
    }
    /// `pass` or `fail`.
    pub fn result(&self) -> &'static str {
        if self.pass {
            RESULT_PASS
        } else {
            RESULT_FAIL
        }
    }
    /// The condition with its unit (`<= 0.5 s`).
    pub fn condition(&self) -> String {
        self.bound.condition(self.unit)
    }
    /// The failure line of a failed check: `<at>: <name> <measured> <unit>, expected <condition>`.
    pub fn failure_line(&self) -> String {
        let at = self.at.as_ref().map_or(String::new(), |a| format!("{a}: "));
        let unit = match (&self.measured, self.unit) {
            (Measured::Number(_) | Measured::Count(_), Some(u)) => format!(" {u}"),
            _ => String::new(),
        };
        format!(
            "{at}{} {}{unit}, expected {}",
            self.name.replace('_', " "),
            self.measured.text(),
            self.condition()
        )
    }
}

impl Serialize for Check {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("Check", 8)?;
        st.serialize_field("name", self.name)?;
        st.serialize_field("at", &self.at)?;
        st.serialize_field("measured", &self.measured)?;
        st.serialize_field("unit", &self.unit)?;
        st.serialize_field("bound", &self.bound)?;
        st.serialize_field("condition", &self.condition())?;
        st.serialize_field("result", self.result())?;
        st.serialize_field("declared", &self.declared)?;
        st.end()
    }
}

/// One injected fault of the scenario (report.json `faults`): as scheduled, and when it took effect.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultReport {
    pub kind: String,
    /// `plant` (a physical or sensor fault of the plant model) or `process` (a process, timing or command
    /// fault of the run).
    pub class: &'static str,
    /// As scheduled: time, magnitude, duration (null: the kind's default).
    pub t_s: f64,
    pub magnitude: f64,
    pub duration_s: Option<f64>,
    /// The tick of `t_s`.
    pub scheduled_tick: u64,
    /// The tick at which it took effect: a plant fault, the first tick whose interval it changes (from the
    /// plant's records: its fault mask); a process fault, its scheduled tick on the logical timeline, or in
    /// real time for a signal (kill, hang) the plant's tick when the supervisor delivered it. Null: it never
    /// took effect (the plant had diverged, or the run ended first).
    pub effective_tick: Option<u64>,
    /// Max |error| of the controlled variable from the effective tick to the end of the run, deg (null
    /// when it never took effect, or the plant diverged).
    pub max_error_after_deg: Option<f64>,
}

/// One trip of the interlock, as docs/DESIGN.md section 4 records it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InterlockEvent {
    /// What was detected: the interlock reason (`plant-watchdog`, `child-exited`, `supervisor-lost`, ...)
    /// or, for the controller layer, its monitor's fault code (`overcurrent`, `stale_sample`, ...).
    pub reason: String,
    /// The layer that detected it: `plant`, `controller` or `supervisor`.
    pub layer: String,
    /// The process concerned, where the reason names one (`plant`, `control`), else null.
    pub process: Option<String>,
    /// The tick at which the fault took effect (an injected fault: its injection tick; the plant watchdog:
    /// the first late tick).
    pub fault_tick: Option<u64>,
    /// The tick at which the safe state was commanded.
    pub trip_tick: u64,
    /// trip_tick - fault_tick.
    pub detection_latency_ticks: Option<u64>,
    /// True for the first detection of the run's first fault (the earliest trip; ties to the plant).
    pub first: bool,
    /// What the trip is attributed to: `host_stall`, `commands_late`, `process_failure`, `plant_fault`,
    /// `unexplained`.
    pub attribution: String,
    /// Real time: a host stall was under way (the plant woke a period or more late within the watchdog
    /// window before the trip). False in logical runs.
    pub host_stall: bool,
    /// Real time: each process's newest wake-up lateness when the supervisor learnt of the trip, ns (null in
    /// logical runs, or when that process had gone).
    pub plant_wake_late_ns: Option<u64>,
    pub control_wake_late_ns: Option<u64>,
    /// Real time, supervisor layer: how long after the fault's wall-clock time the supervisor latched, ns
    /// (a timing figure: reported, never asserted).
    pub supervisor_latency_ns: Option<u64>,
}

/// The interlock's part of the report.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct InterlockReport {
    pub tripped: bool,
    /// The first trip's reason, layer and ticks (null when none).
    pub reason: Option<String>,
    pub layer: Option<String>,
    pub fault_tick: Option<u64>,
    pub trip_tick: Option<u64>,
    /// Every trip, in order.
    pub events: Vec<InterlockEvent>,
}

impl InterlockReport {
    /// The report of `events`, sorted by trip tick (ties: plant, controller, supervisor); the first is
    /// marked.
    pub fn from_events(mut events: Vec<InterlockEvent>) -> InterlockReport {
        let rank = |l: &str| match l {
            "plant" => 0,
            "controller" => 1,
            _ => 2,
        };
        events.sort_by_key(|e| (e.trip_tick, rank(&e.layer)));
        for (i, e) in events.iter_mut().enumerate() {
            e.first = i == 0;
        }
        let first = events.first().cloned();
        InterlockReport {
            tripped: first.is_some(),
            reason: first.as_ref().map(|e| e.reason.clone()),
            layer: first.as_ref().map(|e| e.layer.clone()),
            fault_tick: first.as_ref().and_then(|e| e.fault_tick),
            trip_tick: first.as_ref().map(|e| e.trip_tick),
            events,
        }
    }
}

/// The largest residuals of the controller's cross-checks over the ticks they checked (in-process runs:
/// the controller's monitors are in the supervisor's process; null in the other modes).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MonitorPeaksReport {
    /// Max |compliance-compensated surface angle from the jack sensor - surface-angle sensor|, deg.
    pub peak_disagreement_deg: f64,
    /// Max |low-passed flow residual of the high-pressure chamber|, m3/s (inhibited ticks not counted).
    pub peak_flow_residual_m3_s: f64,
}

/// Counters every mode reports (0 where a mode cannot have them: in-process nothing is ever late).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct Counters {
    pub late_commands: u64,
    pub controller_skips: u64,
    /// Host stalls: the plant's wakes a period or more late (those the controller caused excepted) and the
    /// controller's own.
    pub stalls: u64,
    pub stall_ns_total: u64,
    pub overruns: u64,
    /// The controller's ticks whose compute ended more than a period after the sample's publication.
    pub controller_overruns: u64,
    /// The plant's periods missed because the controller computed past the plant's release (late wakes and
    /// ticks ending late): the controller's overruns as the plant saw them, not host stalls nor the plant's.
    pub plant_misses_by_controller: u64,
    pub dropped_records: u64,
}
