//! `report.json`: the keys every mode writes (DESIGN.md section 5, issue 4's list). Later tools and checks
//! read them; `schema_version` moves when a key changes meaning.

use serde::Serialize;

/// Version of the report's layout.
pub const SCHEMA_VERSION: u32 = 1;

/// One trip of the interlock.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InterlockEvent {
    /// What was detected (a fault code's name, e.g. `overcurrent`, `command_watchdog`).
    pub reason: String,
    /// The first layer that detected it: `plant`, `controller` or `supervisor`.
    pub layer: String,
    /// The tick at which the fault took effect (an injected fault: its injection tick; the plant watchdog:
    /// the first late tick).
    pub fault_tick: Option<u64>,
    /// The tick at which the safe state was commanded.
    pub trip_tick: u64,
    /// trip_tick - fault_tick.
    pub detection_latency_ticks: Option<u64>,
    /// What the trip is attributed to: `process_failure`, `commands_late`, `host_stall`, `fault`.
    pub attribution: String,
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
    pub fn from_events(events: Vec<InterlockEvent>) -> InterlockReport {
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
    pub stalls: u64,
    pub stall_ns_total: u64,
    pub overruns: u64,
    pub dropped_records: u64,
}
