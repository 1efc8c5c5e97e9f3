//! The plant: every component composed as the paper draws it (figure 15), advanced one tick at a time.
//!
//! Signal flow inside one rate evaluation ([`evaluate`]): the inverter's legs (eq. 5) on the bus voltage give
//! the motor's dq voltage; the PMSM (eq. 1-4) gives currents and torque; the pump, driven at the shaft speed,
//! delivers into the hydraulic block (mode valve, check valves, relief valves, accumulator) and the jack's
//! chambers; the jack's force drives the rod and body, the transmission compliance and the lever turn the
//! elevator, which carries the aerodynamic hinge torque (eq. 14-19) at the tick's flight condition.
//!
//! [`Plant::tick`] holds the inputs over the tick (zero-order hold, the LET contract of docs/DESIGN.md section 2)
//! and runs `integrator.substeps_per_tick` RK4 substeps; discrete states (the chopper's hysteresis, the
//! open-phase projection) change only between substeps. The switching model of the inverter instead stops
//! the integrator on every carrier edge. No allocation, I/O or lock happens in a tick.

use crate::aero::{dynamic_pressure_pa, HingeTorqueLaw, KMH_TO_M_S};
use crate::atmosphere::density_kg_m3;
use crate::dc_bus;
use crate::elevator::{jam_torque_nm, Elevator};
use crate::faults::{FaultError, FaultSet, PlantFault};
use crate::hydraulic_block::{self as hb, Accumulator, CheckValveState};
use crate::integrator::{rk4_step, rk4_step_from};
use crate::inverter;
use crate::jack::Jack;
use crate::linkage::Linkage;
use crate::park::{self, Angle};
use crate::pmsm::{inter_turn_is_dynamic, Motor};
use crate::pump::Pump;
use crate::sensors::{SensorSample, SensorTruth, Sensors, FLAG_BRIDGE_TRIPPED, FLAG_CHOPPER_ON};
use crate::short_circuit::{self as sc, ShortCircuitEvent};
use crate::smooth;
use crate::state::{ContinuousState, PlantState};
use crate::trim::TrimPoint;
use rt_core::contract::params::{EhaParams, HydraulicParams, ParamError};
use std::cell::Cell;
use std::f64::consts::{FRAC_1_SQRT_2, TAU};

/// What the plant receives at each tick (held over the tick).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    /// Switching function of leg a, in [0, 1] (clamped; NaN counts as 0.5).
    pub ka: f64,
    /// Switching function of leg b.
    pub kb: f64,
    /// Switching function of leg c.
    pub kc: f64,
    /// Drive enable: false opens every switch (currents decay through the diodes, the motor free-wheels).
    pub drive_enable: bool,
    /// Mode valve command: true = active (energised), false = damping (the fail-safe).
    pub mode_valve_active: bool,
    /// Altitude, m (clamped to [-19000, 19000]; NaN counts as 0).
    pub altitude_m: f64,
    /// True airspeed, km/h (clamped to [0, 2000]; NaN counts as 0).
    pub airspeed_kmh: f64,
    /// Gust: extra hinge torque on the surface, N m, positive towards positive deflection.
    pub gust_nm: f64,
    /// Drive the pump at this shaft speed instead of the motor model (the paper's AMESim interface, figure
    /// 8 input 4): the motor's electrical model still runs, its speed is imposed. `None` in normal use.
    pub motor_speed_override_rad_s: Option<f64>,
}

impl Default for Inputs {
    /// Bridge off, valve in damping, duties at mid-bus, sea level, no airspeed.
    fn default() -> Self {
        Inputs {
            ka: 0.5,
            kb: 0.5,
            kc: 0.5,
            drive_enable: false,
            mode_valve_active: false,
            altitude_m: 0.0,
            airspeed_kmh: 0.0,
            gust_nm: 0.0,
            motor_speed_override_rad_s: None,
        }
    }
}

/// Why a plant could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Params(#[from] ParamError),
    #[error("trim: {0}")]
    Trim(String),
    #[error(transparent)]
    Fault(#[from] FaultError),
}

/// Quantities of interest at one instant, computed alongside the rates (not part of the state).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Diagnostics {
    /// Electromagnetic torque (eq. 3), N m.
    pub cem_nm: f64,
    /// Pump torque Cr, N m.
    pub pump_torque_nm: f64,
    /// Drag of an inter-turn short, N m.
    pub short_drag_nm: f64,
    /// dq voltage at the motor, V (for a current confined to one loop: the dq image of the loop voltage).
    pub vsd_v: f64,
    pub vsq_v: f64,
    /// Electric power into the motor, W.
    pub electric_power_w: f64,
    /// Inverter output currents, A.
    pub i_out_a: [f64; 3],
    /// Leg voltages from the negative rail, V.
    pub v_legs_v: [f64; 3],
    /// DC currents: drawn by the inverter, from the source, into the chopper, A.
    pub i_inverter_a: f64,
    pub i_source_a: f64,
    pub i_chopper_a: f64,
    /// LP (accumulator) pressure, Pa.
    pub p_acc_pa: f64,
    /// Pump port flows into lines 1 and 2, m3/s.
    pub q_pump_a_m3_s: f64,
    pub q_pump_b_m3_s: f64,
    /// Check valve flows into chambers 1 and 2, m3/s.
    pub q_check1_m3_s: f64,
    pub q_check2_m3_s: f64,
    /// Net relief flow from chamber 1 to chamber 2, m3/s.
    pub q_relief_12_m3_s: f64,
    /// Damping orifice flow from chamber 1 to chamber 2, m3/s.
    pub q_damping_12_m3_s: f64,
    /// Transmission force, N (positive pushes the surface towards positive deflection).
    pub link_force_n: f64,
    /// Effective lever arm, m.
    pub r_eff_m: f64,
    /// Aerodynamic hinge torque (eq. 19), N m.
    pub hinge_torque_nm: f64,
    /// Gust torque, N m.
    pub gust_nm: f64,
    /// The last shoot-through's peak current and the charge it took from the DC link (zero until one).
    pub short_circuit: ShortCircuitEvent,
}

