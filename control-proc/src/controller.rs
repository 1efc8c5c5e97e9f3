//! The cascade controller: one `tick` per base period (10 kHz) from one sensor sample to one command.
//!
//! Order in a tick (everything from the same sample y_k; the command u_k is applied by the plant over
//! [t_{k+1}, t_{k+2})):
//! 1. the measured angle (electrical), Clarke and Park of the phase currents a, b (c = -a - b);
//! 2. the monitors: a latched fault answers the safe command (drive off, mode valve to damping); a sample
//!    that did not advance answers the previous command unchanged (the caller may choose not to publish it);
//! 3. on the slow ticks (`tick % ratio == slow_phase`): position loop -> speed set point -> speed loop ->
//!    Cem_ref -> isq_ref (eq. 12), within the current limit and the machine's voltage envelope at the
//!    measured speed;
//! 4. the current loops (isd_ref = 0) with the decoupling, the voltage limit and anti-windup;
//! 5. inverse Park at the advanced angle, SVPWM -> Ka, Kb, Kc.
//!
//! The tick allocates nothing, does no I/O and takes no lock: every piece of state is a fixed-size `Copy`
//! field of [`Controller`].

use crate::config::{ControllerConfig, ResolverAngle};
use crate::current_loop::{isq_voltage_envelope, CurrentLoop};
use crate::gains::{design, rate_ratio, DesignError, Gains};
use crate::modulator::Modulator;
use crate::monitors::{FaultCode, Latched, Monitors, Policy};
use crate::nominal::NominalModel;
use crate::position_loop::{PositionInput, PositionLoop, PositionOutput};
use crate::signals::{CommandOutput, SensorInput};
use crate::speed_loop::SpeedLoop;
use crate::transforms::{clarke_ab, park, Dq, SinCos};

/// The trimmed operating point the controller starts from (its integrators are set so that, with these
/// measurements and the set point equal to the angle, nothing moves).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint {
    /// Jack position, m.
    pub x_jack_m: f64,
    /// Elevator angle, rad.
    pub elevator_angle_rad: f64,
    /// q current that holds the load (hold torque / (p km)), A.
    pub isq_a: f64,
    /// Pump speed that makes up the leakage at this point, rad/s (mechanical).
    pub omega_motor_rad_s: f64,
    /// Chamber pressures at this point, Pa absolute (for the leakage feed-forward).
    pub p1_pa: f64,
    pub p2_pa: f64,
}

