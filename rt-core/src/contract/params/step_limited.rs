//! The ranges of the stiff parameters: the ones whose fastest eigenvalue grows with them (stiffnesses,
//! dampings, valve and leakage conductances times the bulk modulus, 1/L) or with their inverse (masses,
//! inductances, the DC-link RC), so that the fixed-step integrator holds them only up to a point.
//!
//! They are the ranges the default step supports: a 100 us tick in 2 RK4 substeps, `h` = 50 us. RK4 is stable
//! for `|lambda h| <= 2.785` on a real eigenvalue and `omega h <= 2.83` on an oscillatory one; each range end
//! keeps the eigenvalue it sets stable at **twice** that substep (margin 2 on the step: `|lambda| h <= 1.39`,
//! `omega h <= 1.41`, i.e. a time constant of at least 36 us), with the other parameters at their
//! defaults, and the sweeps of docs/PARAMETER-RANGES.md found every run at a range end finite (and
//! well-behaved, except where the physics fails first: large leakages, a large Lq). Parameters whose stiff
//! term saturates (the Coulomb smoothings, the mode valve's travel, the cavitation band) keep their wider
//! ranges: the sweeps found them finite down to their ends.
//!
//! Combinations are checked too: each valve or leakage conductance against the bulk modulus, the bridge-off
//! decay `(Ra + r_off) / L` and the DC link's `R C` (see [`EhaParams::validate`]). A longer step than the
//! default is outside what these ranges guarantee.

use super::error::ParamError;
use super::range::Range;
use super::EhaParams;

/// The substep the ranges are set for, s (the default 100 us tick in 2 RK4 substeps).
pub const SUBSTEP_S: f64 = 50e-6;
/// The shortest time constant (1 / |lambda|) a parameter set may put on the plant, s: RK4 at twice
/// [`SUBSTEP_S`] (2.785 / 100 us = 27 850 1/s).
pub const MIN_TIME_CONSTANT_S: f64 = 36e-6;
/// The shortest time constant RK4 is stable on at [`SUBSTEP_S`] (2.785 / 50 us = 55 700 1/s), s: the bound
/// of the one combination whose members' ranges already sit at [`MIN_TIME_CONSTANT_S`] (the DC link's R C
/// with the hardware trip current of a phase-to-phase short).
pub const STABLE_TIME_CONSTANT_S: f64 = 18e-6;