/// Everything constant between fault events: the components' constants with the faults applied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Model {
    pub motor: Motor,
    pub pump: Pump,
    pub jack: Jack,
    pub linkage: Linkage,
    pub elevator: Elevator,
    pub acc: Accumulator,
    pub hyd: HydraulicParams,
    pub bulk_pa: f64,
    pub check: [CheckValveState; 2],
    pub relief_crack_pa: f64,
    pub relief_band_pa: f64,
    pub relief_q_full_m3_s: f64,
    pub relief_stuck_conductance: f64,
    pub damping_conductance: f64,
    pub floor_pa: f64,
    pub floor_band_pa: f64,
    pub mode_switch_s: f64,
    pub mode_forced: Option<f64>,
    pub acc_leak_conductance: f64,
    pub r_off_ohm: f64,
    pub diode_eps_a: f64,
    pub switch_open: Option<(usize, bool)>,
    /// Loop direction of an open phase.
    pub open_loop: Option<[f64; 3]>,
    /// A phase-to-phase short a-b is present (its resistance may be 0).
    pub short_active: bool,
    pub short_ohm: f64,
    /// The hardware overcurrent trip current, A.
    pub hw_trip_a: f64,
    pub inter_turn_sigma: f64,
    pub inter_turn_rf_ohm: f64,
    /// `faults.inter_turn_loop_inductance_h`, H.
    pub inter_turn_l_loop_h: f64,
    /// The inter-turn short's loop current is integrated (`ContinuousState::i_f_a`); otherwise it is taken
    /// quasi-statically (see [`crate::pmsm`]).
    pub inter_turn_dynamic: bool,
    pub source_v: f64,
    pub source_r_ohm: f64,
    pub source_connected: bool,
    pub capacitance_f: f64,
    pub chopper_r_ohm: f64,
    pub chopper_failed: bool,
    pub jammed: bool,
    pub jam_k: f64,
    pub jam_c: f64,
    pub fault_gust_nm: f64,
}

/// The direction of the a-b loop in abc.
const U_AB: [f64; 3] = [FRAC_1_SQRT_2, -FRAC_1_SQRT_2, 0.0];

impl Model {
    pub(crate) fn new(p: &EhaParams, f: &FaultSet) -> Self {
        use PlantFault as F;
        let h = &p.hydraulic;
        let mut check = [CheckValveState::Normal; 2];
        for (fault, state) in [
            (F::CheckValveStuckClosed, CheckValveState::StuckClosed),
            (F::CheckValveStuckOpen, CheckValveState::StuckOpen),
        ] {
            if let Some(c) = f.get(fault) {
                let c = c as u32;
                if c == 1 || c == 3 {
                    check[0] = state;
                }
                if c == 2 || c == 3 {
                    check[1] = state;
                }
            }
        }
        let relief_band_pa = h.relief_full_flow_pa - h.relief_crack_pa;
        let relief_crack_pa = f
            .get(F::ReliefValveLowCrack)
            .map_or(h.relief_crack_pa, |c| c.min(h.relief_crack_pa));
        let open_loop = f.get(F::MotorPhaseOpen).map(|k| {
            let mut u = [0.0; 3];
            let (m, n) = match k as u32 {
                1 => (1, 2),
                2 => (0, 2),
                _ => (0, 1),
            };
            u[m] = FRAC_1_SQRT_2;
            u[n] = -FRAC_1_SQRT_2;
            u
        });
        let switch_open = f.get(F::InverterSwitchOpen).map(|n| {
            let n = n as usize - 1;
            (n / 2, n & 1 == 0)
        });
        let mode_forced = if f.is_active(F::ModeValveStuckDamping) {
            Some(0.0)
        } else if f.is_active(F::ModeValveStuckActive) {
            Some(1.0)
        } else {
            None
        };
        let inter_turn_sigma = f.get(F::MotorInterTurnShort).unwrap_or(0.0);
        Model {
            motor: Motor::new(&p.pmsm),
            pump: Pump::new(&p.pump, f.get(F::PumpLeakageGrowth).unwrap_or(1.0)),
            jack: Jack::new(&p.jack, f.get(F::JackSealWear).unwrap_or(1.0)),
            linkage: Linkage::new(&p.linkage, !f.is_active(F::Disconnection)),
            elevator: Elevator::new(&p.elevator),
            acc: Accumulator::new(h),
            hyd: *h,
            bulk_pa: h.bulk_modulus_pa,
            check,
            relief_crack_pa,
            relief_band_pa,
            relief_q_full_m3_s: h.relief_full_flow_m3_s,
            relief_stuck_conductance: f
                .get(F::ReliefValveStuckOpen)
                .map_or(0.0, |x| x * h.relief_full_flow_m3_s / relief_band_pa),
            damping_conductance: h.damping_orifice_conductance_m3_s_pa,
            floor_pa: h.cavitation_floor_pa,
            floor_band_pa: h.cavitation_band_pa,
            mode_switch_s: h.mode_valve_switching_time_s,
            mode_forced,
            acc_leak_conductance: f.get(F::AccumulatorExternalLeak).unwrap_or(0.0),
            r_off_ohm: p.inverter.off_state_decay_ohm,
            diode_eps_a: p.inverter.diode_smoothing_a,
            switch_open,
            open_loop,
            short_active: f.is_active(F::MotorPhaseToPhaseShort),
            short_ohm: f.get(F::MotorPhaseToPhaseShort).unwrap_or(0.0),
            hw_trip_a: p.inverter.hardware_trip_current_a,
            inter_turn_sigma,
            inter_turn_rf_ohm: p.faults.inter_turn_short_resistance_ohm,
            inter_turn_l_loop_h: p.faults.inter_turn_loop_inductance_h,
            inter_turn_dynamic: inter_turn_is_dynamic(
                inter_turn_sigma,
                p.pmsm.ra_ohm,
                p.faults.inter_turn_short_resistance_ohm,
                p.faults.inter_turn_loop_inductance_h,
            ),
            source_v: p.dc_bus.source_voltage_v * (1.0 - f.get(F::DcBusSag).unwrap_or(0.0)),
            source_r_ohm: p.dc_bus.source_resistance_ohm,
            source_connected: !f.is_active(F::DcBusLoss),
            capacitance_f: p.dc_bus.capacitance_f,
            chopper_r_ohm: p.dc_bus.chopper_resistance_ohm,
            chopper_failed: f.is_active(F::BrakeChopperFailed),
            jammed: f.is_active(F::MechanicalJam),
            jam_k: p.faults.jam_stiffness_nm_rad,
            jam_c: p.faults.jam_damping_nm_s_rad,
            fault_gust_nm: f.get(F::Gust).unwrap_or(0.0),
        }
    }
}

