//! The hydraulic block between pump and jack (paper figure 9): the mode valve, the anti-cavitation check
//! valves fed by the LP accumulator, the cross-port relief valves, the accumulator itself, and the
//! cavitation floor of the chambers.
//!
//! - Mode valve, spool position `s` in [0, 1] (1 = active, energised; 0 = damping, the fail-safe), travelling
//!   over `mode_valve_switching_time_s`. At `s` the pump's ports see `p_a = s p1 + (1 - s) p_acc` (and
//!   likewise `p_b`): fully active they are the chamber lines, fully damping they are joined to each other and
//!   to the case, so the pump is isolated from the chambers and recirculates. A fraction `s` of each port's
//!   flow reaches its chamber, the rest returns to the accumulator. The chambers are joined through the damping
//!   orifice with conductance `(1 - s) G_damp` (laminar: `c = A^2 / G` is the damping of the surface).
//! - Check valves: from the accumulator into a chamber once `p_acc - p` exceeds the crack pressure; the
//!   opening follows a smoothstep to full at `check_valve_full_open_pa`, where the flow is the rated one.
//! - Relief valves, one each way: flow `Q_full (dp - crack) / (full - crack)` above the crack (C1-smoothed over
//!   1/20 of that band).
//! - Accumulator: gas pressure (absolute) and gas volume are both states, `dV/dt = -Q_in`,
//!   `dp/dt = n p Q_in / V`, which keeps `p V^n` constant without a power law in the loop. Once the oil is
//!   exhausted (gas volume above its precharge volume) the LP pressure collapses towards the floor.
//! - Cavitation floor: a falling chamber pressure is throttled over `cavitation_band_pa` above the floor (the
//!   fluid releases vapour instead of dropping further), so no pressure goes below the floor.

use crate::smooth;
use rt_core::contract::params::HydraulicParams;

/// What a check valve does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CheckValveState {
    Normal,
    StuckOpen,
    StuckClosed,
}

/// Check-valve flow from the accumulator into a chamber, m3/s, at `dp = p_acc - p_chamber`.
#[inline]
pub fn check_valve_flow_m3_s(h: &HydraulicParams, dp_pa: f64, state: CheckValveState) -> f64 {
    let g_full = h.check_valve_full_flow_m3_s / h.check_valve_full_open_pa;
    match state {
        CheckValveState::Normal => {
            let t = (dp_pa - h.check_valve_crack_pa)
                / (h.check_valve_full_open_pa - h.check_valve_crack_pa);
            g_full * smooth::smoothstep(t) * dp_pa
        }
        CheckValveState::StuckOpen => g_full * dp_pa,
        CheckValveState::StuckClosed => 0.0,
    }
}

/// One relief valve's flow, m3/s, at `dp` across it (from its inlet), with crack pressure `crack_pa` and the
/// full flow reached `band_pa` above it.
#[inline]
pub fn relief_flow_m3_s(dp_pa: f64, crack_pa: f64, band_pa: f64, q_full_m3_s: f64) -> f64 {
    q_full_m3_s / band_pa * smooth::soft_ramp(dp_pa - crack_pa, band_pa / 20.0)
}

/// Rate of the mode valve spool, 1/s: full travel in `t_switch_s`, a first-order finish over the last 2 %.
#[inline]
pub fn mode_valve_rate(s: f64, target: f64, t_switch_s: f64) -> f64 {
    smooth::clamp((target - s) / 0.02, -1.0, 1.0) / t_switch_s
}

/// The accumulator's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accumulator {
    pub polytropic_index: f64,
    pub atmospheric_pa: f64,
    /// Gas volume with no oil stored (the precharge volume), m3.
    pub gas_volume_max_m3: f64,
    /// Slope of the LP pressure collapse once empty, Pa/m3.
    pub empty_slope_pa_m3: f64,
    pub floor_pa: f64,
}

impl Accumulator {
    pub fn new(h: &HydraulicParams) -> Self {
        let pre_abs = h.accumulator_precharge_pa + h.atmospheric_pa;
        Accumulator {
            polytropic_index: h.polytropic_index,
            atmospheric_pa: h.atmospheric_pa,
            gas_volume_max_m3: h.accumulator_gas_volume_m3,
            empty_slope_pa_m3: 10.0 * h.polytropic_index * pre_abs / h.accumulator_gas_volume_m3,
            floor_pa: h.cavitation_floor_pa,
        }
    }

    /// The gas state (absolute pressure, volume) at gauge pressure `p_pa` for a gas charged at
    /// `precharge_pa` (gauge) in `gas_volume_max_m3`.
    pub fn gas_state_at(h: &HydraulicParams, p_pa: f64) -> (f64, f64) {
        let pre_abs = h.accumulator_precharge_pa + h.atmospheric_pa;
        let p_abs = p_pa + h.atmospheric_pa;
        (
            p_abs,
            h.accumulator_gas_volume_m3 * libm::pow(pre_abs / p_abs, 1.0 / h.polytropic_index),
        )
    }

