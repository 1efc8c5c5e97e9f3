//! A bridge leg's short circuit under the gate driver's desaturation protection, as one closed-form event:
//! what a shoot-through draws from the DC-link capacitor before the driver turns the leg off, and the
//! hardware overcurrent trip of a phase-to-phase short.
//!
//! The model is the hard-switching short circuit of IGBT application literature ("short circuit type 1":
//! a switch turned on into a short; SEMIKRON, *Application Manual Power Semiconductors*, 2nd ed., 2015,
//! section on short-circuit behaviour and protection; Infineon, *IGBT Modules: Technologies, Driver and
//! Application*, 2nd ed., 2012, chapter on short-circuit operation). The current through the shorted
//! leg rises at `E / L_stray` (the DC-link loop's stray inductance), the switch desaturates at its
//! short-circuit current `I_sc` and holds it, and the driver's desaturation detection turns the leg off
//! after `t_d`:
//!
//! - rise time `t_r = L_stray I_sc / E`;
//! - if `t_r < t_d`: peak `I_sc`, charge `Q = I_sc (t_d - t_r / 2)`;
//! - else (the current never reaches `I_sc`): peak `E t_d / L_stray`, charge `Q = E t_d^2 / (2 L_stray)`.
//!
//! The event (a few microseconds) is far shorter than one integrator substep (50 us), so the plant applies
//! it at once: the capacitor loses `Q` (`v -= Q / C`). Neglected: the bus voltage's fall during the event
//! (`Q / C` = 9.1 V is 3.4 % of E at the defaults), the source's share of the current over `t_d` (below
//! `(E_s - v) / R_source t_d`, about 6 % of `Q` at the defaults), the turn-off overvoltage `L_stray di/dt`
//! and the tail current.

use rt_core::contract::params::InverterParams;

/// One short-circuit event: its peak current and the charge it took from the DC link.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ShortCircuitEvent {
    /// Peak current through the shorted leg, A.
    pub peak_a: f64,
    /// Charge drawn from the DC-link capacitor, C.
    pub charge_c: f64,
}

/// The desaturation-limited short circuit of a leg across a bus at `v_bus_v` (module doc); no event (zeros)
/// on a discharged bus.
pub fn desaturation_event(p: &InverterParams, v_bus_v: f64) -> ShortCircuitEvent {
    let e = v_bus_v.max(0.0);
    if e <= 0.0 {
        return ShortCircuitEvent::default();
    }
    let (l, i_sc, t_d) = (
        p.dc_link_stray_inductance_h,
        p.short_circuit_current_a,
        p.desat_time_s,
    );
    let t_r = l * i_sc / e;
    if t_r < t_d {
        ShortCircuitEvent {
            peak_a: i_sc,
            charge_c: i_sc * (t_d - 0.5 * t_r),
        }
    } else {
        ShortCircuitEvent {
            peak_a: e * t_d / l,
            charge_c: 0.5 * e * t_d * t_d / l,
        }
    }
}

/// Whether the hardware overcurrent trip opens the bridge with a phase-to-phase short of `r_ohm` between
/// legs whose voltages differ by `dv_v`: the short's current `|dv| / R` would exceed `i_trip_a`, written
/// `|dv| > i_trip R` so that a bolted short (R = 0) trips on any voltage difference.
#[inline]
pub fn short_trips(dv_v: f64, r_ohm: f64, i_trip_a: f64) -> bool {
    dv_v.abs() > i_trip_a * r_ohm
}

/// The current of a phase-to-phase short of `r_ohm` under `dv_v`, A: `dv / R`, held at the trip current
/// beyond it (what the desaturating switches let through until the trip opens the bridge), 0 for a bolted
/// short under no voltage difference.
#[inline]
pub fn short_current_a(dv_v: f64, r_ohm: f64, i_trip_a: f64) -> f64 {
    if short_trips(dv_v, r_ohm, i_trip_a) {
        i_trip_a.copysign(dv_v)
    } else if r_ohm > 0.0 {
        dv_v / r_ohm
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rt_core::contract::params::EhaParams;

    #[test]
    fn shoot_through_at_the_defaults() {
        let p = EhaParams::nominal();
        let ev = desaturation_event(&p.inverter, 270.0);
        // t_r = 50 nH x 1500 A / 270 V = 0.278 us < 3 us: the current reaches I_sc.
        assert_eq!(ev.peak_a, 1500.0);
        let t_r = 50e-9 * 1500.0 / 270.0;
        assert!((ev.charge_c - 1500.0 * (3e-6 - 0.5 * t_r)).abs() < 1e-12);
        // About 9 V off the 470 uF link.
        let dv = ev.charge_c / p.dc_bus.capacitance_f;
        assert!(dv > 9.0 && dv < 9.3, "{dv}");
        // A slow loop never reaches I_sc: a triangle.
        let slow = InverterParams {
            dc_link_stray_inductance_h: 1e-6,
            ..p.inverter
        };
        let ev = desaturation_event(&slow, 270.0);
        assert!((ev.peak_a - 270.0 * 3e-6 / 1e-6).abs() < 1e-9);
        assert!((ev.charge_c - 0.5 * ev.peak_a * 3e-6).abs() < 1e-15);
        assert_eq!(
            desaturation_event(&p.inverter, 0.0),
            ShortCircuitEvent::default()
        );
    }

    #[test]
    fn bolted_short_trips_without_dividing_by_zero() {
        assert!(short_trips(1e-9, 0.0, 600.0));
        assert!(!short_trips(0.0, 0.0, 600.0));
        assert_eq!(short_current_a(0.0, 0.0, 600.0), 0.0);
        assert_eq!(short_current_a(-5.0, 0.0, 600.0), -600.0);
        assert_eq!(short_current_a(50.0, 0.5, 600.0), 100.0);
        assert!(!short_trips(300.0, 0.5, 600.0) && short_trips(300.1, 0.5, 600.0));
    }
}
