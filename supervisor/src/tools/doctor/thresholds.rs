//! `eha doctor`'s recommendations: from the measured wake-up latency, the interlock's timing thresholds
//! (`[interlock]` of a scenario, `rt_core::contract::interlock::InterlockPolicy`, whose doc comment gives the
//! reasons for the defaults). Each names the measured figure, the formula and the default:
//! - `watchdog_ticks` and `stale_sample_ticks` = max(2, ceil(max wake-up latency / period) * 2): a wake-up
//!   as late as the worst one measured makes ceil(max / period) commands late in a row; twice that keeps the
//!   watchdog from tripping on the host alone (the default 10 is twice the longest run of late commands seen
//!   while designing). At least 2, the policy's lower bound; at most its upper bound 10000.
//! - `heartbeat_deadline_ms` = max(10, ceil(5 * max wake-up latency in ms)): statuses come at 1 kHz, so 10
//!   ms is 10 missed heartbeats; five times the worst stall is the defaults' margin (100 ms = 5 x 20 ms).
//! - `supervisor_deadline_ms` = ceil(2.5 * heartbeat_deadline_ms): the defaults' ratio (250 / 100): the
//!   processes, the last line, must not trip before the supervisor's own deadline would have.
//!
//! A short measurement under-samples rare stalls (host stalls of 10-20 ms come minutes apart on a shared
//! VM): recommendations below the defaults are stated as such, and should be confirmed by a long `eha bench`
//! or soak before a scenario lowers them.

use rt_core::contract::interlock::InterlockPolicy;
use rt_core::units::Ns;
use serde::Serialize;

use super::measure::LatencyRun;

/// A setting the doctor recommends from what it measured: an `[interlock]` key of a scenario.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Recommendation {
    /// The `[interlock]` key, e.g. `watchdog_ticks`.
    pub name: String,
    /// The recommended value, as it would be written in the scenario.
    pub value: String,
    /// The same as a number (ticks or ms, as the key's unit).
    pub value_num: u64,
    /// The policy's built-in default.
    pub default: u64,
    /// The measured figure the value comes from.
    pub measured: String,
    /// How the value is computed.
    pub formula: String,
    pub reason: String,
}

/// Recommended interlock thresholds from the measured wake-up latency (formulas in the module doc); none
/// without a measurement.
pub fn recommendations(latency: Option<&LatencyRun>) -> Vec<Recommendation> {
    let Some(run) = latency.filter(|r| r.summary.count > 0) else {
        return Vec::new();
    };
    let defaults = InterlockPolicy::default();
    let max_ns = run.summary.max_ns;
    let period_ns = run.period_ns.max(1);
    let measured = format!(
        "max wake-up latency {} over {} wake-ups at period {} ({} missed periods)",
        Ns(max_ns),
        run.summary.count,
        Ns(period_ns),
        run.summary.missed
    );
    let sampling = format!(
        "{:.1} s of measurement under-samples rare host stalls (10-20 ms on a shared VM, minutes apart)",
        run.elapsed_ns as f64 / 1e9
    );
    let compare = |value: u64, default: u64| {
        if value < default {
            format!(
                "below the default {default}: confirm with a long `eha bench` or soak before lowering it, {sampling}"
            )
        } else if value > default {
            format!("above the default {default}: this host's stalls would trip the default; {sampling}")
        } else {
            format!("equal to the default; {sampling}")
        }
    };
    let late_in_a_row = max_ns.div_ceil(period_ns);
    let ticks = (late_in_a_row.saturating_mul(2)).clamp(2, 10_000);
    let tick_formula = format!(
        "max(2, ceil({} / {}) * 2) = max(2, {late_in_a_row} * 2), at most 10000",
        Ns(max_ns),
        Ns(period_ns)
    );
    let max_ms = max_ns as f64 / 1e6;
    let heartbeat = ((5.0 * max_ms).ceil() as u64).clamp(10, 60_000);
    let supervisor = (heartbeat * 5).div_ceil(2).min(60_000);
    let mut out = vec![
        Recommendation {
            name: "watchdog_ticks".into(),
            value: ticks.to_string(),
            value_num: ticks,
            default: defaults.watchdog_ticks.into(),
            measured: measured.clone(),
            formula: tick_formula.clone(),
            reason: format!(
                "a wake-up as late as the worst measured makes {late_in_a_row} commands late in a row; twice that keeps the plant's watchdog off the host's own lateness; {}",
                compare(ticks, defaults.watchdog_ticks.into())
            ),
        },
        Recommendation {
            name: "stale_sample_ticks".into(),
            value: ticks.to_string(),
            value_num: ticks,
            default: defaults.stale_sample_ticks.into(),
            measured: measured.clone(),
            formula: tick_formula,
            reason: format!(
                "the controller's stale-sample monitor sees the same lateness from the other side; {}",
                compare(ticks, defaults.stale_sample_ticks.into())
            ),
        },
        Recommendation {
            name: "heartbeat_deadline_ms".into(),
            value: heartbeat.to_string(),
            value_num: heartbeat,
            default: defaults.heartbeat_deadline_ms.into(),
            measured: measured.clone(),
            formula: format!("max(10, ceil(5 * {max_ms:.3} ms)), at most 60000"),
            reason: format!(
                "statuses come at 1 kHz (10 ms = 10 missed heartbeats); five times the worst stall, the defaults' margin; the supervisor runs at normal priority, whose latency this SCHED_FIFO loop does not measure; {}",
                compare(heartbeat, defaults.heartbeat_deadline_ms.into())
            ),
        },
        Recommendation {
            name: "supervisor_deadline_ms".into(),
            value: supervisor.to_string(),
            value_num: supervisor,
            default: defaults.supervisor_deadline_ms.into(),
            measured,
            formula: format!("ceil(2.5 * heartbeat_deadline_ms {heartbeat})"),
            reason: format!(
                "the defaults' ratio 250/100: the processes, the last line, go safe after the supervisor's own deadline would have tripped; {}",
                compare(supervisor, defaults.supervisor_deadline_ms.into())
            ),
        },
    ];
    out.retain(|r| r.value_num > 0);
    out
}

