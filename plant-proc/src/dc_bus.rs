//! DC bus: a 270 V source with internal resistance (a rectifier: it can only deliver), the DC-link
//! capacitor, and the brake chopper that switches the paper's dissipation resistor across the bus with
//! hysteresis when regenerated energy lifts the voltage.
//!
//! `C dv/dt = i_source - i_inverter - i_chopper`. The chopper's state is discrete and changes only between
//! substeps ([`chopper_next`]), so a step never straddles a switching decision.

use rt_core::contract::params::DcBusParams;

/// Source current, A: `(E_s - v) / R_s` while positive (the rectifier cannot take current back), 0 when the
/// source is lost.
#[inline]
pub fn source_current_a(source_v: f64, r_source_ohm: f64, v_bus_v: f64, connected: bool) -> f64 {
    if connected {
        ((source_v - v_bus_v) / r_source_ohm).max(0.0)
    } else {
        0.0
    }
}

/// Chopper current, A (0 while off or failed).
#[inline]
pub fn chopper_current_a(v_bus_v: f64, on: bool, r_chopper_ohm: f64) -> f64 {
    if on {
        v_bus_v.max(0.0) / r_chopper_ohm
    } else {
        0.0
    }
}

/// The chopper's next state from its hysteresis: on above `chopper_on_v`, off below `chopper_off_v`, else
/// unchanged; never on when `failed`.
#[inline]
pub fn chopper_next(on: bool, v_bus_v: f64, p: &DcBusParams, failed: bool) -> bool {
    if failed {
        false
    } else if v_bus_v > p.chopper_on_v {
        true
    } else if v_bus_v < p.chopper_off_v {
        false
    } else {
        on
    }
}

/// dv/dt of the DC-link capacitor, V/s.
#[inline]
pub fn voltage_rate_v_s(
    capacitance_f: f64,
    i_source_a: f64,
    i_inverter_a: f64,
    i_chopper_a: f64,
) -> f64 {
    (i_source_a - i_inverter_a - i_chopper_a) / capacitance_f
}

#[cfg(test)]
mod tests {
    use super::*;
    use rt_core::contract::params::EhaParams;

    #[test]
    fn hysteresis_and_failure() {
        let p = EhaParams::nominal().dc_bus;
        assert!(!chopper_next(false, 295.0, &p, false));
        assert!(chopper_next(false, 301.0, &p, false));
        assert!(chopper_next(true, 295.0, &p, false));
        assert!(!chopper_next(true, 289.0, &p, false));
        assert!(!chopper_next(true, 350.0, &p, true));
    }

    #[test]
    fn source_is_a_rectifier() {
        assert!((source_current_a(270.0, 0.1, 260.0, true) - 100.0).abs() < 1e-9);
        assert_eq!(source_current_a(270.0, 0.1, 280.0, true), 0.0);
        assert_eq!(source_current_a(270.0, 0.1, 0.0, false), 0.0);
        assert!((chopper_current_a(300.0, true, 4.7) - 63.829_787_234).abs() < 1e-6);
    }
}
