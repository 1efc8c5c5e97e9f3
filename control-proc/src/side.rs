//! The controller's side of a run, the same in every mode (in-process, lockstep, real time, replay): the
//! nominal model taken from a parameter set, the scenario's set point at each tick, one controller tick per
//! sensor sample, and the controller's half of the trace row.
//!
//! It knows nothing about processes or clocks: a caller hands it the sample of tick k and gets u_k back.

use rt_core::contract::params::EhaParams;
use rt_core::contract::payloads::{CommandsV1, SensorsV1};
use rt_core::contract::scenario::{PositionFeedback as ScenarioFeedback, Scenario};

use crate::config::{ControllerConfig, ResolverAngle};
use crate::controller::{Controller, ControllerError, OperatingPoint};
use crate::gains::DesignTargets;
use crate::nominal::{NominalModel, DEG};
use crate::position_loop::PositionFeedback;
use crate::signals::{CommandOutput, SensorInput};
use crate::transforms::{inverse_clarke, inverse_park, Dq, SinCos};

/// The controller's nominal model from a parameter set (the controller's own, which a scenario may set apart
/// from the plant's true one).
pub fn nominal_from_params(p: &EhaParams, base_period_ns: u64, divider: u32) -> NominalModel {
    NominalModel {
        ra_ohm: p.pmsm.ra_ohm,
        ld_h: p.pmsm.ld_h,
        lq_h: p.pmsm.lq_h,
        km_wb: p.pmsm.km_wb,
        pole_pairs: p.pmsm.pole_pairs,
        j_kg_m2: p.pmsm.inertia_kg_m2,
        viscous_nm_s_per_rad: p.pmsm.viscous_nm_s_rad,
        coulomb_nm: p.pmsm.coulomb_nm,
        e_bus_v: p.dc_bus.source_voltage_v,
        i_max_a: p.control.current_limit_a,
        speed_max_rpm: p.control.speed_limit_rpm,
        torque_max_nm: p.control.torque_limit_nm,
        pump_displacement_m3_per_rev: p.pump.displacement_m3_rev,
        jack_area_m2: p.jack.area_m2(),
        jack_half_stroke_m: p.jack.half_stroke_m,
        lever_arm_m: p.linkage.lever_arm_m,
        lever_neutral_rad: p.linkage.neutral_angle_deg * DEG,
        travel_min_rad: p.elevator.travel_min_deg * DEG,
        travel_max_rad: p.elevator.travel_max_deg * DEG,
        pump_internal_leak_m3_per_s_pa: p.pump.internal_leakage_m3_s_pa,
        pump_external_leak_m3_per_s_pa: p.pump.external_leakage_m3_s_pa,
        jack_cross_leak_m3_per_s_pa: p.jack.cross_piston_leakage_m3_s_pa,
        base_period_ns,
        slow_period_ns: base_period_ns * u64::from(divider),
    }
}

/// The controller's configuration for a scenario: design targets from the parameter set, the resolver as
/// the plant's sensor gives it (mechanical angle), the position feedback the scenario asks for.
pub fn config_for(nominal: &NominalModel, p: &EhaParams, scenario: &Scenario) -> ControllerConfig {
    let mut cfg = ControllerConfig::for_nominal(nominal);
    cfg.targets = DesignTargets {
        current_bandwidth_hz: p.control.current_loop_bandwidth_hz,
        speed_natural_hz: p.control.speed_loop_natural_frequency_hz,
        speed_damping: p.control.speed_loop_damping,
        position_gain_per_s: p.control.position_loop_gain_per_s,
        ..cfg.targets
    };
    cfg.resolver = ResolverAngle::Mechanical;
    cfg.position_feedback = match scenario.control.position_feedback {
        ScenarioFeedback::Jack => PositionFeedback::JackPosition,
        ScenarioFeedback::Surface => PositionFeedback::SurfaceAngle,
    };
    cfg
}

/// The controller's half of a trace row: its set points and internals for tick k (from u_k).
pub const CONTROL_COLUMNS: &[&str] = &[
    "theta_ref_deg",
    "theta_controlled_deg",
    "x_jack_ref_m",
    "omega_ref_rad_s",
    "cem_ref_nm",
    "isd_ref_a",
    "isq_ref_a",
    "i_a_ref_a",
    "i_b_ref_a",
    "i_c_ref_a",
    "isd_meas_a",
    "isq_meas_a",
    "vsd_ref_v",
    "vsq_ref_v",
    "ka",
    "kb",
    "kc",
    "drive_enable",
    "mode_valve_cmd",
    "controller_fault",
];

/// One controller in a run.
pub struct ControlSide {
    ctrl: Controller,
    scenario: Scenario,
    period_ns: u64,
    p_atm_pa: f64,
}