#[cfg(test)]
mod tests {
    use super::super::measure::HIST_HIGHEST_NS;
    use super::*;
    use latency::LatencyHist;
    use rt_core::os::{self, RtRequest};

    fn run_with_max(max_ns: u64, period_ns: u64) -> LatencyRun {
        let mut h = LatencyHist::new(HIST_HIGHEST_NS);
        h.record(1_000);
        h.record(max_ns);
        LatencyRun {
            period_ns,
            cycles: 2,
            elapsed_ns: 2_000_000_000,
            cpu: None,
            policy: "SCHED_OTHER".into(),
            rt_setup: os::apply_to_current_thread(&RtRequest::default()),
            summary: h.summary(),
        }
    }

    fn rec<'a>(r: &'a [Recommendation], name: &str) -> &'a Recommendation {
        r.iter().find(|x| x.name == name).expect(name)
    }

    #[test]
    fn recommendations_follow_their_formulas() {
        // max 250 us at 100 us: 3 late in a row, twice that = 6; heartbeat max(10, ceil(1.25)) = 10 ms.
        let r = recommendations(Some(&run_with_max(250_000, 100_000)));
        let max = run_with_max(250_000, 100_000).summary.max_ns;
        let late = max.div_ceil(100_000);
        assert_eq!(rec(&r, "watchdog_ticks").value_num, (late * 2).max(2));
        assert_eq!(rec(&r, "stale_sample_ticks").value_num, (late * 2).max(2));
        assert_eq!(rec(&r, "heartbeat_deadline_ms").value_num, 10);
        assert_eq!(rec(&r, "supervisor_deadline_ms").value_num, 25);
        assert_eq!(rec(&r, "watchdog_ticks").default, 10);
        assert!(rec(&r, "watchdog_ticks")
            .reason
            .contains("below the default"));
        assert!(rec(&r, "watchdog_ticks").reason.contains("under-samples"));
        // A 20 ms stall: 200 late in a row -> 400 ticks; heartbeat ceil(5 * 20) = 100 ms; supervisor 250.
        let r = recommendations(Some(&run_with_max(20_000_000, 100_000)));
        let max = run_with_max(20_000_000, 100_000).summary.max_ns;
        assert_eq!(
            rec(&r, "watchdog_ticks").value_num,
            max.div_ceil(100_000) * 2
        );
        let hb = ((5.0 * max as f64 / 1e6).ceil() as u64).max(10);
        assert_eq!(rec(&r, "heartbeat_deadline_ms").value_num, hb);
        assert_eq!(
            rec(&r, "supervisor_deadline_ms").value_num,
            (hb * 5).div_ceil(2)
        );
        // A tiny latency still gives the policy's lower bound.
        let r = recommendations(Some(&run_with_max(1_500, 100_000)));
        assert_eq!(rec(&r, "watchdog_ticks").value_num, 2);
        assert!(recommendations(None).is_empty());
    }

    #[test]
    fn recommended_values_pass_the_policy_validation() {
        for max in [1_000, 150_000, 5_000_000, 900_000_000] {
            let r = recommendations(Some(&run_with_max(max, 100_000)));
            let p = InterlockPolicy {
                watchdog_ticks: rec(&r, "watchdog_ticks").value_num as u32,
                stale_sample_ticks: rec(&r, "stale_sample_ticks").value_num as u32,
                heartbeat_deadline_ms: rec(&r, "heartbeat_deadline_ms").value_num as u32,
                supervisor_deadline_ms: rec(&r, "supervisor_deadline_ms").value_num as u32,
                ..InterlockPolicy::default()
            };
            assert!(p.validate(1.0).is_ok(), "{max}: {p:?}");
        }
    }
}