/// What a tick holds constant: the inputs after sanitising, and the discrete states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Drive {
    pub duties: [f64; 3],
    pub bridge_on: bool,
    pub omega_imposed: Option<f64>,
    pub mode_target: f64,
    pub hinge: HingeTorqueLaw,
    pub gust_nm: f64,
    pub chopper_on: bool,
    pub theta_jam_rad: f64,
    /// The hardware overcurrent trip opened the bridge this tick (latched by [`Plant::advance`]).
    pub hw_trip: bool,
}

fn duty(k: f64) -> f64 {
    if k.is_nan() {
        0.5
    } else {
        smooth::clamp(k, 0.0, 1.0)
    }
}

fn finite_or(x: f64, default: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        default
    }
}

/// The hinge-torque law at the inputs' flight condition (eq. 14-19 at the ISA density, eq. 20).
fn hinge_law(p: &EhaParams, u: &Inputs) -> HingeTorqueLaw {
    let altitude = smooth::clamp(finite_or(u.altitude_m, 0.0), -19_000.0, 19_000.0);
    let speed = smooth::clamp(finite_or(u.airspeed_kmh, 0.0), 0.0, 2000.0) * KMH_TO_M_S;
    let q = dynamic_pressure_pa(density_kg_m3(&p.aero, altitude), speed);
    HingeTorqueLaw::new(&p.aero, q)
}

/// The last flight condition's hinge-torque law: the atmosphere and the aerodynamic constants are worked out
/// again only when the altitude or the airspeed changes (bit for bit), not twice a tick. A pure cache: the
/// law it gives is the one [`hinge_law`] computes for those inputs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct HingeMemo {
    key: Option<(u64, u64)>,
    law: Option<HingeTorqueLaw>,
}

impl HingeMemo {
    fn law(memo: &Cell<HingeMemo>, p: &EhaParams, u: &Inputs) -> HingeTorqueLaw {
        let key = Some((u.altitude_m.to_bits(), u.airspeed_kmh.to_bits()));
        let m = memo.get();
        match m.law {
            Some(law) if m.key == key => law,
            _ => {
                let law = hinge_law(p, u);
                memo.set(HingeMemo {
                    key,
                    law: Some(law),
                });
                law
            }
        }
    }
}

/// A tick begun by [`Plant::begin_tick`]: its drive, and the rates at the state it began from, which are the
/// first RK4 stage of the tick's first substep (computed once, for the record and the integration).
#[derive(Debug, Clone, Copy)]
pub struct BegunTick {
    inputs: Inputs,
    drive: Drive,
    x: ContinuousState,
    chopper_on: bool,
    theta_jam_rad: f64,
    tick: u64,
    model_generation: u64,
    rates: ContinuousState,
    /// The diagnostics at the state the tick begins from, under its drive.
    pub diagnostics: Diagnostics,
}

impl BegunTick {
    /// The inputs the tick was begun with.
    pub fn inputs(&self) -> &Inputs {
        &self.inputs
    }
}

impl Drive {
    pub(crate) fn new(m: &Model, s: &PlantState, u: &Inputs, hinge: HingeTorqueLaw) -> Self {
        let target = if u.mode_valve_active { 1.0 } else { 0.0 };
        let duties = [duty(u.ka), duty(u.kb), duty(u.kc)];
        let enabled = u.drive_enable && !s.bridge_tripped;
        let hw_trip = enabled && m.short_trips(&duties, s.x.v_dc_v);
        Drive {
            duties,
            bridge_on: enabled && !hw_trip,
            omega_imposed: u.motor_speed_override_rad_s.filter(|w| w.is_finite()),
            mode_target: m.mode_forced.unwrap_or(target),
            hinge,
            gust_nm: finite_or(u.gust_nm, 0.0) + m.fault_gust_nm,
            chopper_on: s.chopper_on,
            theta_jam_rad: s.theta_jam_rad,
            hw_trip,
        }
    }
}

