//! One built-in scenario per fault kind of the catalogue (`fault-<kind>`, e.g. `fault-controller-kill`),
//! each with its declared expectation: detected by which layer within how many ticks (of 100 us: a run at
//! another `--rate` checks the same time), or tolerated within which tracking error. They share one base:
//! the paper's flight condition (5000 m, 500 km/h), the surface trimmed at 8 deg, a step to 10 deg at
//! 0.1 s, the fault at 0.4 s (in the hold), 1 s in all. `eha sim` and `eha run` check the expectation; a
//! test runs every one in process.

/// What a fault scenario must show.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Expectation {
    /// A trip detected by `layer` within `within` ticks of the fault.
    Trip { layer: &'static str, within: u64 },
    /// No trip; the controlled variable stays within `max_error_deg` of the set point after the fault.
    Tolerated { max_error_deg: f64 },
}

/// One entry: kind, magnitude, duration (s, optional), expectation, and why.
pub struct FaultCase {
    pub kind: &'static str,
    pub magnitude: f64,
    pub duration_s: Option<f64>,
    pub expect: Expectation,
    pub why: &'static str,
}

use Expectation::*;

/// The catalogue's cases (docs/FAULTS.md).
pub const CASES: &[FaultCase] = &[
    FaultCase { kind: "motor_phase_open", magnitude: 1.0, duration_s: None, expect: Tolerated { max_error_deg: 0.3 }, why: "one phase open: the loops run on two; a torque ripple, detected or not depending on the load" },
    FaultCase { kind: "motor_inter_turn_short", magnitude: 0.2, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "shorted turns brake the rotor; the speed loop fights it" },
    FaultCase { kind: "motor_phase_to_phase_short", magnitude: 0.5, duration_s: None, expect: Trip { layer: "controller", within: 50 }, why: "a low-resistance short: overcurrent expected" },
    FaultCase { kind: "inverter_switch_open", magnitude: 1.0, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "one switch open: half a phase lost" },
    FaultCase { kind: "inverter_shoot_through", magnitude: 1.0, duration_s: None, expect: Trip { layer: "controller", within: 2 }, why: "the leg shorts the DC link until its desaturation protection turns it off (the capacitor loses 9 V at once), then the bridge trips: its status flag trips the controller's plant-flag monitor" },
    FaultCase { kind: "dc_bus_sag", magnitude: 0.3, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "30 % sag: less voltage headroom, tracking in the hold survives" },
    FaultCase { kind: "dc_bus_loss", magnitude: 1.0, duration_s: None, expect: Trip { layer: "controller", within: 2000 }, why: "the source disconnected: the capacitor alone holds the bus" },
    FaultCase { kind: "brake_chopper_failed", magnitude: 1.0, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "no regeneration in a hold: nothing to dissipate" },
    FaultCase { kind: "current_sensor_offset", magnitude: 5.0, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "5 A offset on phase a" },
    FaultCase { kind: "current_sensor_gain", magnitude: 1.2, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "gain 1.2 on phase a" },
    FaultCase { kind: "position_sensor_bias", magnitude: 0.001, duration_s: None, expect: Trip { layer: "controller", within: 50 }, why: "1 mm bias: the loop tracks the wrong position (a disagreement monitor may see it)" },
    FaultCase { kind: "position_sensor_drift", magnitude: 0.002, duration_s: None, expect: Trip { layer: "controller", within: 3500 }, why: "2 mm/s drift: the jack sensor and the surface sensor part, the disagreement monitor trips at 0.2 deg" },
    FaultCase { kind: "position_sensor_stuck", magnitude: 1.0, duration_s: None, expect: Trip { layer: "controller", within: 5000 }, why: "frozen reading in a hold: the loop sees nothing wrong, the surface creeps away and the disagreement monitor trips at 0.2 deg" },
    FaultCase { kind: "position_sensor_noise", magnitude: 0.0001, duration_s: None, expect: Trip { layer: "controller", within: 50 }, why: "0.1 mm noise" },
    FaultCase { kind: "position_sensor_loss", magnitude: 1.0, duration_s: None, expect: Trip { layer: "controller", within: 10 }, why: "NaN reading: the range monitor trips at once" },
    FaultCase { kind: "resolver_fault", magnitude: 1.0, duration_s: None, expect: Trip { layer: "controller", within: 10 }, why: "NaN angle and speed: the monitors trip at once" },
    FaultCase { kind: "resolver_angle_offset", magnitude: 0.05, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "mis-commutation: torque lost in part" },
    FaultCase { kind: "pump_leakage_growth", magnitude: 5.0, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "the position integral takes up the leakage" },
    FaultCase { kind: "jack_seal_wear", magnitude: 100.0, duration_s: None, expect: Tolerated { max_error_deg: 0.3 }, why: "cross-piston leakage x100" },
    FaultCase { kind: "accumulator_gas_loss", magnitude: 0.5, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "half the gas lost: the LP side stiffens" },
    FaultCase { kind: "accumulator_external_leak", magnitude: 1e-12, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "the LP side loses oil slowly" },
    FaultCase { kind: "check_valve_stuck_open", magnitude: 1.0, duration_s: None, expect: Trip { layer: "controller", within: 50 }, why: "chamber 1 joined to the LP side" },
    FaultCase { kind: "check_valve_stuck_closed", magnitude: 3.0, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "no anti-cavitation feed: harmless in a hold" },
    FaultCase { kind: "relief_valve_stuck_open", magnitude: 0.1, duration_s: None, expect: Trip { layer: "controller", within: 500 }, why: "chambers joined through 10 % of the relief flow: the hydraulic flow monitor sees the pump's flow go nowhere" },
    FaultCase { kind: "relief_valve_low_crack", magnitude: 2.0e6, duration_s: None, expect: Trip { layer: "controller", within: 50 }, why: "crack at 20 bar, below the hold's pressure: the relief's flow trips the hydraulic flow monitor" },
    FaultCase { kind: "mode_valve_stuck_damping", magnitude: 1.0, duration_s: None, expect: Trip { layer: "controller", within: 1000 }, why: "the surface is no longer held: the mismatch monitor should see it" },
    FaultCase { kind: "mode_valve_stuck_active", magnitude: 1.0, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "stuck where it is anyway: no effect until a trip" },
    FaultCase { kind: "mechanical_jam", magnitude: 1.0, duration_s: None, expect: Tolerated { max_error_deg: 0.1 }, why: "the hinge seizes in the hold" },
    FaultCase { kind: "disconnection", magnitude: 1.0, duration_s: None, expect: Trip { layer: "controller", within: 50 }, why: "the surface is free: jack and surface sensors disagree" },
    FaultCase { kind: "gust", magnitude: 500.0, duration_s: Some(0.05), expect: Tolerated { max_error_deg: 0.1 }, why: "a 50 ms, 500 N m hinge-torque burst" },
    FaultCase { kind: "controller_kill", magnitude: 1.0, duration_s: None, expect: Trip { layer: "plant", within: 10 }, why: "the plant's watchdog: N ticks after the first missing command" },
    FaultCase { kind: "controller_hang", magnitude: 1.0, duration_s: Some(0.3), expect: Trip { layer: "plant", within: 10 }, why: "the watchdog first, the heartbeat deadline later" },
    FaultCase { kind: "plant_kill", magnitude: 1.0, duration_s: None, expect: Trip { layer: "supervisor", within: 20 }, why: "the supervisor sees the child exit; the controller's stale-sample monitor trips too" },
    FaultCase { kind: "supervisor_kill", magnitude: 1.0, duration_s: None, expect: Trip { layer: "plant", within: 2500 }, why: "the processes see the supervisor's heartbeat stop (supervisor_deadline_ms); in real time both go safe and exit" },
    FaultCase { kind: "overrun_storm", magnitude: 2.0, duration_s: Some(0.5), expect: Trip { layer: "supervisor", within: 4100 }, why: "every other tick late: the per-window overrun limit (200 in 1 s) trips" },
    FaultCase { kind: "sample_loss", magnitude: 2.0, duration_s: Some(0.0005), expect: Tolerated { max_error_deg: 0.05 }, why: "5 commands lost: fewer than N, held by the zero-order hold" },
    FaultCase { kind: "sample_delay", magnitude: 2.0, duration_s: Some(0.1), expect: Trip { layer: "plant", within: 10 }, why: "every command 2 ticks late: N consecutive late ticks" },
    FaultCase { kind: "plant_hang", magnitude: 1.0, duration_s: Some(0.2), expect: Trip { layer: "controller", within: 20 }, why: "the plant stopped for 200 ms: the controller's stale-sample monitor first (N - 1 ticks), the supervisor's heartbeat deadline at 100 ms" },
    FaultCase { kind: "supervisor_hang", magnitude: 1.0, duration_s: Some(0.4), expect: Trip { layer: "plant", within: 2600 }, why: "the supervisor stopped for 400 ms: the processes see its heartbeat stop (supervisor_deadline_ms), go safe and exit; the resumed supervisor records the gap" },
    FaultCase { kind: "loss_of_command", magnitude: 1.0, duration_s: None, expect: Trip { layer: "controller", within: 1 }, why: "the set point is NaN: the set-point monitor trips at once" },
];

