//! The ranges of the stiff parameters ([`rt_core::contract::params::step_limited`]) are ranges the default
//! step holds: the plant and its controller run at each end of each, alone (the others nominal), at the
//! stiffest flight corner (sea level, 800 km/h) with a step, and the state stays finite. A parameter whose
//! stiff term acts only in some condition is run there: the bridge-off decay and the damping orifice after a
//! loss of command (the safe state), the travel stops with the surface disconnected and a gust pushing it
//! onto the 30 deg stop, the jam spring with the hinge jammed, the check valves stuck open, the hardware trip
//! current with a phase-to-phase short the bridge keeps feeding. The jack's end stops are
//! reached by no scenario (the travel ends inside the stroke): their ends rest on the analytic estimate of
//! docs/PARAMETER-RANGES.md.

use rt_core::contract::params::{step_limited, EhaParams, Range};

use super::scenarios::from_bytes;
use super::sim::{run_in_process, SimOptions};

/// The plant's state in the trace: every one must stay finite.
const STATE: &[&str] = &[
    "elevator_angle_deg",
    "elevator_rate_deg_s",
    "x_jack_m",
    "x_rod_m",
    "x_body_m",
    "omega_motor_rad_s",
    "isd_a",
    "isq_a",
    "p1_pa",
    "p2_pa",
    "p_acc_pa",
    "v_bus_v",
    "mode_valve_position",
];

/// The faults (kind, time, magnitude) that put the plant where `key`'s stiff term acts, if any.
fn condition(key: &str) -> &'static [(&'static str, f64, f64)] {
    match key {
        "hydraulic.damping_orifice_conductance_m3_s_pa" | "inverter.off_state_decay_ohm" => {
            &[("loss_of_command", 0.15, 1.0)]
        }
        "pmsm.ld_h" | "pmsm.lq_h" | "pmsm.ra_ohm" => &[("loss_of_command", 0.25, 1.0)],
        // Surface disconnected and pushed past 30 deg by a 50 kN m gust: it rests on the stop.
        "elevator.stop_stiffness_nm_rad" | "elevator.stop_damping_nm_s_rad" => {
            &[("disconnection", 0.1, 1.0), ("gust", 0.1, 50_000.0)]
        }
        "faults.jam_stiffness_nm_rad" | "faults.jam_damping_nm_s_rad" => {
            &[("mechanical_jam", 0.15, 1.0)]
        }
        "hydraulic.check_valve_full_flow_m3_s" | "hydraulic.bulk_modulus_pa" => {
            &[("check_valve_stuck_open", 0.2, 1.0)]
        }
        // A short just above the resistance the trip current opens the bridge for at full duty (E / I_hw):
        // the bridge keeps feeding it, the DC link carries its stiffest admitted pole.
        "inverter.hardware_trip_current_a" => &[("motor_phase_to_phase_short", 0.15, 0.37)],
        _ => &[],
    }
}

/// The finite ends of a range (an open end at 0 is no value to run).
fn ends(r: &Range) -> Vec<f64> {
    let mut v = Vec::new();
    if r.lo_closed || r.lo != 0.0 {
        v.push(if r.lo_closed { r.lo } else { r.lo * 1.0001 });
    }
    v.push(if r.hi_closed { r.hi } else { r.hi * 0.9999 });
    v
}

fn scenario(key: &str, value: f64) -> String {
    // The controller's nominal model follows the motor and bus parameters (a parameter file sets both).
    let both = key.starts_with("pmsm.") || key.starts_with("dc_bus.");
    let line = format!("{key} = {value:e}\n");
    let fault: String = condition(key)
        .iter()
        .map(|(kind, t, m)| {
            format!("[[faults]]\nt_s = {t}\nkind = \"{kind}\"\nmagnitude = {m:?}\n\n")
        })
        .collect();
    format!(
        "name = \"range-end\"\nduration_s = 0.3\n\n\
         [flight]\naltitude_m = 0.0\nairspeed_kmh = 800.0\n\n\
         [setpoint]\ninitial_deg = 4.0\nsegments = [{{ kind = \"step\", t_s = 0.05, target_deg = 13.5 }}]\n\n\
         {fault}[expect]\ninterlock = \"any\"\n\n[params.plant]\n{line}\n[params.controller]\n{}",
        if both { line.as_str() } else { "" }
    )
}

#[test]
fn stiff_parameter_range_ends_stay_finite_at_the_default_step() {
    let opts = SimOptions {
        decimate: 1,
        records: false,
        out_dir: None,
        progress: crate::outputs::progress::Shown::Quiet,
        threaded_recorder: true,
        monitors_off: false,
    };
    let nominal = EhaParams::nominal();
    assert_eq!(nominal.integrator.substep_s(), step_limited::SUBSTEP_S);
    let mut runs = 0;
    let mut bad = Vec::new();
    for (key, range) in step_limited::ALL {
        for value in ends(range) {
            let text = scenario(key, value);
            let mut l = match from_bytes(text.as_bytes(), &format!("{key} = {value:e}")) {
                Ok(l) => l,
                Err(e) => {
                    bad.push(format!("{key} = {value:e} must be valid: {e}"));
                    continue;
                }
            };
            let r = match run_in_process(&mut l, &opts) {
                Ok(r) => r,
                Err(e) => {
                    bad.push(format!("{key} = {value:e} must run: {e}"));
                    continue;
                }
            };
            let d = &r.trace.data;
            for col in STATE {
                let c = d.column(col).unwrap();
                assert!(c.len() >= 3000, "{key} = {value:e}: {} rows", c.len());
                if let Some(i) = c.iter().position(|x| !x.is_finite()) {
                    bad.push(format!("{key} = {value:e}: {col} not finite at row {i}"));
                    break;
                }
            }
            runs += 1;
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
    assert!(runs >= 2 * step_limited::ALL.len() - 12, "{runs} runs");
}