impl Model {
    /// Whether a phase-to-phase short a-b draws more than the hardware trip current from legs at `duties`
    /// on a bus at `v_bus_v` (no short: never).
    #[inline]
    fn short_trips(&self, duties: &[f64; 3], v_bus_v: f64) -> bool {
        self.short_active
            && sc::short_trips(
                (duties[0] - duties[1]) * v_bus_v.max(0.0),
                self.short_ohm,
                self.hw_trip_a,
            )
    }
}

#[inline]
fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// A conducting bridge: the leg voltages (duty times bus, an open switch's leg set by its diode) and the
/// currents out of the legs (the motor's, plus a phase-to-phase short's between a and b).
#[inline(always)]
fn conducting_legs(m: &Model, d: &Drive, e_bus: f64, i_m: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let mut v = [
        d.duties[0] * e_bus,
        d.duties[1] * e_bus,
        d.duties[2] * e_bus,
    ];
    if let Some((leg, upper)) = m.switch_open {
        v[leg] =
            inverter::leg_with_open_switch(d.duties[leg], e_bus, i_m[leg], upper, m.diode_eps_a);
    }
    let mut i_out = i_m;
    if m.short_active {
        let i_s = sc::short_current_a(v[0] - v[1], m.short_ohm, m.hw_trip_a);
        i_out[0] += i_s;
        i_out[1] -= i_s;
    }
    (v, i_out)
}

/// The currents out of the inverter's legs at `x` (what the phase current sensors see): the `i_out_a` of
/// [`evaluate`]'s diagnostics, without the rest of the rate function.
#[inline]
fn output_currents(x: &ContinuousState, m: &Model, d: &Drive) -> [f64; 3] {
    let angle = Angle::new(m.motor.p * x.theta_m_rad);
    let i_m = park::dq_to_abc(x.isd_a, x.isq_a, &angle);
    if d.bridge_on {
        conducting_legs(m, d, x.v_dc_v.max(0.0), i_m).1
    } else {
        i_m
    }
}