/// Effective bulk modulus. Below 1e8 the oil column is too soft to hold the corner load (tracking fails
/// from 1.8e7); above, the open check valve's chamber time constant (95 us at 700 MPa) reaches
/// [`MIN_TIME_CONSTANT_S`] at 1.85e9, the oil column's mode (1.4 kHz at 700 MPa) at 1e10; the sweeps go
/// non-finite from 3.2e9 with a check valve stuck open, ring from 1.8e10 and go non-finite from 5.6e10 at
/// the sea-level 800 km/h corner.
pub const BULK_MODULUS_PA: Range = Range::within(1e8, 1.5e9);
/// Check valves' full flow (at `check_valve_full_open_pa`): chamber time constant V / (beta G).
pub const CHECK_VALVE_FULL_FLOW_M3_S: Range = Range::above(0.0, 2e-3);
/// Relief valves' full flow (over the crack-to-full band): both chambers, V / (2 beta G).
pub const RELIEF_FULL_FLOW_M3_S: Range = Range::above(0.0, 2e-2);
/// Damping orifice (mode valve in damping): V / (2 beta G); the sweep went non-finite from 3.3e-8.
pub const DAMPING_ORIFICE_M3_S_PA: Range = Range::within(0.0, 1e-8);
/// Pump cross-port leakage. The step would hold 1e-8 (V / (2 beta G) = 38 us); the range ends at 1e-10,
/// where the pump can still be trimmed at every corner (from 1e-9 the source cannot deliver the power the
/// trim needs). The pump cannot hold the corner load from about 1e-11: that is the physics, not the step.
pub const PUMP_INTERNAL_LEAKAGE_M3_S_PA: Range = Range::within(0.0, 1e-10);
/// Pump port-to-case leakage (the step would hold 2e-8; trimmable to about 3e-10). Not 0: the trim needs
/// the case path (with none, no chamber pressure level balances the anti-cavitation feed).
pub const PUMP_EXTERNAL_LEAKAGE_M3_S_PA: Range = Range::above(0.0, 1e-10);
/// Cross-piston leakage (the step would hold 1e-8; trimmable to about 3e-10).
pub const CROSS_PISTON_LEAKAGE_M3_S_PA: Range = Range::within(0.0, 1e-10);
/// Ld and Lq: the bridge-off decay (Ra + r_off) / L (20 200 1/s at the defaults) and, bridge on, the
/// current loop designed for them. The sweeps went non-finite below 3.2e-5 (controller nominal) and the
/// decay reaches [`MIN_TIME_CONSTANT_S`] at 1.82e-4.
pub const INDUCTANCE_H: Range = Range::within(2e-4, 1e-2);
/// Stator resistance: (Ra + r_off) / L; tracking fails from 2.45 ohm (the bus voltage no longer covers
/// the resistive drop), non-finite from 29 ohm.
pub const RA_OHM: Range = Range::above(0.0, 1.5);
/// Bridge-off decay resistor (a regularisation): (Ra + r_off) / L.
pub const OFF_STATE_DECAY_OHM: Range = Range::above(0.0, 6.0);
/// DC-link capacitor: the source's R C (47 us at the defaults).
pub const CAPACITANCE_F: Range = Range::within(4e-4, 10.0);
/// Source resistance: the source's R C. (Up to 1 ohm the paper case and the corners run; at 1000 ohm,
/// the old end, the source cannot deliver the power the trim needs.)
pub const SOURCE_RESISTANCE_OHM: Range = Range::within(0.08, 1.0);
/// Transmission stiffness on the rod mass (omega = sqrt((k + k_oil) / M1)); non-finite from 3.1e10.
pub const LINKAGE_STIFFNESS_N_M: Range = Range::above(0.0, 3e9);
/// Transmission damping on the rod mass (c / M1); non-finite from 3.6e5.
pub const LINKAGE_DAMPING_N_S_M: Range = Range::within(0.0, 5e4);
/// Anchorage stiffness on the body mass; non-finite at 1e11.
pub const ANCHORAGE_STIFFNESS_N_M: Range = Range::above(0.0, 1e10);
/// Anchorage damping on the body mass (c / M); non-finite from 2.7e6.
pub const ANCHORAGE_DAMPING_N_S_M: Range = Range::within(0.0, 5e5);
/// Seal viscous friction on the rod-body reduced mass; non-finite from 2.5e5.
pub const SEAL_VISCOUS_N_S_M: Range = Range::within(0.0, 5e4);
/// Jack end stops on the rod mass (in contact only).
pub const END_STOP_STIFFNESS_N_M: Range = Range::above(0.0, 2e9);
/// Jack end-stop damping.
pub const END_STOP_DAMPING_N_S_M: Range = Range::within(0.0, 1e5);
/// Rod + piston mass: omega = sqrt((k + k_oil) / M1); non-finite from 0.12 kg.
pub const ROD_MASS_KG: Range = Range::within(0.5, 1e4);
/// Body mass: omega = sqrt((k_anchorage + k_oil) / M); non-finite from 0.088 kg.
pub const BODY_MASS_KG: Range = Range::within(0.5, 1e4);
/// Elevator travel stops on the hinge inertia (in contact only).
pub const TRAVEL_STOP_STIFFNESS_NM_RAD: Range = Range::above(0.0, 5e9);
/// Elevator travel-stop damping.
pub const TRAVEL_STOP_DAMPING_NM_S_RAD: Range = Range::within(0.0, 2e5);
/// The drive's hardware overcurrent (desaturation) trip current. Below it, a phase-to-phase short of
/// resistance R carries `|dK| E / R <= I_hw`, which adds at most `I_hw / (E C)` to the DC link's pole
/// `(1 / R_source + 1 / R_chopper) / C`; the end keeps the sum inside [`MIN_TIME_CONSTANT_S`] at the
/// defaults (767 A would reach it). With other DC-link values the combination is checked against RK4's
/// own limit, [`STABLE_TIME_CONSTANT_S`] (see [`EhaParams::check_step_limited_combinations`]).
pub const HARDWARE_TRIP_CURRENT_A: Range = Range::above(0.0, 750.0);
/// Jammed hinge spring (fault model).
pub const JAM_STIFFNESS_NM_RAD: Range = Range::above(0.0, 5e9);
/// Jammed hinge damper (fault model).
pub const JAM_DAMPING_NM_S_RAD: Range = Range::within(0.0, 2e5);

