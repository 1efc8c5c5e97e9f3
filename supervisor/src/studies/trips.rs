//! Interlock events for the report, the same in every mode: a layer's trip, the fault it answers (its
//! injection tick, or the plant watchdog's first late tick), and its attribution by the decision table of
//! `rt_core::contract::interlock::attribute`.

use plant_proc::faults::PlantFault;
use rt_core::contract::interlock::{attribute, Attribution, Trip, TripContext};
use rt_core::contract::payloads::{InterlockLayer, InterlockReason};
use rt_core::contract::process_faults::{ProcessFaultKind, ProcessFaultPlan};
use rt_core::contract::scenario::{tick_of, Scenario};

use crate::outputs::report::InterlockEvent;

/// What the attribution of a run's trips looks at.
pub struct TripInputs<'a> {
    pub scenario: &'a Scenario,
    pub plan: &'a ProcessFaultPlan,
    pub period_ns: u64,
    /// The ticks at which the plant held an older command (late), increasing.
    pub late: &'a [u64],
    /// The tick at which the plant's state diverged, if it did: that trip and every later one are the
    /// divergence's.
    pub diverged_at: Option<u64>,
}

impl TripInputs<'_> {
    /// The newest injected fault (plant or process) at or before `tick`: (injection tick, is a process
    /// fault).
    pub fn injected_before(&self, tick: u64) -> Option<(u64, bool)> {
        self.scenario
            .faults
            .iter()
            .filter_map(|f| {
                let t = tick_of(f.t_s, self.period_ns);
                let process = ProcessFaultKind::from_name(&f.kind).is_some();
                let plant = f.kind.parse::<PlantFault>().is_ok();
                (t <= tick && (process || plant)).then_some((t, process))
            })
            .max_by_key(|&(t, _)| t)
    }

    /// What nothing else explains: in a run whose plant diverged, the divergence (a diverging integration
    /// swings wildly before it turns non-finite, and monitors trip on that), else `unexplained`.
    fn unexplained(&self) -> Attribution {
        if self.diverged_at.is_some() {
            Attribution::PlantDiverged
        } else {
            Attribution::Unexplained
        }
    }

    /// Late commands among the `window` ticks up to `tick`.
    fn late_within(&self, tick: u64, window: u64) -> bool {
        let lo = tick.saturating_sub(window);
        let i = self.late.partition_point(|&t| t < lo);
        self.late.get(i).is_some_and(|&t| t <= tick)
    }

    /// The report's event for `trip` (`reason`: the name to print).
    pub fn event(
        &self,
        trip: &Trip,
        reason: String,
        process: Option<&str>,
        host_stall: bool,
    ) -> InterlockEvent {
        let injected = self.injected_before(trip.trip_tick);
        let process_event = trip.layer == InterlockLayer::Supervisor
            || trip.reason == InterlockReason::SupervisorLost;
        let ctx = TripContext {
            process_fault_injected: injected.is_some_and(|(_, p)| p)
                || self.plan.any_at(trip.fault_tick),
            plant_fault_injected: injected.is_some_and(|(_, p)| !p),
            host_stall,
            commands_late: trip.reason == InterlockReason::PlantWatchdog
                || self.late_within(trip.trip_tick, 10),
            process_event,
            plant_diverged: self.diverged_at.is_some_and(|d| d <= trip.trip_tick),
        };
        let attribution = match attribute(&ctx) {
            Attribution::Unexplained => self.unexplained(),
            a => a,
        };
        InterlockEvent {
            reason,
            layer: trip.layer.as_str().to_string(),
            process: process.map(str::to_string),
            fault_tick: Some(trip.fault_tick),
            trip_tick: trip.trip_tick,
            detection_latency_ticks: Some(trip.latency_ticks()),
            first: false,
            attribution: attribution.as_str().to_string(),
            host_stall,
            plant_wake_late_ns: None,
            control_wake_late_ns: None,
            supervisor_latency_ns: None,
        }
    }

    /// A controller-layer trip latched at `trip_tick` by monitor `code_name`: its fault tick is the newest
    /// injected fault's tick before it, or else `fault_tick` (the first tick its condition held, e.g. the
    /// first skipped tick of a stale sample), or else the trip tick.
    pub fn controller_event(
        &self,
        code_name: &str,
        code: u32,
        fault_tick: Option<u64>,
        trip_tick: u64,
    ) -> InterlockEvent {
        let fault_tick = self
            .injected_before(trip_tick)
            .map(|(t, _)| t)
            .or(fault_tick)
            .unwrap_or(trip_tick);
        let trip = Trip {
            reason: InterlockReason::ControllerFault,
            layer: InterlockLayer::Controller,
            detail: code,
            fault_tick,
            trip_tick,
        };
        let mut e = self.event(&trip, code_name.to_string(), Some("control"), false);
        if self.injected_before(trip_tick).is_none()
            && !self.late_within(trip_tick, 10)
            && self.diverged_at.is_none_or(|d| d > trip_tick)
        {
            e.attribution = self.unexplained().as_str().into();
        }
        e
    }
}

/// The process a supervisor-layer trip names, from its role detail (1 plant, 2 controller).
pub fn role_name(role: u32) -> Option<&'static str> {
    match role {
        1 => Some("plant"),
        2 => Some("control"),
        _ => None,
    }
}