impl ControlSide {
    /// A controller trimmed at `trim` (the trimmed plant's operating point).
    pub fn new(
        params: &EhaParams,
        scenario: &Scenario,
        period_ns: u64,
        divider: u32,
        trim: &OperatingPoint,
    ) -> Result<ControlSide, ControllerError> {
        let nominal = nominal_from_params(params, period_ns, divider);
        let cfg = config_for(&nominal, params, scenario);
        let ctrl = Controller::trimmed(&nominal, &cfg, trim)?;
        Ok(ControlSide {
            ctrl,
            scenario: scenario.clone(),
            period_ns,
            p_atm_pa: params.hydraulic.atmospheric_pa,
        })
    }

    /// The set point at tick `k`, deg.
    #[inline]
    pub fn setpoint_deg(&self, k: u64) -> f64 {
        self.scenario
            .setpoint_deg(k as f64 * self.period_ns as f64 * 1e-9)
    }

    /// u_k from y_k. `input.setpoint_elevator_rad` is overwritten with the scenario's set point at tick k.
    #[inline]
    pub fn step(&mut self, k: u64, input: &SensorInput) -> CommandOutput {
        let mut s = *input;
        s.setpoint_elevator_rad = self.setpoint_deg(k) * DEG;
        self.ctrl.tick(k, &s)
    }

    /// The atmosphere the controller adds to the gauge pressure readings, Pa.
    pub fn atmospheric_pa(&self) -> f64 {
        self.p_atm_pa
    }

    pub fn controller(&self) -> &Controller {
        &self.ctrl
    }

    /// Writes the controller's half of the row of tick `k` (see [`CONTROL_COLUMNS`]); `input` is the sample
    /// u answered (its rotor angle gives the phase-current set points, the inverse Park of the dq ones).
    #[inline]
    pub fn record(&self, _k: u64, input: &SensorInput, u: &CommandOutput, out: &mut [f64]) {
        let r = 1.0 / DEG;
        let theta_e = match self.ctrl.config().resolver {
            ResolverAngle::Mechanical => {
                input.rotor_angle_rad * f64::from(self.ctrl.nominal().pole_pairs)
            }
            ResolverAngle::Electrical => input.rotor_angle_rad,
        };
        let iref = inverse_clarke(inverse_park(
            Dq {
                d: u.isd_ref_a,
                q: u.isq_ref_a,
            },
            SinCos::of(theta_e),
        ));
        let vals = [
            u.theta_ref_rad * r,
            u.theta_controlled_rad * r,
            u.x_jack_ref_m,
            u.omega_ref_rad_s,
            u.cem_ref_nm,
            u.isd_ref_a,
            u.isq_ref_a,
            iref.a,
            iref.b,
            iref.c,
            u.isd_a,
            u.isq_a,
            u.vsd_v,
            u.vsq_v,
            u.ka,
            u.kb,
            u.kc,
            f64::from(u8::from(u.drive_enable)),
            f64::from(u8::from(u.mode_valve_active)),
            f64::from(u.fault as u16),
        ];
        out[..vals.len()].copy_from_slice(&vals);
    }
}

/// The controller's input from the `sensors` channel: a copy of every reading, the gauge pressures made
/// absolute with the controller's nominal atmosphere.
pub fn sensor_input_from_payload(s: &SensorsV1, p_atm_pa: f64) -> SensorInput {
    SensorInput {
        tick: s.tick,
        x_jack_m: s.x_jack_m,
        omega_motor_rad_s: s.omega_motor_rad_s,
        rotor_angle_rad: s.theta_resolver_rad,
        i_a_a: s.i_a_a,
        i_b_a: s.i_b_a,
        e_bus_v: s.v_bus_v,
        p1_pa: s.p1_pa + p_atm_pa,
        p2_pa: s.p2_pa + p_atm_pa,
        elevator_angle_rad: s.elevator_angle_rad,
        mode_valve_active: s.mode_valve_position > 0.5,
        status_flags: s.status_flags,
        setpoint_elevator_rad: s.elevator_ref_rad,
    }
}

/// u_k as it travels on the `commands` channel.
pub fn commands_payload(u: &CommandOutput, publish_ns: u64, flags: u32) -> CommandsV1 {
    CommandsV1 {
        tick: u.tick,
        publish_ns,
        ka: u.ka,
        kb: u.kb,
        kc: u.kc,
        theta_ref_rad: u.theta_ref_rad,
        x_jack_ref_m: u.x_jack_ref_m,
        theta_controlled_rad: u.theta_controlled_rad,
        omega_ref_rad_s: u.omega_ref_rad_s,
        cem_ref_nm: u.cem_ref_nm,
        isd_ref_a: u.isd_ref_a,
        isq_ref_a: u.isq_ref_a,
        isd_a: u.isd_a,
        isq_a: u.isq_a,
        vsd_v: u.vsd_v,
        vsq_v: u.vsq_v,
        mode_valve_cmd: u32::from(u.mode_valve_active),
        drive_enable: u32::from(u.drive_enable),
        fault_code: u32::from(u.fault as u16),
        flags,
    }
}