/// The built-in name of a case.
pub fn name_of(kind: &str) -> String {
    format!("fault-{}", kind.replace('_', "-"))
}

/// The scenario text of a case.
pub fn text_of(c: &FaultCase) -> String {
    let name = name_of(c.kind);
    let duration = c
        .duration_s
        .map(|d| format!("duration_s = {d}\n"))
        .unwrap_or_default();
    let expect = match c.expect {
        Trip { layer, within } => format!(
            "interlock = \"trip\"\ntrip_layer = \"{layer}\"\ntrip_within_ticks = {within}\n"
        ),
        Tolerated { max_error_deg } => {
            format!("interlock = \"none\"\ntolerated_error_max_deg = {max_error_deg}\n")
        }
    };
    format!(
        "name = \"{name}\"\ndescription = \"{kind} at 0.4 s (magnitude {m}): {why}\"\nduration_s = 1.0\n\n\
         [flight]\naltitude_m = 5000.0\nairspeed_kmh = 500.0\n\n\
         [setpoint]\ninitial_deg = 8.0\nsegments = [{{ kind = \"step\", t_s = 0.1, target_deg = 10.0 }}]\n\n\
         [[faults]]\nt_s = 0.4\nkind = \"{kind}\"\nmagnitude = {m:?}\n{duration}\n\
         [expect]\n{expect}",
        kind = c.kind,
        m = c.magnitude,
        why = c.why,
    )
}

/// The case named `name` (`fault-<kind>`), if any.
pub fn find(name: &str) -> Option<&'static FaultCase> {
    CASES.iter().find(|c| name_of(c.kind) == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_of_the_catalogue_has_a_case() {
        let kinds = crate::studies::scenarios::fault_kinds();
        for k in &kinds {
            assert!(CASES.iter().any(|c| c.kind == *k), "no built-in for {k}");
        }
        assert_eq!(CASES.len(), kinds.len());
    }
}