/// The plant's rate function: `dx/dt = f(x)` for the tick's model and drive, with the diagnostics.
#[inline(always)]
pub(crate) fn evaluate(
    x: &ContinuousState,
    m: &Model,
    d: &Drive,
) -> (ContinuousState, Diagnostics) {
    let mo = &m.motor;
    let angle = Angle::new(mo.p * x.theta_m_rad);
    let omega_m = x.omega_m_rad_s;
    let omega_e = mo.p * omega_m;
    let e_bus = x.v_dc_v.max(0.0);
    let i_m = park::dq_to_abc(x.isd_a, x.isq_a, &angle);

    // --- Inverter (eq. 5) and PMSM currents (eq. 1-2).
    let mut i_out = i_m;
    let v_legs;
    let i_inverter;
    let (disd, disq, vsd, vsq, p_el);
    if d.bridge_on {
        let v;
        (v, i_out) = conducting_legs(m, d, e_bus, i_m);
        v_legs = v;
        if let Some(u) = m.open_loop {
            let v_loop = dot3(&u, &v);
            (disd, disq) = mo.loop_current_rates(x.isd_a, x.isq_a, omega_e, &angle, &u, v_loop);
            p_el = v_loop * dot3(&u, &i_m);
            let (ud, uq) = park::abc_to_dq(&u, &angle);
            (vsd, vsq) = (ud * v_loop, uq * v_loop);
        } else {
            (vsd, vsq) = park::abc_to_dq(&v, &angle);
            (disd, disq) = mo.current_rates(x.isd_a, x.isq_a, omega_e, vsd, vsq);
            p_el = vsd * x.isd_a + vsq * x.isq_a;
        }
        i_inverter = inverter::bus_current_a(&v_legs, &i_out, e_bus);
    } else {
        let emf = park::dq_to_abc(0.0, omega_e * mo.km_wb, &angle);
        let loop_dir = m
            .open_loop
            .or(if m.short_active { Some(U_AB) } else { None });
        if let Some(u) = loop_dir {
            let i_u = dot3(&u, &i_m);
            let (v_loop, clamped) = if m.open_loop.is_some() {
                let want = dot3(&u, &emf) - m.r_off_ohm * i_u;
                let v = inverter::bridge_off_loop_voltage(
                    std::f64::consts::SQRT_2 * dot3(&u, &emf),
                    std::f64::consts::SQRT_2 * i_u,
                    e_bus,
                    m.r_off_ohm,
                ) * FRAC_1_SQRT_2;
                (v, v != want)
            } else {
                // Terminals a and b joined through the short, the third phase idle.
                (-0.5 * m.short_ohm * i_u, false)
            };
            (disd, disq) = mo.loop_current_rates(x.isd_a, x.isq_a, omega_e, &angle, &u, v_loop);
            p_el = v_loop * i_u;
            i_inverter = if clamped && e_bus > 1e-9 {
                p_el / e_bus
            } else {
                0.0
            };
            v_legs = [0.5 * e_bus; 3];
            let (ud, uq) = park::abc_to_dq(&u, &angle);
            (vsd, vsq) = (ud * v_loop, uq * v_loop);
        } else {
            let v = inverter::bridge_off_legs(&emf, &i_m, e_bus, m.r_off_ohm);
            (vsd, vsq) = park::abc_to_dq(&v, &angle);
            (disd, disq) = mo.current_rates(x.isd_a, x.isq_a, omega_e, vsd, vsq);
            p_el = vsd * x.isd_a + vsq * x.isq_a;
            // Only legs sitting on the positive rail exchange current with the bus (diode conduction).
            let mut i_plus = 0.0;
            for k in 0..3 {
                if v[k] >= e_bus {
                    i_plus += i_m[k];
                }
            }
            i_inverter = i_plus;
            v_legs = v;
        }
    }

    // --- DC bus.
    let i_source =
        dc_bus::source_current_a(m.source_v, m.source_r_ohm, x.v_dc_v, m.source_connected);
    let i_chopper = dc_bus::chopper_current_a(x.v_dc_v, d.chopper_on, m.chopper_r_ohm);
    let dv_dc = dc_bus::voltage_rate_v_s(m.capacitance_f, i_source, i_inverter, i_chopper);

    // --- Hydraulic block: mode valve, pump, valves, accumulator.
    let s = smooth::clamp(x.mode_valve_position, 0.0, 1.0);
    let ds = hb::mode_valve_rate(x.mode_valve_position, d.mode_target, m.mode_switch_s);
    let p_acc = m.acc.pressure_pa(x.acc_gas_abs_pa, x.acc_gas_volume_m3);
    let p_a = s * x.p1_pa + (1.0 - s) * p_acc;
    let p_b = s * x.p2_pa + (1.0 - s) * p_acc;
    let pump = m.pump.flows(omega_m, p_a, p_b, p_acc);
    let dp12 = x.p1_pa - x.p2_pa;
    let q_cv1 = check_flow(m, p_acc - x.p1_pa, 0);
    let q_cv2 = check_flow(m, p_acc - x.p2_pa, 1);
    let q_relief = hb::relief_flow_m3_s(
        dp12,
        m.relief_crack_pa,
        m.relief_band_pa,
        m.relief_q_full_m3_s,
    ) - hb::relief_flow_m3_s(
        -dp12,
        m.relief_crack_pa,
        m.relief_band_pa,
        m.relief_q_full_m3_s,
    ) + m.relief_stuck_conductance * dp12;
    let q_damp = (1.0 - s) * m.damping_conductance * dp12;
    let q_cp = m.jack.cross_piston_leakage_m3_s_pa * dp12;
    let q1 = s * pump.q_a_m3_s + q_cv1 - q_relief - q_damp - q_cp;
    let q2 = s * pump.q_b_m3_s + q_cv2 + q_relief + q_damp + q_cp;
    let q_leak_out = m.acc_leak_conductance * p_acc.max(0.0);
    let q_acc_in =
        (1.0 - s) * (pump.q_a_m3_s + pump.q_b_m3_s) + pump.q_case_m3_s - q_cv1 - q_cv2 - q_leak_out;
    let (dp_gas, dv_gas) = m.acc.rates(x.acc_gas_abs_pa, x.acc_gas_volume_m3, q_acc_in);

    // --- Motor torque balance (eq. 3-4).
    let cem = mo.torque_nm(x.isd_a, x.isq_a);
    let (short_drag, di_f) = if m.inter_turn_dynamic {
        let sigma = m.inter_turn_sigma;
        (
            mo.inter_turn_drag_nm(sigma, &angle, x.i_f_a),
            mo.inter_turn_loop_current_rate(
                sigma,
                m.inter_turn_rf_ohm,
                m.inter_turn_l_loop_h,
                &angle,
                omega_m,
                x.i_f_a,
            ),
        )
    } else if m.inter_turn_sigma > 0.0 {
        let drag =
            mo.inter_turn_short_torque_nm(m.inter_turn_sigma, m.inter_turn_rf_ohm, &angle, omega_m);
        (drag, 0.0)
    } else {
        (0.0, 0.0)
    };
    let domega = if d.omega_imposed.is_some() {
        0.0
    } else {
        mo.speed_rate(cem, pump.torque_nm + short_drag, omega_m)
    };

    // --- Jack chambers and forces.
    let x_jack = x.x_rod_m - x.x_body_m;
    let v_rel = x.v_rod_m_s - x.v_body_m_s;
    let (dp1, dp2) = m.jack.pressure_rates(m.bulk_pa, x_jack, q1, q2, v_rel);
    let dp1 = hb::cavitation_limited_rate(x.p1_pa, dp1, m.floor_pa, m.floor_band_pa);
    let dp2 = hb::cavitation_limited_rate(x.p2_pa, dp2, m.floor_pa, m.floor_band_pa);
    let f_pressure = m.jack.area_m2 * dp12;

    // --- Linkage and elevator.
    let lever = m.linkage.lever(x.theta_el_rad);
    let f_link = m
        .linkage
        .force_n(&lever, x.x_rod_m, x.v_rod_m_s, x.omega_el_rad_s);
    let (a_rod, a_body) =
        m.jack
            .accelerations(f_pressure, f_link, x_jack, v_rel, x.x_body_m, x.v_body_m_s);
    let hinge = d.hinge.torque_nm(x.theta_el_rad);
    let jam = if m.jammed {
        jam_torque_nm(
            x.theta_el_rad,
            x.omega_el_rad_s,
            d.theta_jam_rad,
            m.jam_k,
            m.jam_c,
        )
    } else {
        0.0
    };
    let alpha = m.elevator.acceleration(
        x.theta_el_rad,
        x.omega_el_rad_s,
        f_link * lever.r_eff_m + hinge + d.gust_nm + jam,
    );

    let rates = ContinuousState {
        isd_a: disd,
        isq_a: disq,
        omega_m_rad_s: domega,
        theta_m_rad: omega_m,
        v_dc_v: dv_dc,
        p1_pa: dp1,
        p2_pa: dp2,
        acc_gas_abs_pa: dp_gas,
        acc_gas_volume_m3: dv_gas,
        mode_valve_position: ds,
        x_body_m: x.v_body_m_s,
        v_body_m_s: a_body,
        x_rod_m: x.v_rod_m_s,
        v_rod_m_s: a_rod,
        theta_el_rad: x.omega_el_rad_s,
        omega_el_rad_s: alpha,
        i_f_a: di_f,
    };
    let diag = Diagnostics {
        cem_nm: cem,
        pump_torque_nm: pump.torque_nm,
        short_drag_nm: short_drag,
        vsd_v: vsd,
        vsq_v: vsq,
        electric_power_w: p_el,
        i_out_a: i_out,
        v_legs_v: v_legs,
        i_inverter_a: i_inverter,
        i_source_a: i_source,
        i_chopper_a: i_chopper,
        p_acc_pa: p_acc,
        q_pump_a_m3_s: pump.q_a_m3_s,
        q_pump_b_m3_s: pump.q_b_m3_s,
        q_check1_m3_s: q_cv1,
        q_check2_m3_s: q_cv2,
        q_relief_12_m3_s: q_relief,
        q_damping_12_m3_s: q_damp,
        link_force_n: f_link,
        r_eff_m: lever.r_eff_m,
        hinge_torque_nm: hinge,
        gust_nm: d.gust_nm,
        short_circuit: ShortCircuitEvent::default(),
    };
    (rates, diag)
}

