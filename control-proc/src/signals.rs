//! What the controller reads each tick and what it answers: plain `Copy` structs, no heap, so the real-time
//! tick can take and return them by value. The lead maps them to and from the channel payloads of rt-core.

use crate::monitors::FaultCode;
use crate::svpwm::Duty;

/// One sensor sample (docs/DESIGN.md section 3, `sensors`), plus the set point for this tick. SI units; angles in
/// radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorInput {
    /// Tick of the sample (the plant's state at t_k).
    pub tick: u64,
    /// Jack position, m (0 at mid-stroke, positive extending).
    pub x_jack_m: f64,
    /// Motor (and pump) speed, rad/s, mechanical.
    pub omega_motor_rad_s: f64,
    /// Resolver angle, rad: electrical by default (a resolver with the machine's pole count), mechanical if
    /// the configuration says [`crate::config::ResolverAngle::Mechanical`]. Any finite value (wrapped or not).
    pub rotor_angle_rad: f64,
    /// Measured phase currents a and b, A (c = -a - b).
    pub i_a_a: f64,
    pub i_b_a: f64,
    /// DC bus voltage, V.
    pub e_bus_v: f64,
    /// Chamber pressures, Pa absolute (chamber 1 extends the jack).
    pub p1_pa: f64,
    pub p2_pa: f64,
    /// Elevator (surface) angle sensor, rad.
    pub elevator_angle_rad: f64,
    /// Mode valve position sensor: true = active (energised), false = damping.
    pub mode_valve_active: bool,
    /// Mode valve position sensor, continuous: 1 = fully active, 0 = damping (the hydraulic flow check runs
    /// only with the valve fully active).
    pub mode_valve_position: f64,
    /// Plant status flags (bit meanings are the plant's; the monitors trip on those in their mask).
    pub status_flags: u32,
    /// Elevator angle set point for this tick, rad.
    pub setpoint_elevator_rad: f64,
}

/// The controller's answer to one sample (docs/DESIGN.md section 3, `commands`), with the internals the records
/// hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandOutput {
    /// Tick of the sample answered.
    pub tick: u64,
    /// Switching functions of the three legs, in [0, 1].
    pub ka: f64,
    pub kb: f64,
    pub kc: f64,
    /// Mode valve command: true = 1 = active (energised), false = 0 = damping (the fail-safe).
    pub mode_valve_active: bool,
    /// Inverter enable; false = inverter off, motor free-wheeling.
    pub drive_enable: bool,
    /// Latched fault ([`FaultCode::None`] while healthy).
    pub fault: FaultCode,
    // --- internals for the record ---
    /// Elevator angle set point in use, rad.
    pub theta_ref_rad: f64,
    /// Jack position set point (the set point through the kinematics), m.
    pub x_jack_ref_m: f64,
    /// The angle the position loop controls (from the sensor it closes on), rad.
    pub theta_controlled_rad: f64,
    /// Speed set point, rad/s (mechanical).
    pub omega_ref_rad_s: f64,
    /// Torque set point, N m.
    pub cem_ref_nm: f64,
    /// Current set points, A.
    pub isd_ref_a: f64,
    pub isq_ref_a: f64,
    /// Measured dq currents (Park of the phase currents at the measured angle), A.
    pub isd_a: f64,
    pub isq_a: f64,
    /// dq voltage commands (after decoupling and limit), V.
    pub vsd_v: f64,
    pub vsq_v: f64,
}

impl CommandOutput {
    /// The safe answer: inverter off, mode valve to damping, neutral duties, the fault reported.
    pub fn safe(tick: u64, fault: FaultCode) -> Self {
        Self {
            tick,
            ka: Duty::NEUTRAL.ka,
            kb: Duty::NEUTRAL.kb,
            kc: Duty::NEUTRAL.kc,
            mode_valve_active: false,
            drive_enable: false,
            fault,
            theta_ref_rad: 0.0,
            x_jack_ref_m: 0.0,
            theta_controlled_rad: 0.0,
            omega_ref_rad_s: 0.0,
            cem_ref_nm: 0.0,
            isd_ref_a: 0.0,
            isq_ref_a: 0.0,
            isd_a: 0.0,
            isq_a: 0.0,
            vsd_v: 0.0,
            vsq_v: 0.0,
        }
    }
}