/// Every step-limited key with its range (the tests run the plant at each end).
pub const ALL: &[(&str, Range)] = &[
    ("hydraulic.bulk_modulus_pa", BULK_MODULUS_PA),
    (
        "hydraulic.check_valve_full_flow_m3_s",
        CHECK_VALVE_FULL_FLOW_M3_S,
    ),
    ("hydraulic.relief_full_flow_m3_s", RELIEF_FULL_FLOW_M3_S),
    (
        "hydraulic.damping_orifice_conductance_m3_s_pa",
        DAMPING_ORIFICE_M3_S_PA,
    ),
    (
        "pump.internal_leakage_m3_s_pa",
        PUMP_INTERNAL_LEAKAGE_M3_S_PA,
    ),
    (
        "pump.external_leakage_m3_s_pa",
        PUMP_EXTERNAL_LEAKAGE_M3_S_PA,
    ),
    (
        "jack.cross_piston_leakage_m3_s_pa",
        CROSS_PISTON_LEAKAGE_M3_S_PA,
    ),
    ("pmsm.ld_h", INDUCTANCE_H),
    ("pmsm.lq_h", INDUCTANCE_H),
    ("pmsm.ra_ohm", RA_OHM),
    ("inverter.off_state_decay_ohm", OFF_STATE_DECAY_OHM),
    ("inverter.hardware_trip_current_a", HARDWARE_TRIP_CURRENT_A),
    ("dc_bus.capacitance_f", CAPACITANCE_F),
    ("dc_bus.source_resistance_ohm", SOURCE_RESISTANCE_OHM),
    ("linkage.stiffness_n_m", LINKAGE_STIFFNESS_N_M),
    ("linkage.damping_n_s_m", LINKAGE_DAMPING_N_S_M),
    ("jack.anchorage_stiffness_n_m", ANCHORAGE_STIFFNESS_N_M),
    ("jack.anchorage_damping_n_s_m", ANCHORAGE_DAMPING_N_S_M),
    ("jack.seal_viscous_n_s_m", SEAL_VISCOUS_N_S_M),
    ("jack.end_stop_stiffness_n_m", END_STOP_STIFFNESS_N_M),
    ("jack.end_stop_damping_n_s_m", END_STOP_DAMPING_N_S_M),
    ("jack.rod_mass_kg", ROD_MASS_KG),
    ("jack.body_mass_kg", BODY_MASS_KG),
    (
        "elevator.stop_stiffness_nm_rad",
        TRAVEL_STOP_STIFFNESS_NM_RAD,
    ),
    (
        "elevator.stop_damping_nm_s_rad",
        TRAVEL_STOP_DAMPING_NM_S_RAD,
    ),
    ("faults.jam_stiffness_nm_rad", JAM_STIFFNESS_NM_RAD),
    ("faults.jam_damping_nm_s_rad", JAM_DAMPING_NM_S_RAD),
];