#[inline]
fn check_flow(m: &Model, dp: f64, chamber: usize) -> f64 {
    hb::check_valve_flow_m3_s(&m.hyd, dp, m.check[chamber])
}

/// The plant: parameters, the model with its faults, and the state.
#[derive(Debug, Clone)]
pub struct Plant {
    params: EhaParams,
    model: Model,
    state: PlantState,
    drive: Drive,
    /// The equilibrium of [`Plant::trimmed`].
    pub(crate) trim_point: Option<TrimPoint>,
    hinge_memo: Cell<HingeMemo>,
    /// Counts the model's changes (fault injections and clearances): a [`BegunTick`] of an older model is
    /// not continued.
    model_generation: u64,
    /// The last shoot-through's surge (reported in the diagnostics).
    short_circuit: ShortCircuitEvent,
}

impl Plant {
    /// A plant at rest: surface at 0 deg, pressures at the accumulator's nominal, mode valve in damping,
    /// motor stopped, bus charged to the source voltage. The parameters are validated.
    pub fn new(params: &EhaParams) -> Result<Self, PlantError> {
        params.validate()?;
        let h = &params.hydraulic;
        let (gas_p, gas_v) = Accumulator::gas_state_at(h, h.accumulator_nominal_pa);
        let linkage = Linkage::new(&params.linkage, true);
        let x_lever = linkage.lever(0.0).x_m;
        let x = ContinuousState {
            v_dc_v: params.dc_bus.source_voltage_v,
            p1_pa: h.accumulator_nominal_pa,
            p2_pa: h.accumulator_nominal_pa,
            acc_gas_abs_pa: gas_p,
            acc_gas_volume_m3: gas_v,
            x_rod_m: x_lever,
            ..ContinuousState::default()
        };
        Ok(Self::with_state(params, x))
    }

    /// A plant with the given continuous state, no fault, discrete states reset.
    pub fn with_state(params: &EhaParams, x: ContinuousState) -> Self {
        let faults = FaultSet::default();
        let model = Model::new(params, &faults);
        let state = PlantState {
            x,
            chopper_on: false,
            bridge_tripped: false,
            theta_jam_rad: 0.0,
            tick: 0,
            faults,
            sensors: Sensors::new(&params.sensors),
        };
        let inputs = Inputs::default();
        let drive = Drive::new(&model, &state, &inputs, hinge_law(params, &inputs));
        let mut plant = Plant {
            params: *params,
            model,
            state,
            drive,
            trim_point: None,
            hinge_memo: Cell::new(HingeMemo::default()),
            model_generation: 0,
            short_circuit: ShortCircuitEvent::default(),
        };
        plant.take_sample();
        plant
    }

    /// The parameters.
    pub fn params(&self) -> &EhaParams {
        &self.params
    }

    /// The state.
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// The continuous state, for tests and scenario set-up (the next tick starts from it).
    pub fn continuous_mut(&mut self) -> &mut ContinuousState {
        &mut self.state.x
    }

    /// Every bit of the state (continuous, discrete, faults, sensor memories), little-endian.
    pub fn state_bytes(&self) -> Vec<u8> {
        self.state.to_bytes()
    }

    /// Ticks run.
    pub fn tick_count(&self) -> u64 {
        self.state.tick
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.state.tick as f64 * self.params.integrator.tick_s()
    }

    /// The sensor sample of the current state (taken at the end of the last tick).
    pub fn sensors(&self) -> SensorSample {
        *self.state.sensors.last()
    }

    /// The state's rates under the drive of the last tick (for tests and benches).
    pub fn rates(&self) -> ContinuousState {
        evaluate(&self.state.x, &self.model, &self.drive).0
    }

    /// Diagnostics at the current state under the drive of the last tick.
    pub fn diagnostics(&self) -> Diagnostics {
        self.with_event(evaluate(&self.state.x, &self.model, &self.drive).1)
    }

    /// Diagnostics at the current state under `inputs`.
    pub fn diagnostics_with(&self, inputs: &Inputs) -> Diagnostics {
        let d = self.drive_for(inputs);
        self.with_event(evaluate(&self.state.x, &self.model, &d).1)
    }

    /// `diag` with the plant's last short-circuit event.
    fn with_event(&self, diag: Diagnostics) -> Diagnostics {
        Diagnostics {
            short_circuit: self.short_circuit,
            ..diag
        }
    }