    /// LP (gauge) pressure the accumulator holds, Pa.
    #[inline]
    pub fn pressure_pa(&self, gas_abs_pa: f64, gas_volume_m3: f64) -> f64 {
        let deficit = (gas_volume_m3 - self.gas_volume_max_m3).max(0.0);
        (gas_abs_pa - self.atmospheric_pa - self.empty_slope_pa_m3 * deficit).max(self.floor_pa)
    }

    /// (d p_gas_abs / dt, d V_gas / dt) for a net oil inflow `q_in_m3_s`.
    #[inline]
    pub fn rates(&self, gas_abs_pa: f64, gas_volume_m3: f64, q_in_m3_s: f64) -> (f64, f64) {
        let v = gas_volume_m3.max(1e-3 * self.gas_volume_max_m3);
        (
            self.polytropic_index * gas_abs_pa * q_in_m3_s / v,
            -q_in_m3_s,
        )
    }
}

/// A chamber pressure rate after the cavitation floor: falling rates are throttled to zero at the floor.
#[inline]
pub fn cavitation_limited_rate(p_pa: f64, rate_pa_s: f64, floor_pa: f64, band_pa: f64) -> f64 {
    if rate_pa_s < 0.0 {
        rate_pa_s * smooth::clamp((p_pa - floor_pa) / band_pa, 0.0, 1.0)
    } else {
        rate_pa_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rt_core::contract::params::EhaParams;

    #[test]
    fn check_valve_numbers() {
        let h = EhaParams::nominal().hydraulic;
        // 48 L/min at 1 bar, nothing below the crack, nothing backwards.
        assert!(
            (check_valve_flow_m3_s(&h, 1.0e5, CheckValveState::Normal) * 60_000.0 - 48.0).abs()
                < 1e-9
        );
        assert_eq!(
            check_valve_flow_m3_s(&h, 0.29e5, CheckValveState::Normal),
            0.0
        );
        assert_eq!(
            check_valve_flow_m3_s(&h, -50e5, CheckValveState::Normal),
            0.0
        );
        assert!(check_valve_flow_m3_s(&h, -50e5, CheckValveState::StuckOpen) < 0.0);
        assert_eq!(
            check_valve_flow_m3_s(&h, 5e5, CheckValveState::StuckClosed),
            0.0
        );
        // Time constant of a chamber refilled through an open valve: about 0.1 ms (docs/PARAMETERS.md).
        let a = EhaParams::nominal().jack.area_m2();
        let v = 0.12e-3 + a * 0.07;
        let tau =
            v / h.bulk_modulus_pa / (h.check_valve_full_flow_m3_s / h.check_valve_full_open_pa);
        assert!(tau > 0.05e-3 && tau < 0.15e-3, "{tau}");
    }

    #[test]
    fn relief_valve_numbers() {
        let h = EhaParams::nominal().hydraulic;
        let band = h.relief_full_flow_pa - h.relief_crack_pa;
        let q = |dp| relief_flow_m3_s(dp, h.relief_crack_pa, band, h.relief_full_flow_m3_s);
        assert_eq!(q(379e5), 0.0);
        // Full flow at 400 bar, less the half-band rounding at the crack.
        assert!((q(400e5) - h.relief_full_flow_m3_s).abs() / h.relief_full_flow_m3_s < 0.03);
        assert!(
            q(390e5) > 0.4 * h.relief_full_flow_m3_s && q(390e5) < 0.5 * h.relief_full_flow_m3_s
        );
    }

    #[test]
    fn accumulator_keeps_p_v_n_constant() {
        let h = EhaParams::nominal().hydraulic;
        let acc = Accumulator::new(&h);
        let (p0, v0) = Accumulator::gas_state_at(&h, h.accumulator_nominal_pa);
        assert!((acc.pressure_pa(p0, v0) - 10e5).abs() < 1e-6);
        // Oil in at 1e-5 m3/s for 5 s: 50 mL more oil.
        let f = |x: &[f64; 2]| {
            let (a, b) = acc.rates(x[0], x[1], 1e-5);
            [a, b]
        };
        let x = crate::integrator::rk4_integrate(&[p0, v0], 5.0, 500, f);
        assert!((x[1] - (v0 - 5e-5)).abs() < 1e-12);
        let inv0 = p0 * libm::pow(v0, 1.4);
        let inv1 = x[0] * libm::pow(x[1], 1.4);
        assert!((inv1 / inv0 - 1.0).abs() < 1e-9);
        // Empty accumulator: the LP pressure collapses to the floor.
        assert_eq!(
            acc.pressure_pa(p0, h.accumulator_gas_volume_m3 * 1.1),
            h.cavitation_floor_pa
        );
    }

    #[test]
    fn floor_and_mode_valve() {
        assert_eq!(cavitation_limited_rate(-0.95e5, -1e9, -0.95e5, 1e5), 0.0);
        assert_eq!(cavitation_limited_rate(-0.95e5, 1e9, -0.95e5, 1e5), 1e9);
        assert_eq!(cavitation_limited_rate(10e5, -1e9, -0.95e5, 1e5), -1e9);
        assert!((mode_valve_rate(0.0, 1.0, 0.03) - 1.0 / 0.03).abs() < 1e-12);
        assert!((mode_valve_rate(0.995, 1.0, 0.03) - 0.25 / 0.03).abs() < 1e-9);
    }
}