impl EhaParams {
    /// The combinations of stiff parameters the default step must hold (the module doc): each time
    /// constant at least [`MIN_TIME_CONSTANT_S`].
    ///
    /// - every valve or leakage conductance G against the bulk modulus: the chamber (at mid-stroke) it drains
    ///   relaxes with `V / (n beta G)`, n = 2 for a conductance between the chambers, 1 into one chamber (the
    ///   check valves at full opening, `G = Q_full / p_full_open`; the relief valves over their band);
    /// - the bridge-off current decay `L / (Ra + r_off)` on the smaller of Ld, Lq;
    /// - the DC link's `R_source C` and `R_chopper C`;
    /// - the DC link's pole with a phase-to-phase short just below the hardware trip,
    ///   `(1 / R_source + 1 / R_chopper) / C + I_hw / (E C)` at the source voltage E, against
    ///   [`STABLE_TIME_CONSTANT_S`]: the source's R C alone may sit at the 36 us rule (0.08 ohm x 470 uF =
    ///   37.6 us), so the short's share is held to RK4's stability, not to the margin (at the defaults the
    ///   sum is 37.8 us, inside the rule).
    pub(super) fn check_step_limited_combinations(&self) -> Result<(), ParamError> {
        let tau_min = MIN_TIME_CONSTANT_S;
        let us = |t: f64| t * 1e6;
        let (h, j, p) = (&self.hydraulic, &self.jack, &self.pump);
        let v_mid = j.dead_volume_m3 + j.area_m2() * j.half_stroke_m;
        let beta = h.bulk_modulus_pa;
        for (key, g, n) in [
            (
                "hydraulic.check_valve_full_flow_m3_s / hydraulic.check_valve_full_open_pa",
                h.check_valve_full_flow_m3_s / h.check_valve_full_open_pa,
                1.0,
            ),
            (
                "hydraulic.relief_full_flow_m3_s over the relief band",
                h.relief_full_flow_m3_s / (h.relief_full_flow_pa - h.relief_crack_pa),
                2.0,
            ),
            (
                "hydraulic.damping_orifice_conductance_m3_s_pa",
                h.damping_orifice_conductance_m3_s_pa,
                2.0,
            ),
            (
                "pump.internal_leakage_m3_s_pa",
                p.internal_leakage_m3_s_pa,
                2.0,
            ),
            (
                "pump.external_leakage_m3_s_pa",
                p.external_leakage_m3_s_pa,
                1.0,
            ),
            (
                "jack.cross_piston_leakage_m3_s_pa",
                j.cross_piston_leakage_m3_s_pa,
                2.0,
            ),
        ] {
            let tau = v_mid / (n * beta * g);
            if tau < tau_min {
                return Err(ParamError::Inconsistent(format!(
                    "the chamber time constant through {key} (G = {g:e} m3/(s Pa)) at \
                     hydraulic.bulk_modulus_pa = {beta:e} is {:.1} us, below the {:.0} us the default step \
                     holds (lower the conductance or the bulk modulus; docs/PARAMETER-RANGES.md)",
                    us(tau),
                    us(tau_min)
                )));
            }
        }
        let m = &self.pmsm;
        let r_off = self.inverter.off_state_decay_ohm;
        let l_min = m.ld_h.min(m.lq_h);
        let tau = l_min / (m.ra_ohm + r_off);
        if tau < tau_min {
            return Err(ParamError::Inconsistent(format!(
                "the bridge-off current decay min(pmsm.ld_h, pmsm.lq_h) / (pmsm.ra_ohm + \
                 inverter.off_state_decay_ohm) = {l_min:e} / {} is {:.1} us, below the {:.0} us the default \
                 step holds (docs/PARAMETER-RANGES.md)",
                m.ra_ohm + r_off,
                us(tau),
                us(tau_min)
            )));
        }
        let d = &self.dc_bus;
        for (key, r) in [
            ("dc_bus.source_resistance_ohm", d.source_resistance_ohm),
            ("dc_bus.chopper_resistance_ohm", d.chopper_resistance_ohm),
        ] {
            let tau = r * d.capacitance_f;
            if tau < tau_min {
                return Err(ParamError::Inconsistent(format!(
                    "the DC link's {key} x dc_bus.capacitance_f = {r} x {:e} is {:.1} us, below the {:.0} us \
                     the default step holds (docs/PARAMETER-RANGES.md)",
                    d.capacitance_f,
                    us(tau),
                    us(tau_min)
                )));
            }
        }
        let i_hw = self.inverter.hardware_trip_current_a;
        let e = d.source_voltage_v;
        let c = d.capacitance_f;
        let pole =
            (1.0 / d.source_resistance_ohm + 1.0 / d.chopper_resistance_ohm) / c + i_hw / (e * c);
        if pole * STABLE_TIME_CONSTANT_S > 1.0 {
            return Err(ParamError::Inconsistent(format!(
                "the DC link's pole with a phase-to-phase short at inverter.hardware_trip_current_a = {i_hw} A, \
                 (1 / dc_bus.source_resistance_ohm + 1 / dc_bus.chopper_resistance_ohm) / dc_bus.capacitance_f \
                 + I_hw / (dc_bus.source_voltage_v x dc_bus.capacitance_f), is a time constant of {:.1} us, \
                 below the {:.0} us RK4 holds at the default step (lower the trip current; \
                 docs/PARAMETER-RANGES.md)",
                us(1.0 / pole),
                us(STABLE_TIME_CONSTANT_S)
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::params::{ParamError, DEFAULT_TOML};

    #[test]
    fn step_limited_ranges_hold_the_default_and_refuse_the_issue_12_bulk_modulus() {
        let d = EhaParams::nominal();
        assert_eq!(d.integrator.substep_s(), SUBSTEP_S);
        let text = DEFAULT_TOML;
        for (key, range) in ALL {
            let (section, name) = key.split_once('.').unwrap();
            // The default value is inside, and each end alone (the others nominal) is a valid set.
            let table: toml::Table = toml::from_str(text).unwrap();
            let v = table[section][name].as_float().unwrap();
            assert!(range.contains(v), "default {key} = {v} outside {range}");
            for end in [range.lo, range.hi] {
                let over = format!("[{section}]\n{name} = {end:e}\n");
                let r = d.with_overrides(&over);
                let inside = range.contains(end);
                assert_eq!(r.is_ok(), inside, "{key} = {end:e}: {r:?}");
            }
        }
        // The issue's value: refused, with the range.
        let e = d
            .with_overrides("[hydraulic]\nbulk_modulus_pa = 1e11\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("hydraulic.bulk_modulus_pa") && e.contains("1.5e9"),
            "{e}"
        );
        // A combination: each alone is inside its range, together the check valves are too fast.
        let e = d
            .with_overrides(
                "[hydraulic]\nbulk_modulus_pa = 1.5e9\ncheck_valve_full_flow_m3_s = 2e-3\n",
            )
            .unwrap_err();
        assert!(matches!(e, ParamError::Inconsistent(_)), "{e}");
        assert!(e.to_string().contains("check_valve_full_flow_m3_s"), "{e}");
        let e = d
            .with_overrides("[pmsm]\nld_h = 2e-4\n[inverter]\noff_state_decay_ohm = 6.0\n")
            .unwrap_err();
        assert!(e.to_string().contains("bridge-off"), "{e}");
        let e = d
            .with_overrides("[dc_bus]\ncapacitance_f = 4e-4\nsource_resistance_ohm = 0.08\n")
            .unwrap_err();
        assert!(
            e.to_string().contains("dc_bus.source_resistance_ohm"),
            "{e}"
        );
        let e = d
            .with_overrides("[dc_bus]\nsource_voltage_v = 28.0\n")
            .unwrap_err();
        assert!(
            e.to_string().contains("inverter.hardware_trip_current_a"),
            "{e}"
        );
    }
}
