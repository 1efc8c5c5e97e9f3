//! The controller's side of a run, the same in every mode (in-process, lockstep, real time, replay): the
//! nominal model taken from a parameter set, the scenario's set point at each tick, one controller tick per
//! sensor sample, and the controller's half of the trace row.
//!
//! It knows nothing about processes or clocks: a caller hands it the sample of tick k and gets u_k back.
//!
//! The controller layer of the interlock (docs/DESIGN.md section 4) lives here too, as a function of the tick,
//! the inputs and the scenario only, so in-process, lockstep and real-time runs agree:
//! - the monitors' stale-sample threshold is the scenario's `interlock.stale_sample_ticks` (stated at 10 kHz,
//!   counted in ticks of the run's period: `InterlockPolicy::stale_sample_ticks_at`);
//! - loss of command (`loss_of_command`): the set point is NaN on the planned ticks and the
//!   `SetpointInvalid` monitor trips (drive off, mode valve to damping, latched);
//! - ticks that bring no sample at all ([`ControlSide::skip`]) count towards the `StaleSample` trip:
//!   fault tick = the first skipped tick of the run, trip tick = the tick of the N-th consecutive skip
//!   (= fault tick + N - 1 when every tick of the run is skipped, as in lockstep);
//! - standby: while the supervisor's interlock is latched ([`ControlSide::set_interlock`]) or the plant
//!   reports its safe state (`plant_flags::SAFE_STATE`), the safe command is answered and no loop is
//!   updated (nothing winds up); the monitors keep watching;
//! - bumpless re-entry: at the first tick that is neither in standby nor latched after a standby, a
//!   latched fault or a reset, the loops are re-trimmed at the state that sample measures
//!   ([`Controller::retrim`]: with the inverter off during the safe state the measured current is about 0,
//!   so the current and speed integrators restart from about 0 and the position loop from the measured
//!   position; the reference is the scenario's set point);
//! - resets ([`ControlSide::reset`]): the scenario's `interlock.resets_s` are applied inside
//!   [`ControlSide::step`] / [`ControlSide::skip`] at the first tick at or after each reset tick; a reset
//!   published by the supervisor is applied by the process through the same call.

use rt_core::contract::interlock::InterlockPolicy;
use rt_core::contract::params::EhaParams;
use rt_core::contract::payloads::{plant_flags, CommandsV2, SensorsV1};
use rt_core::contract::process_faults::{ProcessFaultKind, ProcessFaultPlan};
use rt_core::contract::scenario::{PositionFeedback as ScenarioFeedback, Scenario};

use crate::config::{ControllerConfig, ResolverAngle};
use crate::controller::{Controller, ControllerError, OperatingPoint};
use crate::gains::DesignTargets;
use crate::monitors::{FaultCode, Peaks, Policy};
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
        linkage_stiffness_n_m: p.linkage.stiffness_n_m,
        anchorage_stiffness_n_m: p.jack.anchorage_stiffness_n_m,
        bulk_modulus_pa: p.hydraulic.bulk_modulus_pa,
        dead_volume_m3: p.jack.dead_volume_m3,
        relief_crack_pa: p.hydraulic.relief_crack_pa,
        accumulator_abs_pa: p.hydraulic.accumulator_nominal_pa + p.hydraulic.atmospheric_pa,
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
    cfg.monitors.stale_ticks = scenario
        .interlock
        .stale_sample_ticks_at(nominal.base_period_ns)
        .max(1);
    cfg.monitors.position_disagreement_max_rad =
        scenario.interlock.position_disagreement_max_deg * DEG;
    cfg.monitors.flow_gap_max_m3_s = scenario.interlock.flow_gap_max_m3_s;
    cfg.monitors.flow_leak_factor_max = scenario.interlock.flow_leak_factor_max;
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
    "interlock_seen",
    "supervisor_latch_applied",
    "reset_applied",
    "controller_fault",
];