/// Why a controller could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    #[error(transparent)]
    Design(#[from] DesignError),
    #[error("controller configuration: invalid {0}")]
    Config(&'static str),
    #[error("operating point: {0} must be a finite number")]
    OperatingPoint(&'static str),
    #[error("scenario: {0}")]
    Faults(rt_core::contract::process_faults::PlanError),
}

/// The cascade controller with all its state.
#[derive(Debug, Clone)]
pub struct Controller {
    nominal: NominalModel,
    config: ControllerConfig,
    gains: Gains,
    ratio: u32,
    current: CurrentLoop,
    speed: SpeedLoop,
    position: PositionLoop,
    modulator: Modulator,
    monitors: Monitors,
    isq_ref_a: f64,
    cem_ref_nm: f64,
    pos: PositionOutput,
    last: Option<CommandOutput>,
}

impl Controller {
    /// A controller at rest (integrators zero), gains designed from `nominal` for `config.targets`.
    pub fn new(nominal: &NominalModel, config: &ControllerConfig) -> Result<Self, ControllerError> {
        let gains = design(nominal, &config.targets)?;
        let ratio = rate_ratio(nominal)?;
        config.validate(ratio).map_err(ControllerError::Config)?;
        Ok(Self {
            nominal: *nominal,
            config: *config,
            gains,
            ratio,
            current: CurrentLoop::new(
                &gains.current,
                nominal,
                config.voltage_limit,
                config.predictive_decoupling,
            ),
            speed: SpeedLoop::new(&gains.speed.pi, nominal),
            position: PositionLoop::new(
                &gains.position,
                nominal,
                config.position_feedback,
                config.leakage_feedforward,
            ),
            modulator: Modulator {
                period_s: nominal.base_period_s(),
                advance_periods: config.angle_advance_periods,
                zoh_compensation: config.zoh_compensation,
                modulation_fraction: config.modulation_fraction,
            },
            monitors: Monitors::new(&config.monitors, nominal),
            isq_ref_a: 0.0,
            cem_ref_nm: 0.0,
            pos: PositionOutput::default(),
            last: None,
        })
    }

    /// A controller trimmed at an operating point: the position integral makes up the leakage not covered
    /// by the feed-forward, the speed integral holds the load torque, the current integrals hold isq.
    pub fn trimmed(
        nominal: &NominalModel,
        config: &ControllerConfig,
        op: &OperatingPoint,
    ) -> Result<Self, ControllerError> {
        let fields = [
            ("x_jack_m", op.x_jack_m),
            ("elevator_angle_rad", op.elevator_angle_rad),
            ("isq_a", op.isq_a),
            ("omega_motor_rad_s", op.omega_motor_rad_s),
            ("p1_pa", op.p1_pa),
            ("p2_pa", op.p2_pa),
        ];
        if let Some((name, _)) = fields.iter().find(|(_, v)| !v.is_finite()) {
            return Err(ControllerError::OperatingPoint(name));
        }
        let mut c = Self::new(nominal, config)?;
        c.apply_trim(op);
        Ok(c)
    }

    /// Sets the integrators and the loops' memory so that, at `op` with the set point equal to the angle,
    /// nothing moves (the trim of [`Controller::trimmed`]). Non-finite values count as 0 (a reading lost:
    /// the monitors trip on it anyway).
    fn apply_trim(&mut self, op: &OperatingPoint) {
        let f = |v: f64| if v.is_finite() { v } else { 0.0 };
        let nominal = self.nominal;
        let theta = self
            .position
            .measured_angle_rad(f(op.x_jack_m), f(op.elevator_angle_rad));
        let theta = f(theta);
        self.position
            .trim(f(op.omega_motor_rad_s), theta, f(op.p1_pa), f(op.p2_pa));
        let isq = f(op.isq_a).clamp(-nominal.isq_max_a(), nominal.isq_max_a());
        let kt = nominal.torque_constant_nm_per_a();
        self.speed.set_integrator(kt * isq);
        self.current.set_integrators(Dq {
            d: 0.0,
            q: nominal.ra_ohm * isq,
        });
        self.isq_ref_a = isq;
        self.cem_ref_nm = kt * isq;
        let leak = self
            .position
            .leakage_feedforward_m_s(f(op.p1_pa), f(op.p2_pa));
        self.pos = PositionOutput {
            theta_ref_rad: theta,
            theta_meas_rad: theta,
            x_ref_m: nominal.jack_position_m(theta),
            xdot_leak_m_s: f(leak),
            omega_ref_rad_s: f(op.omega_motor_rad_s),
            saturated: false,
        };
        self.last = None;
    }

    /// The operating point a sample measures: positions, the measured q current (Park of the phase
    /// currents at the measured angle), the motor speed and the chamber pressures.
    pub fn measured_operating_point(&self, s: &SensorInput) -> OperatingPoint {
        let i_dq = park(
            clarke_ab(s.i_a_a, s.i_b_a),
            SinCos::of(self.electrical_angle(s)),
        );
        OperatingPoint {
            x_jack_m: s.x_jack_m,
            elevator_angle_rad: s.elevator_angle_rad,
            isq_a: i_dq.q,
            omega_motor_rad_s: s.omega_motor_rad_s,
            p1_pa: s.p1_pa,
            p2_pa: s.p2_pa,
        }
    }

    /// Bumpless re-initialisation after a standby or a reset: the loops re-trimmed at the state `s`
    /// measures, exactly as a controller built by [`Controller::trimmed`] at that operating point (after a
    /// safe state the inverter was off, so the measured current, and the current and speed integrators
    /// with it, are about 0; the position integrator makes up the measured speed less the leakage
    /// feed-forward). The monitors (and a latched fault) are left alone.
    pub fn retrim(&mut self, s: &SensorInput) {
        let op = self.measured_operating_point(s);
        self.apply_trim(&op);
    }

    /// Replaces the monitors' policy (their thresholds and memory stay).
    pub fn set_monitor_policy(&mut self, policy: Policy) {
        self.monitors.set_policy(policy);
    }

    /// Latches `code` at `tick` through the monitors' policy (a condition found outside the tick: the
    /// controller's side counts missing samples). True when it latched now.
    pub fn latch_fault(&mut self, code: FaultCode, tick: u64) -> bool {
        self.monitors.latch(code, tick)
    }

    /// One base tick in standby (an external interlock or the plant's safe state holds): the monitors run
    /// (the mode valve is commanded to damping), the safe command is answered, and no loop is updated, so
    /// nothing winds up. A fault found latches as in [`Controller::tick`].
    pub fn tick_standby(&mut self, tick_index: u64, sample: &SensorInput) -> CommandOutput {
        let s = sample;
        let theta_e = self.electrical_angle(s);
        let i_dq = park(clarke_ab(s.i_a_a, s.i_b_a), SinCos::of(theta_e));
        let verdict = self
            .monitors
            .check(tick_index, s, theta_e, i_dq.magnitude(), false);
        let code = verdict.latched.map_or(FaultCode::None, |l| l.code);
        let mut out = CommandOutput::safe(s.tick, code);
        if i_dq.d.is_finite() && i_dq.q.is_finite() {
            out.isd_a = i_dq.d;
            out.isq_a = i_dq.q;
        }
        self.last = Some(out);
        out
    }

    fn electrical_angle(&self, s: &SensorInput) -> f64 {
        match self.config.resolver {
            ResolverAngle::Electrical => s.rotor_angle_rad,
            ResolverAngle::Mechanical => f64::from(self.nominal.pole_pairs) * s.rotor_angle_rad,
        }
    }

    /// One base tick: `tick_index` is the controller's logical tick (the rate group runs the slow loops
    /// when `tick_index % ratio == slow_phase`), `sample` the newest sensor sample.
    pub fn tick(&mut self, tick_index: u64, sample: &SensorInput) -> CommandOutput {
        let s = sample;
        let pp = f64::from(self.nominal.pole_pairs);
        let theta_e = match self.config.resolver {
            ResolverAngle::Electrical => s.rotor_angle_rad,
            ResolverAngle::Mechanical => pp * s.rotor_angle_rad,
        };
        let sc = SinCos::of(theta_e);
        let i_dq = park(clarke_ab(s.i_a_a, s.i_b_a), sc);
        let valve_commanded_active = self.monitors.latched().is_none();
        let verdict = self.monitors.check(
            tick_index,
            s,
            theta_e,
            i_dq.magnitude(),
            valve_commanded_active,
        );

        if let Some(l) = verdict.latched {
            let mut out = CommandOutput::safe(s.tick, l.code);
            if i_dq.d.is_finite() && i_dq.q.is_finite() {
                out.isd_a = i_dq.d;
                out.isq_a = i_dq.q;
            }
            self.last = Some(out);
            return out;
        }
        if !verdict.fresh {
            if let Some(last) = self.last {
                return last;
            }
        }

        if tick_index % u64::from(self.ratio) == u64::from(self.config.slow_phase) {
            self.pos = self.position.update(&PositionInput {
                theta_ref_rad: s.setpoint_elevator_rad,
                x_jack_m: s.x_jack_m,
                elevator_angle_rad: s.elevator_angle_rad,
                p1_pa: s.p1_pa,
                p2_pa: s.p2_pa,
                hydraulics_active: s.mode_valve_active,
            });
            // The torque the machine can give at this speed and bus voltage with isd = 0.
            let v_env = self.config.envelope_voltage_fraction
                * self
                    .modulator
                    .voltage_limit_v(s.e_bus_v, pp * s.omega_motor_rad_s);
            let (isq_lo, isq_hi) = isq_voltage_envelope(&self.nominal, s.omega_motor_rad_s, v_env);
            let spd = self.speed.update_within(
                self.pos.omega_ref_rad_s,
                s.omega_motor_rad_s,
                isq_lo,
                isq_hi,
            );
            self.isq_ref_a = spd.isq_ref_a;
            self.cem_ref_nm = spd.cem_ref_nm;
        }

        let omega_e = pp * s.omega_motor_rad_s;
        let v_max = self.modulator.voltage_limit_v(s.e_bus_v, omega_e);
        let i_ref = Dq {
            d: 0.0,
            q: self.isq_ref_a,
        };
        let cl = self.current.update(i_ref, i_dq, s.omega_motor_rad_s, v_max);
        let pwm = self.modulator.modulate(cl.v, theta_e, omega_e, s.e_bus_v);
        let out = CommandOutput {
            tick: s.tick,
            ka: pwm.duty.ka,
            kb: pwm.duty.kb,
            kc: pwm.duty.kc,
            mode_valve_active: true,
            drive_enable: true,
            fault: FaultCode::None,
            theta_ref_rad: self.pos.theta_ref_rad,
            x_jack_ref_m: self.pos.x_ref_m,
            theta_controlled_rad: self.pos.theta_meas_rad,
            omega_ref_rad_s: self.pos.omega_ref_rad_s,
            cem_ref_nm: self.cem_ref_nm,
            isd_ref_a: i_ref.d,
            isq_ref_a: i_ref.q,
            isd_a: i_dq.d,
            isq_a: i_dq.q,
            vsd_v: cl.v.d,
            vsq_v: cl.v.q,
        };
        self.last = Some(out);
        out
    }

    /// Clears a latched fault (the monitors' memory too: their rate checks restart from the next sample),
    /// leaving the loops as they are (see [`Controller::retrim`]).
    pub fn clear_fault(&mut self) {
        self.monitors.clear();
    }

    /// Clears a latched fault and restarts the loops from rest (integrators zero); the monitors' rate checks
    /// restart from the next sample.
    pub fn reset(&mut self) {
        self.monitors.clear();
        self.current.set_integrators(Dq::default());
        self.speed.set_integrator(0.0);
        self.position.reset();
        self.isq_ref_a = 0.0;
        self.cem_ref_nm = 0.0;
        self.pos = PositionOutput::default();
        self.last = None;
    }

    /// The latched fault and the tick it was detected at.
    pub fn fault(&self) -> Option<Latched> {
        self.monitors.latched()
    }

    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    pub fn nominal(&self) -> &NominalModel {
        &self.nominal
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    pub fn monitors(&self) -> &Monitors {
        &self.monitors
    }

    /// Slow period / base period.
    pub fn rate_ratio(&self) -> u32 {
        self.ratio
    }

    /// Integrators, for the record and the tests: (current d and q in V, speed in N m, position in rad/s).
    pub fn integrators(&self) -> (Dq, f64, f64) {
        (
            self.current.integrators(),
            self.speed.integrator_nm(),
            self.position.integrator_rad_s(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::monitors::FaultCode;
    use crate::nominal::DEG;

    fn sample(tick: u64, n: &NominalModel) -> SensorInput {
        SensorInput {
            tick,
            x_jack_m: n.jack_position_m(4.0 * DEG),
            omega_motor_rad_s: 0.0,
            rotor_angle_rad: 0.3,
            i_a_a: 0.0,
            i_b_a: 0.0,
            e_bus_v: 270.0,
            p1_pa: 10e5,
            p2_pa: 10e5,
            elevator_angle_rad: 4.0 * DEG,
            mode_valve_active: true,
            mode_valve_position: 1.0,
            status_flags: 0,
            setpoint_elevator_rad: 4.0 * DEG,
        }
    }

    #[test]
    fn bad_configurations_are_errors() {
        let n = NominalModel::default();
        let cfg = ControllerConfig {
            slow_phase: 10,
            ..ControllerConfig::default()
        };
        assert_eq!(
            Controller::new(&n, &cfg).unwrap_err(),
            ControllerError::Config("slow_phase")
        );
        let n2 = NominalModel {
            slow_period_ns: 1_000_001,
            ..n
        };
        assert!(matches!(
            Controller::new(&n2, &ControllerConfig::default()),
            Err(ControllerError::Design(DesignError::PeriodRatio { .. }))
        ));
        let op = OperatingPoint {
            x_jack_m: f64::NAN,
            elevator_angle_rad: 0.0,
            isq_a: 0.0,
            omega_motor_rad_s: 0.0,
            p1_pa: 0.0,
            p2_pa: 0.0,
        };
        assert_eq!(
            Controller::trimmed(&n, &ControllerConfig::default(), &op).unwrap_err(),
            ControllerError::OperatingPoint("x_jack_m")
        );
        // The error message names the field.
        let msg = ControllerError::Config("slow_phase").to_string();
        assert!(msg.contains("slow_phase"));
    }

    #[test]
    fn slow_loops_run_on_the_configured_phase_only() {
        let n = NominalModel::default();
        for phase in [0u32, 3, 9] {
            let cfg = ControllerConfig {
                slow_phase: phase,
                ..ControllerConfig::default()
            };
            let mut c = Controller::new(&n, &cfg).unwrap();
            let mut changes = Vec::new();
            let mut last = c.tick(0, &sample(0, &n)).omega_ref_rad_s;
            for k in 1..40u64 {
                let mut s = sample(k, &n);
                s.setpoint_elevator_rad = (4.0 + 0.01 * k as f64) * DEG; // a ramp: the set point moves
                let out = c.tick(k, &s);
                if out.omega_ref_rad_s != last {
                    changes.push(k);
                }
                last = out.omega_ref_rad_s;
            }
            let want: Vec<u64> = (1..40u64).filter(|k| k % 10 == u64::from(phase)).collect();
            assert_eq!(changes, want, "phase {phase}");
        }
    }

    #[test]
    fn ratio_follows_the_periods() {
        let n = NominalModel {
            base_period_ns: 50_000,
            ..NominalModel::default()
        };
        let c = Controller::new(&n, &ControllerConfig::for_nominal(&n)).unwrap();
        assert_eq!(c.rate_ratio(), 20);
        assert!((c.gains().current.q.period_s - 5e-5).abs() < 1e-18);
    }

    #[test]
    fn trimmed_at_rest_commands_the_holding_voltage() {
        let n = NominalModel::default();
        let cfg = ControllerConfig::default();
        let isq = 12.0;
        let op = OperatingPoint {
            x_jack_m: n.jack_position_m(4.0 * DEG),
            elevator_angle_rad: 4.0 * DEG,
            isq_a: isq,
            omega_motor_rad_s: 0.0,
            p1_pa: 10e5,
            p2_pa: 10e5,
        };
        let mut c = Controller::trimmed(&n, &cfg, &op).unwrap();
        // Measured currents = isq on the q axis at the angle of the sample: a = sqrt(2/3) (-isq sin theta).
        let mut s = sample(0, &n);
        let th: f64 = s.rotor_angle_rad;
        let k = crate::transforms::SQRT_2_3;
        s.i_a_a = k * (-isq * libm::sin(th));
        s.i_b_a = k * (-isq * libm::sin(th - 2.0 * std::f64::consts::PI / 3.0));
        let out = c.tick(0, &s);
        assert!(out.drive_enable && out.mode_valve_active);
        assert_eq!(out.fault, FaultCode::None);
        assert!((out.isq_a - isq).abs() < 1e-9 && out.isd_a.abs() < 1e-9);
        assert!((out.isq_ref_a - isq).abs() < 1e-9, "{}", out.isq_ref_a);
        assert!((out.vsq_v - n.ra_ohm * isq).abs() < 1e-9, "{}", out.vsq_v);
        assert!(out.vsd_v.abs() < 1e-9);
        assert!((out.cem_ref_nm - n.torque_constant_nm_per_a() * isq).abs() < 1e-9);
        assert!(out.omega_ref_rad_s.abs() < 1e-9);
    }

    #[test]
    fn a_fault_gives_the_safe_state_latched_until_reset() {
        let n = NominalModel::default();
        let mut c = Controller::new(&n, &ControllerConfig::default()).unwrap();
        assert!(c.tick(0, &sample(0, &n)).drive_enable);
        let mut s = sample(1, &n);
        s.e_bus_v = 50.0;
        let out = c.tick(1, &s);
        assert!(!out.drive_enable && !out.mode_valve_active);
        assert_eq!(out.fault, FaultCode::BusVoltageRange);
        assert_eq!((out.ka, out.kb, out.kc), (0.5, 0.5, 0.5));
        let out = c.tick(2, &sample(2, &n));
        assert_eq!(out.fault, FaultCode::BusVoltageRange);
        assert!(!out.drive_enable);
        assert_eq!(c.fault().map(|l| l.tick), Some(1));
        c.reset();
        let out = c.tick(3, &sample(3, &n));
        assert!(out.drive_enable && out.fault == FaultCode::None);
    }

    #[test]
    fn a_repeated_sample_repeats_the_previous_command() {
        let n = NominalModel::default();
        let mut c = Controller::new(&n, &ControllerConfig::default()).unwrap();
        let mut s = sample(0, &n);
        s.setpoint_elevator_rad = 5.0 * DEG;
        let first = c.tick(0, &s);
        let again = c.tick(1, &s);
        assert_eq!(first, again);
        let integ = c.integrators();
        c.tick(2, &s);
        assert_eq!(integ, c.integrators());
    }

    #[test]
    fn mechanical_resolver_angle_is_scaled_by_pole_pairs() {
        let n = NominalModel::default();
        let cfg = ControllerConfig {
            resolver: ResolverAngle::Mechanical,
            ..ControllerConfig::default()
        };
        let mut c = Controller::new(&n, &cfg).unwrap();
        let mut ce = Controller::new(&n, &ControllerConfig::default()).unwrap();
        let mut s = sample(0, &n);
        s.i_a_a = 5.0;
        s.i_b_a = 2.0;
        let mut se = s;
        s.rotor_angle_rad = 0.1;
        se.rotor_angle_rad = 0.4;
        let (a, b) = (c.tick(0, &s), ce.tick(0, &se));
        assert!((a.isd_a - b.isd_a).abs() < 1e-12 && (a.isq_a - b.isq_a).abs() < 1e-12);
    }
}
