//! report.json `faults`: every injected fault of the scenario as scheduled, the tick it took effect, and the
//! controlled variable's worst error after it. The same in every mode: a plant fault's effect is read from
//! the plant's records (its fault mask, exact at every tick), a process fault's from the logical timeline or,
//! in real time, from the supervisor's delivery of its signal.

use plant_proc::faults::PlantFault;
use rt_core::contract::process_faults::ProcessFaultKind;
use rt_core::contract::scenario::{tick_of, Scenario};

use crate::outputs::report::FaultReport;
use crate::running::guard::Delivered;

/// The plant's fault mask at tick `k` from its changes `(tick, mask)` (increasing ticks; 0 before the
/// first).
fn mask_at(changes: &[(u64, u64)], k: u64) -> u64 {
    let i = changes.partition_point(|&(t, _)| t <= k);
    i.checked_sub(1).map_or(0, |i| changes[i].1)
}

/// What the faults' report is made of.
pub struct FaultInputs<'a> {
    pub scenario: &'a Scenario,
    pub period_ns: u64,
    /// The plant's fault mask where it changed, `(tick, mask)`, from the records of every tick.
    pub fault_mask: &'a [(u64, u64)],
    /// Real time: the signals the supervisor delivered (empty otherwise).
    pub delivered: &'a [Delivered],
    pub realtime: bool,
    /// The plant diverged at this tick: nothing takes effect on its physics from then on, and no error is
    /// measured.
    pub diverged_at: Option<u64>,
    /// (t_s, target, controlled variable) of the trace, deg.
    pub series: (&'a [f64], &'a [f64], &'a [f64]),
}

/// One entry per scenario fault, in the scenario's order.
pub fn fault_reports(x: &FaultInputs<'_>) -> Vec<FaultReport> {
    let (t, target, measured) = x.series;
    x.scenario
        .faults
        .iter()
        .map(|f| {
            let scheduled = tick_of(f.t_s, x.period_ns);
            let (class, effective) = match ProcessFaultKind::from_name(&f.kind) {
                Some(kind) => {
                    let effective = if x.realtime && kind.is_signal() {
                        x.delivered
                            .iter()
                            .find(|d| d.kind == f.kind && d.tick == scheduled)
                            .map(|d| d.delivered_tick)
                    } else {
                        Some(scheduled)
                    };
                    ("process", effective)
                }
                None => {
                    let bit = f
                        .kind
                        .parse::<PlantFault>()
                        .map_or(0, |p| 1u64 << (p as u32));
                    let stopped = x.diverged_at.is_some_and(|d| d <= scheduled);
                    let on = bit != 0 && mask_at(x.fault_mask, scheduled) & bit != 0;
                    ("plant", (on && !stopped).then_some(scheduled))
                }
            };
            let max_error_after_deg = match (effective, x.diverged_at) {
                (Some(k), None) => {
                    let t0 = crate::studies::sim::tick_time_s(k, x.period_ns);
                    t.iter()
                        .zip(target.iter().zip(measured))
                        .filter(|(ts, _)| **ts >= t0 - 1e-12)
                        .map(|(_, (a, b))| (b - a).abs())
                        .filter(|e| e.is_finite())
                        .fold(None, |m: Option<f64>, e| Some(m.map_or(e, |m| m.max(e))))
                }
                _ => None,
            };
            FaultReport {
                kind: f.kind.clone(),
                class,
                t_s: f.t_s,
                magnitude: f.magnitude,
                duration_s: f.duration_s,
                scheduled_tick: scheduled,
                effective_tick: effective,
                max_error_after_deg,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mask_at_a_tick_is_the_newest_change_at_or_before_it() {
        let c = [(10, 0b100), (20, 0b110), (30, 0)];
        assert_eq!(mask_at(&c, 0), 0);
        assert_eq!(mask_at(&c, 9), 0);
        assert_eq!(mask_at(&c, 10), 0b100);
        assert_eq!(mask_at(&c, 25), 0b110);
        assert_eq!(mask_at(&c, 30), 0);
        assert_eq!(mask_at(&[], 5), 0);
    }
}