/// What the controller does at a tick of the logical timeline (in-process and lockstep runs), from the
/// scenario's process faults alone: the one rule both modes follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogicalTick {
    /// y_k is there: [`ControlSide::step`] answers it.
    Answer,
    /// The controller runs but y_k never comes (the plant dropped it, or the plant is dead):
    /// [`ControlSide::skip`] counts it towards the stale-sample trip.
    Skip,
    /// The controller itself does not run (killed, or hung): nothing is computed and nothing counted, as a
    /// stopped process counts nothing in real time.
    Frozen,
}

/// The controller's own latched trip: its fault code, fault tick and trip tick.
pub type ControllerTrip = (FaultCode, u64, u64);

/// One controller in a run.
pub struct ControlSide {
    ctrl: Controller,
    scenario: Scenario,
    period_ns: u64,
    p_atm_pa: f64,
    plan: ProcessFaultPlan,
    /// The scenario's reset ticks, increasing; `next_reset` indexes the first not yet applied.
    reset_ticks: Vec<u64>,
    next_reset: usize,
    stale_ticks: u32,
    /// The supervisor's interlock holds (set by the process; cleared by a reset).
    external: bool,
    /// Consecutive skipped ticks and the first of them.
    skip_run: u32,
    /// The stale-sample count arms at the first sample answered (as the plant's watchdog arms at the first
    /// command): the ticks before it are start-up, not staleness.
    answered_any: bool,
    first_skip: u64,
    /// The loops are re-trimmed at the next tick that is neither in standby nor latched.
    retrim_pending: bool,
    trip: Option<ControllerTrip>,
    /// Tick of the newest step and whether it was in standby (the `interlock_seen` column).
    standby_at: Option<u64>,
    /// Tick at which the newest reset took effect (the `reset_applied` column).
    reset_at: Option<u64>,
    /// A reset or a supervisor latch applied since the last recorded row: the next row shows it (a tick
    /// without a row, skipped, would otherwise lose it, and replay needs every one).
    reset_pulse: std::cell::Cell<bool>,
    latch_pulse: std::cell::Cell<bool>,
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
        let plan = ProcessFaultPlan::from_scenario(scenario, period_ns)
            .map_err(ControllerError::Faults)?;
        let mut reset_ticks: Vec<u64> = scenario.interlock.reset_ticks(period_ns).collect();
        reset_ticks.sort_unstable();
        Ok(ControlSide {
            ctrl,
            scenario: scenario.clone(),
            period_ns,
            p_atm_pa: params.hydraulic.atmospheric_pa,
            plan,
            reset_ticks,
            next_reset: 0,
            stale_ticks: cfg.monitors.stale_ticks,
            external: false,
            skip_run: 0,
            answered_any: false,
            first_skip: 0,
            retrim_pending: false,
            trip: None,
            standby_at: None,
            reset_at: None,
            reset_pulse: std::cell::Cell::new(false),
            latch_pulse: std::cell::Cell::new(false),
        })
    }

    /// The same controller with every monitor decision made [`crate::monitors::Decision::Report`]: violations are counted,
    /// no command changes and nothing latches, so the controller never trips (a monitors-off run: the
    /// campaigns' "detectable" is what the plant does then).
    pub fn monitors_off(mut self) -> Self {
        self.ctrl.set_monitor_policy(Policy::report_all());
        self
    }

    /// The largest residuals of the monitors' cross-checks so far.
    pub fn monitor_peaks(&self) -> Peaks {
        self.ctrl.monitors().peaks()
    }

    /// The scenario's interlock policy.
    pub fn policy(&self) -> &InterlockPolicy {
        &self.scenario.interlock
    }

    /// The scenario's process faults (the plan the process executes in real time).
    pub fn plan(&self) -> &ProcessFaultPlan {
        &self.plan
    }

    /// What the controller does at tick `j` of the logical timeline (see [`LogicalTick`]).
    #[inline]
    pub fn logical_tick(&self, j: u64) -> LogicalTick {
        let frozen = self.plan.faults().iter().any(|f| match f.kind {
            ProcessFaultKind::ControllerKill => j >= f.tick,
            ProcessFaultKind::ControllerHang => f.tick <= j && j < f.end,
            _ => false,
        });
        if frozen {
            LogicalTick::Frozen
        } else if !self.plan.controller_answers(j) || self.plan.sample_lost(j) {
            LogicalTick::Skip
        } else {
            LogicalTick::Answer
        }
    }

    /// The supervisor's interlock as the process sees it from tick `k`: while latched, the controller is
    /// in standby (safe command, loops held). `false` releases it (a reset does too).
    pub fn set_interlock(&mut self, _k: u64, latched: bool) {
        if latched {
            self.retrim_pending = true;
            self.latch_pulse.set(true);
        }
        self.external = latched;
    }

    /// Is the supervisor's interlock held?
    pub fn interlock_latched(&self) -> bool {
        self.external
    }

    /// A reset at tick `k`: clears the controller's latched fault, its trip, the external interlock and
    /// the run of skipped ticks; the loops are re-trimmed bumplessly at the next tick that is neither in
    /// standby nor latched. True when something was latched (it is then recorded in `reset_applied`); a
    /// reset with nothing latched changes nothing.
    pub fn reset(&mut self, k: u64) -> bool {
        let latched = self.ctrl.fault().is_some() || self.external || self.trip.is_some();
        self.skip_run = 0;
        if !latched {
            return false;
        }
        self.ctrl.clear_fault();
        self.external = false;
        self.trip = None;
        self.retrim_pending = true;
        self.reset_at = Some(k);
        self.reset_pulse.set(true);
        true
    }

    /// Applies the scenario's resets due at or before tick `k`.
    #[inline]
    fn apply_scenario_resets(&mut self, k: u64) {
        while self.next_reset < self.reset_ticks.len() && self.reset_ticks[self.next_reset] <= k {
            self.next_reset += 1;
            self.reset(k);
        }
    }

    /// Tick `k` brought no sample (y_k lost, or not there within the controller's wait): counts towards
    /// the stale-sample trip. True when the `StaleSample` fault latched at this call (the caller then
    /// publishes [`ControlSide::safe_command`], if it can).
    #[inline]
    pub fn skip(&mut self, k: u64) -> bool {
        self.apply_scenario_resets(k);
        if !self.answered_any {
            return false;
        }
        if self.skip_run == 0 {
            self.first_skip = k;
        }
        self.skip_run = self.skip_run.saturating_add(1);
        if self.skip_run >= self.stale_ticks && self.ctrl.latch_fault(FaultCode::StaleSample, k) {
            self.retrim_pending = true;
            if self.trip.is_none() {
                self.trip = Some((FaultCode::StaleSample, self.first_skip, k));
            }
            return true;
        }
        false
    }

    /// The controller's latched trip: (fault code, fault tick, trip tick). For a loss of command the fault
    /// tick is the injection tick (it trips at once); for a stale sample from skipped ticks, the first
    /// skipped tick; for a stale sample the monitors saw (a sample that did not advance), the first tick
    /// that brought nothing new; for the others the tick the monitors detected it.
    pub fn trip(&self) -> Option<ControllerTrip> {
        self.trip
    }

    /// The safe command at tick `k` (drive off, mode valve to damping, the latched fault reported).
    pub fn safe_command(&self, k: u64) -> CommandOutput {
        CommandOutput::safe(k, self.ctrl.fault().map_or(FaultCode::None, |l| l.code))
    }

    /// The set point at tick `k`, deg.
    #[inline]
    pub fn setpoint_deg(&self, k: u64) -> f64 {
        self.scenario
            .setpoint_deg(k as f64 * self.period_ns as f64 * 1e-9)
    }

    /// u_k from y_k. `input.setpoint_elevator_rad` is overwritten with the scenario's set point at tick k
    /// (NaN on the ticks of a planned loss of command). The scenario's resets due are applied first; in
    /// standby the safe command is answered with the loops held.
    #[inline]
    pub fn step(&mut self, k: u64, input: &SensorInput) -> CommandOutput {
        self.apply_scenario_resets(k);
        self.skip_run = 0;
        self.answered_any = true;
        let mut s = *input;
        s.setpoint_elevator_rad = if self.plan.setpoint_lost(k) {
            f64::NAN
        } else {
            self.setpoint_deg(k) * DEG
        };
        let standby = self.external || s.status_flags & plant_flags::SAFE_STATE != 0;
        let u = if standby {
            self.retrim_pending = true;
            self.ctrl.tick_standby(k, &s)
        } else {
            if self.retrim_pending && self.ctrl.fault().is_none() {
                self.ctrl.retrim(&s);
                self.retrim_pending = false;
            }
            self.ctrl.tick(k, &s)
        };
        if let Some(l) = self.ctrl.fault() {
            self.retrim_pending = true;
            if self.trip.is_none() {
                let fault_tick = if l.code == FaultCode::StaleSample {
                    l.tick.saturating_sub(u64::from(self.stale_ticks) - 1)
                } else {
                    l.tick
                };
                self.trip = Some((l.code, fault_tick, l.tick));
            }
        }
        self.standby_at = if standby { Some(k) } else { None };
        u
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
    pub fn record(&self, k: u64, input: &SensorInput, u: &CommandOutput, out: &mut [f64]) {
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
            f64::from(u8::from(self.standby_at == Some(k))),
            f64::from(u8::from(self.latch_pulse.replace(false))),
            f64::from(u8::from(self.reset_pulse.replace(false))),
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
        mode_valve_position: s.mode_valve_position,
        status_flags: s.status_flags,
        setpoint_elevator_rad: s.elevator_ref_rad,
    }
}