    /// The drive `inputs` give at the present state.
    fn drive_for(&self, inputs: &Inputs) -> Drive {
        let hinge = HingeMemo::law(&self.hinge_memo, &self.params, inputs);
        Drive::new(&self.model, &self.state, inputs, hinge)
    }

    /// Begins a tick with `inputs`: their drive, and the rates and diagnostics at the present state under it
    /// (what a record of the tick's start shows). [`Plant::finish_tick`] then advances the plant exactly as
    /// [`Plant::tick`] with the same inputs would, without evaluating the rates at the start a second time.
    pub fn begin_tick(&self, inputs: &Inputs) -> BegunTick {
        let drive = self.drive_for(inputs);
        let (rates, diagnostics) = evaluate(&self.state.x, &self.model, &drive);
        let diagnostics = self.with_event(diagnostics);
        BegunTick {
            inputs: *inputs,
            drive,
            x: self.state.x,
            chopper_on: self.state.chopper_on,
            theta_jam_rad: self.state.theta_jam_rad,
            tick: self.state.tick,
            model_generation: self.model_generation,
            rates,
            diagnostics,
        }
    }

    /// Advances the plant by the tick `begun` began (see [`Plant::begin_tick`]). If the plant changed since
    /// (its state, tick or model), the start's rates are evaluated again: the result is always that of
    /// [`Plant::tick`] with the begun tick's inputs.
    pub fn finish_tick(&mut self, begun: &BegunTick) {
        let bits = |x: &ContinuousState| x.to_array().map(f64::to_bits);
        let same = begun.tick == self.state.tick
            && begun.model_generation == self.model_generation
            && begun.chopper_on == self.state.chopper_on
            && begun.theta_jam_rad.to_bits() == self.state.theta_jam_rad.to_bits()
            && bits(&begun.x) == bits(&self.state.x);
        if same {
            self.drive = begun.drive;
            self.advance(Some(&begun.rates));
        } else {
            self.tick(&begun.inputs);
        }
    }

    /// The active faults.
    pub fn faults(&self) -> &FaultSet {
        &self.state.faults
    }

    /// Injects `fault` with `magnitude` (see [`crate::faults`]); it acts from the next tick on. A
    /// shoot-through in a conducting bridge discharges the DC link at once ([`crate::short_circuit`]); an
    /// inter-turn short's loop current starts from 0.
    pub fn inject(&mut self, fault: PlantFault, magnitude: f64) -> Result<(), FaultError> {
        self.state.faults.insert(fault, magnitude)?;
        let x = &mut self.state.x;
        match fault {
            PlantFault::InverterShootThrough => {
                if self.drive.bridge_on && !self.state.bridge_tripped {
                    let ev = sc::desaturation_event(&self.params.inverter, x.v_dc_v);
                    x.v_dc_v -= ev.charge_c / self.params.dc_bus.capacitance_f;
                    self.short_circuit = ev;
                }
                self.state.bridge_tripped = true;
            }
            PlantFault::MechanicalJam => self.state.theta_jam_rad = x.theta_el_rad,
            PlantFault::AccumulatorGasLoss => x.acc_gas_abs_pa *= 1.0 - magnitude,
            PlantFault::MotorInterTurnShort => x.i_f_a = 0.0,
            _ => {}
        }
        self.state.sensors.on_inject(fault, self.time_s());
        self.model = Model::new(&self.params, &self.state.faults);
        self.model_generation += 1;
        self.project_currents();
        Ok(())
    }

    /// Clears `fault` (from the next tick on). A gas loss stays lost; a bridge tripped by a shoot-through or
    /// by a phase-to-phase short's overcurrent is re-armed with its fault's clearance (unless a shoot-through
    /// is still present); an inter-turn short's loop current returns to 0.
    pub fn clear(&mut self, fault: PlantFault) {
        self.state.faults.remove(fault);
        if fault == PlantFault::MotorInterTurnShort {
            self.state.x.i_f_a = 0.0;
        }
        if matches!(
            fault,
            PlantFault::InverterShootThrough | PlantFault::MotorPhaseToPhaseShort
        ) {
            self.state.bridge_tripped = self
                .state
                .faults
                .is_active(PlantFault::InverterShootThrough);
        }
        self.model = Model::new(&self.params, &self.state.faults);
        self.model_generation += 1;
    }

    fn project_currents(&mut self) {
        if let Some(u) = self.model.open_loop {
            let x = &mut self.state.x;
            let angle = Angle::new(self.model.motor.p * x.theta_m_rad);
            (x.isd_a, x.isq_a) = self
                .model
                .motor
                .project_on_loop(x.isd_a, x.isq_a, &angle, &u);
        }
    }

    /// Discrete updates between substeps.
    #[inline]
    fn after_substep(&mut self) {
        let x = &mut self.state.x;
        x.mode_valve_position = smooth::clamp(x.mode_valve_position, 0.0, 1.0);
        let on = dc_bus::chopper_next(
            self.drive.chopper_on,
            x.v_dc_v,
            &self.params.dc_bus,
            self.model.chopper_failed,
        );
        self.drive.chopper_on = on;
        self.state.chopper_on = on;
        if self.model.open_loop.is_some() || (!self.drive.bridge_on && self.model.short_active) {
            let u = self.model.open_loop.unwrap_or(U_AB);
            let angle = Angle::new(self.model.motor.p * x.theta_m_rad);
            (x.isd_a, x.isq_a) = self
                .model
                .motor
                .project_on_loop(x.isd_a, x.isq_a, &angle, &u);
        }
    }

