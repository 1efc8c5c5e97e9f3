//! `report.json`: the keys every mode writes (DESIGN.md section 5, issue 4's list). Later tools and checks
//! read them; `schema_version` moves when a key changes meaning.

use serde::Serialize;

/// Version of the report's layout.
pub const SCHEMA_VERSION: u32 = 1;

/// One trip of the interlock, as DESIGN.md section 4 records it.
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