/// u_k as it travels on the `commands` channel.
pub fn commands_payload(u: &CommandOutput, publish_ns: u64, flags: u32) -> CommandsV2 {
    CommandsV2 {
        tick: u.tick,
        publish_ns,
        // The real-time controller sets its compute start; elsewhere start and end are one instant.
        compute_start_ns: publish_ns,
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

#[cfg(test)]
mod tests {
    use super::*;
    use rt_core::contract::scenario::FaultSpec;

    const T_NS: u64 = 100_000;

    fn scenario() -> Scenario {
        Scenario::from_resolved_toml("name = \"interlock\"\nduration_s = 1.0\n").unwrap()
    }

    fn trim(side_params: &EhaParams) -> OperatingPoint {
        let n = nominal_from_params(side_params, T_NS, 10);
        OperatingPoint {
            x_jack_m: n.jack_position_m(4.0 * DEG),
            elevator_angle_rad: 4.0 * DEG,
            isq_a: 0.0,
            omega_motor_rad_s: 0.0,
            p1_pa: 10e5,
            p2_pa: 10e5,
        }
    }

    fn side(s: &Scenario) -> ControlSide {
        let p = EhaParams::default();
        ControlSide::new(&p, s, T_NS, 10, &trim(&p)).unwrap()
    }

    /// A sample at rest at the trim (the surface at `angle_deg`), tagged k.
    fn sample(c: &ControlSide, k: u64, angle_deg: f64) -> SensorInput {
        let n = c.controller().nominal();
        SensorInput {
            tick: k,
            x_jack_m: n.jack_position_m(angle_deg * DEG),
            omega_motor_rad_s: 0.0,
            rotor_angle_rad: 0.3,
            i_a_a: 0.0,
            i_b_a: 0.0,
            e_bus_v: n.e_bus_v,
            p1_pa: 10e5,
            p2_pa: 10e5,
            elevator_angle_rad: angle_deg * DEG,
            mode_valve_active: true,
            mode_valve_position: 1.0,
            status_flags: 0,
            setpoint_elevator_rad: 0.0,
        }
    }

    fn row(c: &ControlSide, k: u64, input: &SensorInput, u: &CommandOutput) -> Vec<f64> {
        let mut r = vec![0.0; CONTROL_COLUMNS.len()];
        c.record(k, input, u, &mut r);
        r
    }

    fn col(name: &str) -> usize {
        CONTROL_COLUMNS.iter().position(|c| *c == name).unwrap()
    }

    #[test]
    fn columns_keep_controller_fault_last() {
        assert_eq!(CONTROL_COLUMNS.last(), Some(&"controller_fault"));
        let n = CONTROL_COLUMNS.len();
        assert_eq!(
            &CONTROL_COLUMNS[n - 4..n - 1],
            &[
                "interlock_seen",
                "supervisor_latch_applied",
                "reset_applied"
            ]
        );
    }

    #[test]
    fn loss_of_command_trips_setpoint_invalid_at_the_injection_tick() {
        let mut s = scenario();
        s.faults.push(FaultSpec {
            t_s: 0.01,
            kind: "loss_of_command".into(),
            magnitude: 1.0,
            duration_s: None,
        });
        let mut c = side(&s);
        for k in 0..200 {
            let y = sample(&c, k, 4.0);
            let u = c.step(k, &y);
            if k < 100 {
                assert!(u.drive_enable && u.mode_valve_active, "tick {k}");
                assert_eq!(c.trip(), None);
            } else {
                assert!(!u.drive_enable && !u.mode_valve_active, "tick {k}");
                assert_eq!(u.fault, FaultCode::SetpointInvalid);
            }
        }
        assert_eq!(c.trip(), Some((FaultCode::SetpointInvalid, 100, 100)));
    }

    #[test]
    fn monitors_off_reports_and_never_trips() {
        let mut s = scenario();
        s.faults.push(FaultSpec {
            t_s: 0.01,
            kind: "loss_of_command".into(),
            magnitude: 1.0,
            duration_s: None,
        });
        let mut c = side(&s).monitors_off();
        for k in 0..200 {
            let y = sample(&c, k, 4.0);
            let u = c.step(k, &y);
            assert!(u.drive_enable && u.mode_valve_active, "tick {k}");
        }
        // A silent plant too: counted, never latched.
        for k in 200..300 {
            assert!(!c.skip(k));
        }
        assert_eq!(c.trip(), None);
        assert_eq!(c.controller().fault(), None);
        let m = c.controller().monitors();
        assert_eq!(m.reported(FaultCode::SetpointInvalid), 100);
        assert!(m.reported(FaultCode::StaleSample) > 0);
    }

    #[test]
    fn consecutive_skips_trip_stale_sample_at_the_nth() {
        for n in [2u32, 7, 10] {
            let mut s = scenario();
            s.interlock.stale_sample_ticks = n;
            let mut c = side(&s);
            assert_eq!(c.controller().monitors().config().stale_ticks, n);
            for k in 0..20 {
                c.step(k, &sample(&c, k, 4.0));
            }
            // A run of n - 1 skips, then a sample: no trip, the run starts again.
            for k in 20..20 + u64::from(n) - 1 {
                assert!(!c.skip(k));
            }
            let k = 20 + u64::from(n) - 1;
            assert!(c.step(k, &sample(&c, k, 4.0)).drive_enable);
            let first = k + 1;
            let mut tripped = None;
            for j in first..first + 3 * u64::from(n) {
                if c.skip(j) {
                    assert!(tripped.is_none(), "latches once");
                    tripped = Some(j);
                }
            }
            let trip_tick = first + u64::from(n) - 1;
            assert_eq!(tripped, Some(trip_tick), "n = {n}");
            assert_eq!(
                c.trip(),
                Some((FaultCode::StaleSample, first, trip_tick)),
                "fault_tick = first skipped tick, trip_tick = fault_tick + N - 1"
            );
            assert!(!c.safe_command(trip_tick).drive_enable);
            // Latched: a fresh sample afterwards gets the safe command.
            let j = first + 3 * u64::from(n);
            let u = c.step(j, &sample(&c, j, 4.0));
            assert!(!u.drive_enable && !u.mode_valve_active);
            assert_eq!(u.fault, FaultCode::StaleSample);
        }
    }

    #[test]
    fn external_interlock_holds_safe_without_windup_and_resets_bumplessly() {
        let s = scenario();
        let mut c = side(&s);
        for k in 0..50 {
            assert!(c.step(k, &sample(&c, k, 4.0)).drive_enable);
        }
        let held = c.controller().integrators();
        c.set_interlock(50, true);
        // 1000 ticks of standby while the surface sags to 1 deg (at 60 deg/s, plausible): a 3 deg error
        // the loops never see.
        for k in 50..1050 {
            let y = sample(&c, k, 4.0 - 3.0 * ((k - 50) as f64 / 500.0).min(1.0));
            let u = c.step(k, &y);
            assert!(!u.drive_enable && !u.mode_valve_active, "tick {k}");
            assert_eq!(u.fault, FaultCode::None);
            assert_eq!(row(&c, k, &y, &u)[col("interlock_seen")], 1.0);
            assert_eq!(row(&c, k, &y, &u)[col("reset_applied")], 0.0);
        }
        assert_eq!(c.controller().integrators(), held, "nothing wound up");
        assert_eq!(
            c.trip(),
            None,
            "an external interlock is not the controller's trip"
        );
        assert!(c.reset(1050));
        c.set_interlock(1050, false);
        let k = 1050;
        let y = sample(&c, k, 1.0);
        let u = c.step(k, &y);
        let r = row(&c, k, &y, &u);
        assert_eq!(
            (r[col("interlock_seen")], r[col("reset_applied")]),
            (0.0, 1.0)
        );
        // The first command equals that of a controller freshly trimmed at the measured state.
        let p = EhaParams::default();
        let nominal = nominal_from_params(&p, T_NS, 10);
        let cfg = config_for(&nominal, &p, &s);
        let op = c.controller().measured_operating_point(&y);
        let mut fresh = Controller::trimmed(&nominal, &cfg, &op).unwrap();
        let mut yf = y;
        yf.setpoint_elevator_rad = c.setpoint_deg(k) * DEG;
        let uf = fresh.tick(k, &yf);
        assert_eq!(u, uf);
        assert!(u.drive_enable && u.isq_ref_a.abs() <= nominal.i_max_a);
        let next = sample(&c, k + 1, 1.0);
        let un = c.step(k + 1, &next);
        assert_eq!(row(&c, k + 1, &next, &un)[col("reset_applied")], 0.0);
    }

    #[test]
    fn plant_safe_state_is_standby_not_a_trip() {
        let mut c = side(&scenario());
        c.step(0, &sample(&c, 0, 4.0));
        let mut y = sample(&c, 1, 4.0);
        y.status_flags = plant_flags::SAFE_STATE;
        let u = c.step(1, &y);
        assert!(!u.drive_enable && u.fault == FaultCode::None);
        assert_eq!(row(&c, 1, &y, &u)[col("interlock_seen")], 1.0);
        let u = c.step(2, &sample(&c, 2, 4.0));
        assert!(u.drive_enable, "leaves standby when the plant does");
        assert_eq!(c.trip(), None);
    }

    #[test]
    fn scenario_reset_clears_a_latched_fault() {
        let mut s = scenario();
        s.faults.push(FaultSpec {
            t_s: 0.01,
            kind: "loss_of_command".into(),
            magnitude: 1.0,
            duration_s: Some(0.005),
        });
        s.interlock.resets_s = vec![0.02];
        let mut c = side(&s);
        for k in 0..300 {
            let y = sample(&c, k, 4.0);
            let u = c.step(k, &y);
            let r = row(&c, k, &y, &u);
            match k {
                0..=99 => assert!(u.drive_enable, "tick {k}"),
                100..=199 => {
                    assert!(
                        !u.drive_enable,
                        "tick {k}: latched after the set point came back"
                    );
                    assert_eq!(u.fault, FaultCode::SetpointInvalid);
                }
                _ => {
                    assert!(u.drive_enable && u.fault == FaultCode::None, "tick {k}");
                    assert_eq!(r[col("reset_applied")], f64::from(u8::from(k == 200)));
                }
            }
        }
        assert_eq!(c.trip(), None);
    }

    #[test]
    fn logical_ticks_follow_the_plan() {
        let mut s = scenario();
        for (t_s, kind, m, d) in [
            (0.001, "controller_hang", 1.0, Some(0.001)),
            (0.003, "sample_loss", 1.0, Some(0.0002)),
            (0.005, "controller_kill", 1.0, None),
        ] {
            s.faults.push(FaultSpec {
                t_s,
                kind: kind.into(),
                magnitude: m,
                duration_s: d,
            });
        }
        let c = side(&s);
        let kinds: Vec<LogicalTick> = [0u64, 10, 19, 20, 30, 31, 32, 49, 50, 900]
            .iter()
            .map(|&j| c.logical_tick(j))
            .collect();
        use LogicalTick::*;
        assert_eq!(
            kinds,
            [Answer, Frozen, Frozen, Answer, Skip, Skip, Answer, Answer, Frozen, Frozen]
        );
    }
}