    /// Sets the drive from `inputs` without advancing (the next [`Plant::diagnostics`] and the sensor sample
    /// see it); [`Plant::tick`] does this itself.
    pub fn set_drive(&mut self, inputs: &Inputs) {
        self.drive = self.drive_for(inputs);
        self.take_sample();
    }

    /// Advances the plant by one tick with `inputs` held over it, then samples the sensors.
    pub fn tick(&mut self, inputs: &Inputs) {
        self.drive = self.drive_for(inputs);
        self.advance(None);
    }

    /// The tick under `self.drive`; `first_rates`: the rates at the present state under it, when known.
    fn advance(&mut self, first_rates: Option<&ContinuousState>) {
        let mut first_rates = first_rates.copied();
        if let Some(w) = self.drive.omega_imposed {
            self.state.x.omega_m_rad_s = w;
            first_rates = None;
        }
        let n = self.params.integrator.substeps_per_tick.max(1);
        let h = self.params.integrator.tick_s() / f64::from(n);
        if self.params.inverter.switching_model && self.drive.bridge_on {
            self.tick_switching(h);
        } else {
            for _ in 0..n {
                let (m, d) = (&self.model, &self.drive);
                self.state.x = match first_rates.take() {
                    Some(k1) => rk4_step_from(&self.state.x, h, &k1, |x| evaluate(x, m, d).0),
                    None => rk4_step(&self.state.x, h, |x| evaluate(x, m, d).0),
                };
                self.after_substep();
            }
        }
        self.state.bridge_tripped |= self.drive.hw_trip;
        let x = &mut self.state.x;
        x.theta_m_rad -= TAU * libm::floor(x.theta_m_rad / TAU);
        self.state.tick += 1;
        self.take_sample();
    }

    /// One tick of the switching model: the integrator stops on every carrier edge (exact edge times), and
    /// splits longer segments into steps no longer than `h_max`.
    fn tick_switching(&mut self, h_max: f64) {
        let period_ns = (1e9 / self.params.inverter.pwm_frequency_hz)
            .round()
            .max(1.0) as u64;
        let tick_ns = self.params.integrator.tick_period_ns;
        let period_s = period_ns as f64 * 1e-9;
        let offset_s = ((self.state.tick.wrapping_mul(tick_ns)) % period_ns) as f64 * 1e-9;
        let t_end = offset_s + tick_ns as f64 * 1e-9;
        let duties = self.drive.duties;
        let mut edges = [0.0; 128];
        let n_edges = inverter::carrier_edges(&duties, period_s, offset_s, t_end, &mut edges);
        let mut t = offset_s;
        for b in edges[..n_edges]
            .iter()
            .copied()
            .chain(std::iter::once(t_end))
        {
            let len = b - t;
            if len <= 1e-12 {
                continue;
            }
            self.drive.duties = inverter::leg_states(&duties, period_s, 0.5 * (t + b));
            if self.drive.bridge_on
                && self
                    .model
                    .short_trips(&self.drive.duties, self.state.x.v_dc_v)
            {
                self.drive.bridge_on = false;
                self.drive.hw_trip = true;
            }
            let steps = libm::ceil(len / h_max).max(1.0) as u32;
            let h = len / f64::from(steps);
            for _ in 0..steps {
                let (m, d) = (&self.model, &self.drive);
                self.state.x = rk4_step(&self.state.x, h, |x| evaluate(x, m, d).0);
                self.after_substep();
            }
            t = b;
        }
        self.drive.duties = duties;
    }

    fn take_sample(&mut self) {
        let i_out = output_currents(&self.state.x, &self.model, &self.drive);
        let x = &self.state.x;
        let truth = SensorTruth {
            jack_position_m: x.x_jack_m(),
            motor_speed_rad_s: x.omega_m_rad_s,
            rotor_angle_rad: x.theta_m_rad,
            phase_current_a_a: i_out[0],
            phase_current_b_a: i_out[1],
            dc_bus_voltage_v: x.v_dc_v,
            chamber1_pressure_pa: x.p1_pa,
            chamber2_pressure_pa: x.p2_pa,
            elevator_angle_rad: x.theta_el_rad,
            mode_valve_position: x.mode_valve_position,
        };
        let mut flags = 0;
        if self.state.bridge_tripped {
            flags |= FLAG_BRIDGE_TRIPPED;
        }
        if self.state.chopper_on {
            flags |= FLAG_CHOPPER_ON;
        }
        let t = self.time_s();
        self.state
            .sensors
            .sample(self.state.tick, t, &truth, &self.state.faults, flags);
    }

    /// Switching functions (min-max centred) that put the dq voltage `(vsd, vsq)` on the motor at the middle
    /// of the next tick, at the present speed; for open-loop tests and as the trim's hold command.
    pub fn duties_for_dq_voltage(&self, vsd_v: f64, vsq_v: f64) -> [f64; 3] {
        let x = &self.state.x;
        let half = 0.5 * self.params.integrator.tick_s();
        let angle = Angle::new(self.model.motor.p * (x.theta_m_rad + x.omega_m_rad_s * half));
        let v = park::dq_to_abc(vsd_v, vsq_v, &angle);
        let e = x.v_dc_v.max(1.0);
        let mid = 0.5 * (v[0].max(v[1]).max(v[2]) + v[0].min(v[1]).min(v[2]));
        [
            smooth::clamp(0.5 + (v[0] - mid) / e, 0.0, 1.0),
            smooth::clamp(0.5 + (v[1] - mid) / e, 0.0, 1.0),
            smooth::clamp(0.5 + (v[2] - mid) / e, 0.0, 1.0),
        ]
    }
}
